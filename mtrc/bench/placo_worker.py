"""The placo peer's worker: runs in the peers' environment (``.venv-peers/``), not in mtrc's.

placo's wheels are built against another pinocchio than mtrc's, so placo runs in a process of
its own. This script imports only the standard library, numpy and placo. It reads JSON Lines on
stdin and answers each with one JSON line on stdout:

- ``{"op": "hello", "urdf": PATH, "joints": [...]}`` -> ``{"ok": true, "versions": {...}}``
- ``{"op": "problem", "name", "movable": [...], "fixed": [...], "goals": GOALS, "budget_s",
  "tolerance_m", "tolerance_rad", "seed": int}`` -> ``{"ok"}`` (or ``{"unsupported": why}``)
- ``{"op": "solve", "goals": GOALS, "seed": [...], "index": i}`` -> ``{"q": [...], "ms": t,
  "cpu_ms": c}``
- ``{"op": "quit"}`` ends it.

GOALS is ``{"pose": [{"link", "position", "rotation"}], "position": [{"link", "position"}],
"orientation": [{"link", "rotation"}], "direction": [...]}``, rotations row-major,
configurations in the order of ``joints``. ``ms`` (wall) and ``cpu_ms`` (this thread's CPU time,
``time.thread_time``) are measured here, around the solve alone. The solve iterates placo's QP
(goals as soft tasks of weight 1, no secondary task, joint limits on, the floating base and the
non-movable joints masked) until every goal is within tolerance or the CPU budget is spent,
restarting from random configurations within the limits when an attempt stalls. placo has no
cone task, so a problem with a direction goal is answered ``unsupported``.
"""

from __future__ import annotations

import json
import math
import sys
import time
import zlib
from importlib import metadata
from typing import Any

import numpy as np
import placo

MAX_ITERATIONS = 60
STALL_ITERATIONS = 8


def _rotation(flat: list[float]) -> Any:
    return np.array(flat, dtype=float).reshape(3, 3)


def _angle(a: Any, b: Any) -> float:
    d = a.T @ b
    s = math.sqrt((d[2, 1] - d[1, 2]) ** 2 + (d[0, 2] - d[2, 0]) ** 2 + (d[1, 0] - d[0, 1]) ** 2)
    return math.atan2(s / 2.0, (float(np.trace(d)) - 1.0) / 2.0)


