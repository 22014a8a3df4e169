"""``mtrc study``: create a study from a plan, list studies, export tidy tables, write the
report (docs/study.md).

The store is ``RECORD/studies.sqlite`` (``--record``, default the server's record directory).
Per-trial metrics need the trials' touch logs replayed: the CLI passes a ``Replayer`` (the
package imports nothing from the server).
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the verbs import their modules when they run: `mtrc` starts fast
    from mtrc.study.metrics import TrialMetrics
    from mtrc.study.store import Study, StudyStore

Replayer = Callable[[Path], Iterable[Mapping[str, Any]]]
"""Replays a touch log: its replay-output records with ``ik_failures`` (in time order)."""


def measure(
    store: StudyStore, study: Study, record_dir: Path, replay: Replayer
) -> tuple[dict[int, TrialMetrics], list[str]]:
    """The metrics of every ended trial that has its touch log, replaying each log once; and
    one remark per log that could not be used."""
    from mtrc.errors import MtrcError
    from mtrc.study.metrics import Window, trial_metrics

    windows: dict[str, list[Window]] = defaultdict(list)
    for trial in store.trials(study_id=study.id):
        if trial.log_file and trial.started_ms is not None and trial.ended_ms is not None:
            windows[trial.log_file].append(Window(trial.id, trial.started_ms, trial.ended_ms))
    metrics: dict[int, TrialMetrics] = {}
    remarks: list[str] = []
    for name, spans in windows.items():
        path = Path(name) if Path(name).is_absolute() else record_dir / name
        if not path.is_file():
            remarks.append(f"{len(spans)} trial(s) without metrics: their log {path} is missing")
            continue
        try:
            metrics.update(trial_metrics(replay(path), spans))
        except MtrcError as error:
            remarks.append(f"{len(spans)} trial(s) without metrics: {path}: {error.detail}")
    return metrics, remarks


def _store(args: argparse.Namespace) -> tuple[StudyStore, Path]:
    from mtrc.config import load_settings
    from mtrc.study.store import StudyStore

    settings = load_settings(args.config, **{"server.record_dir": args.record})
    record_dir = Path(settings.server.record_dir)
    return StudyStore.in_directory(record_dir), record_dir


def _create(args: argparse.Namespace) -> int:
    from mtrc.study.plan import read_plan

    _, text = read_plan(args.plan)  # a bad plan is refused before the store is touched
    store, _ = _store(args)
    with store:
        study = store.create_study(text, str(args.plan))
    plan = study.plan
    per_person = len(plan.conditions) * len(plan.tasks) * plan.study.repetitions
    print(
        f"created study {study.name} in {store.path}: {len(plan.conditions)} conditions x "
        f"{len(plan.tasks)} tasks x {plan.study.repetitions} repetitions = {per_person} "
        "trials per participant"
    )
    return 0


def _list(args: argparse.Namespace) -> int:
    store, _ = _store(args)
    with store:
        for name in store.studies():
            study = store.study(name)
            trials = store.trials(study_id=study.id)
            done = sum(t.status == "done" for t in trials)
            people = len(store.participants(study.id))
            print(f"{name}: {people} participants, {done} of {len(trials)} trials done")
    return 0


def _export(args: argparse.Namespace, replay: Replayer) -> int:
    from mtrc.study.export import export

    store, record_dir = _store(args)
    with store:
        study = store.study(args.study)
        metrics, remarks = (
            ({}, []) if args.no_metrics else measure(store, study, record_dir, replay)
        )
        out = args.out if args.out is not None else Path(f"{study.name}-export")
        for line in [*export(store, study, out, metrics), *remarks]:
            print(line)
    return 0


def _report(args: argparse.Namespace, replay: Replayer) -> int:
    from mtrc.study.export import tables
    from mtrc.study.report import render

    store, record_dir = _store(args)
    with store:
        study = store.study(args.study)
        metrics, remarks = measure(store, study, record_dir, replay)
        data = tables(store, study, metrics)
        text = render(
            study.plan, data["trials"][1], data["answers"][1], data["notes"][1], remarks=remarks
        )
    out = args.out if args.out is not None else Path(f"{study.name}-report.html")
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}")
    for line in remarks:
        print(line)
    return 0


def add_parser(
    verbs: argparse._SubParsersAction[argparse.ArgumentParser], replay: Replayer
) -> None:
    """``mtrc study create|list|export|report`` under ``verbs``."""
    study = verbs.add_parser("study", help="user studies: create, list, export, report")
    actions = study.add_subparsers(dest="action", required=True, metavar="ACTION")

    def common(parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--record", type=Path, help="record directory (default logs/)")
        parser.add_argument("--config", type=Path, help="TOML settings file")

    create = actions.add_parser("create", help="create a study from a TOML plan")
    create.add_argument("plan", type=Path)
    common(create)
    create.set_defaults(run=_create)

    listing = actions.add_parser("list", help="the studies and their progress")
    common(listing)
    listing.set_defaults(run=_list)

    export = actions.add_parser("export", help="tidy CSV (and Parquet) of trials and answers")
    export.add_argument("study")
    export.add_argument("--out", type=Path, help="directory (default STUDY-export/)")
    export.add_argument("--no-metrics", action="store_true", help="do not replay the logs")
    common(export)
    export.set_defaults(run=lambda args: _export(args, replay))

    report = actions.add_parser("report", help="an HTML report with plots")
    report.add_argument("study")
    report.add_argument("--out", type=Path, help="file (default STUDY-report.html)")
    common(report)
    report.set_defaults(run=lambda args: _report(args, replay))
