"""The Runtime: wires parser -> controls -> IK worker -> axes -> backends (docs/architecture.md).

This module is the composition root, and the Runtime the one stateful object that composes the
pure parts for a given ``Clock``: the ``GestureParser``, the synergy control, the Cartesian arm
and the fingertip mapping, the IK mailbox, the ``AxisManager`` and the robot backends. The
websocket layer (``session.py``) and ``mtrc replay`` drive it through the same few calls:
``start``, ``handle(message, now)``, ``poll(now)``, ``next_due``, ``controller_lost``, ``state``,
``welcome`` and ``close``; the server's drive task (``drive.py``) also waits on
``answer_signal``. Times ``now`` are seconds on the Runtime's clock.

Time (``poll``): the AxisManager ticks at ``axes.rate_hz`` on a grid ``t0 + k / rate_hz`` from
``start``; ``poll(now)`` runs every tick due at or before ``now`` in whole ticks, each after the
backends' samples up to its time have been measured and the heartbeat watchdog has been checked
at its time; it sends its commands to the backends, and then the IK controls may ask for their
next leg (``GoalTracker.poll``). Then the samples up to ``now`` are measured, IK answers are
taken in, and the ends of gesture settle locks are passed on. The watchdog is checked on the
ticks and when a message arrives (``handle``), never at the moment ``poll`` happens to be
called: the live server and a replay of its log (which polls at the messages' receive times
only) then stop the robot at the same moment.

Interlock (docs/protocol.md): the robot may move only while the controller holds the interlock.
The robot stops (a braking stop, docs/protocol.md "Stopping": every moving joint brakes to rest and
holds there; new targets refused, pending IK goals dropped) when the controller releases it,
when its heartbeats (``heartbeat`` or an engaging ``interlock``) stop for
``HEARTBEAT_TIMEOUT_S``, and when its socket closes (``controller_lost``); the effective
interlock then reads false until the controller engages again.

Messages (``handle``): a message either applies fully or raises an ``MtrcError`` and changes
nothing. Commands that move the robot (``amplitudes``, ``axis`` with a velocity, ``all_zero``,
``arm``, ``plane``) are refused (``RefusedError``) while the robot takes no targets (interlock
released, joint states not yet received, robot lost). Pointer frames, selections (``synergy``,
``mode``) and ``hello`` are always taken: the controls follow the fingers, and their targets
reach the robot only while it takes them. ``stop`` and ``speed_scale`` are always allowed.
In detail:

- ``hello``: the touch geometry (size, ``px_per_mm``) for the parser and every control; every
  pointer is lifted. ``control``: the session's business, ignored.
- ``mode``: the active screen; every pointer is lifted, the new screen's control starts afresh;
  entering or leaving the fingertip screen drops the IK goals and the palm target.
- ``pointers``: always parsed into gestures (shown in ``state``); in the synergy screens the
  gesture events drive ``SynergyControl`` (two fingers: hand targets, three: the palm target
  through ``CartesianArm``), in the fingertip screen the raw events drive
  ``FingertipControl``; elsewhere they move nothing.
- ``interlock``: engaged lifts the AxisManager's refusal (nothing resumes) and starts the
  heartbeat watchdog; released stops the robot. ``heartbeat``: feeds the watchdog.
- ``synergy``, ``amplitudes``: select a synergy (its posture is applied while the robot takes
  targets), set all amplitudes to 0 or 50.
- ``axis``: a constant-speed move (0 ends it); it takes the joint over from the IK controls.
- ``stop``: IK goals dropped, a braking stop. ``all_zero``: every target to 0 (the wire
  model has already refused a missing ``confirm``), IK goals dropped.
- ``arm``: a 1 cm tele-op step of the palm target (from the measured palm when there is no
  target) or the home move. ``plane``: moves the fingertip plane (clipped); fingertips in use
  get a new goal.
- ``speed_scale`` (additive extension of docs/protocol.md): the AxisManager's live speed scale, from
  the next tick on (constant moves in progress are clipped to it). A value above the configured
  ``axes.speed_scale`` (the ceiling) is refused: a page may slow the robot, never speed it past
  the configuration. Allowed with the interlock released (slowing down is always safe). The
  scale is server-wide, like the robot: it stays when the controller leaves or another page
  takes the lease, until a controller changes it or the server restarts. ``state.speed_scale``
  shows ``{value, max}``.

Synergy data: ``synergies.directory`` (default: the source tree's ``synergies/``). Without it
the synergy screens do nothing, and say so once per visit: the first ``pointers`` frame in a
synergy mode is refused with ``NO_SYNERGY_DATA`` (and not taken), later ones are followed but
move nothing; ``synergy`` and ``amplitudes`` are refused each time.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Final

import mtrc
from mtrc.clock import Clock, VirtualClock
from mtrc.config import Settings
from mtrc.control.arm import CartesianArm
from mtrc.control.fingertips import FingertipControl
from mtrc.control.goal_tracker import IKJob, RobotState
from mtrc.control.mapping import SEED_SCREEN, Screen
from mtrc.control.synergy import (
    GraspSynergy,
    SynergyFileError,
    load_synergy_set,
    model_limits,
)
from mtrc.control.synergy_modes import SynergyControl, SynergyUpdate
from mtrc.errors import BadMessageError, MtrcError, RefusedError
from mtrc.kinematics.description import HOME_POSE
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.motion_limits import motion_limits
from mtrc.names import ARM_JOINTS, COUPLED_J1
from mtrc.robot.axes import GROUPS, AxisManager, AxisSpec, Group
from mtrc.robot.backend import STALE_AFTER_S, RobotBackend, is_stale, sample_age
from mtrc.robot.bridges.registry import create_backend, group_backends
from mtrc.robot.physics.backend import MujocoRobot
from mtrc.robot.sim import SimulatedRobot
from mtrc.server import oplog
from mtrc.server.ik_worker import HasFileno, IKMailbox, InlineIK, ProcessIK
from mtrc.server.modes import MODE_TABLE, ControlMode, Controls, Emitted, ModeFactory, Robot
from mtrc.server.notices import Notices, clip_detail, ik_detail
from mtrc.server.wire import json_safe
from mtrc.touch.parser import GestureEvent, GestureParser
from mtrc.touch.protocol import (
    PROTOCOL_VERSION,
    AllZero,
    Amplitudes,
    Arm,
    Axis,
    ClientMessage,
    Control,
    Heartbeat,
    Hello,
    Interlock,
    ModeMessage,
    Plane,
    Pointers,
    SceneReset,
    SpeedScale,
    Stop,
    SynergyMessage,
)
from mtrc.touch.server_messages import JointsState, SpeedScaleState, StateSnapshot

__all__ = [
    "HEARTBEAT_TIMEOUT_S",
    "NO_SYNERGY_DATA",
    "Runtime",
    "axis_manager",
    "axis_specs",
    "create_backends",
    "default_synergy_directory",
    "physics_robot",
    "robot_detail",
    "simulated_robot",
]

HEARTBEAT_TIMEOUT_S: Final = 0.25
"""The robot stops when the controller's heartbeats stop for this long [s] (docs/protocol.md)."""

