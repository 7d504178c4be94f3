"""The paper's experiments (§4.1-§4.3), re-run on our presets, with plots and a results table.

Each experiment trains one map with :func:`tribots.learning.train.train`, records its
learning curve, scores the final greedy policy on the full test set, and sets it
beside the paper's figure and the two baselines scored on the same test set.
"""

import csv
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

from sim import get_preset, make_policy, score_policy
from sim.cases import DEFAULT_TEST_SEED
from tribots.core.report import finite
from tribots.learning.layouts import CONTACT_TRAINING


@dataclass(frozen=True)
class Experiment:
    """One training run of the paper's protocol and the paper's figures for it."""

    key: str
    title: str
    preset: str
    map: str
    mode: str
    steps: int
    mirror: bool = True
    compensate: bool = False
    """Decide on the state predicted to when the action takes effect (latency compensation)."""
    layout: str = "paper"
    """Where the map's knots lie: a name in :data:`tribots.learning.layouts.MAPS`."""
    settings: dict = field(default_factory=dict)
    """Training settings beyond the paper's (keyword arguments of ``train``)."""
    paper: dict = field(default_factory=dict)
    """The paper's figures (rates as fractions, times in s); absent where it gives none."""
    paper_source: str = ""


# The paper's figures for each section, and where they are stated.
_GRID = {"intercept": 0.55, "mean_time": 0.95}
_GRID_SRC = "§4.1, Figure 5 (55% after 15 M steps; 1.05 s falling to 0.95 s)"
_LATTICE = {"intercept": 0.36, "contact": 0.70, "naive_contact": 0.63}
_LATTICE_SRC = "§4.2, Figures 6 and 7 (36% after 13 M steps; contact 70%, naive 63%)"
_DELAY = {"intercept": 0.18, "contact": 0.66, "naive_contact": 0.31}
_DELAY_SRC = "§4.3 (18% intercept, 66% contact; naive contact 31%)"
_STEPS = 25_000_000


def _exp(key: str, title: str, preset: str, map_: str, paper: dict, src: str, **kw) -> Experiment:
    return Experiment(
        key,
        title,
        preset,
        map_,
        kw.pop("mode", "trajectory"),
        _STEPS,
        paper=paper,
        paper_source=src,
        **kw,
    )


PAPER_EXPERIMENTS: tuple[Experiment, ...] = (
    _exp("grid", "§4.1 grid map", "grid", "grid", _GRID, _GRID_SRC),
    _exp(
        "grid-nomirror",
        "§4.1 grid map, no mirror symmetry",
        "grid",
        "grid",
        _GRID,
        _GRID_SRC,
        mirror=False,
    ),
    _exp("lattice", "§4.2 lattice map", "lattice", "lattice", _LATTICE, _LATTICE_SRC),
    _exp(
        "lattice-transition",
        "§4.2 lattice map, single transitions from lattice points (the paper's training)",
        "lattice",
        "lattice",
        _LATTICE,
        _LATTICE_SRC,
        mode="transition",
    ),
    _exp(
        "lattice-nomirror",
        "§4.2 lattice map, no mirror symmetry",
        "lattice",
        "lattice",
        _LATTICE,
        _LATTICE_SRC,
        mirror=False,
    ),
    _exp("delay", "§4.3 lattice map with delays", "delay", "lattice", _DELAY, _DELAY_SRC),
    _exp(
        "delay-compensated",
        "§4.3 lattice map with delays, deciding on the state predicted to when the action acts",
        "delay",
        "lattice",
        _DELAY,
        _DELAY_SRC,
        compensate=True,
    ),
)


CONTACT_EXPERIMENTS: tuple[Experiment, ...] = (
    _exp(
        "lattice-contact",
        "lattice map with knots dense at contact, restarts near the ball",
        "lattice",
        "lattice",
        _LATTICE,
        _LATTICE_SRC,
        layout="contact",
        settings=CONTACT_TRAINING,
    ),
    _exp(
        "delay-contact",
        "lattice map dense at contact with delays, deciding on the predicted state",
        "delay",
        "lattice",
        _DELAY,
        _DELAY_SRC,
        compensate=True,
        layout="contact",
        settings=CONTACT_TRAINING,
    ),
)
"""Beyond the paper: the same task and actions, learned with the map resolved at contact."""
EXPERIMENT_SETS = {"paper": PAPER_EXPERIMENTS, "contact": CONTACT_EXPERIMENTS}


@dataclass
class ExperimentResult:
    experiment: Experiment
    curve: list[dict]
    final: dict
    train_seconds: float
    transitions_per_s: float
    policy_file: str


