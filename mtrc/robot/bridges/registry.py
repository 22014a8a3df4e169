"""The backend registry: the one place that imports a bridge, and only the one asked for.

``create_backend(name, joints, section, clock)`` maps ``"ros1"``, ``"ros2"``, ``"fri"`` and
``"can"`` to their bridge classes, importing the bridge module with importlib when it is first
asked for; the bridge imports its middleware when it is created, so a missing middleware fails
at start-up with one line (``BridgeUnavailableError``) and the default install needs none.

``"sim"`` and ``"mujoco"`` return None: the simulated robot and the physics backend need the
initial pose, noise seed, scene and rate that only the composition root (the Runtime) has, so
it builds ``SimulatedRobot`` and ``MujocoRobot`` itself.

Composition: call ``create_backend`` once per backend name, with the joints of every group that
runs on it (``group_backends`` groups them). The ROS 1 bridge has to share one rospy node per
process anyway, and one bridge for arm and hand on the same middleware halves the traffic.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from typing import Final

from mtrc.bridge_settings import BRIDGE_SETTINGS, BridgeSettings
from mtrc.clock import Clock
from mtrc.config import BACKENDS
from mtrc.errors import ConfigError
from mtrc.robot.axes import GROUPS, AxisSpec, Group
from mtrc.robot.backend import RobotBackend
from mtrc.robot.bridges.common import UnknownBackendError

__all__ = ["BACKENDS", "create_backend", "group_backends"]

_CLASSES: Final = {
    "ros1": ("mtrc.robot.bridges.ros1", "Ros1Bridge"),
    "ros2": ("mtrc.robot.bridges.ros2", "Ros2Bridge"),
    "fri": ("mtrc.robot.bridges.fri", "FriBridge"),
    "can": ("mtrc.robot.bridges.can", "CanBridge"),
}
"""Each bridge backend's module and class, imported when first asked for."""

BUILT_BY_RUNTIME: Final = tuple(name for name in BACKENDS if name not in _CLASSES)
"""The backends without a bridge (``sim``, ``mujoco``): the composition root builds them."""


def create_backend(
    name: str,
    group_joints: Sequence[AxisSpec],
    settings_section: BridgeSettings | None,
    clock: Clock,
) -> RobotBackend | None:
    """Create (not connect) the backend ``name`` for ``group_joints``.

    Args:
        name: one of ``BACKENDS``.
        group_joints: the axes it drives (one group or both).
        settings_section: the bridge's section (e.g. ``settings.ros1``), None for its defaults.
        clock: the Runtime's clock.

    Returns:
        The bridge, or None for ``"sim"`` and ``"mujoco"`` (the composition root builds them).

    Raises:
        UnknownBackendError: ``name`` is no backend.
        BridgeUnavailableError: the bridge's middleware is not installed.
        ConfigError: the section is of the wrong kind or the joints do not suit the bridge.
    """
    if name in BUILT_BY_RUNTIME:
        return None
    entry = _CLASSES.get(name)
    if entry is None:
        raise UnknownBackendError(
            f"unknown robot backend {name!r}; use one of {', '.join(BACKENDS)}",
            backend=name,
            known=BACKENDS,
        )
    model = BRIDGE_SETTINGS[name]
    settings = model() if settings_section is None else settings_section
    if not isinstance(settings, model):
        raise ConfigError(
            f"the {name} backend needs a [{name}] section ({model.__name__}), "
            f"not {type(settings).__name__}",
            backend=name,
        )
    groups = sorted({s.group for s in group_joints})
    label = name if len(groups) != 1 else f"{name}:{groups[0]}"
    module_name, class_name = entry
    bridge_class = getattr(importlib.import_module(module_name), class_name)
    backend: RobotBackend = bridge_class(group_joints, settings, clock, name=label)
    return backend


def group_backends(backend_for: Callable[[Group], str]) -> dict[str, tuple[Group, ...]]:
    """Backend name -> the groups it drives, e.g. ``{"fri": ("arm",), "ros1": ("hand",)}``.

    ``backend_for`` is ``RobotSettings.backend_for``.
    """
    plan: dict[str, tuple[Group, ...]] = {}
    for group in GROUPS:
        name = backend_for(group)
        plan[name] = (*plan.get(name, ()), group)
    return plan