CLOSE_BRAKE_S: Final = 3.0
"""``close`` waits at most this long for a braking stop to end [s]."""

NO_SYNERGY_DATA: Final = "no synergy data: run `mtrc synergies build`"
"""The error detail of the synergy screens when no synergy files are there."""

_log = logging.getLogger(__name__)

_TICK_EPS: Final = 1e-9
"""A tick at t0 + k / rate is due at ``now`` if it lies at most this much after it [s]
(float rounding of the grid)."""


# --------------------------------------------------------------------------------------------
# Robot-side wiring


def axis_specs(model: RobotModel) -> list[AxisSpec]:
    """One AxisSpec per joint of ``model``, in its joint order, with its limits [rad], velocity
    limits [rad/s] and acceleration and jerk limits (``motion_limits``). Every joint is
    controllable: the coupled J1 joints get targets of their own (the synergies set them), and
    the hand tracks each."""
    group_of = {name: group for group, names in model.groups.items() for name in names}
    return [
        AxisSpec(
            name=name,
            group="arm" if group_of[name] == "arm" else "hand",
            lower=float(model.lower[i]),
            upper=float(model.upper[i]),
            max_velocity=float(model.max_velocity[i]),
            max_acceleration=motion_limits(name)[0],
            max_jerk=motion_limits(name)[1],
        )
        for i, name in enumerate(model.joint_names)
    ]


def axis_manager(model: RobotModel, settings: Settings) -> AxisManager:
    """The AxisManager for ``model`` with the rate, speed scale and init samples of ``settings``."""
    return AxisManager(
        axis_specs(model),
        rate_hz=settings.axes.rate_hz,
        speed_scale=settings.axes.speed_scale,
        init_samples=settings.axes.init_samples,
    )


