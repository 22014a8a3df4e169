"""``mtrc bench pipeline``: touches through the Runtime on the real clock; the server under load.

Three results (docs/protocol.md "Benchmark output", solver ``mtrc``):

- ``pipeline_synergy``: a 120 Hz two-finger pinch/rotate stream in ``synergy_absolute``.
- ``pipeline_arm``: a 120 Hz three-finger drag in the same screen: palm goals, IK in its worker
  process.
- ``load_240hz_20obs``: one controller at 240 pointer frames per second and 20 observers over
  real websockets against ``create_app(settings)`` on uvicorn (``pipeline_load``).
- ``motion_generator_31``, ``motion_braking``, ``motion_palm_far``: the AxisManager's
  trajectory generator per tick, braking stops at full speed per arm joint, and a far palm
  goal's speed, tilt and straightness (``pipeline_motion``, virtual clock).

The first two run in this process on ``MonotonicClock`` the way ``mtrc serve`` runs the Runtime
(``_Pipeline``): one asyncio loop with the server's drive task (``mtrc.server.drive``: it calls
``runtime.poll(now)`` and waits until ``runtime.next_due()`` or an IK answer), a task encoding
``runtime.state()`` at ``server.state_hz`` (the broadcast's work), the page's heartbeats every
50 ms, a feeder sending the frames at 120 Hz, and a probe measuring the loop's lag; IK runs in
its worker process (``ProcessIK``). A message is handled as the session hub handles a
controller's frame: the text is parsed and validated (``parse_client_message``),
``runtime.poll(now)`` runs what is due, then ``runtime.handle(message, now)``. The session
starts as the page does: ``hello`` (2048 x 1536 px, 264 px per inch), ``mode``, the interlock
engaged once the robot is initialised, heartbeats; an untimed ``arm home`` then waits for the
IK worker's first answer (its start-up is not a figure).

Figures:

- ``time_ms``: per pointer frame, the wall time from the frame's text in hand to ``handle``
  returning, i.e. until the hand targets are set (synergy) or the palm goal is posted to the IK
  worker (arm); every frame of the stream counts, including those that change nothing (below
  the deadband, settle lock, a leg not yet due). ``n`` is the number of frames sent;
  ``success_rate`` the fraction handled without an error.
- ``cpu_ms`` {p50, p99, max}: the loop thread's CPU time over the same span; where wall time
  exceeds it, the process was waiting for a core (2 cores shared with the IK worker and others).
- ``handle_ms`` {p50, p99, max}: ``runtime.handle`` alone; the rest of ``time_ms`` is parsing
  and the ``poll`` before it (which runs the 100 Hz tick when one is due).
- ``update_ms`` {p50, p99, max}: the same, over the frames that did set targets (synergy: the
  AxisManager's hand targets changed during the frame) or post a goal (arm); ``target_changes``
  counts the changes of the hand (synergy) or arm (arm) targets during the stream.
- ``loop_lag_ms`` {p50, p99, max}: a task sleeping 1 ms and measuring how much longer it took.
- ``state_ms`` {p50, p99, max}: one state broadcast's work: the Runtime's snapshot built and
  encoded once (``wire.StateFrame``) and completed for one client.
- ``ik_answers_per_s``: IK answers taken in by the Runtime per second of stream (arm:
  ``ik_answers`` of ``goals_posted`` jobs; a pending job replaced by a newer one is not
  answered). ``rate_hz`` is the frame rate achieved.
- ``goal_to_command_ms`` {p50, p99, max}: from posting a leg's goal to the IK worker (its first
  try; retries count to the same leg) to the AxisManager's arm targets changing with the
  accepted answer. It includes the wait for a job in flight and the wait for the next ``poll``.
- ``ik_solve_ms``: the solver's own time per answer, as reported by the worker (wall).
- ``ik_retries`` (arm): jobs posted as retries of a rejected answer during the stream.

Instrumentation: the Runtime's IK mailbox is wrapped (``_TimedMailbox``, the same interface) to
time posts and answers, and the AxisManager's public ``subscribe`` tells when targets change.
Goals (report, not assert): synergy p99 <= 1 ms, arm frame p99 <= 2 ms, loop lag p99 <= 5 ms;
load p99 <= 2 ms with every observer >= 25 Hz.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

from mtrc.bench import report
from mtrc.bench.pipeline_streams import (
    HEARTBEAT_PERIOD_S,
    Stream,
    hello,
    pinch_rotate,
    three_finger_drag,
)
from mtrc.clock import MonotonicClock
from mtrc.errors import ConfigError, MtrcError
from mtrc.names import ARM_JOINTS, HAND_JOINTS
from mtrc.server.drive import RepeatedFailure, drive
from mtrc.server.wire import StateFrame, json_safe

if TYPE_CHECKING:
    from mtrc.config import Settings
    from mtrc.control.goal_tracker import IKJob
    from mtrc.robot.axes import AxesSnapshot, AxisManager
    from mtrc.server.ik_worker import HasFileno, IKAnswer, IKMailbox
    from mtrc.server.runtime import Runtime

Progress = Callable[[str], None]

SOLVER: Final = "mtrc"
STREAM_HZ: Final = 120.0
"""The page's pointer frame rate in the pipeline streams [Hz]."""
QUICK_S: Final = 10.0
"""Seconds per stream with ``--quick`` (three streams and start-up stay within 60 s)."""
FULL_S: Final = 30.0
"""Seconds per stream by default."""
PROBE_SLEEP_S: Final = 0.001
"""The loop-lag probe sleeps this long and measures its oversleep [s]."""
WAIT_S: Final = 60.0
"""Longest wait for the robot to initialise or the IK worker to answer [s]."""
GOALS: Final[dict[str, dict[str, float]]] = {
    "pipeline_synergy": {"time_ms_p99": 1.0, "loop_lag_ms_p99": 5.0},
    "pipeline_arm": {"time_ms_p99": 2.0, "loop_lag_ms_p99": 5.0},
    "load_240hz_20obs": {"time_ms_p99": 2.0, "observer_state_hz_min": 25.0},
}
"""The issues' goals per result, reported beside the figures (never asserted)."""


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def goal_check(bench: str, record: report.Result) -> dict[str, Any]:
    """The goals of ``bench`` and whether ``record`` met each (None: not measured)."""
    goals = GOALS.get(bench, {})
    met: dict[str, bool | None] = {}
    for name, limit in goals.items():
        if name == "time_ms_p99":
            value = record["time_ms"]["p99"]
            met[name] = None if value is None else value <= limit
        elif name == "loop_lag_ms_p99":
            value = record.get("loop_lag_ms", {}).get("p99")
            met[name] = None if value is None else value <= limit
        elif name == "observer_state_hz_min":
            value = record.get("observer_state_hz", {}).get("min")
            met[name] = None if value is None else value >= limit
    return {"goals": dict(goals), "goals_met": met}


