"""The ``tribots`` command line, in process (``main([...])``) and as the installed script.

Exit codes: 0 on success, 2 with one line on stderr (no traceback) for anything the user can
fix. JSON output is checked for the keys and the relations between figures, not for values
copied from a run.
"""

import contextlib
import io
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import sim
from sim.policies import _REGISTRY
from tribots.cli import COMMANDS, main

SUBCOMMANDS = ("run", "eval", "train", "experiment", "bench", "presets")
TRIBOTS = Path(sys.executable).with_name("tribots")


def call(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def call_json(capsys, *argv: str) -> dict:
    rc, out, err = call(capsys, *argv, "--json")
    assert rc == 0, err
    return json.loads(out)


def assert_usage_error(rc: int, out: str, err: str, *fragments: str) -> None:
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("tribots ")
    assert "error" in lines[0]
    for f in fragments:
        assert f in lines[0], lines[0]


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, dict]:
    """A policy file from ``tribots train`` on the grid preset, and the command's JSON."""
    path = tmp_path_factory.mktemp("train") / "grid.policy"
    argv = ["train", "--preset", "grid", "--steps", "20000", "--out", str(path)]
    argv += ["--eval-every", "10000", "--eval-cases", "200", "--json", "--quiet"]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    assert rc == 0, err.getvalue()
    assert err.getvalue() == ""  # --quiet: no progress lines
    return path, json.loads(out.getvalue())


# ---------------------------------------------------------------- help


def test_every_subcommand_is_registered():
    assert set(SUBCOMMANDS) <= set(COMMANDS)


@pytest.mark.parametrize("command", [*SUBCOMMANDS, None])
def test_help(capsys, command):
    argv = ["--help"] if command is None else [command, "--help"]
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: tribots")
    if command is not None:
        assert "--json" in out
    else:
        for c in SUBCOMMANDS:
            assert c in out


def test_missing_subcommand_is_a_usage_error(capsys):
    rc, out, err = call(capsys)
    assert rc == 2 and out == ""
    assert err.strip().splitlines() == [
        "tribots: error: the following arguments are required: COMMAND"
    ]


def test_an_argument_argparse_cannot_parse_is_one_line(capsys):
    rc, out, err = call(capsys, "eval", "--policy", "naive", "--cases", "abc")
    assert_usage_error(rc, out, err, "--cases", "'abc'")
    rc, out, err = call(capsys, "eval")
    assert_usage_error(rc, out, err, "--policy")


# ---------------------------------------------------------------- eval


def test_eval_naive_json(capsys):
    d = call_json(capsys, "eval", "--policy", "naive", "--preset", "grid", "--cases", "500")
    for key in (
        "intercept",
        "contact",
        "mean_time",
        "cases",
        "preset",
        "policy",
        "seconds",
        "intercept_ci95",
        "contact_ci95",
        "mean_time_ci95",
    ):
        assert key in d, key
    assert d["cases"] == 500
    assert d["preset"] == "grid"
    assert d["policy"] == "naive"
    assert d["seconds"] >= 0
    # an intercept is a contact; rates are counts over the 500 cases
    assert 0.0 <= d["intercept"] <= d["contact"] <= 1.0
    assert d["intercept"] * 500 == pytest.approx(round(d["intercept"] * 500))
    for rate in ("intercept", "contact"):
        lo, hi = d[f"{rate}_ci95"]
        assert 0.0 <= lo <= d[rate] <= hi <= 1.0
    if d["mean_time"] is None:
        assert d["intercept"] == 0.0
    else:
        lo, hi = d["mean_time_ci95"]
        assert 0.0 < d["mean_time"] <= 3.0  # an episode lasts 3 s
        assert lo <= d["mean_time"] <= hi


def test_eval_text(capsys):
    rc, out, err = call(capsys, "eval", "--policy", "naive", "--preset", "grid", "--cases", "50")
    assert rc == 0
    assert "intercept" in out and "contact" in out and "50 cases" in out
    assert not out.lstrip().startswith("{")


