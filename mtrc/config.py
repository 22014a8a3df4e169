"""Settings: every configurable number of mtrc, from defaults, a TOML file and the environment.

Precedence, highest first: explicit overrides (the command line), ``MTRC_`` environment
variables (nested keys joined by ``__``, e.g. ``MTRC_GESTURE__SETTLE_S=1.0``), the TOML file
given with ``--config``, the defaults below. Bad values raise ``ConfigError`` naming the key.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Final, Literal, get_args
from urllib.parse import urlsplit

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator
from pydantic_settings import (
    BaseSettings,
    InitSettingsSource,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    TomlConfigSettingsSource,
)

from mtrc.bridge_settings import (
    BRIDGE_SETTINGS,
    BridgeSettings,
    CanBridgeSettings,
    FriBridgeSettings,
    Ros1BridgeSettings,
    Ros2BridgeSettings,
)
from mtrc.errors import ConfigError
from mtrc.scene_settings import SceneSettings

BackendName = Literal["sim", "mujoco", "ros1", "ros2", "fri", "can"]
"""The one table of robot backend names: ``robot.backend``, ``--backend`` and the backend
registry take theirs from here. A bridge's name also keys its section (``BRIDGE_SETTINGS``, a
``Settings`` field of that name) and its class (``mtrc.robot.bridges.registry``); ``sim`` and
``mujoco`` are built by the Runtime."""

BACKENDS: Final[tuple[str, ...]] = get_args(BackendName)
"""Every backend name, in ``BackendName`` order."""

SEED_SAFE_BOX: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = (
    (-0.2, 0.4),
    (-1.2, -0.8),
    (1.05, 1.17),
)
"""The seed's palm safe box in the world frame [m] (seed Table 4.3): x, y, z ranges."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class GestureSettings(_Section):
    """Gesture parsing (seed 4.3.1)."""

    settle_s: float = Field(0.25, ge=0.0, le=10.0)
    """Time a gesture stays locked after it appears or its pointer count changes [s]."""
    deadband_mm: float = Field(1.0, ge=0.0, le=50.0)
    """Movement a pointer must make before it is passed on to the controls [mm]."""


class AxesSettings(_Section):
    """The AxisManager (seed 5.4)."""

    rate_hz: float = Field(100.0, gt=0.0, le=1000.0)
    """AxisManager tick rate [Hz]."""
    speed_scale: float = Field(1.0, gt=0.0, le=1.0)
    """Every axis's maximum speed is multiplied by this (0 < s <= 1)."""
    init_samples: int = Field(20, ge=1, le=1000)
    """Joint-state samples to receive before targets are accepted (seed 5.4.3)."""


class RobotSettings(_Section):
    """Which backend drives the arm and the hand."""

    backend: BackendName = "sim"
    """Backend for arm and hand."""
    arm_backend: BackendName | None = None
    """Backend for the arm, overriding ``backend``."""
    hand_backend: BackendName | None = None
    """Backend for the hand, overriding ``backend``."""

    def backend_for(self, group: Literal["arm", "hand"]) -> BackendName:
        """Return the backend that drives ``group``."""
        chosen = self.arm_backend if group == "arm" else self.hand_backend
        return chosen if chosen is not None else self.backend


class ArmSettings(_Section):
    """Cartesian arm control (seed 5.5.2)."""

    safe_box: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = SEED_SAFE_BOX
    """Palm safe box ``[[x0, x1], [y0, y1], [z0, z1]]`` in the world frame [m]."""
    max_jump_deg: float = Field(15.0, gt=0.0, le=180.0)
    """An IK answer moving any arm joint further than this from its measured value is rejected
    [deg] (seed 5.5.2; the home move bypasses it while the interlock is held)."""
    ik_retries: int = Field(4, ge=0, le=50)
    """How often a rejected IK answer is retried with a new retry number before the goal is
    given up."""
    ik_timeout_s: float = Field(0.01, gt=0.0, le=1.0)
    """The IK request's ``timeout`` [s]: its fixed work budget, not a wall-clock race."""
    elbow_margin_deg: float = Field(10.0, ge=0.0, le=60.0)
    """Yaw choice: a palm yaw is used only if the arm reaches it with the elbow (A3) this far
    inside its limit [deg]."""
    palm_cone_deg: float = Field(10.0, ge=0.0, le=30.0)
    """Where no level palm reaches a palm target at its yaw, the arm's IK asks for the palm
    normal within this angle of world down instead, the yaw free [deg] (a cone goal)."""

    @field_validator("safe_box")
    @classmethod
    def _ranges_ordered(
        cls, box: tuple[tuple[float, float], ...]
    ) -> tuple[tuple[float, float], ...]:
        for axis, (low, high) in zip("xyz", box, strict=True):
            if not low < high:
                raise ValueError(f"the {axis} range must have lower < upper, got [{low}, {high}]")
        return box