# --------------------------------------------------------------------------------------------
# Instrumentation


class _TimedMailbox:
    """The Runtime's IK mailbox with times (``IKMailbox``; every call passed on).

    ``leg_start(job)`` is when the leg of ``job`` was first posted [perf_counter s]: a retry
    (``job.retry > 0``), posted while the answer it retries is applied, keeps its leg's start.
    """

    def __init__(self, inner: IKMailbox) -> None:
        self.inner = inner
        self.posts: list[float] = []
        self.retries: list[float] = []
        """When each retry (a job with ``retry`` > 0) was posted [perf_counter s]."""
        self.answered: list[tuple[float, float]] = []
        """(time [perf_counter s], solver time [ms]) of every answer taken in."""
        self.batch: list[IKAnswer] = []
        """The answers the Runtime is applying now (from the latest ``answers`` call)."""
        self._starts: dict[IKJob, float] = {}

    def start(self) -> None:
        self.inner.start()

    def post(self, job: IKJob) -> None:
        now = time.perf_counter()
        self.posts.append(now)
        if job.retry > 0:
            self.retries.append(now)
        start = now
        if job.retry > 0 and self.batch and self.batch[-1].job.goal_id == job.goal_id:
            start = self._starts.get(self.batch[-1].job, now)
        self._starts[job] = start
        self.inner.post(job)

    def answers(self) -> list[IKAnswer]:
        for answer in self.batch:
            self._starts.pop(answer.job, None)
        out = self.inner.answers()
        now = time.perf_counter()
        self.answered.extend((now, float(answer.response.ms)) for answer in out)
        self.batch = out
        return out

    def cancel(self) -> None:
        self.inner.cancel()

    def close(self) -> None:
        self.inner.close()

    @property
    def idle(self) -> bool:
        return self.inner.idle

    def answer_signal(self) -> HasFileno | None:
        return self.inner.answer_signal()

    def leg_start(self, job: IKJob) -> float | None:
        return self._starts.get(job)


