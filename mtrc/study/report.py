"""The study report: one self-contained HTML file with tables and plots (matplotlib, SVG
inline) of the tidy tables (``mtrc.study.export``).

- task time [s] per approach and task (box plots of the finished trials, points on top);
- success rate per approach and task with 95 % Wilson confidence intervals;
- the task time over the repetitions (learning), per approach;
- NASA-TLX profiles (mean of each scale per approach) and the raw TLX;
- the plan's questions (mean and range per approach), the supervisor's notes.

Deterministic: the same tables give the same file (no dates in the SVGs, fixed ids).
"""

from __future__ import annotations

import html
import io
import statistics
from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

from mtrc.study.export import Row
from mtrc.study.plan import Plan
from mtrc.study.questionnaire import TLX_KEYS, TLX_SCALES, raw_tlx, weighted_tlx


def wilson(successes: int, n: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate (scipy's ``binomtest``)."""
    from scipy.stats import binomtest

    if n == 0:
        return (0.0, 1.0)
    ci = binomtest(successes, n).proportion_ci(confidence_level=0.95, method="wilson")
    return (float(ci.low), float(ci.high))


def _finished(trials: Iterable[Row]) -> list[Row]:
    return [t for t in trials if t["status"] == "done"]


def summary(plan: Plan, trials: Sequence[Row]) -> list[dict[str, Any]]:
    """Per condition and task: trials done, successes, rate and its interval, median time,
    and the means of the replay metrics."""
    out = []
    done = _finished(trials)
    for condition in plan.conditions:
        for task in plan.tasks:
            rows = [t for t in done if t["condition"] == condition.name and t["task"] == task.name]
            judged = [t for t in rows if t["outcome"] in ("success", "failure")]
            wins = sum(t["outcome"] == "success" for t in judged)
            low, high = wilson(wins, len(judged))
            times = [t["time_s"] for t in rows if t["time_s"] is not None]

            def mean(key: str, rows: list[Row] = rows) -> float | None:
                values = [t[key] for t in rows if t.get(key) is not None]
                return statistics.fmean(values) if values else None

            out.append(
                {
                    "condition": condition.name,
                    "approach": condition.approach,
                    "task": task.name,
                    "done": len(rows),
                    "judged": len(judged),
                    "successes": wins,
                    "rate": wins / len(judged) if judged else None,
                    "ci": (low, high),
                    "median_time_s": statistics.median(times) if times else None,
                    "interlock_s": mean("interlock_s"),
                    "gestures": mean("gestures"),
                    "palm_path_m": mean("palm_path_m"),
                    "ik_failures": mean("ik_failures"),
                }
            )
    return out


def _svg(figure: Any) -> str:
    buffer = io.StringIO()
    figure.savefig(buffer, format="svg", metadata={"Date": None}, bbox_inches="tight")
    text = buffer.getvalue()
    return text[text.index("<svg") :]


def _figures() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["svg.hashsalt"] = "mtrc-study"
    matplotlib.rcParams["svg.fonttype"] = "none"
    import matplotlib.pyplot as plt

    return plt


def plot_times(plan: Plan, trials: Sequence[Row]) -> str:
    """Box plots of task time per task, one box per condition."""
    plt = _figures()
    done = [t for t in _finished(trials) if t["time_s"] is not None]
    fig, ax = plt.subplots(figsize=(8, 3.6))
    width = 0.8 / len(plan.conditions)
    for c, condition in enumerate(plan.conditions):
        data, places = [], []
        for k, task in enumerate(plan.tasks):
            times = [
                t["time_s"]
                for t in done
                if (t["condition"], t["task"]) == (condition.name, task.name)
            ]
            if times:
                data.append(times)
                places.append(k + (c - (len(plan.conditions) - 1) / 2) * width)
        if data:
            box = ax.boxplot(
                data, positions=places, widths=width * 0.9, patch_artist=True, manage_ticks=False
            )
            color = f"C{c}"
            for patch in box["boxes"]:
                patch.set_facecolor(color)
                patch.set_alpha(0.35)
            for place, times in zip(places, data, strict=True):
                ax.plot([place] * len(times), times, "o", color=color, markersize=3)
        ax.plot([], [], "s", color=f"C{c}", alpha=0.5, label=condition.name)
    ax.set_xticks(range(len(plan.tasks)), [t.name for t in plan.tasks])
    ax.set_ylabel("task time [s]")
    ax.set_ylim(bottom=0)
    ax.legend(loc="upper left", fontsize="small")
    ax.grid(axis="y", alpha=0.3)
    try:
        return _svg(fig)
    finally:
        plt.close(fig)


def plot_success(plan: Plan, rows: Sequence[dict[str, Any]]) -> str:
    """Success rate bars per task and condition with 95 % Wilson intervals."""
    plt = _figures()
    fig, ax = plt.subplots(figsize=(8, 3.2))
    width = 0.8 / len(plan.conditions)
    for c, condition in enumerate(plan.conditions):
        mine = [r for r in rows if r["condition"] == condition.name]
        xs = [k + (c - (len(plan.conditions) - 1) / 2) * width for k in range(len(mine))]
        rates = [r["rate"] or 0.0 for r in mine]
        low = [rate - r["ci"][0] for rate, r in zip(rates, mine, strict=True)]
        high = [r["ci"][1] - rate for rate, r in zip(rates, mine, strict=True)]
        ax.bar(xs, rates, width * 0.9, color=f"C{c}", alpha=0.6, label=condition.name)
        ax.errorbar(xs, rates, yerr=[low, high], fmt="none", ecolor="black", capsize=3)
    ax.set_xticks(range(len(plan.tasks)), [t.name for t in plan.tasks])
    ax.set_ylabel("success rate (95 % CI)")
    ax.set_ylim(0, 1.05)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncols=3, fontsize="small")
    ax.grid(axis="y", alpha=0.3)
    try:
        return _svg(fig)
    finally:
        plt.close(fig)


def plot_learning(plan: Plan, trials: Sequence[Row]) -> str:
    """Mean task time over the repetitions, per condition (all tasks together)."""
    plt = _figures()
    done = [t for t in _finished(trials) if t["time_s"] is not None]
    fig, ax = plt.subplots(figsize=(5, 3))
    for c, condition in enumerate(plan.conditions):
        by_rep: dict[int, list[float]] = defaultdict(list)
        for t in done:
            if t["condition"] == condition.name:
                by_rep[t["repetition"]].append(t["time_s"])
        reps = sorted(by_rep)
        ax.plot(
            reps,
            [statistics.fmean(by_rep[r]) for r in reps],
            "o-",
            color=f"C{c}",
            label=condition.name,
        )
    ax.set_xlabel("repetition")
    ax.set_ylabel("mean task time [s]")
    ax.set_xticks(range(1, plan.study.repetitions + 1))
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    try:
        return _svg(fig)
    finally:
        plt.close(fig)


def tlx_profiles(plan: Plan, answers: Sequence[Row]) -> dict[str, dict[str, float]]:
    """Per condition: the mean of each TLX scale, ``raw`` (mean raw TLX of the participants
    who answered all six) and, where participants also answered the 15 pairs, ``weighted``
    (their mean weighted TLX)."""
    out: dict[str, dict[str, float]] = {}
    for condition in plan.conditions:
        people: dict[str, dict[str, float]] = defaultdict(dict)
        pairs: dict[str, dict[str, float]] = defaultdict(dict)
        for a in answers:
            if a["condition"] == condition.name and a["questionnaire"] == "tlx":
                people[a["participant"]][a["item"]] = a["value"]
            elif a["condition"] == condition.name and a["questionnaire"] == "tlx_pairs":
                pairs[a["participant"]][a["item"]] = a["value"]
        complete = [v for v in people.values() if all(k in v for k in TLX_KEYS)]
        if complete:
            profile = {k: statistics.fmean(v[k] for v in complete) for k in TLX_KEYS}
            profile["raw"] = statistics.fmean(raw_tlx(v) for v in complete)
            profile["n"] = float(len(complete))
            weighted = [
                weighted_tlx(people[p], pairs[p])
                for p in people
                if all(k in people[p] for k in TLX_KEYS) and len(pairs.get(p, {})) == 15
            ]
            if weighted:
                profile["weighted"] = statistics.fmean(weighted)
            out[condition.name] = profile
    return out


def plot_tlx(plan: Plan, profiles: dict[str, dict[str, float]]) -> str:
    """The TLX profile of each condition: mean per scale, 0..100."""
    plt = _figures()
    fig, ax = plt.subplots(figsize=(8, 3.2))
    width = 0.8 / len(plan.conditions)
    for c, condition in enumerate(plan.conditions):
        profile = profiles.get(condition.name)
        if profile is None:
            continue
        xs = [k + (c - (len(plan.conditions) - 1) / 2) * width for k in range(len(TLX_KEYS))]
        ax.bar(
            xs,
            [profile[k] for k in TLX_KEYS],
            width * 0.9,
            color=f"C{c}",
            alpha=0.6,
            label=f"{condition.name} (raw TLX {profile['raw']:.0f})",
        )
    ax.set_xticks(range(len(TLX_KEYS)), [s.title.replace(" ", "\n") for s in TLX_SCALES])
    ax.set_ylabel("mean rating (0-100)")
    ax.set_ylim(0, 100)
    if ax.get_legend_handles_labels()[0]:  # no answers yet: no legend (and no warning)
        ax.legend(fontsize="small")
    ax.grid(axis="y", alpha=0.3)
    try:
        return _svg(fig)
    finally:
        plt.close(fig)


def _cell(value: Any, digits: int = 2) -> str:
    if value is None:
        return "&ndash;"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return html.escape(str(value))


def _table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{_cell(v)}</td>" for v in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


STYLE = """
body { font-family: sans-serif; max-width: 60rem; margin: 2rem auto; color: #222; }
table { border-collapse: collapse; margin: 1rem 0; font-size: 0.9rem; }
th, td { border: 1px solid #bbb; padding: 0.2rem 0.5rem; text-align: right; }
th { background: #eee; } td:first-child, td:nth-child(2) { text-align: left; }
figure { margin: 1rem 0; } svg { max-width: 100%; height: auto; }
"""


def render(
    plan: Plan,
    trials: Sequence[Row],
    answers: Sequence[Row],
    notes: Sequence[Row],
    *,
    remarks: Sequence[str] = (),
) -> str:
    """The whole report as HTML text."""
    rows = summary(plan, trials)
    profiles = tlx_profiles(plan, answers)
    people = sorted({t["participant"] for t in trials})
    done = _finished(trials)
    parts = [
        f"<!doctype html><html lang=en><meta charset=utf-8><title>{html.escape(plan.study.name)}"
        f" - mtrc study report</title><style>{STYLE}</style><body>",
        f"<h1>Study {html.escape(plan.study.name)}</h1>",
        f"<p>{html.escape(plan.study.description)}</p>" if plan.study.description else "",
        f"<p>{len(people)} participants, {len(done)} of {len(trials)} trials done "
        f"({sum(t['status'] == 'aborted' for t in trials)} aborted); conditions: "
        + ", ".join(f"{html.escape(c.name)} ({c.approach})" for c in plan.conditions)
        + f"; {plan.study.repetitions} repetitions of each task.</p>",
        *(f"<p><em>{html.escape(line)}</em></p>" for line in remarks),
        "<h2>Task time</h2><figure>",
        plot_times(plan, trials),
        "</figure>",
        "<h2>Success</h2><figure>",
        plot_success(plan, rows),
        "</figure>",
        _table(
            [
                "condition",
                "task",
                "done",
                "judged",
                "successes",
                "rate",
                "95 % CI",
                "median time [s]",
                "interlock [s]",
                "gestures",
                "palm path [m]",
                "IK failures",
            ],
            [
                [
                    r["condition"],
                    r["task"],
                    r["done"],
                    r["judged"],
                    r["successes"],
                    r["rate"],
                    f"{r['ci'][0]:.2f}-{r['ci'][1]:.2f}",
                    r["median_time_s"],
                    r["interlock_s"],
                    r["gestures"],
                    r["palm_path_m"],
                    r["ik_failures"],
                ]
                for r in rows
            ],
        ),
        "<h2>Learning</h2><figure>",
        plot_learning(plan, trials),
        "</figure>",
    ]
    if plan.questionnaire.tlx:
        weighted = plan.questionnaire.tlx_weighted
        parts += [
            "<h2>Workload (NASA-TLX)</h2><figure>",
            plot_tlx(plan, profiles),
            "</figure>",
            _table(
                [
                    "condition",
                    "n",
                    *[s.title for s in TLX_SCALES],
                    "raw TLX",
                    *(["weighted TLX"] if weighted else []),
                ],
                [
                    [
                        name,
                        int(p["n"]),
                        *[p[k] for k in TLX_KEYS],
                        p["raw"],
                        *([p.get("weighted")] if weighted else []),
                    ]
                    for name, p in profiles.items()
                ],
            ),
        ]
    questions = plan.questionnaire.questions
    if questions:
        table_rows = []
        for condition in plan.conditions:
            for q in questions:
                values = [
                    a["value"]
                    for a in answers
                    if a["questionnaire"] == "questions"
                    and a["condition"] == condition.name
                    and a["item"] == q.id
                ]
                table_rows.append(
                    [
                        condition.name,
                        q.text,
                        len(values),
                        statistics.fmean(values) if values else None,
                        f"{min(values):g}-{max(values):g}" if values else None,
                        f"{q.low}-{q.high}",
                    ]
                )
        parts += [
            "<h2>Questions</h2>",
            _table(["condition", "question", "n", "mean", "range", "scale"], table_rows),
        ]
    parts += [
        "<h2>Supervisor's notes</h2>",
        _table(
            ["participant", "trial", "note"],
            [[n["participant"], n["trial"], n["text"]] for n in notes],
        )
        if notes
        else "<p>None.</p>",
        "</body></html>\n",
    ]
    return "".join(parts)