def test_eval_is_seeded(capsys):
    argv = ("eval", "--policy", "naive", "--preset", "lattice", "--cases", "200", "--seed", "3")
    a = call_json(capsys, *argv)
    b = call_json(capsys, *argv)
    assert (a["intercept"], a["contact"]) == (b["intercept"], b["contact"])
    assert a["seed"] == 3


def test_eval_unknown_policy(capsys):
    rc, out, err = call(capsys, "eval", "--policy", "nosuch", "--preset", "grid")
    assert_usage_error(rc, out, err, "nosuch", "naive")


def test_eval_unknown_preset(capsys):
    rc, out, err = call(capsys, "eval", "--policy", "naive", "--preset", "nosuch")
    assert_usage_error(rc, out, err, "nosuch", "grid")


@pytest.mark.parametrize("cases", ["0", "-5"])
def test_eval_needs_positive_cases(capsys, cases):
    rc, out, err = call(capsys, "eval", "--policy", "naive", "--preset", "grid", "--cases", cases)
    assert_usage_error(rc, out, err, "--cases")


# ---------------------------------------------------------------- train and policy files


def test_train_writes_a_policy_that_eval_scores(capsys, trained):
    path, d = trained
    assert path.is_file()
    assert d["out"] == str(path)
    assert d["preset"] == "grid" and d["map"] == "grid" and d["steps"] == 20000
    assert [c["steps"] for c in d["curve"]] == [10000, 20000]
    assert d["eval_cases"] == 200
    assert d["intercept"] == d["curve"][-1]["intercept"]
    e = call_json(capsys, "eval", "--policy", str(path), "--cases", "300")
    assert e["cases"] == 300
    assert e["preset"] == "grid"  # the file's preset is the default
    assert e["policy"] == path.name
    assert 0.0 <= e["intercept"] <= e["contact"] <= 1.0


def test_eval_on_another_preset_says_so(capsys, trained):
    path, _ = trained
    rc, out, err = call(
        capsys, "eval", "--policy", str(path), "--preset", "lattice", "--cases", "20"
    )
    assert rc == 0
    assert "trained on preset grid" in err


def test_train_is_reproducible(capsys, tmp_path):
    # same seed, same file name: the same bytes (nothing of the time goes into the file)
    files = []
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        out = tmp_path / sub / "p.policy"
        rc, _, err = call(
            capsys,
            "train",
            "--preset",
            "grid",
            "--steps",
            "5000",
            "--seed",
            "7",
            "--out",
            str(out),
            "--eval-every",
            "2500",
            "--eval-cases",
            "50",
            "--quiet",
        )
        assert rc == 0, err
        files.append(out.read_bytes())
    assert files[0] == files[1]


def test_train_progress_goes_to_stderr(capsys, tmp_path):
    rc, out, err = call(
        capsys,
        "train",
        "--preset",
        "grid",
        "--steps",
        "2000",
        "--out",
        str(tmp_path / "p"),
        "--eval-every",
        "1000",
        "--eval-cases",
        "20",
    )
    assert rc == 0
    assert "steps" in err
    assert "wrote" in out


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--steps", "0"], "--steps"),
        (["--preset", "nosuch"], "nosuch"),
        (["--eval-cases", "0"], "--eval-cases"),
        (["--eval-every", "-1"], "--eval-every"),
    ],
)
def test_train_usage_errors(capsys, tmp_path, args, fragment):
    rc, out, err = call(capsys, "train", "--steps", "100", "--out", str(tmp_path / "p"), *args)
    assert_usage_error(rc, out, err, fragment)
    assert not (tmp_path / "p").exists()


def test_train_into_a_missing_folder(capsys, tmp_path):
    rc, out, err = call(
        capsys, "train", "--steps", "100", "--out", str(tmp_path / "no" / "p.policy")
    )
    assert_usage_error(rc, out, err, "does not exist")


def test_eval_on_a_corrupt_policy_file(capsys, trained, tmp_path):
    path, _ = trained
    data = bytearray(path.read_bytes())
    data[-10] ^= 0xFF
    bad = tmp_path / "bad.policy"
    bad.write_bytes(bytes(data))
    rc, out, err = call(capsys, "eval", "--policy", str(bad), "--cases", "10")
    assert_usage_error(rc, out, err, str(bad), "checksum")

    short = tmp_path / "short.policy"
    short.write_bytes(path.read_bytes()[:40])
    rc, out, err = call(capsys, "eval", "--policy", str(short), "--cases", "10")
    assert_usage_error(rc, out, err, "truncated")

    text = tmp_path / "notes.txt"
    text.write_text("just some notes\n")
    rc, out, err = call(capsys, "run", "--policy", str(text), "--episodes", "1")
    assert_usage_error(rc, out, err, "not a Tribots policy file")


