"""The ``mtrc`` command: serve, replay, bench, ik, synergies, urdf, cert, study (docs/protocol.md).

Each verb is a small function taking the parsed arguments and returning an exit code. Errors a
user can cause are ``MtrcError``s and end in one line on stderr with exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from mtrc import __version__
from mtrc.errors import MtrcError

Verb = Callable[[argparse.Namespace], int]

DEFAULT_URDF = Path("urdf") / "lwr_shadow.urdf"


def _replay(args: argparse.Namespace) -> int:
    """Replay a touch log headless (docs/protocol.md): records to ``--out`` or stdout; exit 2 with
    one line naming the line number on a malformed log (nothing is written then)."""
    from mtrc.config import load_settings
    from mtrc.server.replay import read_entries, replay

    settings = load_settings(args.config)
    entries = read_entries(args.log)  # a malformed log fails here, before OUT is made
    if args.out is None:
        replay(args.log, settings, sys.stdout, entries=entries)
        return 0
    with open(args.out, "w", encoding="utf-8", newline="\n") as out:
        replay(args.log, settings, out, entries=entries)
    return 0


def _synergies(args: argparse.Namespace) -> int:
    """``mtrc synergies build``: the nine synergy datasets and README.md into ``--out``."""
    import time

    from mtrc.errors import ConfigError
    from mtrc.offline.synergy_build import build_synergies, default_directory

    if args.postures < 2:
        raise ConfigError(f"--postures must be at least 2, got {args.postures}")
    out = args.out if args.out is not None else default_directory()
    t0 = time.perf_counter()
    build_synergies(
        out,
        postures_per_grasp=args.postures,
        progress=lambda line: print(line, file=sys.stderr, flush=True),
    )
    print(f"wrote {out}: g1..g9 mean/vecs files and README.md ({time.perf_counter() - t0:.1f} s)")
    return 0


def _urdf(args: argparse.Namespace) -> int:
    from mtrc.kinematics.description import write_urdf

    path = write_urdf(args.out)
    print(f"wrote {path}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    if args.suite == "arm-reach":
        from mtrc.bench.arm_reach import main as bench_arm_reach

        return bench_arm_reach(quick=args.quick, json_out=args.json)
    if args.suite == "ik-cost":
        from mtrc.bench.ik_cost import main as bench_ik_cost

        return bench_ik_cost(quick=args.quick)
    if args.suite == "page":
        from mtrc.bench.page import main as bench_page

        # --samples: seconds of the hold (default 20, 8 with --quick)
        return bench_page(quick=args.quick, json_out=args.json, seconds=args.samples)
    if args.suite == "physics":
        from mtrc.bench.physics import main as bench_physics

        return bench_physics(quick=args.quick, json_out=args.json)
    if args.suite == "pipeline":
        from mtrc.bench.pipeline import main as bench_pipeline

        # --samples: seconds per stream (default 30, 10 with --quick)
        return bench_pipeline(quick=args.quick, json_out=args.json, seconds=args.samples)
    from mtrc.bench.ik import main as bench_ik

    return bench_ik(
        quick=args.quick,
        json_out=args.json,
        samples=args.samples,
        problems=args.problems,
        solvers=args.solvers,
    )


def _ik(args: argparse.Namespace) -> int:
    """Solve IK requests, one JSON object per line, writing one response per line, in order.

    A line that is not a valid request (no goals, a non-finite number or a goal coordinate
    beyond ``MAX_COORDINATE_M`` among them) gets ``{"ok": false, "error_code": 4, "error": "line
    N: ..."}`` (5: a goal names an unknown link), so responses stay aligned with requests; an
    answer that is not finite gets ``{"ok": false, "error_code": 1, "error": ...}``. Blank lines
    are skipped. After the last line, exit 2 naming the bad lines if there were any. Nothing
    non-finite is ever written (``allow_nan=False``).
    """
    import contextlib
    import json
    from typing import IO

    from pydantic import ValidationError

    from mtrc.errors import BadMessageError, UnknownJointError
    from mtrc.kinematics.model import RobotModel
    from mtrc.kinematics.request import IKErrorCode, IKRequest
    from mtrc.kinematics.solver import IKSolver

    def failure(code: IKErrorCode, number: int, why: str) -> dict[str, object]:
        bad.append(number)
        return {"ok": False, "error_code": int(code), "error": f"line {number}: {why}"}

    try:
        stream: IO[str] = (
            sys.stdin if args.file == "-" else open(args.file, encoding="utf-8")  # noqa: SIM115
        )
    except OSError as error:
        raise BadMessageError(f"cannot read {args.file}: {error.strerror}") from error
    solver = IKSolver(RobotModel.build(), wall_clock_guard=False)
    bad: list[int] = []
    with contextlib.nullcontext() if stream is sys.stdin else stream:
        for number, line in enumerate(stream, start=1):
            if not line.strip():
                continue
            try:
                request = IKRequest.model_validate_json(line)
                if not request.has_goals():
                    out = failure(IKErrorCode.BAD_REQUEST, number, "the request has no goals")
                else:
                    response = solver.solve(request)
                    out = response.to_wire()
                    if not response.is_finite():
                        why = "the solver's answer is not finite; nothing to report"
                        out = failure(IKErrorCode.NO_SOLUTION, number, why)
            except ValidationError as error:
                first = error.errors()[0]
                where = ".".join(str(part) for part in first["loc"])
                why = first["msg"] if first["type"] == "json_invalid" or not where else ""
                why = why or f"{where}: {first['msg']}"
                out = failure(IKErrorCode.BAD_REQUEST, number, why)
            except UnknownJointError as error:
                out = failure(IKErrorCode.UNKNOWN_NAME, number, error.detail)
            sys.stdout.write(json.dumps(out, allow_nan=False) + "\n")
            sys.stdout.flush()
    if bad:
        lines = ", ".join(str(n) for n in bad[:10]) + (" ..." if len(bad) > 10 else "")
        raise BadMessageError(f"{len(bad)} bad request line(s): {lines}", lines=bad)
    return 0


def _add_serve(verbs: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from mtrc.config import BACKENDS

    serve = verbs.add_parser("serve", help="start the server with a simulated or real robot")
    serve.add_argument("--host", help="interface to listen on (default 0.0.0.0)")
    serve.add_argument("--port", type=int, help="port of the page and websocket (default 8000)")
    serve.add_argument("--token", help="pairing token (default: a fresh random one)")
    serve.add_argument("--config", type=Path, help="TOML settings file")
    serve.add_argument("--backend", choices=BACKENDS)
    serve.add_argument("--viewer-port", type=int, help="viser's loopback port (default 8080)")
    serve.add_argument("--no-viewer", action="store_true", help="do not start the 3D view")
    serve.add_argument("--record", type=Path, help="directory for session logs (default logs/)")
    serve.add_argument("--certfile", type=Path, help="TLS certificate (see `mtrc cert`)")
    serve.add_argument("--keyfile", type=Path, help="TLS private key")
    serve.set_defaults(run=_serve)


def _serve(args: argparse.Namespace) -> int:
    """Start the server: settings from --config, the environment and these options."""
    from mtrc.config import load_settings
    from mtrc.server.app import serve

    settings = load_settings(
        args.config,
        **{
            "server.host": args.host,
            "server.port": args.port,
            "server.token": args.token,
            "server.viewer_port": args.viewer_port,
            "server.viewer": False if args.no_viewer else None,
            "server.record_dir": args.record,
            "server.certfile": args.certfile,
            "server.keyfile": args.keyfile,
            "robot.backend": args.backend,
        },
    )
    return serve(settings)


def _cert(args: argparse.Namespace) -> int:
    """Write a self-signed certificate and key into DIR and say how to use them."""
    from mtrc.server.tls import write_certificate

    cert, key = write_certificate(args.dir)
    print(f"wrote {cert} and {key}")
    print(f"use them with: mtrc serve --certfile {cert} --keyfile {key}")
    return 0


def _study_replay(log: Path) -> Iterator[dict[str, Any]]:
    """A session log replayed for the study metrics (``mtrc.study.commands.Replayer``), with
    the settings its header recorded: a dict of settings (``mtrc serve``'s recordings) or the
    name of a TOML file beside the log (``tests/logs/make_logs.py``); defaults without one."""
    from pydantic import ValidationError

    from mtrc.config import Settings, load_settings
    from mtrc.errors import BadMessageError
    from mtrc.server.replay import read_entries, replay_records
    from mtrc.touch.log import read_log_header

    config = (read_log_header(log) or {}).get("config")
    if isinstance(config, str):
        settings = load_settings(log.parent / config)
    else:
        try:
            settings = Settings.model_validate(config if isinstance(config, dict) else {})
        except ValidationError as error:
            why = error.errors()[0]["msg"]
            raise BadMessageError(f"its header's settings are invalid ({why})") from None

    def failures(runtime: Any) -> dict[str, Any]:
        return {"ik_failures": runtime.ik_failures}

    return replay_records(read_entries(log), settings, extra=failures)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mtrc`` with all verbs of docs/protocol.md."""
    parser = argparse.ArgumentParser(
        prog="mtrc", description="Multitouch control of a KUKA LWR 4+ with a Shadow hand."
    )
    parser.add_argument("--version", action="version", version=f"mtrc {__version__}")
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    _add_serve(verbs)

    replay = verbs.add_parser("replay", help="replay a touch log headless")
    replay.add_argument("log", type=Path)
    replay.add_argument("--out", type=Path, help="output file (default: stdout)")
    replay.add_argument("--config", type=Path, help="TOML settings file")
    replay.set_defaults(run=_replay)

    bench = verbs.add_parser("bench", help="measure IK and pipeline performance")
    bench.add_argument(
        "suite", choices=["ik", "ik-cost", "arm-reach", "pipeline", "page", "physics"]
    )
    bench.add_argument("--quick", action="store_true", help="a short run (< 60 s)")
    bench.add_argument("--json", type=Path, help="write the results as JSON")
    bench.add_argument("--samples", type=int, help=argparse.SUPPRESS)  # override every count
    bench.add_argument("--problems", help=argparse.SUPPRESS)  # comma-separated, default all
    bench.add_argument("--solvers", help=argparse.SUPPRESS)  # comma-separated, default all
    bench.set_defaults(run=_bench)

    ik = verbs.add_parser(
        "ik",
        help="solve IK requests (JSON Lines in, responses out)",
        description="One IK request (docs/protocol.md) per line in; one response per line out, in "
        "order: ok, error_code, solution, ms, position_error, orientation_error, evaluations. "
        "error_code: 0 success, 1 no solution within the budget, 2 only colliding solutions, "
        "3 wall-clock guard fired, 4 bad request line, 5 unknown link. A bad line gets "
        '{"ok": false, "error_code": 4 or 5, "error": "line N: ..."}; the command then exits 2.',
    )
    ik.add_argument("file", nargs="?", default="-", help="requests file, or - for stdin")
    ik.set_defaults(run=_ik)

    synergies = verbs.add_parser(
        "synergies",
        help="grasp-synergy data",
        description="build: compute the nine grasp synergies (g1mean.txt .. g9vecs.txt and "
        "README.md) from IK postures on parametrised objects and PCA; deterministic.",
    )
    synergies.add_argument("action", choices=["build"])
    synergies.add_argument(
        "--out",
        type=Path,
        default=None,
        help="directory to write (default: the source tree's synergies/ folder)",
    )
    synergies.add_argument(
        "--postures",
        type=int,
        default=150,
        help="object instances per grasp (default 150)",
    )
    synergies.set_defaults(run=_synergies)

    urdf = verbs.add_parser("urdf", help="write the robot's URDF")
    urdf.add_argument("--out", type=Path, default=DEFAULT_URDF, help=f"default {DEFAULT_URDF}")
    urdf.set_defaults(run=_urdf)

    cert = verbs.add_parser("cert", help="write a self-signed TLS certificate and key")
    cert.add_argument("dir", nargs="?", type=Path, default=Path("."))
    cert.set_defaults(run=_cert)

    from mtrc.study.commands import add_parser as add_study

    add_study(verbs, replay=_study_replay)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``mtrc`` with ``argv`` (default: the process's arguments); return the exit code."""
    args = build_parser().parse_args(argv)
    run: Verb = args.run
    try:
        return run(args)
    except MtrcError as error:
        print(f"mtrc {args.verb}: {error.detail}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
