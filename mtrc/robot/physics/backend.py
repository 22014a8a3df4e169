"""``MujocoRobot``: the physics backend, a ``RobotBackend`` whose robot is a MuJoCo simulation
of the arm, the hand and the objects on the table (``model.py``, ``world.py``).

Time: the physics advances by the Runtime's clock, in whole samples of ``steps_per_sample``
physics steps (100 Hz samples of five 2 ms steps by default) on the grid
``t0 + k / rate_hz`` from ``connect``. ``poll(now)`` makes every sample up to ``now`` due;
the physics thread steps them and the samples come back, stamped with their grid times, from
this or a later ``poll``. Nothing in the physics reads a clock.

Determinism (``wait``: replay, tests on a virtual clock): a command given to ``send`` (and a
``reset_scene``) takes effect from the first sample that a later ``poll`` makes due, so what
the physics does depends only on the order of ``send``, ``reset_scene`` and ``poll(now)``
calls and their ``now``, never on the thread's speed: the same calls give the same samples,
bit for bit, and ``poll`` returns once every due sample is stepped.

Live (no ``wait``, the server): ``poll`` never blocks, and the thread also makes samples due by
reading the clock it was given (it sleeps until the next sample's time), so the physics keeps
pace between polls; a command takes effect from the next sample the thread starts. Samples the
thread has not finished come with a later poll, and a physics thread that falls 200 ms behind
the clock makes the robot ``lost``, as a silent bridge would. The live sample grid starts at
the first ``poll`` (not at ``connect``), so a slow start-up of the server (the 3D view being
built) is not taken for a lagging physics.

States (``state.robot``): ``initializing`` until the AxisManager has its first samples, ``ok``
while the physics keeps up, ``lost`` when it falls behind or diverges (``problem`` says which;
a diverged physics stops until ``reset_scene``).

Threads: the Runtime's calls run on its loop; the physics runs on ``mtrc-physics``; they share
only the event queue, the goal, the sample outbox and the scene snapshot, under one condition.
MuJoCo releases the GIL while it steps.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Mapping, Sequence
from typing import Any, Final

from mtrc.clock import Clock
from mtrc.errors import ConfigError
from mtrc.robot.axes import AxisSpec
from mtrc.robot.backend import JointSample
from mtrc.robot.backend_base import BackendBase
from mtrc.robot.physics.model import TIMESTEP_S, build_model
from mtrc.robot.physics.world import ObjectPose, PhysicsWorld
from mtrc.scene_settings import SceneSettings

__all__ = ["MujocoRobot"]

_log = logging.getLogger(__name__)

_STEP_EPS: Final = 1e-9
"""Samples due are ``floor(elapsed * rate + eps)`` (as the simulated robot's steps)."""

_RESET: Final = "reset"


class MujocoRobot(BackendBase):
    """The physics backend (module docstring).

    Args:
        specs: the joints it drives and measures (one group or both; the others' drives hold
            their initial positions).
        initial: every joint's starting position [rad] (all of ``mtrc.names.ALL_JOINTS``).
        clock: the Runtime's clock.
        scene: the table and objects.
        rate_hz: sample rate [Hz]; ``1 / (rate_hz * timestep)`` must be a whole number.
        timestep: the physics step [s].
        wait: ``poll`` waits for the due samples (replay and virtual clocks).
        name: the backend's name.
    """

    def __init__(
        self,
        specs: Sequence[AxisSpec],
        initial: Mapping[str, float],
        clock: Clock,
        scene: SceneSettings,
        rate_hz: float = 100.0,
        timestep: float = TIMESTEP_S,
        wait: bool = False,
        name: str = "mujoco",
    ) -> None:
        super().__init__(name, specs)
        steps = 1.0 / (rate_hz * timestep)
        if not (math.isfinite(steps) and steps >= 1.0 and abs(steps - round(steps)) < 1e-9):
            raise ConfigError(
                f"a sample period of 1/{rate_hz:g} s is no whole number of {timestep:g} s steps"
            )
        self._clock = clock
        self._rate_hz = float(rate_hz)
        self.steps_per_sample = round(steps)
        self._wait = wait
        self.scene_settings = scene
        self.world = PhysicsWorld(build_model(scene, timestep), initial, scene.table_z)
        self._cond = threading.Condition()
        self._events: list[tuple[int, Any]] = []
        self._goal = 0
        self._done = 0
        self._outbox: list[JointSample] = []
        self._objects: list[ObjectPose] = self.world.objects()
        self._fallen: set[str] = set()
        self._notice: str | None = None
        self._failure: str | None = None
        self._restart = False
        self._stop = False
        self._thread: threading.Thread | None = None
        self._t0 = 0.0
        self._started = False

    # ---- RobotBackend ----------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        """Whether the physics thread runs (``connect`` called, ``close`` not since)."""
        return self._thread is not None

    @property
    def problem(self) -> str | None:
        """Why the physics stopped publishing, in words; None while it runs."""
        return self._failure

    def connect(self) -> None:
        """Start the physics thread with the sample grid at ``clock.now()`` (live: at the
        first ``poll``); idempotent."""
        if self._thread is not None:
            return
        with self._cond:
            self._t0 = self._clock.now()
            self._started = self._wait
            self._goal = self._done = 0
            self._events.clear()
            self._stop = False
        self._thread = threading.Thread(target=self._run, name="mtrc-physics", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the physics thread; the world keeps its state for a later ``connect``."""
        thread, self._thread = self._thread, None
        if thread is None:
            return
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        thread.join()

    def send(self, commands: Mapping[str, float]) -> None:
        """Command positions [rad] (clipped into the limits), from the next due sample on.
        Atomic: an unknown joint or a non-finite value changes nothing."""
        clipped = self._checked(commands)
        with self._cond:
            self._events.append((self._goal, clipped))

    def poll(self, now: float) -> list[JointSample]:
        """Make the samples up to ``now`` [s] due; return those stepped since the last poll,
        oldest first (all due ones with ``wait``)."""
        self._require_connected()
        with self._cond:
            if not self._started:
                self._t0, self._started = now, True
            due = math.floor((now - self._t0) * self._rate_hz + _STEP_EPS)
            if due > self._goal:
                self._goal = due
                self._cond.notify_all()
            while self._wait and self._done < self._goal and self._failure is None:
                self._cond.wait()
            samples, self._outbox = self._outbox, []
        return self._received(samples)

    # ---- the scene -------------------------------------------------------------------------

    def reset_scene(self) -> None:
        """Put the objects back where the scene starts them, from the next due sample on (a
        diverged physics restarts at the commanded positions)."""
        self._require_connected()
        with self._cond:
            if self._failure is not None:
                self._restart = True
                self._cond.notify_all()
            else:
                self._events.append((self._goal, _RESET))

    def scene_state(self) -> dict[str, Any]:
        """``state.scene``: ``{objects: [{name, position, quaternion, on_table}], detail}``
        (positions [m], quaternions ``[x, y, z, w]``, world frame); ``detail`` names the
        objects that fell off the table, else None."""
        with self._cond:
            objects, notice = list(self._objects), self._notice
        return {
            "objects": [
                {
                    "name": o.name,
                    "position": list(o.position),
                    "quaternion": list(o.quaternion),
                    "on_table": o.on_table,
                }
                for o in objects
            ],
            "detail": notice,
        }

    # ---- the physics thread ----------------------------------------------------------------

    def _run(self) -> None:
        while True:
            with self._cond:
                while not (self._stop or self._restart) and (
                    self._done >= self._goal or self._failure
                ):
                    self._cond.wait(None if self._wait else self._pace())
                if self._stop:
                    return
                if self._restart:
                    self._restart_after_failure()
                    continue
                k = self._done
                events = [e for tag, e in self._events if tag <= k]
                self._events = [(tag, e) for tag, e in self._events if tag > k]
            sample, objects = self._step(events)
            with self._cond:
                self._objects = objects
                self._update_fallen(objects)
                if sample is None:
                    self._failure = (
                        f"the physics diverged at t = {k / self._rate_hz:.2f} s; "
                        "scene_reset restarts it"
                    )
                    _log.warning("%s: %s", self._name, self._failure)
                else:
                    self._outbox.append(sample)
                    self._done = k + 1
                self._cond.notify_all()

    def _pace(self) -> float:
        """Live (not ``wait``): make the samples due by the clock due without waiting for a
        poll (under the lock), so the physics keeps up between polls; returns how long to
        sleep until the next one is due [s]."""
        if not self._started:
            return 0.05
        elapsed = self._clock.now() - self._t0
        self._goal = max(self._goal, math.floor(elapsed * self._rate_hz + _STEP_EPS))
        return min(max((self._goal + 1) / self._rate_hz - elapsed, 0.0005), 0.05)

    def _step(self, events: list[Any]) -> tuple[JointSample | None, list[ObjectPose]]:
        """Apply ``events`` and step one sample period (on the physics thread)."""
        for event in events:
            if event == _RESET:
                self.world.reset_objects()
            else:
                self.world.command(event)
        self.world.step(self.steps_per_sample)
        objects = self.world.objects()
        if self.world.diverged:
            return None, objects
        stamp = self._t0 + (self._done + 1) / self._rate_hz
        positions = self.world.positions()
        mine = {joint: positions[joint] for joint in self._joints}
        return JointSample(stamp=stamp, positions=mine), objects

    def _restart_after_failure(self) -> None:
        """A ``reset_scene`` after a divergence (under the lock): the world restarts at rest,
        the samples of the failed time are skipped, events pending until now apply."""
        self.world.reset_objects()
        for _, event in self._events:
            if event != _RESET:
                self.world.command(event)
        self._events.clear()
        self._done = self._goal
        self._failure = None
        self._restart = False

    def _update_fallen(self, objects: list[ObjectPose]) -> None:
        """Name the objects that fell off the table (under the lock)."""
        fallen = {o.name for o in objects if not o.on_table}
        for name in sorted(fallen - self._fallen):
            _log.warning("%s: the %s fell off the table", self._name, name)
        if fallen != self._fallen:
            self._fallen = fallen
            self._notice = _fallen_sentence(sorted(fallen))


def _fallen_sentence(names: list[str]) -> str | None:
    """``The ball and the cube fell off the table; reset the scene to put them back.``"""
    if not names:
        return None
    things = [f"the {name}" for name in names]
    listed = things[0] if len(things) == 1 else ", ".join(things[:-1]) + " and " + things[-1]
    them = "it" if len(names) == 1 else "them"
    return (
        f"{listed[0].upper()}{listed[1:]} fell off the table; reset the scene to put {them} back."
    )
