"""``mtrc bench physics``: how much faster than real time the MuJoCo physics backend runs, with
the full robot (31 joints) and the default scene's five objects.

The physics does per 10 ms sample what ``MujocoRobot``'s thread does: take the commands, step
five 2 ms steps, read every joint and every object's pose. Two sessions:

- ``busy`` (``physics_rtf``): the fingers and thumb close and open (0.5 Hz), the wrist flexes
  the fingertips down to the objects' height and A1 swings the hand across the table (0.2 Hz);
  the hand brushes an object now and then, the objects mostly rest.
- ``grasp`` (``physics_grasp_rtf``): the joint commands of the golden bottle grasp, each held
  until the next, once through (24 s, also with ``--quick``): the arm comes over the standing
  bottle, g1 closes on it, the palm lifts it 7 cm and holds it, so three fingertips press on
  an object that is carried. The commands are package data (``grasp_bottle_commands.json``,
  the current targets of ``tests/logs/grasp_bottle.replay.jsonl``'s records, written from that
  golden by ``tests/logs/make_logs.py``, which also checks that they still agree), so the
  session runs wherever mtrc is installed, the docker image included.

Figures per session: ``real_time_factor`` (simulated time / wall time), ``cpu_real_time_factor``
(/ this process's CPU time, what the physics costs on a machine shared with others),
``cpu_left_percent`` (of one core, when the physics runs at real time: 100 (1 - 1 / cpu
factor)), ``machine_cpu_left_percent`` (of all the machine's cores: 100 cores - 100 / cpu
factor), ``contacts_mean`` (contacts per step; a sleeping object's do not count: they are
not computed), ``robot_contact_share`` (of the samples, those with the robot touching an
object), ``lifted_m`` (the most any object rose) and ``time_ms`` per sample (wall). Goal:
real time factor >= 5, so a 100 Hz loop has room.
"""

from __future__ import annotations

import json
import math
import os
import time
from importlib import resources
from pathlib import Path
from typing import Any, Final

from mtrc.bench import report
from mtrc.kinematics.description import HOME_POSE
from mtrc.names import ARM_JOINTS, HAND_JOINTS
from mtrc.robot.physics.model import build_model
from mtrc.robot.physics.world import PhysicsWorld
from mtrc.scene_settings import SceneSettings

__all__ = ["BENCH", "benchmark", "grasp_commands", "line", "main", "sessions"]

BENCH: Final = "physics_rtf"
GRASP_BENCH: Final = "physics_grasp_rtf"
GRASP_COMMANDS: Final = "grasp_bottle_commands.json"
"""The golden bottle grasp's joint commands, a file of this package (module docstring)."""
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


def grasp_commands_file(replay_output: str) -> str:
    """The text of the package's grasp commands file (``GRASP_COMMANDS``) for a golden grasp's
    replay output (JSON lines, docs/protocol.md "Replay output"): one line per record whose
    current targets differ from the previous record's (the last record always), each
    ``[sample index counted from the first record, [target per joint in "joints" order] rad]``.
    A record equal to the one before only holds what is held already, so leaving it out
    changes nothing."""
    records = [json.loads(line) for line in replay_output.splitlines()]
    joints = list(records[0]["current_targets"])
    t0 = records[0]["t"]
    lines: list[str] = []
    before: list[float] | None = None
    for i, record in enumerate(records):
        targets = [float(record["current_targets"][joint]) for joint in joints]
        if targets == before and i != len(records) - 1:
            continue
        sample = round((record["t"] - t0) / (SAMPLE_S * 1000.0))
        lines.append(json.dumps([sample, targets]))
        before = targets
    head = {"source": "tests/logs/grasp_bottle.replay.jsonl", "sample_s": SAMPLE_S}
    return (
        json.dumps({**head, "joints": joints})[:-1]
        + ', "samples": [\n'
        + ",\n".join(lines)
        + "\n]}\n"
    )


def grasp_commands(text: str | None = None) -> list[tuple[int, dict[str, float]]]:
    """The golden grasp's commands: (sample index, every joint's current target [rad]), from
    the package's file (or from ``text``, such a file's content)."""
    if text is None:
        text = resources.files("mtrc.bench").joinpath(GRASP_COMMANDS).read_text()
    data = json.loads(text)
    joints: list[str] = data["joints"]
    samples: list[tuple[int, list[float]]] = data["samples"]
    return [(int(k), dict(zip(joints, targets, strict=True))) for k, targets in samples]


def _robot_touches_object(world: PhysicsWorld, objects: frozenset[int]) -> bool:
    """Whether a robot geom touches an object now (the plate and floor are the world's)."""
    model, data = world.model, world.data
    for i in range(data.ncon):
        a = int(model.body_rootid[model.geom_bodyid[data.contact.geom1[i]]])
        b = int(model.body_rootid[model.geom_bodyid[data.contact.geom2[i]]])
        if (a in objects) != (b in objects) and 0 not in (a, b):
            return True
    return False


