"""The motion figures of ``mtrc bench pipeline`` (solver ``mtrc``): the AxisManager's trajectory
generator and what the operator sees of it.

- ``motion_generator_31``: the cost of one ``AxisManager.tick()`` for the robot's 31 joints
  in CPU time of the calling thread (``cpu_ms``) and in wall time (``time_ms``, which also
  counts the moments another process had the core), with new hand targets every tick (a
  synergy gesture at 100 Hz) and new arm targets every 5th tick, so the generator recalculates
  both groups most ticks. Goal: CPU p99 <= 0.3 ms, so the 100 Hz loop keeps its slack.
- ``motion_braking``: per arm joint, the braking distance [rad] and time [s] of a stop at full
  speed (``joints``; ``time_ms`` over the seven joints). The joint runs a constant-speed move
  at its maximum speed on a virtual clock, with its range widened so that it can reach full
  speed (the real ranges stop A1 and A2 before that at 0.3 rad/s^2), then ``stop()``.
- ``motion_palm_far``: a far palm goal (30 tele-op steps of 1 cm in +x sent at once, from
  home) through the Runtime, IK and the simulated robot on a virtual clock: the time until the
  palm is within 1 mm of the goal (``time_ms``), its mean and peak speed [m/s], the largest
  tilt of its normal from where it started [deg] and its largest distance from the straight
  line [m].
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from mtrc.bench import report
from mtrc.clock import VirtualClock
from mtrc.kinematics.description import HOME_POSE, PALM_NORMAL_IN_PALM
from mtrc.kinematics.model import RobotModel
from mtrc.names import ARM_JOINTS, HAND_JOINTS
from mtrc.robot.axes import AxisManager
from mtrc.server.runtime import Runtime, axis_specs
from mtrc.touch.protocol import parse_client_message

if TYPE_CHECKING:
    from mtrc.config import Settings

__all__ = ["GENERATOR_GOAL_MS", "braking", "generator_cost", "palm_far"]

SOLVER: Final = "mtrc"
GENERATOR_GOAL_MS: Final = 0.3
RATE_HZ: Final = 100.0


def _ready(model: RobotModel, wide: bool = False) -> AxisManager:
    specs = axis_specs(model)
    if wide:
        specs = [dataclasses.replace(s, lower=-100.0, upper=100.0) for s in specs]
    axes = AxisManager(specs, RATE_HZ, init_samples=1)
    axes.measure({s.name: HOME_POSE[s.name] for s in specs})
    axes.set_interlock(True)
    return axes


def generator_cost(model: RobotModel, ticks: int) -> report.Result:
    """``motion_generator_31``: CPU and wall time of ``tick()`` with targets changing (module
    doc)."""
    axes = _ready(model)
    rng = np.random.default_rng(0)
    hand = np.array([HOME_POSE[j] for j in HAND_JOINTS])
    arm = np.array([HOME_POSE[j] for j in ARM_JOINTS])
    times: list[float] = []
    cpu: list[float] = []
    for k in range(ticks):
        hand = hand + rng.normal(0.0, 0.01, len(hand))
        axes.set_targets(dict(zip(HAND_JOINTS, hand.tolist(), strict=True)))
        if k % 5 == 0:
            arm = arm + rng.normal(0.0, 0.005, len(arm))
            axes.set_targets(dict(zip(ARM_JOINTS, arm.tolist(), strict=True)))
        start, start_cpu = time.perf_counter(), time.thread_time()
        axes.tick()
        cpu.append((time.thread_time() - start_cpu) * 1000.0)
        times.append((time.perf_counter() - start) * 1000.0)
    cpu_stats = report.time_stats(cpu)
    p99 = cpu_stats["p99"]
    return {
        "bench": "motion_generator_31",
        "solver": SOLVER,
        "n": ticks,
        "success_rate": 1.0,
        "time_ms": report.time_stats(times),
        "cpu_ms": cpu_stats,
        "joints": len(axes.names),
        "goal_p99_ms": GENERATOR_GOAL_MS,
        "goals_met": {"p99": p99 is not None and p99 <= GENERATOR_GOAL_MS},
    }


def braking(model: RobotModel) -> report.Result:
    """``motion_braking``: distance and time of a stop from full speed, per arm joint."""
    joints: dict[str, dict[str, float]] = {}
    for joint in ARM_JOINTS:
        axes = _ready(model, wide=True)
        axes.start_moving(joint, axes.max_speed(joint))
        ticks = 0
        while axes.commanded_velocity()[joint] < axes.max_speed(joint) * (1 - 1e-9):
            axes.tick()
            ticks += 1
            assert ticks < 100_000, "never reached full speed"
        start = axes.snapshot().as_dict("current_target")[joint]
        axes.stop()
        ticks = 0
        while axes.braking:
            axes.tick()
            ticks += 1
        end = axes.snapshot().as_dict("current_target")[joint]
        joints[joint] = {
            "speed_rad_s": axes.max_speed(joint),
            "distance_rad": end - start,
            "time_s": ticks / RATE_HZ,
        }
    times = [1000.0 * j["time_s"] for j in joints.values()]
    return {
        "bench": "motion_braking",
        "solver": SOLVER,
        "n": len(joints),
        "success_rate": 1.0,
        "time_ms": report.time_stats(times),
        "joints": joints,
        "goals_met": {"at rest within 2 s": max(times) <= 2000.0},
    }


def palm_far(model: RobotModel, settings: Settings, steps: int = 30) -> report.Result:
    """``motion_palm_far``: a far palm goal through the Runtime (module docstring)."""
    clock = VirtualClock(0.0)
    runtime = Runtime(settings, clock, ik_inline=True, model=model)
    runtime.start()

    def send(kind: str, **fields: Any) -> None:
        now = clock.now()
        runtime.poll(now)
        message = json.dumps({"type": kind, "t": now * 1000.0, **fields})
        runtime.handle(parse_client_message(message), now)

    def palm() -> tuple[np.ndarray, np.ndarray]:
        q = model.q_from_dict(runtime.axes.snapshot().as_dict("measured"))
        position, rotation = model.frame_pose(q, "palm")
        return np.array(position), np.array(rotation) @ np.array(PALM_NORMAL_IN_PALM)

    def tick(k: int) -> None:
        clock.advance(1.0 / RATE_HZ)
        runtime.poll(clock.now())
        if k % 5 == 0:
            send("heartbeat")

    try:
        for k in range(30):
            tick(k)
        send("hello", width=2048, height=1536, px_per_mm=264 / 25.4, dpr=1)
        send("mode", mode="arm")
        send("interlock", engaged=True)
        start, normal = palm()
        for _ in range(steps):
            send("arm", step=[0.01, 0.0, 0.0])
        goal = np.array(runtime.palm() or start)
        path = [(start, normal)]
        k = 0
        while np.linalg.norm(path[-1][0] - goal) > 0.001 and k < 120 * RATE_HZ:
            tick(k)
            path.append(palm())
            k += 1
    finally:
        runtime.close()
    positions = np.array([p for p, _ in path])
    normals = np.array([n for _, n in path])
    arrived = bool(np.linalg.norm(positions[-1] - goal) <= 0.001)
    seconds = (len(path) - 1) / RATE_HZ
    speeds = np.linalg.norm(np.diff(positions, axis=0), axis=1) * RATE_HZ
    along = (goal - start) / max(float(np.linalg.norm(goal - start)), 1e-12)
    offsets = positions - start
    off_line = np.linalg.norm(offsets - np.outer(offsets @ along, along), axis=1)
    tilt = np.degrees(np.arccos(np.clip(normals @ normal, -1.0, 1.0)))
    return {
        "bench": "motion_palm_far",
        "solver": SOLVER,
        "n": 1,
        "success_rate": 1.0 if arrived else 0.0,
        "time_ms": report.time_stats([1000.0 * seconds]),
        "distance_m": float(np.linalg.norm(goal - start)),
        "mean_speed_m_s": float(np.linalg.norm(goal - start)) / seconds if seconds else math.nan,
        "peak_speed_m_s": float(speeds.max(initial=0.0)),
        "max_tilt_deg": float(tilt.max()),
        "max_off_line_m": float(off_line.max()),
    }


def run(settings: Settings, quick: bool) -> list[report.Result]:
    """The three motion results."""
    model = RobotModel.build()
    return [
        generator_cost(model, 2000 if quick else 10000),
        braking(model),
        palm_far(model, settings),
    ]


def line(r: report.Result) -> str:
    """One progress line for a motion result."""
    if "error" in r:
        return f"{r['bench']}: error: {r['error']}"
    t = r["time_ms"]
    if r["bench"] == "motion_braking":
        worst = max(r["joints"].items(), key=lambda item: item[1]["time_s"])
        return (
            f"motion_braking: slowest {worst[0]} {worst[1]['time_s']:.2f} s over "
            f"{worst[1]['distance_rad']:.3f} rad from {worst[1]['speed_rad_s']:.2f} rad/s"
        )
    if r["bench"] == "motion_palm_far":
        return (
            f"motion_palm_far: {r['distance_m']:.3f} m in {t['max'] / 1000.0:.2f} s, mean "
            f"{r['mean_speed_m_s']:.3f} m/s, peak {r['peak_speed_m_s']:.3f} m/s, tilt <= "
            f"{r['max_tilt_deg']:.2f} deg, off the line <= {1000 * r['max_off_line_m']:.1f} mm"
        )
    cpu = r["cpu_ms"]
    return (
        f"{r['bench']}: n={r['n']} CPU p50 {cpu['p50']:.4f} ms p99 {cpu['p99']:.4f} ms "
        f"max {cpu['max']:.4f} ms; wall p50 {t['p50']:.4f} ms p99 {t['p99']:.4f} ms "
        f"max {t['max']:.4f} ms"
    )


def braking_table(r: report.Result) -> str:
    """Per arm joint: full speed, braking distance and time."""
    rows = [["joint", "speed rad/s", "distance rad", "time s"]]
    for joint, j in r.get("joints", {}).items():
        rows.append(
            [joint, f"{j['speed_rad_s']:.3f}", f"{j['distance_rad']:.3f}", f"{j['time_s']:.2f}"]
        )
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(line.rstrip() for line in lines)
