"""The IK worker: answers arrive from its own process, the latest goal wins over a pending one,
posting and collecting never wait for the solver, and inline mode answers at once."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from multiprocessing.connection import Connection

import pytest

from mtrc.control.goal_tracker import IKAnswer, IKJob
from mtrc.kinematics.description import HOME_POSE
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.request import IKErrorCode, IKRequest
from mtrc.kinematics.solver import IKSolver
from mtrc.names import ARM_JOINTS
from mtrc.server.ik_worker import InlineIK, ProcessIK

WAIT_S = 120.0
"""Generous bound on waiting for a worker (process start-up included) on a loaded machine."""


def _request(x: float, timeout: float = 0.005) -> IKRequest:
    return IKRequest(
        joints=list(ARM_JOINTS),
        seed=dict(HOME_POSE),
        timeout=timeout,
        position_goals=[{"link": "palm", "position": (x, -1.2, 1.17)}],  # type: ignore[list-item]
    )


def _slow_request() -> IKRequest:
    """A request that spends its whole (large) budget: the palm 5 m away cannot be reached."""
    return _request(5.0, timeout=1.5)


def _job(goal_id: int, request: IKRequest, retry: int = 0) -> IKJob:
    return IKJob("arm", goal_id, retry, request)


def _collect(worker: ProcessIK, count: int) -> list[IKAnswer]:
    answers: list[IKAnswer] = []
    deadline = time.monotonic() + WAIT_S
    while len(answers) < count and time.monotonic() < deadline:
        answers += worker.answers()
        time.sleep(0.005)
    return answers


@pytest.fixture
def worker() -> Iterator[ProcessIK]:
    ik = ProcessIK()
    ik.start()
    yield ik
    ik.close()


def test_inline_answers_when_posted() -> None:
    """Inline mode solves at ``post``: the answer is there at once, the same as the solver's."""
    model = RobotModel.build()
    ik = InlineIK(model)
    job = _job(1, _request(0.05))
    ik.post(job)
    (answer,) = ik.answers()
    assert answer.job is job and answer.response.ok
    expected = IKSolver(model).solve(job.request)
    assert answer.response.solution == expected.solution
    assert ik.answers() == [] and ik.idle


def test_process_answers_arrive_with_the_same_bits(worker: ProcessIK) -> None:
    """The worker process answers a job with the same solution as the solver in this process,
    bit for bit, and becomes idle."""
    job = _job(1, _request(0.05), retry=2)
    worker.post(job)
    (answer,) = _collect(worker, 1)
    assert answer.job is job
    expected = IKSolver(RobotModel.build()).solve(job.request, retry=2)
    assert answer.response.solution == expected.solution
    assert answer.response.error_code == expected.error_code
    assert worker.idle


def test_a_jobs_limits_reach_the_worker(worker: ProcessIK) -> None:
    """A job's joint limits bound the worker's answer as they bound the solver here."""
    limits = {name: (-0.05, 0.05) for name in ARM_JOINTS}
    job = IKJob("arm", 1, 0, _request(0.3), limits)
    worker.post(job)
    (answer,) = _collect(worker, 1)
    expected = IKSolver(RobotModel.build()).solve(job.request, limits=limits)
    assert answer.response.solution == expected.solution
    assert all(abs(answer.response.solution[name]) <= 0.05 for name in ARM_JOINTS)


def test_latest_goal_wins_and_nothing_waits(worker: ProcessIK) -> None:
    """While the worker is busy with a long job, posting returns at once and collecting finds
    nothing yet; of three jobs posted meanwhile only the last is solved after the long one."""
    slow = _job(1, _slow_request())
    worker.post(slow)
    superseded = [_job(2, _request(0.01)), _job(3, _request(0.02))]
    latest = _job(4, _request(0.03))
    for job in [*superseded, latest]:
        worker.post(job)
    assert worker.answers() == []  # the long job is still running: nothing blocked on it
    assert not worker.idle
    answers = _collect(worker, 2)
    assert [a.job for a in answers] == [slow, latest]
    assert answers[0].response.error_code == IKErrorCode.NO_SOLUTION
    assert answers[1].response.ok
    assert worker.answers() == [] and worker.idle


def test_cancel_drops_the_pending_job(worker: ProcessIK) -> None:
    """``cancel`` removes the job waiting behind the one in flight; only the latter answers."""
    slow = _job(1, _slow_request())
    worker.post(slow)
    worker.post(_job(2, _request(0.01)))
    worker.cancel()
    answers = _collect(worker, 1)
    assert [a.job for a in answers] == [slow]
    time.sleep(0.2)
    assert worker.answers() == [] and worker.idle


def _dying_worker(conn: Connection) -> None:
    """A stand-in worker that dies on its first job."""
    conn.recv()
    raise SystemExit(3)


def _one_job_answered_as_failed(target: Callable[[Connection], None]) -> int:
    """Post one job to a ``ProcessIK`` running ``target``; check that it is answered as failed
    with its seed (nothing moves); the worker's restarts."""
    ik = ProcessIK(target=target)
    ik.start()
    try:
        job = _job(1, _request(0.05))
        ik.post(job)
        answers = _collect(ik, 1)
        assert [a.job for a in answers] == [job]
        assert not answers[0].response.ok
        assert answers[0].response.solution == job.request.seed
        return ik.restarts
    finally:
        ik.close()


def test_a_dead_worker_is_replaced_and_its_job_answered_as_failed() -> None:
    """If the worker process dies, the job it had is answered as failed (it moves nothing) and
    a new worker takes over."""
    assert _one_job_answered_as_failed(_dying_worker) == 1


def _confused_worker(conn: Connection) -> None:
    """A stand-in worker that answers every job with another job's number and a solution."""
    while (message := conn.recv()) is not None:
        solution = dict(message["request"]["seed"], lwr_arm_0_joint=1.0)
        response = {"ok": True, "error_code": 0, "solution": solution, "ms": 0.1}
        response |= {"position_error": 0.0, "orientation_error": 0.0, "evaluations": 1}
        keys = {key: message[key] for key in ("owner", "goal_id", "retry")}
        conn.send({"number": message["number"] + 1, **keys, "response": response})


def test_an_answer_to_another_job_moves_nothing() -> None:
    """An answer whose job number is not the job in flight's (never expected) is not taken
    for it: the job is answered as failed, with its seed (nothing moves)."""
    assert _one_job_answered_as_failed(_confused_worker) == 0


def test_post_before_start_is_an_error() -> None:
    """A worker that was not started refuses jobs instead of dropping them silently."""
    with pytest.raises(RuntimeError, match="start"):
        ProcessIK().post(_job(1, _request(0.0)))
