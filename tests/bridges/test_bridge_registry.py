"""The backend registry: names to bridges, lazily; clear one-line failures."""

from __future__ import annotations

import subprocess
import sys

import pytest
from bridge_harness import ARM_SPECS, HAND_SPECS

from mtrc.bridge_settings import (
    BridgeSettings,
    CanBridgeSettings,
    FriBridgeSettings,
    Ros1BridgeSettings,
    Ros2BridgeSettings,
)
from mtrc.cli import build_parser
from mtrc.clock import MonotonicClock
from mtrc.config import load_settings
from mtrc.errors import ConfigError, MtrcError
from mtrc.robot.axes import AxisSpec
from mtrc.robot.backend import RobotBackend
from mtrc.robot.bridges.can import EXAMPLE_DBC
from mtrc.robot.bridges.common import BridgeUnavailableError, UnknownBackendError
from mtrc.robot.bridges.registry import (
    BACKENDS,
    BUILT_BY_RUNTIME,
    create_backend,
    group_backends,
)

CLOCK = MonotonicClock()


def one_line(error: MtrcError) -> str:
    text = str(error)
    assert "\n" not in text and text == error.detail
    return text


def test_an_unknown_backend_name_gives_one_line_listing_the_choices() -> None:
    """A typo in --backend or robot.backend names every valid backend."""
    with pytest.raises(UnknownBackendError) as info:
        create_backend("ros3", ARM_SPECS, None, CLOCK)
    assert isinstance(info.value, ConfigError)
    text = one_line(info.value)
    assert "'ros3'" in text and all(name in text for name in BACKENDS)


def test_every_name_of_the_backend_table_is_taken_everywhere() -> None:
    """`mtrc serve --backend NAME` and ``robot.backend`` take every name of the one table; a
    name is either built by the Runtime (sim, mujoco) or a bridge with a settings section of
    its own."""
    parser = build_parser()
    for name in BACKENDS:
        assert parser.parse_args(["serve", "--backend", name]).backend == name
        settings = load_settings(**{"robot.backend": name})
        assert settings.robot.backend == name
        section = settings.bridge_section(name)
        assert (section is None) == (name in BUILT_BY_RUNTIME), name
    assert BUILT_BY_RUNTIME == ("sim", "mujoco")


def test_sim_is_left_to_the_composition_root() -> None:
    """'sim' creates nothing here: the Runtime builds the simulated robot itself."""
    assert create_backend("sim", ARM_SPECS + HAND_SPECS, None, CLOCK) is None


@pytest.mark.parametrize(
    ("name", "specs", "section", "class_name"),
    [
        ("fri", ARM_SPECS, FriBridgeSettings(), "FriBridge"),
        ("can", HAND_SPECS, CanBridgeSettings(interface="virtual", dbc=EXAMPLE_DBC), "CanBridge"),
        ("ros2", ARM_SPECS + HAND_SPECS, Ros2BridgeSettings(), "Ros2Bridge"),
        ("ros1", HAND_SPECS, Ros1BridgeSettings(), "Ros1Bridge"),
    ],
)
def test_each_name_creates_its_bridge_unconnected(
    name: str, specs: tuple[AxisSpec, ...], section: BridgeSettings, class_name: str
) -> None:
    """Each backend name gives its bridge, a RobotBackend named after it (and its group)."""
    backend = create_backend(name, specs, section, CLOCK)
    assert type(backend).__name__ == class_name
    assert isinstance(backend, RobotBackend)
    groups = {s.group for s in specs}
    assert backend.name == (name if len(groups) == 2 else f"{name}:{groups.pop()}")
    assert backend.joints == tuple(s.name for s in specs)
    assert backend.last_stamp is None


@pytest.mark.parametrize(
    ("name", "module", "specs", "hint"),
    [
        ("ros2", "cyclonedds", ARM_SPECS, "pip install"),
        ("can", "can", HAND_SPECS, "pip install"),
        ("can", "cantools", HAND_SPECS, "pip install"),
        ("ros1", "rospy", HAND_SPECS, "tools/system-deps.sh"),
    ],
)
def test_a_missing_middleware_fails_at_start_up_in_one_line(
    monkeypatch: pytest.MonkeyPatch, name: str, module: str, specs: tuple[AxisSpec, ...], hint: str
) -> None:
    """Without its middleware a bridge fails when it is created, saying what to install."""
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` fail
    section = CanBridgeSettings(dbc=EXAMPLE_DBC) if name == "can" else None
    with pytest.raises(BridgeUnavailableError) as info:
        create_backend(name, specs, section, CLOCK)
    text = one_line(info.value)
    assert f"the {name} bridge needs" in text and module in text and hint in text


def test_a_section_of_the_wrong_bridge_is_refused() -> None:
    """Handing the [ros1] section to the FRI bridge is a configuration error."""
    with pytest.raises(ConfigError, match=r"\[fri\]"):
        create_backend("fri", ARM_SPECS, Ros1BridgeSettings(), CLOCK)


def test_the_default_install_imports_no_bridge_and_no_middleware() -> None:
    """Importing the registry (as the server does) loads no bridge module and no middleware."""
    code = (
        "import sys, mtrc.robot.bridges.registry, mtrc.bridge_settings\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in "
        "('can', 'cantools', 'cyclonedds', 'rospy', 'genpy')"
        " or m in ('mtrc.robot.bridges.ros1', 'mtrc.robot.bridges.ros2',"
        " 'mtrc.robot.bridges.fri', 'mtrc.robot.bridges.can')]\n"
        "print(bad)\n"
        "print('/usr/lib/python3/dist-packages' in sys.path)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    ).stdout.split("\n")
    assert out[0] == "[]"
    assert out[1] == "False"


def test_arm_and_hand_on_different_backends_are_grouped_per_backend() -> None:
    """robot.arm_backend = fri, robot.hand_backend = ros1: one bridge each; both on ros2: one."""
    split = {"arm": "fri", "hand": "ros1"}
    assert group_backends(lambda g: split[g]) == {"fri": ("arm",), "ros1": ("hand",)}
    assert group_backends(lambda g: "ros2") == {"ros2": ("arm", "hand")}
