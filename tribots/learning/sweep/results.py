"""A sweep's results: one CSV row per run, one JSON summary per (experiment × parameters)
group with each figure across its seeds, and the readable table of the same."""

import csv
import io
import json
from pathlib import Path

from tribots.core.report import finite, pct
from tribots.learning.sweep.grid import Run
from tribots.learning.sweep.planned import figure_name, planned_figures
from tribots.learning.sweep.run import FIGURES
from tribots.learning.sweep.stats import INTERVAL, describe

CSV_NAME = "runs.csv"
JSON_NAME = "summary.json"
MARKDOWN_NAME = "summary.md"
_RUN_COLUMNS = ("bumps", "timeouts", "transitions_per_s", "run_seconds", "policy_file")


def summarise(
    runs: list[Run], records: list[dict], varied: list[str], depths: list[int] | None = None
) -> list[dict]:
    """Per group (in the order of the grid): its parameters, its seeds and each figure's
    statistics across them (the greedy ones, and the planned ones at ``depths``)."""
    names = FIGURES + planned_figures(depths or [])
    groups: dict[str, dict] = {}
    for run, record in zip(runs, records, strict=True):
        g = groups.setdefault(
            run.group,
            {
                "experiment": run.experiment,
                "group": run.group,
                "set": {k: run.param_dict[k] for k in varied},
                "params": run.param_dict,
                "cases": run.cases,
                "test_seed": run.test_seed,
                "seeds": [],
                "_records": [],
            },
        )
        g["seeds"].append(run.seed)
        g["_records"].append(record)
    out = []
    for g in groups.values():
        recs = g.pop("_records")
        g["figures"] = {f: describe(r.get(f) for r in recs) for f in names}
        out.append(g)
    return out


def csv_text(runs: list[Run], records: list[dict], depths: list[int] | None = None) -> str:
    """One row per run: its group, parameters, seed and figures."""
    names = sorted({k for run in runs for k in run.param_dict})
    figures = FIGURES + planned_figures(depths or [])
    header = ["experiment", "group", "seed", *names, "cases", "test_seed", *figures, *_RUN_COLUMNS]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for run, r in zip(runs, records, strict=True):
        p = run.param_dict
        score = r.get("score", {})
        row = [run.experiment, run.group, run.seed, *(value_text(p.get(n)) for n in names)]
        row += [run.cases, run.test_seed, *(value_text(r.get(f)) for f in figures)]
        row += [value_text(score.get("bumps")), value_text(score.get("timeouts"))]
        row += [value_text(r.get(k)) for k in _RUN_COLUMNS[2:]]
        w.writerow(row)
    return buf.getvalue()


def value_text(v: object) -> object:
    """A value as the CSV and the labels write it: lists as 17x11x..., booleans lower-case."""
    if v is None:
        return ""
    if isinstance(v, list):
        return "x".join(str(x) for x in v)
    if isinstance(v, bool):
        return str(v).lower()
    return v


def write_results(out: Path, summary: dict, runs: list[Run], records: list[dict]) -> None:
    from tribots.learning.sweep.store import write_atomic

    write_atomic(out / CSV_NAME, csv_text(runs, records, summary.get("lookahead")).encode())
    write_atomic(out / JSON_NAME, json.dumps(finite(summary), indent=2).encode())
    write_atomic(out / MARKDOWN_NAME, markdown(summary).encode())


