"""Settings: defaults, TOML file, environment and overrides, and clear errors for bad values."""

from pathlib import Path

import pytest

from mtrc.config import SEED_SAFE_BOX, load_settings
from mtrc.errors import ConfigError


def test_defaults_are_protocol_defaults() -> None:
    """With no file and no environment, every key has the default docs/protocol.md documents."""
    settings = load_settings()
    assert settings.gesture.settle_s == 0.25
    assert settings.gesture.deadband_mm == 1.0
    assert settings.axes.rate_hz == 100
    assert settings.axes.speed_scale == 1.0
    assert settings.robot.backend == "sim"
    assert settings.robot.backend_for("arm") == "sim"
    assert settings.arm.safe_box == SEED_SAFE_BOX
    assert settings.server.port == 8000
    assert settings.server.host == "0.0.0.0"


def test_toml_file_sets_keys(tmp_path: Path) -> None:
    """A TOML file sets nested keys; unset keys keep their defaults."""
    config = tmp_path / "mtrc.toml"
    config.write_text(
        '[gesture]\nsettle_s = 1.0\n[robot]\nbackend = "ros1"\narm_backend = "fri"\n'
        "[arm]\nsafe_box = [[-0.1, 0.3], [-1.1, -0.9], [1.06, 1.16]]\n"
    )
    settings = load_settings(config)
    assert settings.gesture.settle_s == 1.0
    assert settings.gesture.deadband_mm == 1.0
    assert settings.robot.backend_for("arm") == "fri"
    assert settings.robot.backend_for("hand") == "ros1"
    assert settings.arm.safe_box[1] == (-1.1, -0.9)


def test_environment_beats_file_and_overrides_beat_environment(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Precedence: command-line overrides, then MTRC_ variables, then the file."""
    config = tmp_path / "mtrc.toml"
    config.write_text("[axes]\nspeed_scale = 0.5\nrate_hz = 50\n[server]\nport = 9000\n")
    monkeypatch.setenv("MTRC_AXES__SPEED_SCALE", "0.25")
    monkeypatch.setenv("MTRC_SERVER__PORT", "9001")
    settings = load_settings(config, **{"server.port": 9002, "server.host": None})
    assert settings.axes.speed_scale == 0.25
    assert settings.axes.rate_hz == 50
    assert settings.server.port == 9002
    assert settings.server.host == "0.0.0.0"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[gesture]\nsettle_s = -1\n", "gesture.settle_s"),
        ("[axes]\nspeed_scale = 1.5\n", "axes.speed_scale"),
        ("[axes]\nspeed_scale = 0\n", "axes.speed_scale"),
        ('[robot]\nbackend = "ros3"\n', "robot.backend"),
        ("[arm]\nsafe_box = [[0.4, -0.2], [-1.2, -0.8], [1.05, 1.17]]\n", "lower < upper"),
        ("[gesture]\nsettle = 1.0\n", "gesture.settle"),
        ("[nonsense]\nx = 1\n", "nonsense"),
        (
            "[server]\nflood_messages = 400\n",
            "server.flood_messages is no longer a setting; delete it",
        ),
    ],
)
def test_bad_values_name_the_key(tmp_path: Path, text: str, message: str) -> None:
    """A bad value or an unknown key is refused with a message naming the key and the file."""
    config = tmp_path / "bad.toml"
    config.write_text(text)
    with pytest.raises(ConfigError) as caught:
        load_settings(config)
    assert message in caught.value.detail
    assert str(config) in caught.value.detail


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    """A missing file and a file that is not TOML each give a one-line error."""
    with pytest.raises(ConfigError, match="cannot read config file"):
        load_settings(tmp_path / "absent.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[gesture\nsettle_s = ")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_settings(broken)


def test_settings_are_immutable() -> None:
    """Settings cannot be changed after loading (the Runtime shares them)."""
    settings = load_settings()
    with pytest.raises(ValueError, match="frozen"):
        settings.gesture.settle_s = 3.0  # type: ignore[misc]
