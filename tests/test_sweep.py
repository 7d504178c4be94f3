"""``tribots sweep``: the grid it expands, records that resume, figures over seeds, usage errors.

Runs are tiny (20,000 steps, 200 cases, two seeds): what is checked is the bookkeeping and
the statistics, not what the policies learn.
"""

import csv
import hashlib
import json
import math
import os
from pathlib import Path

import pytest

from tribots.cli import main
from tribots.core.report import pct
from tribots.learning.sweep import (
    SweepError,
    expand,
    parse_experiments,
    parse_seeds,
    parse_sets,
    run_sweep,
)
from tribots.learning.sweep.stats import describe, t_quantile
from tribots.learning.sweep.store import record_path

STEPS = "steps=20000"
CASES = 200


def tiny_runs(seeds: str = "1-2", *sets: str):
    return expand(
        parse_experiments("lattice"), parse_seeds(seeds), parse_sets([STEPS, *sets]), CASES
    )


def figures(record: dict) -> tuple:
    """What a run's outcome is, without its timings."""
    s = record["score"]
    return (s["intercepts"], s["bumps"], s["timeouts"], s["mean_time"], record["intercept"])


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> tuple[Path, dict]:
    """A finished two-seed sweep, run in this process, and its summary."""
    out = tmp_path_factory.mktemp("sweep")
    return out, run_sweep(tiny_runs(), out, varied=["steps"], workers=1)


# -- the grid ---------------------------------------------------------------------------------


def test_the_grid_is_experiments_by_values_by_seeds():
    sets = parse_sets([STEPS, "mirror=true,false", "epsilon=0.1,0.2,0.3"])
    runs = expand(parse_experiments("lattice,grid"), [1, 2], sets, CASES)
    assert len(runs) == 2 * 2 * 3 * 2
    combos = {(r.experiment, r.param_dict["mirror"], r.param_dict["epsilon"], r.seed) for r in runs}
    assert len(combos) == len(runs)
    assert {r.param_dict["steps"] for r in runs} == {20_000}
    # a group is (experiment x parameters): the seeds share it, nothing else does
    groups = {r.group for r in runs}
    assert len(groups) == 2 * 2 * 3
    for g in groups:
        assert sorted(r.seed for r in runs if r.group == g) == [1, 2]
    # the experiment's own settings stay where not set
    grid = [r for r in runs if r.experiment == "grid"]
    assert {r.param_dict["preset"] for r in grid} == {"grid"}
    assert {tuple(r.param_dict["sizes"]) for r in grid} == {(15, 15, 10, 10, 10)}


def test_a_run_is_identified_by_every_parameter_and_the_test_set():
    base = tiny_runs("1")[0]
    assert tiny_runs("1")[0].group == base.group
    assert tiny_runs("2")[0].group == base.group  # the seed is not part of the group
    assert tiny_runs("1", "epsilon=0.21")[0].group != base.group
    assert tiny_runs("1", "sizes=17x11x12x12x7")[0].group != base.group
    other_cases = expand(parse_experiments("lattice"), [1], parse_sets([STEPS]), CASES + 1)
    assert other_cases[0].group != base.group
    # setting a parameter to the value it has anyway is the same run
    assert tiny_runs("1", "mirror=true")[0].group == base.group


@pytest.mark.parametrize(
    ("text", "seeds"),
    [("1-5", [1, 2, 3, 4, 5]), ("1,3,7", [1, 3, 7]), ("1-3,9", [1, 2, 3, 9]), ("4-4", [4])],
)
def test_seed_ranges(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["5-1", "", ",", "a-3", "1-x", "-2"])
def test_bad_seed_ranges_are_errors(text):
    with pytest.raises(SweepError):
        parse_seeds(text)


@pytest.mark.parametrize(
    ("item", "fragment"),
    [
        ("knots=3", "known: alpha0"),
        ("steps", "NAME=VALUE"),
        ("steps=", "empty value"),
        ("steps=1000,", "empty value"),
        ("steps=0", "positive"),
        ("mirror=maybe", "boolean"),
        ("map=tree", "grid, lattice"),
        ("sizes=3x3", "five sizes"),
        ("sizes=1x5x5x5x5", "five sizes"),
    ],
)
def test_bad_settings_are_errors(item, fragment):
    with pytest.raises(SweepError, match=fragment):
        parse_sets([item])


def test_a_parameter_set_twice_is_an_error():
    with pytest.raises(SweepError, match="twice"):
        parse_sets(["steps=1000", "steps=2000"])


def test_unknown_experiment_is_an_error():
    with pytest.raises(SweepError, match="known: grid"):
        parse_experiments("lattice,latice")