class _TargetWatcher:
    """Counts and times the AxisManager's target changes (``AxisManager.subscribe``).

    While ``active``: every change of the hand targets and of the arm targets is counted, and an
    arm change while the Runtime applies an IK answer gives a goal-to-command time.
    """

    def __init__(self, axes: AxisManager, mailbox: _TimedMailbox) -> None:
        names = list(axes.names)
        self._arm = [names.index(n) for n in ARM_JOINTS]
        self._hand = [names.index(n) for n in HAND_JOINTS]
        self._mailbox = mailbox
        self._last: tuple[float, ...] | None = None
        self._timed: IKAnswer | None = None
        self.active = False
        self.hand_changes = 0
        self.arm_changes = 0
        self.goal_to_command_ms: list[float] = []
        self.unsubscribe = axes.subscribe(self._changed)

    def _changed(self, snap: AxesSnapshot) -> None:
        target, last = snap.target, self._last
        self._last = target
        if not self.active or last is None:
            return
        if any(target[i] != last[i] for i in self._hand):
            self.hand_changes += 1
        if any(target[i] != last[i] for i in self._arm):
            self.arm_changes += 1
            batch = self._mailbox.batch
            if batch and batch[-1] is not self._timed:
                self._timed = batch[-1]
                start = self._mailbox.leg_start(batch[-1].job)
                if start is not None:
                    self.goal_to_command_ms.append((time.perf_counter() - start) * 1e3)


@dataclass
class _StreamRun:
    """What one stream measured."""

    bench: str
    frame_ms: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    handle_ms: list[float] = field(default_factory=list)
    update_ms: list[float] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    start: float = 0.0
    end: float = 0.0