class Worker:
    """One placo robot and solver, set up per problem."""

    def __init__(self, urdf: str, joints: list[str]) -> None:
        self.urdf = urdf
        self.joints = joints
        self.robot: Any = None

    def problem(self, message: dict[str, Any]) -> str | None:
        """Set up for a problem; return why it is unsupported, or None."""
        if message["goals"].get("direction"):
            return "placo has no task for a link axis within a cone of a world direction wired here"
        self.name = str(message["name"])
        self.movable = list(message["movable"])
        self.fixed = np.array(message["fixed"], dtype=float)
        self.budget_s = float(message["budget_s"])
        self.tolerance = (float(message["tolerance_m"]), float(message["tolerance_rad"]))
        self.base_seed = int(message["seed"])
        robot = placo.RobotWrapper(self.urdf, placo.Flags.ignore_collisions)
        solver = placo.KinematicsSolver(robot)
        solver.mask_fbase(True)
        solver.enable_joint_limits(True)
        solver.enable_velocity_limits(False)
        for name in self.joints:
            if name not in self.movable:
                solver.mask_dof(name)
        self.robot, self.solver = robot, solver
        goals = message["goals"]
        eye = np.eye(4)
        self.pose_tasks = [solver.add_frame_task(g["link"], eye) for g in goals["pose"]]
        for task in self.pose_tasks:
            task.configure(f"pose {len(self.pose_tasks)}", "soft", 1.0, 1.0)
        self.position_tasks = [
            solver.add_position_task(g["link"], np.zeros(3)) for g in goals["position"]
        ]
        self.orientation_tasks = [
            solver.add_orientation_task(g["link"], np.eye(3)) for g in goals["orientation"]
        ]
        for i, task in enumerate(self.position_tasks + self.orientation_tasks):
            task.configure(f"goal {i}", "soft", 1.0)
        self.lower = np.array([robot.get_joint_limits(n)[0] for n in self.movable])
        self.upper = np.array([robot.get_joint_limits(n)[1] for n in self.movable])
        return None

    def _set(self, q: Any) -> None:
        for name, value in zip(self.joints, q, strict=True):
            self.robot.set_joint(name, float(value))
        self.robot.update_kinematics()

    def _q(self) -> list[float]:
        return [float(self.robot.get_joint(name)) for name in self.joints]

    def _score(self, goals: dict[str, Any]) -> float:
        position = rotation = 0.0
        robot = self.robot
        for g in goals["pose"] + goals["position"]:
            p = robot.get_T_world_frame(g["link"])[:3, 3]
            position = max(position, float(np.linalg.norm(p - np.array(g["position"]))))
        for g in goals["pose"] + goals["orientation"]:
            R = robot.get_T_world_frame(g["link"])[:3, :3]
            rotation = max(rotation, _angle(_rotation(g["rotation"]), R))
        return max(position / self.tolerance[0], rotation / self.tolerance[1])

    def solve(self, goals: dict[str, Any], seed: list[float], index: int) -> dict[str, Any]:
        start, cpu = time.perf_counter(), time.thread_time()
        deadline = cpu + self.budget_s
        q = np.where([n in self.movable for n in self.joints], np.array(seed), self.fixed)
        self._set(q)
        for task, g in zip(self.pose_tasks, goals["pose"], strict=True):
            T = np.eye(4)
            T[:3, :3] = _rotation(g["rotation"])
            T[:3, 3] = g["position"]
            task.T_world_frame = T
        for task, g in zip(self.position_tasks, goals["position"], strict=True):
            task.target_world = np.array(g["position"], dtype=float)
        for task, g in zip(self.orientation_tasks, goals["orientation"], strict=True):
            task.R_world_frame = _rotation(g["rotation"])
        rng: np.random.Generator | None = None
        best_q, best = self._q(), math.inf
        iterations, attempt_best, since_progress = 0, math.inf, 0
        while True:
            score = self._score(goals)
            if score < best:
                best_q, best = self._q(), score
            if score <= 1.0 or time.thread_time() >= deadline:
                break
            if score < 0.5 * attempt_best:
                attempt_best, since_progress = score, 0
            else:
                since_progress += 1
            stepped = False
            if iterations < MAX_ITERATIONS and since_progress < STALL_ITERATIONS:
                try:
                    self.solver.solve(True)
                    self.robot.update_kinematics()
                    stepped = True
                    iterations += 1
                except Exception:  # an infeasible QP: restart
                    stepped = False
            if not stepped:
                if rng is None:
                    rng = np.random.default_rng(
                        [self.base_seed, zlib.crc32(self.name.encode()), index]
                    )
                values = dict(zip(self.movable, rng.uniform(self.lower, self.upper), strict=True))
                self._set([values.get(n, v) for n, v in zip(self.joints, q, strict=True)])
                iterations, attempt_best, since_progress = 0, math.inf, 0
        ms = (time.perf_counter() - start) * 1e3
        return {"q": best_q, "ms": ms, "cpu_ms": (time.thread_time() - cpu) * 1e3}


def main() -> int:
    worker: Worker | None = None
    out = sys.stdout
    for line in sys.stdin:
        if not line.strip():
            continue
        message = json.loads(line)
        op = message.get("op")
        try:
            if op == "quit":
                break
            if op == "hello":
                worker = Worker(str(message["urdf"]), list(message["joints"]))
                reply: dict[str, Any] = {
                    "ok": True,
                    "versions": {
                        "placo": metadata.version("placo"),
                        "pin": metadata.version("pin"),
                        "numpy": np.__version__,
                        "python": sys.version.split()[0],
                    },
                }
            elif worker is None:
                reply = {"error": "hello first"}
            elif op == "problem":
                why = worker.problem(message)
                reply = {"ok": True} if why is None else {"unsupported": why}
            elif op == "solve":
                reply = worker.solve(message["goals"], message["seed"], int(message["index"]))
            else:
                reply = {"error": f"unknown op {op!r}"}
        except Exception as error:  # report, do not die: the client decides
            reply = {"error": f"{type(error).__name__}: {error}"}
        out.write(json.dumps(reply) + "\n")
        out.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