# -- the statistics ---------------------------------------------------------------------------


def test_t_quantiles_match_the_table():
    # two-sided 95% critical values of Student's t, as printed in statistics tables
    for df, t in ((1, 12.706), (2, 4.303), (4, 2.776), (9, 2.262), (30, 2.042)):
        assert t_quantile(0.975, df) == pytest.approx(t, abs=6e-4)


def test_figures_across_seeds_by_hand():
    s = describe([0.6, 0.7, 0.8, 0.65, 0.75])
    # mean 0.7; deviations -0.1, 0, 0.1, -0.05, 0.05: sum of squares 0.025 over n-1 = 4
    sd = math.sqrt(0.025 / 4)
    half = 2.776445 * sd / math.sqrt(5)
    assert s["n"] == 5
    assert s["mean"] == pytest.approx(0.7)
    assert s["std"] == pytest.approx(sd)
    assert (s["min"], s["max"]) == (0.6, 0.8)
    assert s["ci95"] == pytest.approx([0.7 - half, 0.7 + half], abs=1e-6)


def test_one_seed_has_no_spread_and_none_has_no_figure():
    assert describe([0.64]) == {
        "n": 1,
        "mean": 0.64,
        "std": None,
        "min": 0.64,
        "max": 0.64,
        "ci95": None,
    }
    # a mean time over no intercepts is missing, and left out rather than counted as zero
    assert describe([None, math.nan])["mean"] is None
    assert describe([2.0, None, 4.0])["mean"] == 3.0


# -- running and resuming ---------------------------------------------------------------------


def test_a_sweep_writes_a_record_and_policy_per_run_and_figures_per_group(swept):
    out, summary = swept
    assert (summary["runs"], summary["ran"], summary["skipped"]) == (2, 2, 0)
    rows = list(csv.DictReader(open(out / "runs.csv")))
    assert [int(r["seed"]) for r in rows] == [1, 2]
    assert {r["steps"] for r in rows} == {"20000"}
    for r in rows:
        assert (out / r["policy_file"]).is_file()
    (group,) = summary["groups"]
    assert group["seeds"] == [1, 2]
    assert group["set"] == {"steps": 20_000}
    rates = [float(r["contact"]) for r in rows]
    f = group["figures"]["contact"]
    assert f["mean"] == pytest.approx(sum(rates) / 2)
    assert (f["min"], f["max"]) == (min(rates), max(rates))
    assert f["std"] == pytest.approx(abs(rates[0] - rates[1]) / math.sqrt(2))
    assert json.loads((out / "summary.json").read_text())["groups"][0]["group"] == group["group"]
    assert not list(out.rglob("*.tmp"))


def test_the_markdown_summary_gives_each_group_its_mean_over_the_seeds(swept):
    out, summary = swept
    (group,) = summary["groups"]
    lines = (out / "summary.md").read_text().splitlines()
    (row,) = [ln for ln in lines if f"(`{group['experiment']}`)" in ln]
    cells = [c.strip() for c in row.strip("|").split("|")]
    f = group["figures"]["intercept"]
    assert cells[1] == "steps=20000" and cells[2] == "2"
    assert cells[3].startswith(f"**{pct(f['mean'])}** ± {pct(f['std'])}")
    assert cells[6] == "36.0% / 70.0% / —"  # the paper's lattice figures beside ours


def test_a_second_call_runs_nothing(swept):
    out, first = swept
    again = run_sweep(tiny_runs(), out, varied=["steps"], workers=1)
    assert (again["ran"], again["skipped"]) == (0, 2)
    assert again["groups"][0]["figures"] == first["groups"][0]["figures"]


def test_a_deleted_record_is_run_again_and_only_it(swept):
    out, first = swept
    runs = tiny_runs()
    keep, lost = record_path(out, runs[0]), record_path(out, runs[1])
    kept_before = (keep.read_bytes(), os.stat(keep).st_mtime_ns)
    lost_before = json.loads(lost.read_text())
    lost.unlink()
    again = run_sweep(runs, out, varied=["steps"], workers=1)
    assert (again["ran"], again["skipped"]) == (1, 1)
    assert (keep.read_bytes(), os.stat(keep).st_mtime_ns) == kept_before
    assert figures(json.loads(lost.read_text())) == figures(lost_before)  # the same seed, again


def test_changed_parameters_make_new_runs_beside_the_old(swept):
    out, _ = swept
    old = [record_path(out, r) for r in tiny_runs()]
    new = run_sweep(tiny_runs("1", "epsilon=0.25"), out, varied=["epsilon"], workers=1)
    assert (new["ran"], new["skipped"]) == (1, 0)
    assert all(p.is_file() for p in old)
    assert new["groups"][0]["params"]["epsilon"] == 0.25