class FingertipSettings(_Section):
    """Direct fingertip mapping (seed 4.4, 5.2.2, 5.6)."""

    plane_z: float = Field(1.07, ge=0.5, le=2.0)
    """Height z0 [m, world] of the plane's base b = (0.1, -1.1, z0) the fingertips are mapped
    onto; the palm stays about 0.05..0.1 m above it, inside the safe box."""
    return_radius_mm: float = Field(15.0, gt=0.0, le=100.0)
    """A finger put down within this distance [mm] of a lifted, still included fingertip takes
    it over again (seed 5.2.2)."""
    max_error_m: float = Field(0.02, gt=0.0, le=0.2)
    """Largest fingertip position error [m] of an accepted (approximate) IK answer."""
    max_tilt_deg: float = Field(10.0, gt=0.0, le=90.0)
    """Largest angle [deg] between the palm normal of an accepted answer and world -z."""
    ik_timeout_s: float = Field(0.02, gt=0.0, le=1.0)
    """The fingertip IK request's ``timeout`` [s] (a work budget of about that much CPU time:
    enough for the gradient phase from a nearby start; the global phase's far answers would
    fail the jump check anyway)."""


class SynergySettings(_Section):
    """Grasp-synergy data (seed 5.5.3)."""

    directory: Path | None = None
    """The folder with ``g1mean.txt`` .. ``g8vecs.txt``; None: the source tree's
    ``synergies/`` (``Path(mtrc.__file__).parent.parent / "synergies"``)."""


class ServerSettings(_Section):
    """The web server (``mtrc serve``)."""

    host: str = "0.0.0.0"
    port: int = Field(8000, ge=1, le=65535)
    token: str | None = Field(None, min_length=8)
    """Pairing token; a fresh random one is made at start-up when unset."""
    viewer: bool = True
    viewer_port: int = Field(8080, ge=1, le=65535)
    """viser's own port, bound to loopback and relayed through ``port``."""
    record_dir: Path = Path("logs")
    """Where every session is recorded as a touch log."""
    certfile: Path | None = None
    keyfile: Path | None = None
    record_keep_days: float = Field(30.0, ge=0.0, le=36500.0)
    """Session logs older than this [days] are deleted at start-up and when a session opens;
    0 keeps them all."""
    record_keep_files: int = Field(1000, ge=0, le=1_000_000)
    """At most this many session logs are kept (the oldest go first); 0 keeps them all."""
    message_rate_hz: float = Field(400.0, gt=0.0, le=100000.0)
    """Messages per second one connection may send on average [1/s]; a page sends about 120."""
    message_burst: int = Field(400, ge=1, le=100000)
    """Messages one connection may send at once above ``message_rate_hz``."""
    public_url: str | None = None
    """The base URL printed in the banner and its QR code instead of this machine's interface
    addresses (docker, reverse proxies), e.g. ``http://lab-pc.local:8000``."""
    state_hz: float = Field(30.0, gt=0.0, le=30.0)
    """Rate of ``state`` broadcasts [Hz], at most 30."""
    reconnect_s: float = Field(10.0, ge=0.0, le=600.0)
    """A controller that reconnects with its ``client_id`` within this time [s] gets its lease
    back; meanwhile no one else can take it."""
    web_dir: Path | None = None
    """The page's files; None: the ``web/`` folder of the source tree."""

    @field_validator("public_url")
    @classmethod
    def _http_url(cls, url: str | None) -> str | None:
        if url is None:
            return None
        parts = urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.netloc:
            raise ValueError(f"must be an http:// or https:// URL with a host, got {url!r}")
        if parts.query or parts.fragment:
            raise ValueError("must not carry a query or fragment (the token is added to it)")
        return url.rstrip("/")