class _Pipeline:
    """The Runtime on the real clock, driven as ``mtrc serve`` drives it (module docstring)."""

    def __init__(self, settings: Settings) -> None:
        from mtrc.server.runtime import Runtime

        self.settings = settings
        self.clock = MonotonicClock()
        self.runtime: Runtime = Runtime(settings, self.clock)
        self.mailbox = _TimedMailbox(self.runtime._ik)
        self.runtime._ik = self.mailbox  # the one seam: the same mailbox, with times
        self.watcher = _TargetWatcher(self.runtime.axes, self.mailbox)
        self.lags: list[tuple[float, float]] = []
        self.state_costs: list[tuple[float, float]] = []
        self.other_failures: list[str] = []
        self.stopping = False
        self.last_cpu_ms = 0.0
        self.last_handle_ms = 0.0

    # -- the server's tasks ----------------------------------------------------------------

    async def drive(self) -> None:
        """The server's drive task (``mtrc.server.drive``): poll when due or answered."""
        await drive(self.runtime, self.clock, RepeatedFailure("Runtime.poll"))

    async def broadcast(self) -> None:
        """The state broadcast's work on the loop at ``state_hz``: the snapshot built and
        encoded once (``StateFrame``), completed for one client; keeps (time, its cost [ms])."""
        period = 1.0 / self.settings.server.state_hz
        while not self.stopping:
            before = time.perf_counter()
            StateFrame(self.runtime.snapshot()).for_client("controller", None)
            after = time.perf_counter()
            self.state_costs.append((after, (after - before) * 1e3))
            await asyncio.sleep(period)

    async def probe(self) -> None:
        """Sleep ``PROBE_SLEEP_S`` again and again; keep (time, oversleep [ms])."""
        while not self.stopping:
            before = time.perf_counter()
            await asyncio.sleep(PROBE_SLEEP_S)
            after = time.perf_counter()
            self.lags.append((after, (after - before - PROBE_SLEEP_S) * 1e3))

    async def heartbeats(self) -> None:
        """The page's heartbeats while the interlock is held."""
        while not self.stopping:
            error = self.send({"type": "heartbeat", "t": self._t_ms()})[1]
            if error is not None:
                self.other_failures.append(f"heartbeat: {error}")
            await asyncio.sleep(HEARTBEAT_PERIOD_S)

    # -- messages --------------------------------------------------------------------------

    def _t_ms(self) -> float:
        return self.clock.now() * 1e3

    def send(self, message: dict[str, Any]) -> tuple[float, str | None]:
        """Handle ``message`` as the hub handles a controller's frame; (wall time [ms], the
        error or None). The JSON text is made first (the page's work, not timed); the thread's
        CPU time of the last call is ``last_cpu_ms``."""
        from mtrc.touch.protocol import parse_client_message

        text = json.dumps(message)
        cpu = time.thread_time()
        started = time.perf_counter()
        now = self.clock.now()
        error: str | None = None
        handling = started
        try:
            parsed = parse_client_message(text)
            with contextlib.suppress(Exception):  # the hub logs a failing poll and goes on
                self.runtime.poll(now)
            handling = time.perf_counter()
            self.runtime.handle(parsed, now)
            self.last_handle_ms = (time.perf_counter() - handling) * 1e3
        except MtrcError as failure:
            self.last_handle_ms = (time.perf_counter() - handling) * 1e3
            error = f"{failure.code}: {failure.detail}"
        wall = (time.perf_counter() - started) * 1e3
        self.last_cpu_ms = (time.thread_time() - cpu) * 1e3
        return wall, error

    def setup_message(self, message: dict[str, Any]) -> None:
        error = self.send(message)[1]
        if error is not None:
            raise MtrcError(f"the session could not start: {message['type']}: {error}")

    async def wait_for(
        self, ready: Callable[[], bool], what: str, limit_s: float = WAIT_S
    ) -> float:
        """Wait until ``ready()`` (the drive task runs meanwhile), at most ``limit_s`` [s];
        seconds waited."""
        started = time.perf_counter()
        while not ready():
            if time.perf_counter() - started > limit_s:
                raise MtrcError(f"{what} did not happen within {limit_s:.0f} s")
            await asyncio.sleep(0.01)
        return time.perf_counter() - started

    async def stream(self, bench: str, stream: Stream, seconds: float, arm: bool) -> _StreamRun:
        """Send ``stream``'s frames at ``STREAM_HZ`` for ``seconds``, then lift the fingers."""
        run = _StreamRun(bench)
        watcher, mailbox = self.watcher, self.mailbox
        watcher.active = True
        period = 1.0 / STREAM_HZ
        frames = max(2, round(seconds * STREAM_HZ))
        run.start = time.perf_counter()
        for k in range(frames + 1):
            due = run.start + k * period
            delay = due - time.perf_counter()
            if delay > 0:
                await asyncio.sleep(delay)
            if k < frames:
                message = stream.frame(k * period, self._t_ms())
            else:
                message = stream.lift(self._t_ms())
            hand, posts = watcher.hand_changes, len(mailbox.posts)
            ms, error = self.send(message)
            run.frame_ms.append(ms)
            run.cpu_ms.append(self.last_cpu_ms)
            run.handle_ms.append(self.last_handle_ms)
            if error is not None:
                run.failures.append(error)
            if (len(mailbox.posts) > posts) if arm else (watcher.hand_changes > hand):
                run.update_ms.append(ms)
        run.end = time.perf_counter()
        return run

    async def run(self, seconds: float, progress: Progress) -> list[report.Result]:
        """Start, open the session, run both streams, stop; the two results."""
        runtime = self.runtime
        started = time.perf_counter()
        runtime.start()
        tasks = [
            asyncio.create_task(self.drive()),
            asyncio.create_task(self.broadcast()),
            asyncio.create_task(self.probe()),
        ]
        try:
            self.setup_message(hello(self._t_ms(), client_id="bench-pipeline"))
            self.setup_message({"type": "control", "t": self._t_ms(), "take": True})
            self.setup_message({"type": "mode", "t": self._t_ms(), "mode": "synergy_absolute"})
            await self.wait_for(lambda: runtime.axes.initialized, "the robot's initialisation")
            self.setup_message({"type": "interlock", "t": self._t_ms(), "engaged": True})
            tasks.append(asyncio.create_task(self.heartbeats()))
            self.setup_message({"type": "arm", "t": self._t_ms(), "home": True})
            await self.wait_for(
                lambda: bool(self.mailbox.answered) and self.mailbox.idle, "the IK worker's answer"
            )
            progress(
                f"pipeline: Runtime and IK worker ready ({time.perf_counter() - started:.1f} s)"
            )
            synergy = await self.stream(
                "pipeline_synergy", Stream(pinch_rotate, first_id=1), seconds, arm=False
            )
            self.watcher.active = False
            record = self._result(synergy, self.watcher.hand_changes, [], [])
            progress(_line(record))
            results = [record]
            await asyncio.sleep(0.3)
            self.watcher.active = True
            self.watcher.hand_changes = self.watcher.arm_changes = 0
            self.watcher.goal_to_command_ms = []
            answered_before, posted_before = len(self.mailbox.answered), len(self.mailbox.posts)
            arm = await self.stream(
                "pipeline_arm", Stream(three_finger_drag, first_id=11), seconds, arm=True
            )
            answers = [t for t, _ in self.mailbox.answered[answered_before:] if t <= arm.end]
            solve = [ms for _, ms in self.mailbox.answered[answered_before:]]
            with contextlib.suppress(MtrcError):  # the answers still on their way
                await self.wait_for(lambda: self.mailbox.idle, "the last IK answer", 1.0)
            self.watcher.active = False
            record = self._result(
                arm, self.watcher.arm_changes, answers, solve, self.watcher.goal_to_command_ms
            )
            posted = [t for t in self.mailbox.posts[posted_before:] if t <= arm.end]
            record["goals_posted"] = len(posted)
            record["ik_answers"] = len(answers)
            record["ik_retries"] = sum(1 for t in self.mailbox.retries if arm.start <= t <= arm.end)
            progress(_line(record))
            results.append(record)
            self.send({"type": "interlock", "t": self._t_ms(), "engaged": False})
            return results
        finally:
            self.stopping = True
            for task in tasks:
                task.cancel()
            for task in tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
            self.watcher.unsubscribe()
            runtime.close()

    def _result(
        self,
        run: _StreamRun,
        changes: int,
        answers: list[float],
        solve_ms: list[float],
        goal_to_command: list[float] | None = None,
    ) -> report.Result:
        n = len(run.frame_ms)
        seconds = run.end - run.start
        lags = [lag for t, lag in self.lags if run.start <= t <= run.end]
        state_ms = [cost for t, cost in self.state_costs if run.start <= t <= run.end]
        record: report.Result = {
            "bench": run.bench,
            "solver": SOLVER,
            "n": n,
            "success_rate": (n - len(run.failures)) / n if n else 0.0,
            "time_ms": report.time_stats(run.frame_ms),
            "cpu_ms": report.spread(run.cpu_ms),
            "handle_ms": report.spread(run.handle_ms),
            "update_ms": report.spread(run.update_ms),
            "updates": len(run.update_ms),
            "target_changes": changes,
            "loop_lag_ms": report.spread(lags),
            "state_ms": report.spread(state_ms),
            "ik_answers_per_s": len(answers) / seconds if seconds > 0 else 0.0,
            "goal_to_command_ms": report.spread(goal_to_command or []),
            "ik_solve_ms": report.spread(solve_ms, ("p50", "p99")),
            "rate_hz": (n - 1) / seconds if seconds > 0 else 0.0,
            "wall_s": round(seconds, 3),
        }
        if run.failures:
            record["failures"] = sorted(set(run.failures))[:5]
        record.update(goal_check(run.bench, record))
        return record


