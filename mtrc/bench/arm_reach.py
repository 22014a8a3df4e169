"""``mtrc bench arm-reach``: the share of palm-down targets the Cartesian arm reaches, with the
palm kept level (cone 0) and with the palm normal's cone of ``arm.palm_cone_deg`` (issue 12,
Deliver 4).

Targets: palm positions drawn uniformly (fixed seed ``SEED``) in the seed's safe box widened by
``WIDEN_M`` on every side (a user's ``arm.safe_box`` may be larger than the seed's; inside the
seed's box a level palm reaches every point), each with a commanded yaw uniform in the yaw
range. Each target is driven from home through ``CartesianArm`` (its legs, checks and retries,
the real ``IKSolver`` without the wall-clock guard) on an ideal robot that is where it is told
at once, for each cone angle in turn. *Reached*: the palm ends within 1 mm of the target with
its normal within the cone (+ the tolerance) of down. Cone 0 asks for a level palm at the
chosen yaw, what the arm asked for before the cone (a palm pose goal).

Figures per cone: ``success_rate`` (reached), ``level_reachable`` (targets where some yaw
admits a level palm, ``palm_yaw.feasible_yaws`` without a margin), ``max_tilt_deg`` of the
reached palms, ``time_ms`` per solve (wall) and ``cpu_ms`` (the thread's CPU time). Targets are
the same for every cone.
"""

from __future__ import annotations

import json
import math
import platform
import time
from pathlib import Path
from typing import Any, Final

import numpy as np

from mtrc.config import SEED_SAFE_BOX, load_settings
from mtrc.control.arm import CartesianArm
from mtrc.control.goal_tracker import IKAnswer, RobotState
from mtrc.control.mapping import YAW_RANGE, PalmTarget
from mtrc.control.palm_yaw import feasible_yaws, palm_tilt
from mtrc.kinematics.model import RobotModel
from mtrc.kinematics.solver import IKSolver
from mtrc.names import PALM_LINK

SEED: Final = 20261217
WIDEN_M: Final = 0.15
"""How far the targets' box extends beyond the seed's safe box on every side [m]."""
SAMPLES: Final = 300
QUICK_SAMPLES: Final = 60
CONES_DEG: Final = (0.0, 10.0, 20.0)
"""Cone angles tried [deg]: 0 (level), the default ``arm.palm_cone_deg``, and twice it."""
REACHED_M: Final = 1e-3
"""A palm within this of its target [m] has reached it."""
MAX_ANSWERS: Final = 400
"""Answers one target's drive may take at most."""
LEVEL_YAWS: Final = 361
"""Yaws over the yaw range tried for ``level_reachable``."""


def targets(n: int) -> list[PalmTarget]:
    """``n`` palm targets (position [m], yaw [rad]) in the widened box (module docstring)."""
    rng = np.random.default_rng(SEED)
    lo = np.array([r[0] for r in SEED_SAFE_BOX]) - WIDEN_M
    hi = np.array([r[1] for r in SEED_SAFE_BOX]) + WIDEN_M
    out = []
    for _ in range(n):
        x, y, z = rng.uniform(lo, hi).tolist()
        out.append(PalmTarget(x, y, z, float(rng.uniform(*YAW_RANGE))))
    return out


def widened_box() -> tuple[tuple[float, float], ...]:
    """The targets' box [m]."""
    return tuple((lo - WIDEN_M, hi + WIDEN_M) for lo, hi in SEED_SAFE_BOX)


def drive(
    arm: CartesianArm, solver: IKSolver, target: PalmTarget
) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """Drive ``target`` from home on an ideal robot: the final joints [rad] and each solve's
    (wall, CPU) time [ms]."""
    q = arm.model.home()
    state = RobotState(q.copy(), q.copy(), True)
    job = arm.move_to(target, state)
    times: list[tuple[float, float]] = []
    for _ in range(MAX_ANSWERS):
        if job is None:
            job = arm.poll(state)
            if job is None:
                break
        t0, c0 = time.perf_counter(), time.thread_time()
        response = solver.solve(job.request, job.retry, job.limits)
        times.append(((time.perf_counter() - t0) * 1e3, (time.thread_time() - c0) * 1e3))
        decision = arm.judge(IKAnswer(job, response), state)
        if decision.targets is not None:
            q = q.copy()
            for name, value in decision.targets.items():
                q[arm.model.index(name)] = value
            state = RobotState(q.copy(), q.copy(), True)
        job = decision.job
    return q, times


def run(quick: bool = False) -> list[dict[str, Any]]:
    """One result per cone angle (module docstring)."""
    model = RobotModel.build()
    solver = IKSolver(model, wall_clock_guard=False)
    goals = targets(QUICK_SAMPLES if quick else SAMPLES)
    box = widened_box()
    yaws = np.linspace(*YAW_RANGE, LEVEL_YAWS)
    results = []
    for cone in CONES_DEG:
        settings = load_settings(arm={"safe_box": box, "palm_cone_deg": cone}).arm
        reached, level = 0, 0
        tilts: list[float] = []
        times: list[tuple[float, float]] = []
        for target in goals:
            arm = CartesianArm(model, settings)
            level += bool(feasible_yaws(arm.geometry, target.position, yaws, 0.0).any())
            q, spent = drive(arm, solver, target)
            times += spent
            position, rotation = model.frame_pose(q, PALM_LINK)
            tilt = palm_tilt(rotation)
            near = float(np.linalg.norm(position - np.array(target.position))) < REACHED_M
            if near and tilt <= math.radians(cone) + 1e-3:
                reached += 1
                tilts.append(math.degrees(tilt))
        t, cpu = np.array([w for w, _ in times]), np.array([c for _, c in times])
        results.append(
            {
                "bench": f"arm_reach_cone_{cone:g}deg",
                "solver": "mtrc",
                "n": len(goals),
                "success_rate": reached / len(goals),
                "level_reachable": level / len(goals),
                "max_tilt_deg": max(tilts, default=0.0),
                "solves": int(t.size),
                "time_ms": {
                    "mean": float(t.mean()),
                    "p50": float(np.percentile(t, 50)),
                    "p99": float(np.percentile(t, 99)),
                    "max": float(t.max()),
                },
                "cpu_ms": {
                    "p50": float(np.percentile(cpu, 50)),
                    "p99": float(np.percentile(cpu, 99)),
                    "max": float(cpu.max()),
                },
            }
        )
    return results


def main(quick: bool = False, json_out: Path | None = None) -> int:
    """Run, print a line per cone, optionally write the JSON (docs/protocol.md)."""
    results = run(quick)
    for r in results:
        t, c = r["time_ms"], r["cpu_ms"]
        print(
            f"{r['bench']}: n={r['n']} reached {100 * r['success_rate']:.1f} % "
            f"(a level palm reaches {100 * r['level_reachable']:.1f} %), "
            f"tilt <= {r['max_tilt_deg']:.2f} deg; {r['solves']} solves, "
            f"wall p50 {t['p50']:.3f} / p99 {t['p99']:.3f} ms, "
            f"CPU p50 {c['p50']:.3f} / p99 {c['p99']:.3f} ms"
        )
    if json_out is not None:
        machine = {"python": platform.python_version(), "machine": platform.machine()}
        json_out.write_text(json.dumps({"machine": machine, "results": results}, indent=2))
    return 0
