"""``mtrc bench physics``: how much faster than real time the MuJoCo physics backend runs, with
the full robot (31 joints) and the default scene's five objects.

The physics does per 10 ms sample what ``MujocoRobot``'s thread does: take the commands, step
five 2 ms steps, read every joint and every object's pose. The commands are a busy session:
the fingers and thumb close and open (0.5 Hz), the wrist flexes the fingertips down to the
objects' height and A1 swings the hand across the table (0.2 Hz), so contacts come and go.
Figures: ``real_time_factor`` (simulated time / wall time), ``cpu_real_time_factor`` (/ this
process's CPU time, what the physics costs on a machine shared with others),
``cpu_left_percent`` (of one core, when the physics runs at real time: 100 (1 - 1 / cpu
factor)), and ``time_ms`` per sample (wall). Goal: real time factor >= 5, so a 100 Hz loop
has room.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any, Final

from mtrc.bench import report
from mtrc.kinematics.description import HOME_POSE
from mtrc.names import ARM_JOINTS, HAND_JOINTS
from mtrc.robot.physics.model import build_model
from mtrc.robot.physics.world import PhysicsWorld
from mtrc.scene_settings import SceneSettings

__all__ = ["BENCH", "benchmark", "main"]

BENCH: Final = "physics_rtf"
SOLVER: Final = "mujoco"
GOAL_RTF: Final = 5.0
FULL_S: Final = 60.0
QUICK_S: Final = 10.0
"""Simulated seconds of a full and a quick run."""
SAMPLE_S: Final = 0.01
STEPS_PER_SAMPLE: Final = 5


def commands(t: float) -> dict[str, float]:
    """The busy session's joint commands at simulated time ``t`` [s] (module docstring)."""
    close = 0.6 * (1.0 - math.cos(2.0 * math.pi * 0.5 * t))  # 0 .. 1.2 rad
    a1 = "lwr_arm_0_joint"
    out = {joint: close for joint in HAND_JOINTS if joint[2:] in ("J3", "J2", "J1")}
    out.update(THJ4=close, WRJ1=0.48, **{a1: HOME_POSE[a1] + 0.25 * math.sin(0.4 * math.pi * t)})
    return out


def benchmark(seconds: float) -> dict[str, Any]:
    """Simulate ``seconds`` of the busy session; the result record."""
    scene = SceneSettings()
    world = PhysicsWorld(build_model(scene), HOME_POSE, scene.table_z)
    samples = round(seconds / SAMPLE_S)
    wall_ms: list[float] = []
    cpu_start, wall_start = time.process_time(), time.perf_counter()
    for k in range(samples):
        started = time.perf_counter()
        world.command(commands(k * SAMPLE_S))
        world.step(STEPS_PER_SAMPLE)
        world.positions()
        world.objects()
        wall_ms.append((time.perf_counter() - started) * 1000.0)
    wall = time.perf_counter() - wall_start
    cpu = time.process_time() - cpu_start
    simulated = samples * SAMPLE_S
    rtf, cpu_rtf = simulated / wall, simulated / cpu
    return {
        "bench": BENCH,
        "solver": SOLVER,
        "n": samples,
        "success_rate": 0.0 if world.diverged else 1.0,
        "time_ms": report.time_stats(wall_ms),
        "simulated_s": simulated,
        "real_time_factor": rtf,
        "cpu_real_time_factor": cpu_rtf,
        "cpu_left_percent": 100.0 * (1.0 - 1.0 / cpu_rtf),
        "joints": len(ARM_JOINTS) + len(HAND_JOINTS),
        "objects": len(scene.objects),
        "fallen": [o.name for o in world.objects() if not o.on_table],
        "goal": f"real_time_factor >= {GOAL_RTF:g}: {'met' if rtf >= GOAL_RTF else 'missed'}",
    }


def main(quick: bool = False, json_out: Path | None = None) -> int:
    """The ``mtrc bench physics`` verb: run, print one line, write the JSON; exit code 0."""
    load_before = os.getloadavg()
    started = time.perf_counter()
    record = benchmark(QUICK_S if quick else FULL_S)
    machine = report.machine(
        {
            "quick": quick,
            "load_average_before": [round(v, 2) for v in load_before],
            "load_average_after": [round(v, 2) for v in os.getloadavg()],
            "duration_s": round(time.perf_counter() - started, 1),
        }
    )
    t = record["time_ms"]
    print(
        f"{BENCH}: {record['n']} samples ({record['simulated_s']:g} s simulated, "
        f"{record['joints']} joints, {record['objects']} objects): "
        f"real time x{record['real_time_factor']:.1f} (CPU x{record['cpu_real_time_factor']:.1f}, "
        f"{record['cpu_left_percent']:.0f} % of a core left at real time); "
        f"per 10 ms sample p50 {t['p50']:.2f} / p99 {t['p99']:.2f} ms; {record['goal']}"
    )
    print(f"{machine['cpu']}, {machine['cores']} cores, load {machine['load_average_before']}")
    if json_out is not None:
        report.write_json(json_out, machine, [record])
    return 0