# --------------------------------------------------------------------------------------------
# The verb


def _fmt(value: Any, unit: str = " ms") -> str:
    if value is None:
        return "-"
    return f"{value:.3f}{unit}" if isinstance(value, float) else f"{value}{unit}"


def _line(r: report.Result) -> str:
    """One progress line for a result."""
    if "error" in r:
        return f"{r['bench']}: error: {r['error']}"
    t = r["time_ms"]
    parts = [
        f"{r['bench']}: n={r['n']} success {100 * r['success_rate']:.2f}%",
        f"p50 {_fmt(t['p50'])} p99 {_fmt(t['p99'])}",
    ]
    if "loop_lag_ms" in r:
        parts.append(f"loop lag p99 {_fmt(r['loop_lag_ms']['p99'])}")
    if "state_ms" in r:
        parts.append(f"state frame p50 {_fmt(r['state_ms']['p50'])}")
    if r.get("ik_answers_per_s"):
        g2c = r["goal_to_command_ms"]
        parts.append(
            f"IK {r['ik_answers_per_s']:.1f}/s goal->command p50 {_fmt(g2c['p50'])} "
            f"p99 {_fmt(g2c['p99'])}"
        )
    if "observer_state_hz" in r:
        hz = r["observer_state_hz"]
        parts.append(f"observers {_fmt(hz['min'], ' Hz')} min {_fmt(hz['mean'], ' Hz')} mean")
    return ", ".join(parts) + f" ({r.get('wall_s', 0.0):.1f} s)"


