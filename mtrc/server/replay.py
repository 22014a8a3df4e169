"""``mtrc replay``: a touch log through the Runtime, headless and deterministic (docs/protocol.md
"Touch log", "Replay output").

The Runtime runs with the simulated robot (or, where the config says ``mujoco``, the physics
backend, whose records add ``scene``), a ``VirtualClock`` and IK solved synchronously when a
goal is posted, so the same log gives the same output, bit for bit on one installation (the
solver's answers depend on the request alone; the simulated robot's noise is seeded).

Time: the clock is driven by each line's ``rt`` where present, else its ``t`` [ms]. The
simulated robot has already published its initial joint states when the first message arrives:
the clock starts ``warmup_s`` before the first line's time, the robot connects then, and the
AxisManager is initialised by the first ``poll``. For each message at time t the Runtime's
``poll(t)`` runs first (every AxisManager tick due at or before t), then the message is handled,
then its record is written. A message the Runtime refuses (as the live server would, with an
``error`` frame) changes nothing and still gets its record. ``invalid`` lines get no record but
count in ``in``.

Records are compact JSON, one per line, with docs/protocol.md's fields: ``in``, ``t``, ``type``,
``mode``, ``interlock``, ``gestures``, ``amplitudes``, ``palm``, ``fingertips``, ``targets``,
``current_targets``, ``measured`` (every joint by name [rad]; a value not measured yet is null).
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from mtrc.clock import VirtualClock
from mtrc.config import Settings
from mtrc.errors import BadMessageError, MtrcError
from mtrc.kinematics.model import RobotModel
from mtrc.robot.axes import GROUPS
from mtrc.robot.backend import RobotBackend
from mtrc.robot.bridges.registry import group_backends
from mtrc.server.runtime import Runtime, physics_robot, simulated_robot
from mtrc.server.wire import json_safe
from mtrc.touch.log import LogEntry, read_touch_log

SIM_RATE_HZ = 100.0
"""The simulated robot's sample rate [Hz] (``SimulatedRobot``'s default)."""


def warmup_s(settings: Settings) -> float:
    """How long before the first line the simulated robot starts [s]: its ``init_samples``
    samples and a little more."""
    return (settings.axes.init_samples + 5) / SIM_RATE_HZ


def read_entries(path: Path) -> list[LogEntry]:
    """Every entry of the log, read before anything runs, so that a malformed line fails the
    replay before any output.

    Raises:
        LogFormatError: a malformed line (its ``detail`` starts with ``line N:``).
        BadMessageError: the file cannot be read.
    """
    try:
        return list(read_touch_log(path))
    except OSError as error:
        raise BadMessageError(f"cannot read {path}: {error.strerror}", path=str(path)) from None


def replay_backends(
    settings: Settings, model: RobotModel, clock: VirtualClock
) -> list[RobotBackend]:
    """The physics backend for the groups the config puts on ``mujoco``, the simulated robot
    for the others (a replay never reaches a real robot)."""
    physics = group_backends(settings.robot.backend_for).get("mujoco", ())
    others = tuple(group for group in GROUPS if group not in physics)
    backends: list[RobotBackend] = []
    if physics:
        backends.append(physics_robot(settings, model, clock, groups=physics))
    if others:
        backends.append(simulated_robot(model, clock, groups=others))
    return backends


def record(runtime: Runtime, entry: LogEntry) -> dict[str, Any]:
    """The replay-output record of ``entry`` after it was handled; with the physics backend
    also ``scene``, the objects' poses (``state.scene``)."""
    assert entry.message is not None
    snap = runtime.axes.snapshot()
    scene = runtime.snapshot().scene
    extra = {} if scene is None else {"scene": scene.model_dump(mode="json")}
    return {
        "in": entry.index,
        "t": entry.time_ms,
        "type": entry.message.type,
        "mode": runtime.mode,
        "interlock": runtime.interlock,
        "gestures": runtime.gestures(),
        "amplitudes": runtime.amplitudes(),
        "palm": runtime.palm(),
        "fingertips": runtime.fingertips(),
        "targets": json_safe(snap.as_dict("target")),
        "current_targets": json_safe(snap.as_dict("current_target")),
        "measured": json_safe(snap.as_dict("measured")),
        **extra,
    }


def replay_records(
    entries: list[LogEntry],
    settings: Settings,
    model: RobotModel | None = None,
    extra: Callable[[Runtime], dict[str, Any]] | None = None,
) -> Iterator[dict[str, Any]]:
    """Run ``entries`` through a fresh Runtime (module docstring); yield one record per
    message, with the fields of ``extra(runtime)`` added where given (e.g. the study
    metrics' ``ik_failures``)."""
    messages = [entry for entry in entries if entry.message is not None]
    if not messages:
        return
    first = messages[0].time_ms / 1000.0
    clock = VirtualClock(first - warmup_s(settings))
    model = model if model is not None else RobotModel.build()
    runtime = Runtime(
        settings,
        clock,
        ik_inline=True,
        model=model,
        backends=replay_backends(settings, model, clock),
    )
    runtime.start()
    try:
        for entry in messages:
            assert entry.message is not None
            now = max(clock.now(), entry.time_ms / 1000.0)
            clock.set(now)
            runtime.poll(now)
            with contextlib.suppress(MtrcError):  # refused as live: nothing changed
                runtime.handle(entry.message, now)
            item = record(runtime, entry)
            yield item if extra is None else {**item, **extra(runtime)}
    finally:
        runtime.close()


def dumps(item: dict[str, Any]) -> str:
    """One output line: compact JSON (``repr`` floats, so the bits survive)."""
    return json.dumps(item, separators=(",", ":"), allow_nan=False)


def replay(
    path: Path,
    settings: Settings,
    out: IO[str],
    model: RobotModel | None = None,
    entries: list[LogEntry] | None = None,
) -> int:
    """Replay the log at ``path`` (or its already read ``entries``) into ``out`` (JSON Lines);
    returns the number of records.

    Raises:
        LogFormatError: a malformed line (before anything is written).
        BadMessageError: the file cannot be read.
    """
    count = 0
    for item in replay_records(
        entries if entries is not None else read_entries(path), settings, model
    ):
        out.write(dumps(item) + "\n")
        count += 1
    out.flush()
    return count