def _run_one(args: tuple[Experiment, int, int, int, int, str]) -> ExperimentResult:
    """Train and score one experiment (in a worker process)."""
    from tribots.core.policyfile import PolicyFile, save_policy
    from tribots.learning.layouts import map_spec
    from tribots.learning.train import train

    exp, seed, eval_every, eval_cases, final_cases, out = args
    preset = get_preset(exp.preset)
    spec = map_spec(preset, exp.map, exp.layout, mirror=exp.mirror)

    from tribots.core.progress import ProgressLine

    # workers train side by side: plain lines (no rewriting one line), one every few seconds
    shown = ProgressLine(tty=False)

    def progress(line: str) -> None:
        shown(f"[{exp.key}] {line}")

    r = train(
        preset,
        spec,
        exp.steps,
        seed,
        mode=exp.mode,
        eval_every=eval_every,
        eval_cases=eval_cases,
        progress=progress,
        compensate=exp.compensate,
        **exp.settings,
    )
    shown.end()
    final = score_policy(r.policy(exp.key), preset, final_cases, DEFAULT_TEST_SEED).to_dict()
    path = Path(out) / f"{exp.key}.policy"
    meta = {
        "name": path.name,
        "steps": exp.steps,
        "seed": seed,
        "mode": exp.mode,
        "sizes": list(spec.sizes),
        "curve": r.curve,
        "experiment": exp.key,
        "layout": exp.layout,
        "settings": exp.settings,
    }
    save_policy(path, PolicyFile(r.qmap, spec.mirror, preset.name, meta, exp.compensate))
    return ExperimentResult(exp, r.curve, final, r.seconds, r.stats["transitions_per_s"], str(path))