def simulated_robot(
    model: RobotModel, clock: Clock, seed: int = 0, groups: tuple[str, ...] = GROUPS
) -> SimulatedRobot:
    """The simulated ``groups`` (default: arm and hand), standing at the home pose (palm at the
    seed's home facing down, hand open), publishing joint states at 100 Hz on ``clock``."""
    specs = [spec for spec in axis_specs(model) if spec.group in groups]
    initial = {spec.name: HOME_POSE[spec.name] for spec in specs}
    return SimulatedRobot(specs, initial=initial, clock=clock, seed=seed)


def physics_robot(
    settings: Settings, model: RobotModel, clock: Clock, groups: tuple[str, ...] = GROUPS
) -> MujocoRobot:
    """The MuJoCo physics backend for ``groups``, the robot at the home pose among the
    ``[scene]`` objects, sampling at 100 Hz on ``clock``; on a virtual clock (replay, tests)
    its ``poll`` waits for the physics, so every poll's samples are fixed."""
    specs = [spec for spec in axis_specs(model) if spec.group in groups]
    label = "mujoco" if len(groups) != 1 else f"mujoco:{groups[0]}"
    return MujocoRobot(
        specs,
        initial=HOME_POSE,
        clock=clock,
        scene=settings.scene,
        wait=isinstance(clock, VirtualClock),
        name=label,
    )


def create_backends(settings: Settings, model: RobotModel, clock: Clock) -> list[RobotBackend]:
    """The backends of ``settings.robot``, one per backend name, each driving the joints of the
    groups set to it (arm and hand may sit on different backends, e.g. the arm on ``fri`` and
    the hand on ``ros2``): the simulated robot at the home pose for ``sim`` (one simulation for
    both groups when both are), and for every other name the bridge the backend registry
    (``mtrc.robot.bridges.registry``) makes, configured by its section (``[ros1]``, ``[ros2]``,
    ``[fri]``, ``[can]``). The bridges are created here, not connected (``Runtime.start``).

    Raises:
        BridgeUnavailableError: a bridge's middleware is not installed (one line saying what
            to install).
        ConfigError: a bridge's section or the joints it was given do not suit it (e.g. the
            hand on ``fri``).
    """
    built_here: dict[str, Callable[[tuple[Group, ...]], RobotBackend]] = {
        "sim": lambda groups: simulated_robot(model, clock, groups=groups),
        "mujoco": lambda groups: physics_robot(settings, model, clock, groups=groups),
    }
    specs = axis_specs(model)
    backends: list[RobotBackend] = []
    for name, groups in group_backends(settings.robot.backend_for).items():
        if name in built_here:
            backends.append(built_here[name](groups))
            continue
        mine = [spec for spec in specs if spec.group in groups]
        bridge = create_backend(name, mine, settings.bridge_section(name), clock)
        assert bridge is not None, f"{name} has a bridge"
        backends.append(bridge)
    return backends


def default_synergy_directory() -> Path:
    """The source tree's ``synergies/`` folder (beside the ``mtrc`` package)."""
    return Path(mtrc.__file__).resolve().parent.parent / "synergies"


def load_synergies(
    settings: Settings, model: RobotModel
) -> tuple[dict[str, GraspSynergy], str | None]:
    """The synergies of ``settings.synergies.directory`` and None, or none and the problem
    (``NO_SYNERGY_DATA`` when the folder is missing or holds no synergy, else the file error's
    sentence). A relative directory given in a config file is taken relative to that file."""
    directory = Path(settings.synergies.directory or default_synergy_directory())
    if not directory.is_absolute() and settings.config_file is not None:
        directory = Path(settings.config_file).parent / directory
    if not directory.is_dir() or not any(
        path.name.lower().startswith("g") and "mean" in path.name.lower()
        for path in directory.iterdir()
    ):
        return {}, NO_SYNERGY_DATA
    try:
        return load_synergy_set(directory, limits=model_limits(model)), None
    except SynergyFileError as error:
        return {}, f"{NO_SYNERGY_DATA} ({error.detail})"


def robot_detail(
    status: str, backends: Sequence[RobotBackend], now: float, init_samples: int
) -> str | None:
    """``state.robot_detail``: None while ``status`` is ``ok``; else a sentence naming each
    backend without fresh joint states at ``now`` [s] or with a ``problem``, and what it
    reports, e.g. ``"ros1:arm: no joint states for 1.2 s (the ROS master does not answer)"``."""
    if status == "ok":
        return None
    parts = []
    for backend in backends:
        age = sample_age(backend, now)
        if age <= STALE_AFTER_S and backend.problem is None:
            continue
        if backend.last_stamp is None:
            what = "no joint states yet"
        elif age > STALE_AFTER_S:
            what = f"no joint states for {age:.1f} s"
        else:
            what = "joint states arrive"
        if backend.problem is not None:
            what += f" ({backend.problem})"
        parts.append(f"{backend.name}: {what}")
    if parts:
        return "; ".join(parts)
    if status == "initializing":
        return f"collecting the first {init_samples} joint states of every joint"
    return f"joint states are back: collecting {init_samples} fresh ones"