@pytest.mark.parametrize("workers", [1, 2])
def test_an_interrupted_sweep_run_again_finishes_only_the_rest(tmp_path, workers):
    runs = tiny_runs("1-3")

    def interrupt(line: str) -> None:
        if "1/3 done" in line:  # the first run is kept: Ctrl-C now
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(runs, tmp_path, varied=["steps"], workers=workers, progress=interrupt)
    assert len(list(tmp_path.rglob("seed-*.json"))) == 1
    assert not list(tmp_path.rglob("*.tmp"))
    again = run_sweep(runs, tmp_path, varied=["steps"], workers=workers)
    assert (again["ran"], again["skipped"]) == (2, 1)
    assert again["groups"][0]["seeds"] == [1, 2, 3]


def test_a_worker_pool_gives_the_figures_of_one_process(swept, tmp_path):
    out, _ = swept
    pooled = run_sweep(tiny_runs(), tmp_path, varied=["steps"], workers=2)
    assert pooled["ran"] == 2
    for run in tiny_runs():
        here = json.loads(record_path(out, run).read_text())
        there = json.loads(record_path(tmp_path, run).read_text())
        assert figures(there) == figures(here)
        assert there["pid"] != os.getpid()  # it did run in a worker
        assert digest(out / there["policy_file"]) == digest(tmp_path / there["policy_file"])


# -- the command ------------------------------------------------------------------------------