def run_paper(
    out: str | Path,
    quick: bool = False,
    seed: int = 1,
    jobs: int | None = None,
    only: list[str] | None = None,
    which: str = "paper",
) -> dict:
    """Run the experiment set ``which`` into folder ``out``; return the summary written there.

    ``quick`` shortens every run (for tests): 200,000 steps, 2,000 test cases.
    """
    if which not in EXPERIMENT_SETS:
        raise ValueError(f"unknown experiment set {which!r}; use {' or '.join(EXPERIMENT_SETS)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    chosen = EXPERIMENT_SETS[which]
    exps = [e for e in chosen if not only or e.key in only]
    if only and len(exps) != len(set(only)):
        known = ", ".join(e.key for e in chosen)
        raise ValueError(f"unknown experiment in {only}; known: {known}")
    if quick:
        exps = [Experiment(**{**asdict(e), "steps": 200_000}) for e in exps]
    eval_cases = 2_000 if quick else 10_000
    final_cases = 2_000 if quick else 50_000
    t0 = time.perf_counter()
    baselines = _score_baselines({e.preset for e in exps}, final_cases)
    tasks = [
        (e, seed, e.steps // (4 if quick else 25), eval_cases, final_cases, str(out)) for e in exps
    ]
    jobs = jobs or min(2, os.cpu_count() or 1)
    if jobs > 1 and len(tasks) > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(_run_one, tasks))
    else:
        results = [_run_one(t) for t in tasks]
    summary = {
        "set": which,
        "quick": quick,
        "seed": seed,
        "test_cases": final_cases,
        "test_seed": DEFAULT_TEST_SEED,
        "seconds": time.perf_counter() - t0,
        "baselines": baselines,
        "experiments": [
            {
                **finite(asdict(r.experiment)),
                "final": finite(r.final),
                "curve": finite(r.curve),
                "train_seconds": r.train_seconds,
                "transitions_per_s": r.transitions_per_s,
                "policy_file": r.policy_file,
            }
            for r in results
        ],
    }
    for r in results:
        _write_curve_csv(out / f"{r.experiment.key}.csv", r.curve)
        _plot(out / f"{r.experiment.key}.png", r, baselines[r.experiment.preset])
    (out / "results.json").write_text(json.dumps(summary, indent=2))
    (out / "results.md").write_text(_results_md(summary))
    return summary


def _score_baselines(presets: set[str], cases: int) -> dict:
    out: dict = {}
    for name in sorted(presets):
        p = get_preset(name)
        out[name] = {
            b: finite(score_policy(make_policy(b), p, cases).to_dict()) for b in ("naive", "catch")
        }
    return out


def _write_curve_csv(path: Path, curve: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["steps", "intercept", "contact", "mean_time"])
        w.writeheader()
        for row in curve:
            w.writerow({k: row.get(k) for k in w.fieldnames})


def _plot(path: Path, r: ExperimentResult, baselines: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [c["steps"] / 1e6 for c in r.curve]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    ax1.plot(steps, [100 * c["intercept"] for c in r.curve], "-o", ms=3, label="learned: intercept")
    ax1.plot(steps, [100 * c["contact"] for c in r.curve], "-s", ms=3, label="learned: contact")
    styles = {"naive": ":", "catch": "--"}
    for b, style in styles.items():
        s = baselines[b]
        ax1.axhline(100 * s["intercept"], color="tab:blue", ls=style, lw=1, label=f"{b}: intercept")
        ax1.axhline(100 * s["contact"], color="tab:orange", ls=style, lw=1, label=f"{b}: contact")
    for k, colour in (("intercept", "tab:blue"), ("contact", "tab:orange")):
        if k in r.experiment.paper:
            ax1.axhline(
                100 * r.experiment.paper[k],
                color=colour,
                ls="-.",
                lw=1.5,
                alpha=0.5,
                label=f"paper: {k}",
            )
    ax1.set_xlabel("training steps (millions)")
    ax1.set_ylabel("successful test cases (%)")
    ax1.set_ylim(0, 100)
    ax1.legend(fontsize=7, loc="lower right")
    ax1.grid(alpha=0.3)
    times = [c["mean_time"] if c["mean_time"] is not None else math.nan for c in r.curve]
    ax2.plot(steps, times, "-o", ms=3, label="learned")
    for b, style in styles.items():
        t = baselines[b]["mean_time"]
        if t is not None:
            ax2.axhline(t, color="k", ls=style, lw=1, label=b)
    if "mean_time" in r.experiment.paper:
        ax2.axhline(
            r.experiment.paper["mean_time"],
            color="tab:red",
            ls="-.",
            lw=1.5,
            alpha=0.5,
            label="paper",
        )
    ax2.set_xlabel("training steps (millions)")
    ax2.set_ylabel("average time until intercept (s)")
    ax2.legend(fontsize=7)
    ax2.grid(alpha=0.3)
    fig.suptitle(f"{r.experiment.title} (preset {r.experiment.preset})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(x: float | None, pct: bool = True) -> str:
    if x is None:
        return "—"
    return f"{100 * x:.1f}%" if pct else f"{x:.2f} s"


def _results_md(summary: dict) -> str:
    lines = [
        "# The paper's experiments, re-run"
        if summary.get("set", "paper") == "paper"
        else "# Beyond the paper: the map resolved at contact",
        "",
        f"Final scores on {summary['test_cases']:,} test cases (seed {summary['test_seed']}) of "
        f"each preset; training seed {summary['seed']}"
        + (" — **quick mode, not the real figures**" if summary["quick"] else "")
        + ".",
        f"Wall time of the whole run: {summary['seconds']:.0f} s.",
        "",
        "| experiment | preset | steps | paper: intercept / contact / time | ours: intercept "
        "/ contact / time | naive | catch | training |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for e in summary["experiments"]:
        p = e["paper"]
        f = e["final"]
        b = summary["baselines"][e["preset"]]
        paper = (
            f"{_fmt(p.get('intercept'))} / {_fmt(p.get('contact'))} / "
            f"{_fmt(p.get('mean_time'), pct=False)}"
        )
        ours = (
            f"**{_fmt(f['intercept'])}** / {_fmt(f['contact'])} / {_fmt(f['mean_time'], pct=False)}"
        )
        base = {
            k: f"{_fmt(v['intercept'])} / {_fmt(v['contact'])} / {_fmt(v['mean_time'], pct=False)}"
            for k, v in b.items()
        }
        lines.append(
            f"| {e['title']} | `{e['preset']}` | {e['steps'] / 1e6:g} M ({e['mode']}) | {paper} "
            f"| {ours} | {base['naive']} | {base['catch']} | {e['train_seconds']:.0f} s at "
            f"{e['transitions_per_s'] / 1e6:.2f} M/s |"
        )
    lines += ["", "Sources of the paper's figures:", ""]
    for e in summary["experiments"]:
        lines.append(f"- {e['title']}: {e['paper_source']}")
    lines += [
        "",
        "Times are mean times to intercept over the intercepted cases. The paper's naive "
        "contact rates (63% without delay, 31% with) are its reference strategy on its own "
        "simulator; ours are scored on the reference model of `SPEC-intercept.md`.",
        "",
        "Learning curves: `<experiment>.csv` and `<experiment>.png` beside this file; the "
        "trained policies are the `.policy` files (score one with "
        "`tribots eval --policy FILE`).",
        "",
    ]
    return "\n".join(lines)