# --------------------------------------------------------------------------------------------
# The Runtime


class Runtime:
    """The composed system for one clock (module docstring).

    Args:
        settings: every configurable number.
        clock: the time source of ``state`` and of the backends; ``poll`` and ``handle`` take
            their ``now`` from the caller, on this clock [s].
        ik_inline: solve IK synchronously when a goal is posted (replay, tests) instead of in a
            worker process.
        model: the robot model (built when None).
        backends: the robot backends; default: ``create_backends(settings, model, clock)``.
        modes: the screens and their control modes; default: ``MODE_TABLE``.

    Attributes:
        model: the robot model (for the 3D viewer).
        axes: the AxisManager.
        backends: the robot backends.
    """

    def __init__(
        self,
        settings: Settings,
        clock: Clock,
        *,
        ik_inline: bool = False,
        model: RobotModel | None = None,
        backends: Sequence[RobotBackend] | None = None,
        modes: Mapping[str, ModeFactory] | None = None,
    ) -> None:
        self.settings = settings
        self.clock = clock
        self.model = model if model is not None else RobotModel.build()
        self.axes = axis_manager(self.model, settings)
        self.backends: list[RobotBackend] = (
            list(backends) if backends is not None else create_backends(settings, self.model, clock)
        )
        self._box = settings.arm.safe_box
        self._parser = GestureParser(settings.gesture, px_per_mm=SEED_SCREEN.px_per_mm)
        self._synergies, self._synergy_problem = load_synergies(settings, self.model)
        self._synergy = SynergyControl(self._synergies, safe_box=self._box)
        self._arm = CartesianArm(self.model, settings.arm)
        self._fingertips = FingertipControl(
            self.model, settings.fingertips, settings.arm, settings.gesture
        )
        controls = Controls(
            self._synergy, self._synergy_problem, self._arm, self._fingertips, self._box
        )
        self._modes: dict[str, ControlMode] = {
            name: make(controls) for name, make in (modes or MODE_TABLE).items()
        }
        self._mode: str | None = None
        self._ik: IKMailbox = InlineIK(self.model) if ik_inline else ProcessIK(now=clock.now)
        self._ik_status: dict[str, Any] | None = None
        self._notices = Notices()
        self._ik_streak = oplog.IKStreak()
        self.ik_failures = 0
        """IK answers rejected so far (a running count, for the study metrics)."""
        self._rate_hz = float(settings.axes.rate_hz)
        self._t0: float | None = None
        self._ticks = 0
        self._last_beat: float | None = None
        self._stale: dict[int, bool] = {id(b): False for b in self.backends}
        self._closed = False

    # -- lifecycle -----------------------------------------------------------------------------

    def start(self) -> None:
        """Connect the backends and start the IK worker; ticks start one period from now."""
        for backend in self.backends:
            backend.connect()
        self._ik.start()
        self._t0 = self.clock.now()
        self._ticks = 0

    def close(self, wait: Callable[[float], None] | None = None) -> None:
        """Stop the robot (a braking stop) and hold it, close the backends, end the IK worker.
        Idempotent.

        With ``wait`` (e.g. ``time.sleep``, for a real clock) the Runtime keeps ticking, calling
        ``wait(seconds)`` until each tick is due, until the robot is at rest (at most
        ``CLOSE_BRAKE_S``), so the backends get the whole braking ramp before they close;
        without, it sends one more tick's commands."""
        if self._closed:
            return
        self._closed = True
        self._halt()
        if self._t0 is not None:
            self._send(self.axes.tick().commands)
            for _ in range(int(CLOSE_BRAKE_S * self._rate_hz)):
                if wait is None or not self.axes.braking:
                    break
                wait(max(self._next_tick() - self.clock.now(), 0.0))
                self.poll(self.clock.now())
        for backend in self.backends:
            with contextlib.suppress(MtrcError):
                backend.close()
        self._ik.close()

    # -- time ----------------------------------------------------------------------------------

    def answer_signal(self) -> HasFileno | None:
        """What turns readable when an IK answer arrives (``IKMailbox.answer_signal``): the
        server's loop waits on it besides ``next_due``, so that an answer is taken in (``poll``)
        as soon as it is there. None when IK is inline."""
        return self._ik.answer_signal()

    def next_due(self) -> float:
        """When ``poll`` should be called next [s]: the next tick or the end of a gesture's
        settle lock, whichever is first (the heartbeat watchdog is checked on the ticks)."""
        due = [self._next_tick()]
        unlock = self._parser.next_unlock()
        if unlock is not None:
            due.append(unlock)
        return min(due)

    def poll(self, now: float) -> None:
        """Run everything due up to ``now`` [s] (module docstring)."""
        if self._t0 is None:
            raise RuntimeError("the Runtime is not started; call start() first")
        while self._next_tick() <= now + _TICK_EPS:
            t = self._next_tick()
            self._measure(t)
            self._watchdog(t)
            self._ticks += 1
            self._send(self.axes.tick().commands)
            self._poll_controls()
        self._measure(now)
        self._take_ik_answers()
        self._poll_controls()
        self._apply_gestures(self._parser.update(now))

    def _take_ik_answers(self) -> None:
        """Apply the IK answers that have arrived: the arm and fingertip controls judge each
        (accept, retry or give up); accepted targets reach the robot while it takes them. In
        inline mode retries are answered at once, so this runs until no answer is left (the
        retries are bounded)."""
        while True:
            answers = self._ik.answers()
            if not answers:
                return
            for answer in answers:
                control = self._arm if answer.job.owner == "arm" else self._fingertips
                decision = control.judge(answer, self._robot_state())
                if decision.status is not None:
                    code = int(decision.status.get("error_code", 0))  # type: ignore[call-overload]
                    detail = ik_detail(code, answer.job.owner, self.settings.arm.max_jump_deg)
                    self._ik_status = {**decision.status, "detail": detail}
                    self._ik_streak.note(self._ik_status)
                    self.ik_failures += not self._ik_status.get("ok", True)
                if decision.targets is not None and self._accepting():
                    self.axes.set_targets(decision.targets)
                if decision.job is not None:
                    self._ik.post(decision.job)

    def _poll_controls(self) -> None:
        """Ask the IK controls for their next leg (once the arm has come near its targets)."""
        if not (self._arm.due or self._fingertips.due) or not self._accepting():
            return
        state = self._robot_state()
        for control in (self._arm, self._fingertips):
            if control.due:
                self._post(control.poll(state))

    def _post(self, job: IKJob | None) -> None:
        """Post a control's job (and, inline, apply its answer at once). One control drives the
        IK at a time: a job of one cancels the other's goal (its job could otherwise be
        replaced in the mailbox and never answered)."""
        if job is None:
            return
        other = self._fingertips if job.owner == "arm" else self._arm
        if other.busy:
            other.cancel()
        self._ik.post(job)
        self._take_ik_answers()

    def _robot_state(self) -> RobotState:
        measured, targets = self.axes.joint_values()
        return RobotState(measured, targets, self.axes.interlock_engaged)

    def _next_tick(self) -> float:
        assert self._t0 is not None, "the Runtime is not started"
        return self._t0 + (self._ticks + 1) / self._rate_hz

    def _measure(self, now: float) -> None:
        """Feed the backends' samples up to ``now`` into the axes. A backend whose newest
        sample turns older than ``STALE_AFTER_S`` makes its joints lost, once per silence
        (``AxisManager.lose_robot``: the robot stops, ``state.robot`` reads ``lost``, and 20
        fresh samples re-initialise it); before its first sample it is only initialising.
        While a lost backend's newest sample is still too old, the samples it delivers (late
        ones, from a link that lags or a physics that falls behind) are not fed: they must not
        re-initialise the robot on joint states that are not current."""
        for backend in self.backends:
            samples = backend.poll(now)
            key = id(backend)
            stale = backend.last_stamp is not None and is_stale(backend, now)
            if not (stale and self._stale[key]):
                for sample in samples:
                    self.axes.measure(sample.positions)
            if backend.last_stamp is None:
                continue
            if stale and not self._stale[key]:
                _log.warning(
                    "%s: no joint states for %.0f ms: the robot is lost and stopped%s",
                    backend.name,
                    STALE_AFTER_S * 1000.0,
                    f" ({backend.problem})" if backend.problem else "",
                )
                self._halt_controls()
                self.axes.lose_robot(backend.joints)
            elif self._stale[key] and not stale:
                _log.warning("%s: joint states are back; re-initialising", backend.name)
            self._stale[key] = stale

    def _send(self, commands: Mapping[str, Mapping[str, float]]) -> None:
        """Hand each backend the commanded positions of its joints [rad]."""
        if not commands:
            return
        merged = {name: value for group in commands.values() for name, value in group.items()}
        for backend in self.backends:
            mine = {name: merged[name] for name in backend.joints if name in merged}
            if mine:
                backend.send(mine)

    # -- the interlock -------------------------------------------------------------------------

    def _beat_deadline(self) -> float | None:
        if not self.axes.interlock_engaged or self._last_beat is None:
            return None
        return self._last_beat + HEARTBEAT_TIMEOUT_S

    def _watchdog(self, now: float) -> None:
        """Stop the robot if the controller's heartbeats have stopped by ``now``."""
        deadline = self._beat_deadline()
        if deadline is not None and now + _TICK_EPS >= deadline:
            oplog.interlock_dropped(
                f"heartbeat timeout (none for {HEARTBEAT_TIMEOUT_S * 1000.0:.0f} ms)"
            )
            self._release()

    def _release(self) -> None:
        """The interlock is released (by the controller, the watchdog or a lost socket)."""
        self._halt_controls()
        self.axes.set_interlock(False)

    def _halt_controls(self) -> None:
        """Forget pending IK goals and the palm target: nothing queued moves the robot later,
        and the next palm move starts from where the robot stopped."""
        self._ik.cancel()
        self._arm.cancel()
        self._fingertips.cancel()

    def _halt(self) -> None:
        """Stop the robot: pending goals dropped, targets := measured, interlock released."""
        self._release()
        self._last_beat = None

    def controller_lost(self, now: float) -> None:
        """The controller's socket closed: stop the robot, lift every pointer."""
        self._halt()
        self._parser.clear(now)
        self._synergy.reset()
        self._fingertips.clear()

    # -- messages ------------------------------------------------------------------------------

    def handle(self, message: ClientMessage, now: float) -> None:
        """Apply one controller message received at ``now`` [s] (module docstring).

        Raises:
            RefusedError: the message is not allowed now (e.g. a move while the interlock is
                released); nothing changed.
            BadMessageError: the message cannot apply (e.g. a joint that takes no targets);
                nothing changed.
        """
        self._watchdog(now)
        if isinstance(message, Hello):
            self._hello(message, now)
        elif isinstance(message, Control):
            return  # the session's business
        elif isinstance(message, ModeMessage):
            self._set_mode(message.mode, now)
        elif isinstance(message, Pointers):
            self._pointers(message, now)
        elif isinstance(message, Interlock):
            self._interlock(message.engaged, now)
        elif isinstance(message, Heartbeat):
            if self.axes.interlock_engaged:
                self._last_beat = now
        elif isinstance(message, SynergyMessage):
            self._select_synergy(message.name)
        elif isinstance(message, Amplitudes):
            self._preset(message.preset)
        elif isinstance(message, Axis):
            self._axis(message.joint, message.velocity)
        elif isinstance(message, Stop):
            self._halt_controls()
            self.axes.stop()
        elif isinstance(message, AllZero):
            self.axes.all_zero(message.confirm)
            self._halt_controls()
        elif isinstance(message, Arm):
            self._arm_message(message)
        elif isinstance(message, Plane):
            self._plane(message.offset)
        elif isinstance(message, SpeedScale):
            self._set_speed_scale(message.value)
        elif isinstance(message, SceneReset):
            self._scene_reset()

    def _hello(self, message: Hello, now: float) -> None:
        """A new touch geometry: gestures start over on it."""
        screen = Screen(message.width, message.height, message.px_per_mm)
        self._apply_gestures(self._parser.clear(now))
        self._parser.set_px_per_mm(screen.px_per_mm)
        self._synergy.set_screen(screen)
        self._fingertips.cancel()
        self._fingertips.set_screen(screen)

    def _set_mode(self, mode: str, now: float) -> None:
        """Switch screens: every pointer is lifted, the old screen's mode leaves, the new one's
        enters (and starts afresh).

        Raises:
            BadMessageError: no mode of that name (the wire model refuses it first).
        """
        if mode == self._mode:
            return
        if mode not in self._modes:
            raise BadMessageError(
                f"unknown screen {mode!r}; this server has {', '.join(self._modes)}", mode=mode
            )
        self._parser.clear(now)
        if (active := self._active()) is not None:
            active.leave()
        self._modes[mode].enter()
        self._mode = mode

    def _active(self) -> ControlMode | None:
        """The active screen's mode, None before the first ``mode`` message."""
        return None if self._mode is None else self._modes[self._mode]

    def _robot(self) -> Robot:
        """What a mode sees of the robot now."""
        axes = self.axes
        return Robot(self._robot_state(), self._accepting(), axes.initialized, axes.braking)

    def _apply(self, out: Emitted) -> None:
        """Apply what a mode emitted: hand targets, then its IK job, then its notices."""
        if out.hand is not None:
            self.axes.set_targets(out.hand)
        if out.job is not None:
            self._post(out.job)
        for detail, repeat in out.notices:
            self._notices.post(detail, repeat=repeat)

    def _interlock(self, engaged: bool, now: float) -> None:
        if engaged:
            self.axes.set_interlock(True)
            self._last_beat = now
            self._notices.end_run()
        else:
            if self.axes.interlock_engaged:
                oplog.interlock_dropped("released by the controller")
            self._halt()

    def _pointers(self, message: Pointers, now: float) -> None:
        """The raw events to the active mode (which may refuse the frame: nothing taken), the
        parser's gesture events to it too; then what it emitted for the raw events."""
        active = self._active()
        raw = Emitted() if active is None else active.pointers(message.events, self._robot())
        self._apply_gestures(self._parser.feed(message.events, now))
        self._apply(raw)

    def _apply_gestures(self, events: list[GestureEvent]) -> None:
        """Pass gesture events to the active mode and apply what it emits."""
        if events and (active := self._active()) is not None:
            self._apply(active.gestures(events, self._robot()))

    def _apply_synergy(self, update: SynergyUpdate) -> None:
        if update.hand is not None and self._accepting():
            self.axes.set_targets(update.hand)

    def _select_synergy(self, name: str) -> None:
        self._require_synergies()
        self._apply_synergy(self._synergy.select(name))

    def _preset(self, preset: Any) -> None:
        self._require_synergies()
        self._require_accepting()
        self._apply_synergy(self._synergy.preset(preset))

    def _axis(self, joint: str, velocity: float) -> None:
        """A constant-speed move of one joint; it takes the joint over from the IK controls."""
        if velocity == 0.0:
            self.axes.stop_moving(joint)
            return
        self.axes.start_moving(joint, velocity)
        if joint in ARM_JOINTS:
            self._arm.cancel()
        self._fingertips.cancel()

    def _arm_message(self, message: Arm) -> None:
        """A tele-op step of the palm target [m] or the home move (seed 5.5.2)."""
        self._require_accepting()
        state = self._robot_state()
        if message.home:
            self._post(self._arm.go_home(state))
        elif message.step is not None:
            start = self._arm.reference(state)
            self._post(self._arm.step(message.step, state))
            target = self._arm.target
            if start is not None and target is not None:
                wanted = [a + float(d) for a, d in zip(start.position, message.step, strict=True)]
                clipped = clip_detail(wanted, target.position, self._box, "the palm target")
                if clipped is not None:
                    self._notices.post(clipped)

    def _plane(self, offset: tuple[float, float, float]) -> None:
        """Move the fingertip plane [m] (clipped so the palm stays in the box); fingertips in
        use get a new goal."""
        self._require_accepting()
        before = self._fingertips.base
        if self._fingertips.move_plane(offset) and (active := self._active()) is not None:
            self._apply(active.plane_moved(self._robot()))
        wanted = [b + float(d) for b, d in zip(before, offset, strict=True)]
        clipped = clip_detail(wanted, self._fingertips.base, None, "the fingertip plane")
        if clipped is not None:
            self._notices.post(clipped + " (the palm must stay inside the safe box)")

    def _set_speed_scale(self, value: float) -> None:
        """The live speed scale (a fraction of the axes' maximum speeds), at most the
        configured ``axes.speed_scale``; allowed with the interlock released."""
        ceiling = self.settings.axes.speed_scale
        if value > ceiling:
            raise RefusedError(
                f"speed scale {value:g} is above this server's axes.speed_scale {ceiling:g}: "
                "a page may slow the robot, never speed it past the configuration",
                value=value,
                max=ceiling,
            )
        self.axes.set_speed_scale(value)

    def _physics(self) -> MujocoRobot | None:
        """The physics backend, if one drives a group."""
        return next((b for b in self.backends if isinstance(b, MujocoRobot)), None)

    def _scene_reset(self) -> None:
        """Put the physics scene's objects back (the robot is not moved; allowed with the
        interlock released); refused without a physics backend."""
        physics = self._physics()
        if physics is None:
            names = ", ".join(b.name for b in self.backends)
            raise RefusedError(
                f"there is no scene to reset: the robot runs on {names}, "
                "not on the mujoco physics backend",
                backends=names,
            )
        physics.reset_scene()

    def _require_synergies(self) -> None:
        if self._synergy_problem is not None:
            raise RefusedError(self._synergy_problem)

    def _require_accepting(self) -> None:
        """Raise the AxisManager's refusal (``RefusedError``) if it takes no targets now: an
        empty ``set_targets`` checks exactly that and changes nothing."""
        self.axes.set_targets({})

    def _accepting(self) -> bool:
        return self.axes.initialized and self.axes.interlock_engaged and not self.axes.braking

    # -- reports -------------------------------------------------------------------------------

    @property
    def mode(self) -> str | None:
        """The active screen, or None before the first ``mode`` message."""
        return self._mode

    @property
    def interlock(self) -> bool:
        """The effective interlock: engaged and not stopped since."""
        return self.axes.interlock_engaged

    def gestures(self) -> list[dict[str, Any]]:
        """The current gestures as replay-output records."""
        return self._parser.records()

    def amplitudes(self) -> list[float]:
        """The synergy amplitudes (alpha1, alpha2, alpha3), seed units."""
        return list(self._synergy.amplitudes)

    def palm(self) -> list[float] | None:
        """The palm target [m, world], or None when none is set."""
        target = self._arm.target
        return None if target is None else list(target.position)

    def plane(self) -> list[list[float]] | None:
        """The plane the active screen maps the touch area to (the fingertip screen: its
        corners [m, world], clockwise from top-left), else None."""
        active = self._active()
        return None if active is None else active.plane()

    def fingertips(self) -> list[dict[str, Any]]:
        """The fingertips of direct mapping as replay-output records."""
        return self._fingertips.records()

    def snapshot(self) -> StateSnapshot:
        """This tick's ``state`` (docs/protocol.md) but ``role``, ``ack_t`` and ``recording``,
        typed: built once per broadcast, encoded once (``wire.StateFrame``) and drawn by the 3D
        view. Joint values not known yet are None (null on the wire); ``robot_detail`` from
        ``robot_detail``; the additive ``speed_scale`` ``{value, max}``, the live scale and the
        configured ceiling (fractions of the axes' maximum speeds); ``notice``
        ``{n, detail, cause}``, the latest notice (``mtrc.server.notices``); ``palm_yaw`` [rad]
        and ``plane`` (corners [m]) for the 3D view."""
        snap = self.axes.snapshot()
        now = self.clock.now()
        target = self._arm.target
        physics = self._physics()
        return StateSnapshot(
            t=now * 1000.0,
            robot=snap.status,
            robot_detail=robot_detail(
                snap.status, self.backends, now, self.settings.axes.init_samples
            ),
            initialized=snap.initialized,
            interlock=snap.interlock,
            mode=self._mode,
            joints=JointsState(
                names=list(snap.names),
                target=json_safe(snap.target),
                current_target=json_safe(snap.current_target),
                measured=json_safe(snap.measured),
            ),
            gestures=self._parser.records(),
            amplitudes=self._synergy.amplitudes,
            palm=None if target is None else target.position,
            palm_yaw=None if target is None else target.yaw,
            plane=self.plane(),
            fingertips=self._fingertips.records(),
            ik=self._ik_status,
            notice=self._notices.record(),
            speed_scale=SpeedScaleState(
                value=self.axes.speed_scale, max=self.settings.axes.speed_scale
            ),
            scene=None if physics is None else physics.scene_state(),
        )

    def state(self) -> dict[str, Any]:
        """``snapshot()`` as the wire's JSON object (null for NaN), for tests and tools."""
        fields: dict[str, Any] = self.snapshot().model_dump(mode="json")
        return fields

    def welcome(self) -> dict[str, Any]:
        """docs/protocol.md's ``welcome`` fields but ``role`` and ``viewer_url``. ``synergies`` are
        the loaded synergies' names (``g1`` ..; their titles are
        ``mtrc.control.synergy.SYNERGY_TITLES``), empty without synergy data.

        ``max_velocity`` [rad/s] is each axis's speed limit at the configured
        ``axes.speed_scale`` (the ceiling), as before the live speed scale existed: it does not
        follow ``speed_scale`` messages, so every page gets the same number whenever it
        connects (``state.speed_scale`` shows the live scale). A page's constant-speed moves
        are fractions of it, clipped by the server to the live limit."""
        ceiling = self.settings.axes.speed_scale
        return {
            "type": "welcome",
            "v": PROTOCOL_VERSION,
            "joints": [
                {
                    "name": spec.name,
                    "group": spec.group,
                    "lower": spec.lower,
                    "upper": spec.upper,
                    "max_velocity": spec.max_velocity * ceiling,
                    "controllable": spec.controllable,
                    "coupled_to": COUPLED_J1.get(spec.name),
                }
                for spec in self.axes.specs
            ],
            "synergies": list(self._synergies),
            "modes": list(self._modes),
        }