def markdown(summary: dict) -> str:
    """The groups as a Markdown table beside the paper's figures: what ``docs/experiments``
    shows, each figure the mean over the seeds with its spread."""
    from tribots.learning.experiments import CONTACT_EXPERIMENTS, PAPER_EXPERIMENTS

    paper = {e.key: e for e in (*PAPER_EXPERIMENTS, *CONTACT_EXPERIMENTS)}
    depths = summary.get("lookahead") or []
    planned_head = "".join(f" depth {k}: intercept / mean time |" for k in depths)
    lines = [
        "| experiment | set | seeds | intercept: mean ± sd [95% interval] (min–max) | contact "
        f"| mean time | paper: intercept / contact / time |{planned_head}",
        "|---|---|---|---|---|---|---|" + "---|" * len(depths),
    ]
    for g in summary["groups"]:
        label = ", ".join(f"{k}={value_text(v)}" for k, v in g["set"].items()) or "—"
        f = g["figures"]
        exp = paper.get(g["experiment"])
        figs = exp.paper if exp is not None else {}
        ref = " / ".join(
            _pct(figs[k])
            if k in figs and k != "mean_time"
            else (_sec3(figs[k]) if k in figs else "—")
            for k in ("intercept", "contact", "mean_time")
        )
        lines.append(
            f"| {exp.title if exp else g['experiment']} (`{g['experiment']}`) | {label} "
            f"| {len(g['seeds'])} | {_md_spread(f['intercept'], _pct)} "
            f"| {_md_mean(f['contact'], _pct)} | {_md_mean(f['mean_time'], _sec3)} | {ref} |"
            + "".join(
                f" {_md_spread(f[figure_name('intercept', k)], _pct)} / "
                f"{_md_mean(f[figure_name('mean_time', k)], _sec3)} |"
                for k in depths
            )
        )
    lines += [
        "",
        f"{summary['runs']} runs; each scored on {summary['groups'][0]['cases']:,} test cases "
        f"(seed {summary['groups'][0]['test_seed']}). {summary['interval']}."
        if summary["groups"]
        else "no runs",
    ]
    return "\n".join(lines) + "\n"


def _md_mean(s: dict, fmt) -> str:
    if s["n"] == 0:
        return "—"
    if s["std"] is None:
        return fmt(s["mean"])
    return f"{fmt(s['mean'])} ± {fmt(s['std'])}"


def _md_spread(s: dict, fmt) -> str:
    if s["n"] == 0:
        return "—"
    if s["std"] is None:
        return f"{fmt(s['mean'])} (one seed)"
    lo, hi = s["ci95"]
    return (
        f"**{fmt(s['mean'])}** ± {fmt(s['std'])} [{fmt(lo)}, {fmt(hi)}] "
        f"({fmt(s['min'])}–{fmt(s['max'])})"
    )


def table(summary: dict) -> str:
    """The groups as a readable table: mean ± sd [95% interval] of each figure."""
    lines = [
        f"sweep into {summary['out']}: {summary['runs']} runs ({summary['ran']} ran, "
        f"{summary['skipped']} already done and skipped) on {summary['backend']} in "
        f"{summary['seconds']:.0f} s",
        f"figures: mean ± sd [{INTERVAL.split(':')[0]}] over the seeds of each group",
        "",
    ]
    for g in summary["groups"]:
        label = ", ".join(f"{k}={value_text(v)}" for k, v in g["set"].items()) or "(its defaults)"
        seeds = ",".join(str(s) for s in g["seeds"])
        lines.append(
            f"{g['experiment']}  {label}  —  {len(g['seeds'])} seeds ({seeds}), "
            f"{g['cases']:,} cases (seed {g['test_seed']})"
        )
        f = g["figures"]
        lines.append(f"  intercept    {_spread(f['intercept'], _pct)}")
        lines.append(f"  contact      {_spread(f['contact'], _pct)}")
        lines.append(f"  mean time    {_spread(f['mean_time'], _sec3)}")
        lines.append(f"  training     {_spread(f['train_seconds'], _sec1)}")
        for k in summary.get("lookahead") or []:
            planned = _spread(f[figure_name("intercept", k)], _pct)
            lines.append(f"  depth {k}: intercept  {planned}")
            planned = _spread(f[figure_name("mean_time", k)], _sec3)
            lines.append(f"  depth {k}: mean time  {planned}")
    lines += ["", f"wrote {summary['csv']}, {summary['json']} and {MARKDOWN_NAME} beside them"]
    return "\n".join(lines)


def _pct(x: float) -> str:
    return pct(x)


def _sec3(x: float) -> str:
    return f"{x:.3f} s"


def _sec1(x: float) -> str:
    return f"{x:.1f} s"


def _spread(s: dict, fmt) -> str:
    if s["n"] == 0:
        return "n/a"
    text = fmt(s["mean"])
    if s["std"] is None:
        return f"{text} (one seed: no spread)"
    lo, hi = s["ci95"]
    unit = fmt(s["std"])
    return f"{text} ± {unit} [{fmt(lo)}, {fmt(hi)}]  min {fmt(s['min'])}, max {fmt(s['max'])}"