def benchmark(
    seconds: float, session: str = "busy", grasp: list[tuple[int, dict[str, float]]] | None = None
) -> dict[str, Any]:
    """Simulate ``seconds`` of ``session`` (``busy`` or ``grasp``, whose ``grasp`` commands are
    given and repeat); the result record."""
    scene = SceneSettings()
    first = HOME_POSE if grasp is None else {**HOME_POSE, **grasp[0][1]}
    world = PhysicsWorld(build_model(scene), first, scene.table_z)
    objects = frozenset(int(world.model.body(o.name).id) for o in scene.objects)
    samples = round(seconds / SAMPLE_S)
    schedule = dict(grasp) if grasp is not None else {}
    period = grasp[-1][0] + 1 if grasp is not None else 0
    wall_ms: list[float] = []
    contacts = touching = 0
    start_z = [o.position[2] for o in world.objects()]
    lift = 0.0
    cpu_start, wall_start = time.process_time(), time.perf_counter()
    for k in range(samples):
        started = time.perf_counter()
        if grasp is None:
            world.command(commands(k * SAMPLE_S))
        elif (k % period) in schedule:
            world.command(schedule[k % period])
        world.step(STEPS_PER_SAMPLE)
        world.positions()
        poses = world.objects()
        lift = max(lift, *(o.position[2] - z for o, z in zip(poses, start_z, strict=True)))
        wall_ms.append((time.perf_counter() - started) * 1000.0)
        contacts += world.data.ncon
        touching += _robot_touches_object(world, objects)
    wall = time.perf_counter() - wall_start
    cpu = time.process_time() - cpu_start
    simulated = samples * SAMPLE_S
    rtf, cpu_rtf = simulated / wall, simulated / cpu
    cores = os.cpu_count() or 1
    return {
        "bench": BENCH if grasp is None else GRASP_BENCH,
        "solver": SOLVER,
        "n": samples,
        "success_rate": 0.0 if world.diverged else 1.0,
        "time_ms": report.time_stats(wall_ms),
        "simulated_s": simulated,
        "real_time_factor": rtf,
        "cpu_real_time_factor": cpu_rtf,
        "cpu_left_percent": 100.0 * (1.0 - 1.0 / cpu_rtf),
        "machine_cpu_left_percent": 100.0 * cores - 100.0 / cpu_rtf,
        "contacts_mean": contacts / samples,
        "robot_contact_share": touching / samples,
        "lifted_m": lift,
        "joints": len(ARM_JOINTS) + len(HAND_JOINTS),
        "objects": len(scene.objects),
        "fallen": [o.name for o in world.objects() if not o.on_table],
        "goal": f"real_time_factor >= {GOAL_RTF:g}: {'met' if rtf >= GOAL_RTF else 'missed'}",
    }


def line(record: dict[str, Any]) -> str:
    """One session's record as the line the verb prints."""
    t = record["time_ms"]
    return (
        f"{record['bench']}: {record['n']} samples ({record['simulated_s']:g} s simulated, "
        f"{record['joints']} joints, {record['objects']} objects, "
        f"{record['contacts_mean']:.1f} contacts, robot on an object "
        f"{100 * record['robot_contact_share']:.0f} % of samples, lifted "
        f"{100 * record['lifted_m']:.1f} cm): "
        f"real time x{record['real_time_factor']:.1f} (CPU x{record['cpu_real_time_factor']:.1f}, "
        f"{record['cpu_left_percent']:.0f} % of a core left at real time, "
        f"{record['machine_cpu_left_percent']:.0f} % of the machine's); "
        f"per 10 ms sample p50 {t['p50']:.2f} / p99 {t['p99']:.2f} ms; {record['goal']}"
    )


def sessions(seconds: float) -> list[dict[str, Any]]:
    """Both sessions' records: ``busy`` for ``seconds`` of simulated time, then the golden
    ``grasp`` once through."""
    grasp = grasp_commands()
    return [benchmark(seconds), benchmark((grasp[-1][0] + 1) * SAMPLE_S, "grasp", grasp)]


def main(quick: bool = False, json_out: Path | None = None) -> int:
    """The ``mtrc bench physics`` verb: run, print one line per session, write the JSON; exit
    code 0."""
    load_before = os.getloadavg()
    started = time.perf_counter()
    records = sessions(QUICK_S if quick else FULL_S)
    machine = report.machine(
        {
            "quick": quick,
            "load_average_before": [round(v, 2) for v in load_before],
            "load_average_after": [round(v, 2) for v in os.getloadavg()],
            "duration_s": round(time.perf_counter() - started, 1),
        }
    )
    for record in records:
        print(line(record))
    print(
        f"{machine['cpu']}, {machine['cores']} cores, load {machine['load_average_before']} "
        f"before, {machine['load_average_after']} after"
    )
    if json_out is not None:
        report.write_json(json_out, machine, records)
    return 0