# ---------------------------------------------------------------- presets, run


def test_presets_json(capsys):
    d = call_json(capsys, "presets")
    by_name = {p["name"]: p for p in d["presets"]}
    assert {"grid", "lattice", "delay"} <= set(by_name)
    # the spec's table
    g, la, de = by_name["grid"], by_name["lattice"], by_name["delay"]
    assert (g["r_max"], g["vb_max"], g["v_max"]) == (1.5, 0.5, 1.0)
    assert g["half_angle"] == pytest.approx(math.radians(30))
    assert (la["r_max"], la["vb_max"], la["v_max"]) == (5.0, 3.5, 2.5)
    assert la["half_angle"] == pytest.approx(math.radians(45))
    assert (de["command_delay_cycles"], de["observation_delay_cycles"]) == (3, 1)
    assert g["command_delay_cycles"] == la["command_delay_cycles"] == 0


def test_presets_text(capsys):
    rc, out, _ = call(capsys, "presets")
    assert rc == 0
    assert "120 ms" in out and "40 ms" in out  # the delay preset's 3 and 1 cycles of 40 ms


# `tribots run` itself (the full stack over the link) is tested in tests/test_run.py


def test_run_needs_episodes(capsys):
    rc, out, err = call(capsys, "run", "--episodes", "0")
    assert_usage_error(rc, out, err, "--episodes")


# ---------------------------------------------------------------- experiment


def test_experiment_paper_quick(capsys, tmp_path, monkeypatch):
    if "catch" not in sim.policy_names():
        # the experiment scores both baselines; stand in for catch until it exists
        from sim.baselines import NaivePolicy

        monkeypatch.setitem(_REGISTRY, "catch", NaivePolicy)
    t0 = time.process_time()  # this process's compute: what other jobs on the machine
    rc, out, err = call(  # take does not count (--jobs 1 runs here)
        capsys,
        "experiment",
        "paper",
        "--quick",
        "--only",
        "grid",
        "--out",
        str(tmp_path),
        "--jobs",
        "1",
        "--json",
    )
    seconds = time.process_time() - t0
    assert rc == 0, err
    summary = json.loads(out)
    assert [e["key"] for e in summary["experiments"]] == ["grid"]
    assert summary["experiments"][0]["steps"] == 200_000
    md = (tmp_path / "results.md").read_text()
    assert "grid" in md and "quick mode" in md
    rows = (tmp_path / "grid.csv").read_text().splitlines()
    assert rows[0] == "steps,intercept,contact,mean_time"
    # quick mode scores every quarter of the run
    assert [int(r.split(",")[0]) for r in rows[1:]] == [50_000, 100_000, 150_000, 200_000]
    assert (tmp_path / "grid.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "grid.policy").is_file()
    assert seconds < 60


def test_experiment_unknown_key(capsys, tmp_path):
    rc, out, err = call(
        capsys, "experiment", "paper", "--quick", "--only", "nosuch", "--out", str(tmp_path)
    )
    assert_usage_error(rc, out, err, "nosuch")


# ---------------------------------------------------------------- the installed script


def script(*argv: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.run(
        [str(TRIBOTS), *argv], capture_output=True, text=True, timeout=120, env=env
    )


@pytest.mark.skipif(not TRIBOTS.exists(), reason="the tribots script is not installed here")
def test_console_script_eval():
    r = script("eval", "--policy", "naive", "--preset", "grid", "--cases", "200", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["cases"] == 200 and d["policy"] == "naive"


@pytest.mark.skipif(not TRIBOTS.exists(), reason="the tribots script is not installed here")
def test_console_script_usage_error():
    r = script("eval", "--policy", "nosuch")
    assert r.returncode == 2
    assert r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr
