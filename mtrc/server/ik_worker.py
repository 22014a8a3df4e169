"""The IK worker: a one-slot mailbox in front of the IK solver (docs/architecture.md "Time and
threads").

The controls (``mtrc.control.arm``, ``mtrc.control.fingertips``) turn goals into ``IKJob``s; the
Runtime posts them here and collects ``IKAnswer``s in its ``poll``. Two implementations with one
interface (``IKMailbox``):

- ``ProcessIK``: the solver runs in a worker process of its own (multiprocessing, ``spawn``
  context: pinocchio holds the GIL, so a thread would stall the event loop). The process builds
  its own ``RobotModel`` and ``IKSolver`` once. At most one job is in flight; posting while one
  is in flight puts the new job into the single pending slot, replacing a pending job that was
  not sent yet (latest goal wins, seed Fig. 5.10). ``post``, ``answers`` and ``cancel`` never
  block: the pipe carries at most one job each way, answers are read only when
  ``Connection.poll(0)`` says one is there, and jobs are written into the pipe by a sender
  thread (``_Sender``): a write that wakes the sleeping worker process can take milliseconds
  on a virtual machine (the kernel interrupts the worker's core), and the event loop must not
  wait for it.
- ``InlineIK``: the same interface solving synchronously in ``post`` (replay and tests), so a
  replay does not depend on how fast the machine is.

Jobs and answers cross the process boundary as plain dicts (the request's JSON form and the
response's fields), so nothing but the solver's inputs and outputs is shared.

A hung worker (stopped, deadlocked) is found by ``ProcessIK.answers``: once the worker has said
it is ready (its model built), a job unanswered for more than ``hung_after`` (1 s for the
server's jobs) while the worker used no CPU time on it (``/proc/PID/stat``; a worker that is
merely slow on a loaded machine keeps computing and is given up to ``BUSY_LIMIT_S``) is answered
as failed (``STALLED``, error code 3), the worker is killed and a new one started; the operator
log says so (docs/protocol.md "Websocket").
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import queue
import signal
import threading
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any, Final, Literal, Protocol

from mtrc.control.goal_tracker import IKAnswer, IKJob, Owner
from mtrc.errors import UnknownJointError
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.request import IKErrorCode, IKRequest, IKResponse
from mtrc.kinematics.solver import GUARD_FACTOR, GUARD_OFFSET_S, IKSolver, JointLimits
from mtrc.server import oplog

__all__ = ["HasFileno", "IKAnswer", "IKJob", "IKMailbox", "InlineIK", "Owner", "ProcessIK"]

_log = logging.getLogger(__name__)

JOIN_TIMEOUT_S: Final = 2.0
"""How long ``close`` waits for the worker process to end before terminating it [s]."""

HUNG_AFTER_S: Final = 1.0
"""A job the ready worker has not answered this long [s] means a hung worker: the job fails
(``STALLED``) and the worker is replaced. A job whose solver guard allows longer (a large
``timeout``) gets its guard time plus ``HUNG_MARGIN_S``."""
HUNG_MARGIN_S: Final = 0.5
"""Time past the solver's wall-clock guard before a job counts as unanswered [s]."""
BUSY_LIMIT_S: Final = 30.0
"""A late worker that is still using CPU time (a loaded machine, not a hang) is given up to this
long [s] before it counts as hung too."""
CPU_PROGRESS_S: Final = 0.02
"""CPU time [s] a late worker must have used since the job was sent to count as working."""


READY: Final = "ready"
"""The worker's first message, once its model and solver are built: ``{"ready": True}``."""

_Parcel = tuple[Connection, dict[str, Any] | None]
"""For the sender thread: a pipe and a job's wire form (``_job_to_wire``) to write into it, or
None to close the pipe."""


class HasFileno(Protocol):
    """Something with a file descriptor (a pipe's end, a socket)."""

    def fileno(self) -> int:
        """The file descriptor."""
        ...


class IKMailbox(Protocol):
    """Where the Runtime posts IK jobs and collects answers; nothing here ever blocks."""

    def start(self) -> None:
        """Get ready to solve (start a worker process, if there is one)."""
        ...

    def post(self, job: IKJob) -> None:
        """Submit ``job``; it replaces a pending job that has not been sent to the solver."""
        ...

    def answers(self) -> list[IKAnswer]:
        """The answers that have arrived since the last call, oldest first."""
        ...

    def cancel(self) -> None:
        """Drop the pending job (a job in flight still answers; its owner ignores it)."""
        ...

    def close(self) -> None:
        """Stop solving and release the worker (idempotent)."""
        ...

    @property
    def idle(self) -> bool:
        """True if no job is in flight or pending."""
        ...

    def answer_signal(self) -> HasFileno | None:
        """What turns readable when an answer arrives, for an event loop to wait on (then
        ``answers`` has it); None when answers come from ``post`` itself. It changes when the
        worker is started again."""
        ...


def _failed(job: IKJob, code: IKErrorCode) -> IKAnswer:
    """An answer that moves nothing: ``ok`` false, the seed as the solution."""
    return IKAnswer(
        job,
        IKResponse.model_construct(
            ok=False,
            error_code=int(code),
            solution=dict(job.request.seed),
            ms=0.0,
            position_error=float("inf"),
            orientation_error=float("inf"),
            evaluations=0,
        ),
    )


def _solve(
    solver: IKSolver, request: IKRequest, retry: int, limits: JointLimits | None
) -> IKResponse | IKErrorCode:
    """The solver's answer, or the error code of a request naming an unknown link."""
    try:
        return solver.solve(request, retry=retry, limits=limits)
    except UnknownJointError:
        return IKErrorCode.UNKNOWN_NAME


class InlineIK:
    """Solves each job synchronously when it is posted (replay, tests).

    Args:
        model: the robot model (built when None). It may be the caller's own: everything runs
            on the caller's thread, one call at a time.
    """

    def __init__(self, model: RobotModel | None = None) -> None:
        self._solver = IKSolver(
            model if model is not None else RobotModel.build(), wall_clock_guard=False
        )
        self._answers: list[IKAnswer] = []

    def start(self) -> None:
        """Nothing to start."""

    def post(self, job: IKJob) -> None:
        """Solve ``job`` now; its answer is returned by the next ``answers``."""
        result = _solve(self._solver, job.request, job.retry, job.limits)
        if isinstance(result, IKErrorCode):
            self._answers.append(_failed(job, result))
        else:
            self._answers.append(IKAnswer(job, result))

    def answers(self) -> list[IKAnswer]:
        """The answers of the jobs posted since the last call."""
        out, self._answers = self._answers, []
        return out

    def cancel(self) -> None:
        """Nothing is ever pending."""

    def close(self) -> None:
        """Nothing to release."""

    @property
    def idle(self) -> bool:
        """Always true: every job is answered when posted."""
        return True

    def answer_signal(self) -> HasFileno | None:
        """None: every answer is there when ``post`` returns."""
        return None


def hung_after(request: IKRequest) -> float:
    """How long [s] a worker may leave ``request`` unanswered before it counts as hung:
    ``HUNG_AFTER_S``, or the solver's wall-clock guard for it plus ``HUNG_MARGIN_S`` when
    that is longer (the guard answers every job of a working worker in time)."""
    guard = GUARD_FACTOR * request.timeout * request.attempts + GUARD_OFFSET_S
    return max(HUNG_AFTER_S, guard + HUNG_MARGIN_S)


def cpu_seconds(pid: int | None) -> float | None:
    """The CPU time [s] process ``pid`` has used (user + system, from ``/proc``), or None when
    it cannot be read (no such process, no ``/proc``)."""
    if pid is None:
        return None
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _job_to_wire(job: IKJob, number: int) -> dict[str, Any]:
    """``job`` for the pipe, with its ``number`` among the jobs sent (the answer repeats it)."""
    return {
        "number": number,
        "owner": job.owner,
        "goal_id": job.goal_id,
        "retry": job.retry,
        "request": job.request.model_dump(mode="json"),
        "limits": None if job.limits is None else dict(job.limits),
    }


def worker_main(conn: Connection) -> None:
    """The worker process: build the model and solver once, then answer jobs until ``None``.

    Each job is a dict (``_job_to_wire``); each answer ``{"number", "goal_id", "owner",
    "retry", "response"}`` (the job's own ``number`` and keys) with the response's fields, or
    ``"error_code"`` instead of ``"response"`` when the request named an unknown link.

    The worker ignores SIGINT and SIGTERM: a Ctrl-C in the terminal reaches the whole process
    group, and the server, not the signal, ends the worker (``close``) after holding the robot.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    solver = IKSolver(RobotModel.build())
    try:
        conn.send({READY: True})
    except (BrokenPipeError, OSError):
        return
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        request = IKRequest.model_validate(message["request"])
        limits = message.get("limits")
        result = _solve(solver, request, int(message["retry"]), limits)
        keys = ("number", "owner", "goal_id", "retry")
        answer: dict[str, Any] = {key: message[key] for key in keys}
        if isinstance(result, IKErrorCode):
            answer["error_code"] = int(result)
        else:
            answer["response"] = result.to_wire()
        try:
            conn.send(answer)
        except (BrokenPipeError, OSError):
            return


class _Sender:
    """A thread writing jobs into the worker's pipe, in the order they are given (``put``).

    The event loop's thread only queues a job; this thread makes the ``send`` system call
    (which releases the GIL while the kernel wakes the worker). A write that fails means the
    worker is gone: the pipe then reads end-of-file, which ``ProcessIK.answers`` handles. A
    dead worker's pipe is closed here too (``retire``), after the writes queued before: closed
    on the loop's thread during a write, its file descriptor could be given to the new
    worker's pipe and the old job written there.
    """

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[_Parcel | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="mtrc-ik-sender", daemon=True)
        self._thread.start()

    def put(self, conn: Connection, wire: dict[str, Any]) -> None:
        """Have ``wire`` written into ``conn`` (returns at once)."""
        self._queue.put((conn, wire))

    def retire(self, conn: Connection) -> None:
        """Have ``conn`` closed once what was queued before is written (returns at once)."""
        self._queue.put((conn, None))

    def close(self) -> None:
        """Write what is queued, then end the thread (waits up to ``JOIN_TIMEOUT_S``)."""
        self._queue.put(None)
        self._thread.join(JOIN_TIMEOUT_S)

    def _run(self) -> None:
        while (parcel := self._queue.get()) is not None:
            conn, wire = parcel
            if wire is None:
                conn.close()
                continue
            try:
                conn.send(wire)
            except (BrokenPipeError, OSError):
                _log.debug("the IK worker's pipe is closed; the job is lost with the worker")


class ProcessIK:
    """Solves jobs in a worker process behind a one-slot mailbox (module docstring).

    Args:
        target: the worker's main function (tests may pass a stand-in); ``worker_main``.
        context: the multiprocessing start method, ``spawn`` (default) or ``forkserver``.
        now: the clock that times jobs in flight [s] (the Runtime's).
    """

    def __init__(
        self,
        target: Callable[[Connection], None] = worker_main,
        context: Literal["spawn", "forkserver"] = "spawn",
        now: Callable[[], float] = time.monotonic,
    ) -> None:
        self._target = target
        self._now = now
        self._sent_at = 0.0
        """When the job in flight was sent [s]."""
        self._cpu_at_send: float | None = None
        """The worker's CPU time when the job in flight was sent [s]."""
        self._ready_at: float | None = None
        """When the worker said it was ready [s]; None before (a stand-in may never say)."""
        self._context: Any = multiprocessing.get_context(context)
        self._process: BaseProcess | None = None
        self._conn: Connection | None = None
        self._in_flight: IKJob | None = None
        self._pending: IKJob | None = None
        self._answers: list[IKAnswer] = []
        self._sender: _Sender | None = None
        self._sent = 0
        """How many jobs were sent; the job in flight has this number."""
        self.restarts = 0
        """How often the worker process died and was started again."""

    def start(self) -> None:
        """Start the worker process (idempotent); it builds its model while jobs queue."""
        if self._process is not None and self._process.is_alive():
            return
        parent, child = self._context.Pipe(duplex=True)
        process = self._context.Process(
            target=self._target, args=(child,), name="mtrc-ik-worker", daemon=True
        )
        process.start()
        child.close()
        self._process, self._conn = process, parent
        self._ready_at = None
        if self._sender is None:
            self._sender = _Sender()

    def post(self, job: IKJob) -> None:
        """Send ``job`` if the worker is free, else make it the pending job (replacing one)."""
        if self._conn is None:
            raise RuntimeError("the IK worker is not started; call start() first")
        if self._in_flight is None:
            self._send(job)
        else:
            self._pending = job

    def answers(self) -> list[IKAnswer]:
        """Read every answer that has arrived (never waits); send the pending job when the
        worker became free."""
        conn = self._conn
        if conn is None:
            return []
        try:
            while conn.poll(0):
                message = conn.recv()
                if message.get(READY):
                    self._ready_at = self._now()  # a job in flight counts from here
                    self._cpu_at_send = cpu_seconds(self._process.pid if self._process else None)
                elif self._in_flight is not None:
                    self._receive(message)
        except (EOFError, OSError):
            self._restart("the IK worker process died; starting a new one")
        if self._in_flight is None and self._process is not None and not self._process.is_alive():
            self._restart("the IK worker process died; starting a new one")
        self._check_hung()
        out, self._answers = self._answers, []
        return out

    def cancel(self) -> None:
        """Drop the pending job."""
        self._pending = None

    def close(self) -> None:
        """Ask the worker to end, wait up to ``JOIN_TIMEOUT_S``, then terminate it."""
        conn, process, sender = self._conn, self._process, self._sender
        self._conn = self._process = self._sender = None
        self._in_flight = self._pending = None
        if sender is not None:
            sender.close()
        if conn is not None:
            with contextlib.suppress(BrokenPipeError, OSError):
                conn.send(None)
        if process is not None:
            process.join(JOIN_TIMEOUT_S)
            if process.is_alive():
                process.terminate()
                process.join(JOIN_TIMEOUT_S)
        if conn is not None:
            conn.close()

    @property
    def idle(self) -> bool:
        """True if no job is in flight or pending."""
        return self._in_flight is None and self._pending is None

    def answer_signal(self) -> HasFileno | None:
        """The worker's pipe (readable once an answer has arrived), None before ``start``."""
        return self._conn

    # -- internals -----------------------------------------------------------------------------

    def _send(self, job: IKJob) -> None:
        assert self._conn is not None and self._sender is not None
        self._in_flight = job
        self._sent_at = self._now()
        self._cpu_at_send = cpu_seconds(self._process.pid if self._process else None)
        self._sent += 1
        self._sender.put(self._conn, _job_to_wire(job, self._sent))

    def _receive(self, message: dict[str, Any]) -> None:
        job = self._in_flight
        assert job is not None
        self._in_flight = None
        if message.get("number") != self._sent:  # never expected: not another job's answer
            _log.error("the IK worker answered another job than the one in flight; dropped")
            self._answers.append(_failed(job, IKErrorCode.STALLED))
        elif "response" in message:  # the worker's own ``to_wire``: not validated again
            response = IKResponse.model_construct(**message["response"])
            self._answers.append(IKAnswer(job, response))
        else:
            self._answers.append(_failed(job, IKErrorCode(message["error_code"])))
        if self._pending is not None:
            pending, self._pending = self._pending, None
            self._send(pending)

    def _check_hung(self) -> None:
        """Replace a ready worker that has left the job in flight unanswered too long."""
        job = self._in_flight
        if job is None or self._ready_at is None:
            return
        waited = self._now() - max(self._sent_at, self._ready_at)
        if waited <= hung_after(job.request):
            return
        process = self._process
        used = cpu_seconds(process.pid if process else None)
        start = self._cpu_at_send
        working = used is not None and start is not None and used - start > CPU_PROGRESS_S
        if working and waited <= BUSY_LIMIT_S + hung_after(job.request):
            return  # slow, not hung: it is computing on a loaded machine
        oplog.ik_worker_hung(waited)
        if process is not None and process.is_alive():
            process.kill()  # not joined here: the loop must not wait; it is reaped later
        self._restart("the IK worker hung; starting a new one")

    def _restart(self, why: str) -> None:
        """The worker died or hung: answer the job in flight as failed and start a new one."""
        _log.error(why)
        self.restarts += 1
        lost, self._in_flight = self._in_flight, None
        if lost is not None:
            self._answers.append(_failed(lost, IKErrorCode.STALLED))
        if self._conn is not None and self._sender is not None:
            self._sender.retire(self._conn)
        self._conn = self._process = None
        self.start()
        if self._pending is not None:
            pending, self._pending = self._pending, None
            self._send(pending)
