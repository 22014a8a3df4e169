"""Probe how robust a physics grasp scenario is: replay it with the object moved by a grid of
small offsets (equivalent to placing the palm that much differently), and print whether the
object is lifted and held.

    .venv/bin/python tests/logs/probe_grasp.py grasp_bottle bottle [--step 0.0025] [--span 0.005]

For each offset (dx, dy) [m] of the object's start (world x, y), the scenario's log is replayed
in-process on the physics backend with its own config and the scene's object moved; printed:
the object's lift [cm] (its lowest height in the last 2 s minus its resting height) and
whether that is at least 5 cm (``held``). The scenarios' palm placements in ``make_logs.py``
are the centres of the regions this prints as held.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
LIFT_M = 0.05
HOLD_MS = 2000.0


def lift(records: list[dict[str, Any]], thing: str) -> float:
    """The object's lowest height over the last 2 s minus its first height [m]."""

    def z(r: dict[str, Any]) -> float:
        return float(next(o for o in r["scene"]["objects"] if o["name"] == thing)["position"][2])

    end = records[-1]["t"]
    return min(z(r) for r in records if r["t"] >= end - HOLD_MS) - z(records[0])


def probe(name: str, thing: str, dx: float, dy: float, session: Any = None) -> float:
    """Replay scenario ``name`` (or the ``Session`` given) with ``thing`` moved by (dx, dy)
    [m]; its lift [m]."""
    import make_logs

    from mtrc.config import load_settings
    from mtrc.server.replay import read_entries, replay_records

    settings = load_settings(HERE / f"{name}.toml")
    objects = tuple(
        o.model_copy(update={"position": (o.position[0] + dx, o.position[1] + dy)})
        if o.name == thing
        else o
        for o in settings.scene.objects
    )
    settings = settings.model_copy(
        update={"scene": settings.scene.model_copy(update={"objects": objects})}
    )
    tmp = Path("/tmp") / f"probe_{name}.jsonl"
    tmp.write_text((session or make_logs.SCENARIOS[name]()).text())
    return lift(list(replay_records(read_entries(tmp), settings)), thing)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("thing")
    parser.add_argument("--span", type=float, default=0.005)
    parser.add_argument("--step", type=float, default=0.005)
    parser.add_argument("--axis", choices=("x", "y", "xy"), default="xy")
    args = parser.parse_args(argv)
    n = round(args.span / args.step)
    offsets = [k * args.step for k in range(-n, n + 1)]
    grid = [
        (dx, dy)
        for dx in (offsets if "x" in args.axis else [0.0])
        for dy in (offsets if "y" in args.axis else [0.0])
    ]
    held = 0
    for dx, dy in grid:
        value = probe(args.scenario, args.thing, dx, dy)
        held += value >= LIFT_M
        mark = "held" if value >= LIFT_M else "DROPPED"
        print(f"dx {dx * 1000:+5.1f} mm dy {dy * 1000:+5.1f} mm: lift {value * 100:5.1f} cm {mark}")
        sys.stdout.flush()
    print(f"{held}/{len(grid)} held")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    sys.exit(main(sys.argv[1:]))