def figures_table(results: Sequence[report.Result]) -> str:
    """The pipeline's own figures beside ``report.table``: one row per result."""
    header = [
        "bench",
        "update p99",
        "loop lag p99",
        "IK answers/s",
        "IK solve p50/p99",
        "retries",
        "goal->cmd p50",
        "goal->cmd p99",
        "observers min/mean Hz",
        "goals met",
    ]
    rows = [header]
    for r in results:
        if "error" in r:
            continue
        hz = r.get("observer_state_hz")
        g2c = r.get("goal_to_command_ms", {})
        solve = r.get("ik_solve_ms", {})
        met = r.get("goals_met", {})
        rows.append(
            [
                r["bench"],
                _fmt(r.get("update_ms", {}).get("p99")),
                _fmt(r.get("loop_lag_ms", {}).get("p99")),
                _fmt(r.get("ik_answers_per_s"), ""),
                "-" if not solve.get("p50") else f"{_fmt(solve['p50'], '')}/{_fmt(solve['p99'])}",
                _fmt(r.get("ik_retries"), ""),
                _fmt(g2c.get("p50")),
                _fmt(g2c.get("p99")),
                "-" if hz is None else f"{_fmt(hz['min'], '')}/{_fmt(hz['mean'], '')}",
                ", ".join(
                    f"{k} {'yes' if v else 'no' if v is not None else '-'}" for k, v in met.items()
                ),
            ]
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    lines = [
        "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in rows
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _physics(seconds: float, progress: Progress) -> list[report.Result]:
    """The physics backend's real-time factor, as ``mtrc bench physics`` measures it: its busy
    session for ``seconds`` of simulated time, then the golden bottle grasp once through (the
    full robot and the scene's five objects; goal >= 5x real time)."""
    from mtrc.bench import physics

    try:
        records = physics.sessions(seconds)
    except Exception as error:  # one part failing must not hide the others
        message = f"{type(error).__name__}: {error}"
        progress(f"physics: error: {message}")
        return [
            report.error_result(name, physics.SOLVER, message)
            for name in (physics.BENCH, physics.GRASP_BENCH)
        ]
    for record in records:
        progress(physics.line(record))
    return records


def benchmark(
    seconds: float,
    quick: bool = False,
    settings: Settings | None = None,
    progress: Progress = _stderr,
    load: bool = True,
) -> tuple[dict[str, Any], list[report.Result]]:
    """Run the pipeline streams (``seconds`` each), the motion figures, the physics backend's
    real-time factor and the load bench; (machine, results).

    A part that fails is reported as a result with an ``error``; the others still run.
    """
    from mtrc.bench import pipeline_load, pipeline_motion
    from mtrc.config import load_settings

    settings = settings if settings is not None else load_settings()
    started = time.perf_counter()
    load_before = os.getloadavg()
    results: list[report.Result] = []
    try:
        results.extend(asyncio.run(_Pipeline(settings).run(seconds, progress)))
    except Exception as error:  # one part failing must not hide the others
        message = f"{type(error).__name__}: {error}"
        progress(f"pipeline: error: {message}")
        results.extend(
            report.error_result(name, SOLVER, message)
            for name in ("pipeline_synergy", "pipeline_arm")
        )
    try:
        motion = pipeline_motion.run(settings, quick)
    except Exception as error:  # one part failing must not hide the others
        message = f"{type(error).__name__}: {error}"
        progress(f"motion: error: {message}")
        motion = [
            report.error_result(name, SOLVER, message)
            for name in ("motion_generator_31", "motion_braking", "motion_palm_far")
        ]
    for record in motion:
        progress(pipeline_motion.line(record))
    results.extend(motion)
    results.extend(_physics(seconds, progress))
    if load:
        try:
            record = pipeline_load.run(settings, seconds, progress)
            record.update(goal_check(record["bench"], record))
            progress(_line(record))
        except Exception as error:
            message = f"{type(error).__name__}: {error}"
            progress(f"{pipeline_load.BENCH}: error: {message}")
            record = report.error_result(pipeline_load.BENCH, SOLVER, message)
        results.append(record)
    machine = report.machine(
        {
            "quick": quick,
            "stream_s": seconds,
            "load_average_before": [round(v, 2) for v in load_before],
            "load_average_after": [round(v, 2) for v in os.getloadavg()],
            "duration_s": round(time.perf_counter() - started, 1),
        }
    )
    return machine, results


def main(quick: bool = False, json_out: Path | None = None, seconds: float | None = None) -> int:
    """The ``mtrc bench pipeline`` verb: run, print the tables, write the JSON; exit code.

    ``seconds`` overrides the length of each stream (``--samples``): default 30 s, 10 s quick.
    """
    if seconds is not None and seconds <= 0:
        raise ConfigError("--samples (seconds per stream) must be positive", samples=seconds)
    length = seconds if seconds is not None else (QUICK_S if quick else FULL_S)
    machine, results = benchmark(length, quick=quick)
    results = [json_safe(r) for r in results]
    print(report.table(results))
    print()
    print(figures_table(results))
    from mtrc.bench import physics, pipeline_motion

    for r in results:
        if "error" not in r and r["bench"].startswith("motion_"):
            print()
            print(pipeline_motion.line(r))
            if r["bench"] == "motion_braking":
                print(pipeline_motion.braking_table(r))
    print()
    for r in results:
        if "error" not in r and r["bench"] in (physics.BENCH, physics.GRASP_BENCH):
            print(physics.line(r))
    print(f"\n{machine['cpu']}, {machine['cores']} cores; {machine['duration_s']} s")
    if json_out is not None:
        report.write_json(json_out, machine, results)
        _stderr(f"wrote {json_out}")
    return 0