class Settings(BaseSettings):
    """All of mtrc's settings. Build with ``load_settings``; every section is immutable."""

    model_config = SettingsConfigDict(
        env_prefix="MTRC_",
        env_nested_delimiter="__",
        extra="forbid",
        frozen=True,
        nested_model_default_partial_update=True,
    )

    config_file: Path | None = None
    """The TOML file these settings were read from, if any."""
    gesture: GestureSettings = GestureSettings()
    axes: AxesSettings = AxesSettings()
    robot: RobotSettings = RobotSettings()
    arm: ArmSettings = ArmSettings()
    fingertips: FingertipSettings = FingertipSettings()
    synergies: SynergySettings = SynergySettings()
    server: ServerSettings = ServerSettings()
    ros1: Ros1BridgeSettings = Ros1BridgeSettings()
    ros2: Ros2BridgeSettings = Ros2BridgeSettings()
    fri: FriBridgeSettings = FriBridgeSettings()
    can: CanBridgeSettings = CanBridgeSettings()
    scene: SceneSettings = SceneSettings()

    def bridge_section(self, name: str) -> BridgeSettings | None:
        """The section of the bridge backend ``name`` (``self.ros1`` for ``"ros1"``), None for
        a backend without one (``sim``, ``mujoco``)."""
        if name not in BRIDGE_SETTINGS:
            return None
        section: BridgeSettings = getattr(self, name)
        return section

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        """Overrides, then environment, then the TOML file named by ``config_file``."""
        assert isinstance(init_settings, InitSettingsSource)
        config_file = init_settings.init_kwargs.get("config_file")
        sources: list[PydanticBaseSettingsSource] = [init_settings, env_settings]
        if config_file is not None:
            sources.append(TomlConfigSettingsSource(settings_cls, toml_file=config_file))
        return tuple(sources)


def _nest(overrides: dict[str, Any]) -> dict[str, Any]:
    """Turn ``{"gesture.settle_s": 1.0}`` into ``{"gesture": {"settle_s": 1.0}}``."""
    nested: dict[str, Any] = {}
    for dotted, value in overrides.items():
        *sections, key = dotted.split(".")
        node = nested
        for section in sections:
            node = node.setdefault(section, {})
        node[key] = value
    return nested


REMOVED_KEYS: Final[dict[str, str]] = {
    "server.flood_messages": "delete it (it was never read: a connection is closed as a flood, "
    "1008, when it sends more than twice server.message_rate_hz within one second)",
}
"""Keys that older config files may still carry, and what to do instead."""


def _describe(error: ValidationError) -> str:
    """One line per invalid key: ``key: problem (got value)``; a removed key says why."""
    lines = []
    for item in error.errors():
        key = ".".join(str(part) for part in item["loc"])
        if item["type"] == "extra_forbidden" and key in REMOVED_KEYS:
            lines.append(f"{key} is no longer a setting; {REMOVED_KEYS[key]}")
            continue
        got = f" (got {item['input']!r})" if item["type"] != "missing" else ""
        lines.append(f"{key}: {item['msg']}{got}")
    return "; ".join(lines)


def load_settings(config_file: Path | None = None, **overrides: Any) -> Settings:
    """Read settings from defaults, ``config_file`` (TOML), ``MTRC_*`` variables and overrides.

    Args:
        config_file: a TOML file with sections ``[gesture]``, ``[axes]``, ``[robot]``, ``[arm]``,
            ``[server]``; None for none.
        overrides: dotted keys (``"server.port"``) with values that beat every other source;
            a value of None is ignored, so unset command-line options can be passed as they are.

    Raises:
        ConfigError: the file is missing or not TOML, a key is unknown, or a value is invalid.
    """
    if config_file is not None:
        config_file = Path(config_file)
        try:
            tomllib.loads(config_file.read_text(encoding="utf-8"))
        except OSError as error:
            raise ConfigError(f"cannot read config file {config_file}: {error.strerror}") from None
        except UnicodeDecodeError:
            raise ConfigError(
                f"config file {config_file} is not a TOML text file (not UTF-8)"
            ) from None
        except tomllib.TOMLDecodeError as error:
            raise ConfigError(f"config file {config_file} is not valid TOML: {error}") from None
    given = _nest({key: value for key, value in overrides.items() if value is not None})
    try:
        return Settings(config_file=config_file, **given)
    except ValidationError as error:
        where = f" in {config_file}" if config_file else ""
        raise ConfigError(f"invalid settings{where}: {_describe(error)}") from None