def sweep_cli(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(["sweep", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def assert_usage_error(rc: int, out: str, err: str, fragment: str) -> None:
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tribots sweep: error:"), err
    assert fragment in lines[0]


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--set", "foo=1"], "unknown parameter 'foo'; known: alpha0, alpha1, compensate"),
        (["--seeds", "5-1"], "empty"),
        (["--seeds", ""], "no seed"),
        (["--experiments", "nope"], "unknown experiment"),
        (["--cases", "0"], "--cases"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_bad_grids_are_usage_errors(capsys, tmp_path, argv, fragment):
    assert_usage_error(*sweep_cli(capsys, "--out", str(tmp_path), *argv), fragment)
    assert not (tmp_path / "runs").exists()


def test_ray_without_ray_installed_says_what_to_install(capsys, tmp_path, monkeypatch):
    import tribots.learning.sweep.ray_backend as ray_backend

    monkeypatch.setattr(ray_backend, "ray_available", lambda: False)
    rc, out, err = sweep_cli(capsys, "--out", str(tmp_path), "--ray", "local")
    assert_usage_error(rc, out, err, "install tribots[cluster]")


def test_the_command_prints_the_table_or_the_json(capsys, swept):
    out, first = swept
    argv = ["--experiments", "lattice", "--seeds", "1-2", "--set", STEPS, "--cases", str(CASES)]
    rc, text, err = sweep_cli(capsys, *argv, "--out", str(out), "--workers", "1")
    assert rc == 0, err
    assert "2 runs (0 ran, 2 already done and skipped)" in text
    assert "lattice  steps=20000" in text and "2 seeds (1,2)" in text
    assert "2 already done (skipped), 0 to run" in err  # the progress line says so
    rc, text, _ = sweep_cli(capsys, *argv, "--out", str(out), "--json", "--quiet")
    assert rc == 0
    data = json.loads(text)
    for f in ("intercept", "contact", "mean_time"):  # a record was re-run: the same outcome
        assert data["groups"][0]["figures"][f] == first["groups"][0]["figures"][f]
    assert "t-interval" in data["interval"]
    rc, text, _ = sweep_cli(capsys, *argv[:3], "1", *argv[4:], "--out", str(out), "--quiet")
    assert rc == 0
    assert "one seed: no spread" in text


def test_the_contact_layout_can_be_swept_with_its_own_knots_and_training() -> None:
    """The contact map's experiment, and the layout set on the paper's lattice experiment,
    resolve to the contact layout's knots and sizes; its training settings come along."""
    from sim.presets import get_preset
    from tribots.learning.layouts import CONTACT_TRAINING, contact_map
    from tribots.learning.sweep.grid import run_map

    want = contact_map(get_preset("lattice"), "lattice")
    (own,) = expand(parse_experiments("lattice-contact"), [1], parse_sets([STEPS]), CASES)
    (set_,) = expand(
        parse_experiments("lattice"), [1], parse_sets([STEPS, "layout=contact"]), CASES
    )
    for run in (own, set_):
        spec = run_map(run.param_dict)
        assert spec.knots == want.knots and spec.knots is not None
        assert run.param_dict["sizes"] == list(want.sizes)
    assert own.param_dict["restart"] == CONTACT_TRAINING["restart"]
    assert set_.param_dict["restart"] == 0.0  # only the experiment brings its settings
    (paper,) = tiny_runs("1")
    assert run_map(paper.param_dict).knots is None and paper.group != set_.group


def test_sizes_of_a_laid_out_map_are_its_own() -> None:
    with pytest.raises(SweepError, match="own sizes"):
        expand(
            parse_experiments("lattice"),
            [1],
            parse_sets([STEPS, "layout=contact", "sizes=9x9x9x9x5"]),
            CASES,
        )


# -- planned scores (--lookahead) -------------------------------------------------------------


def eval_json(capsys, *argv: str) -> dict:
    rc = main(["eval", "--json", *argv])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return json.loads(out)


def test_lookahead_on_a_finished_sweep_scores_its_policies_as_eval_does_without_training(
    capsys, swept, tmp_path
):
    import shutil

    out = tmp_path / "sweep"
    shutil.copytree(swept[0], out)
    runs = tiny_runs()
    policies = {
        r.seed: digest(out / json.loads(record_path(out, r).read_text())["policy_file"])
        for r in runs
    }
    planned = run_sweep(runs, out, varied=["steps"], workers=1, lookahead=[1])
    assert (planned["ran"], planned["skipped"]) == (0, 2)  # nothing trained again
    assert planned["lookahead"] == [1]
    rates = []
    for run in runs:
        record = json.loads(record_path(out, run).read_text())
        assert digest(out / record["policy_file"]) == policies[run.seed]
        # the same figures as `tribots eval --policy FILE --lookahead 1` on the run's test set
        ev = eval_json(
            capsys,
            "--policy",
            str(out / record["policy_file"]),
            "--lookahead",
            "1",
            "--cases",
            str(CASES),
            "--seed",
            str(run.test_seed),
        )
        assert record["intercept_k1"] == ev["intercept"]
        assert record["contact_k1"] == ev["contact"]
        assert record["mean_time_k1"] == pytest.approx(ev["mean_time"])
        assert record["lookahead"]["1"]["intercepts"] == ev["intercepts"]
        # and planning does change the outcome: this is not the greedy score copied
        outcome = ("intercepts", "bumps", "timeouts")
        assert [record["lookahead"]["1"][k] for k in outcome] != [
            record["score"][k] for k in outcome
        ], (record["lookahead"]["1"], record["score"])
        rates.append(record["intercept_k1"])
    f = planned["groups"][0]["figures"]["intercept_k1"]
    assert f["mean"] == pytest.approx(sum(rates) / 2)
    assert (f["min"], f["max"]) == (min(rates), max(rates))
    rows = list(csv.DictReader(open(out / "runs.csv")))
    assert [float(r["intercept_k1"]) for r in rows] == pytest.approx(rates)
    (row,) = [ln for ln in (out / "summary.md").read_text().splitlines() if "(`lattice`)" in ln]
    cells = [c.strip() for c in row.strip().strip("|").split("|")]
    assert len(cells) == 8  # the depth's column beside the greedy ones
    assert cells[7].startswith(f"**{pct(f['mean'])}** ± {pct(f['std'])}")
    # run again: a record that has the depth is not scored again
    stamps = [os.stat(record_path(out, r)).st_mtime_ns for r in runs]
    lines: list[str] = []
    again = run_sweep(runs, out, varied=["steps"], workers=1, lookahead=[1], progress=lines.append)
    assert [os.stat(record_path(out, r)).st_mtime_ns for r in runs] == stamps
    assert not any("planning ahead" in ln for ln in lines)
    assert again["groups"][0]["figures"]["intercept_k1"] == f


@pytest.mark.parametrize("text", ["1", "4", "3,4", "4,1"])
def test_lookahead_depths_from_one_to_the_planners_limit(text):
    from tribots.learning.sweep import parse_depths

    assert parse_depths(text) == [int(k) for k in text.split(",")]


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("0", "not in 1..4"),
        ("5", "not in 1..4"),
        ("-1", "not in 1..4"),
        ("x", "not a depth"),
        ("", "not a depth"),
        ("3,3", "twice"),
        ("3,", "not a depth"),
    ],
)
def test_bad_lookahead_depths_are_usage_errors(capsys, tmp_path, text, fragment):
    assert_usage_error(*sweep_cli(capsys, "--out", str(tmp_path), "--lookahead", text), fragment)
    assert not (tmp_path / "runs").exists()
