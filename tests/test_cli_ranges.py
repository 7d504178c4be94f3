"""Every numeric option has a range, checked before any work starts (issue 12, defect 4): a
value just inside is taken, just outside (either side), non-finite or not a number is a usage
error (exit 2) naming the range."""

import argparse
import math

import pytest

from tribots.cli import main
from tribots.cli.common import SEED_MAX, bounded


@pytest.mark.parametrize("kind,lo,hi", [(int, 1, 50_000), (float, 0.001, 1e7), (int, 0, SEED_MAX)])
def test_the_ends_of_a_range_are_taken_and_just_beyond_them_refused(kind, lo, hi) -> None:
    parse = bounded(kind, lo, hi)
    assert parse(str(lo)) == lo and parse(str(hi)) == hi
    step = 1 if kind is int else lo / 10
    for outside in (lo - step, hi + (1 if kind is int else hi / 10)):
        with pytest.raises(argparse.ArgumentTypeError, match="must be from"):
            parse(str(outside))


@pytest.mark.parametrize("text", ["nan", "inf", "-inf", "abc", "", "1e3x"])
def test_non_finite_and_non_numbers_are_refused(text: str) -> None:
    for kind in (int, float):
        with pytest.raises(argparse.ArgumentTypeError):
            bounded(kind, -math.inf if kind is float else -10, 10)(text)


def test_an_integer_option_refuses_a_fraction() -> None:
    with pytest.raises(argparse.ArgumentTypeError, match="integer"):
        bounded(int, 0, 10)("2.5")


@pytest.mark.parametrize(
    "argv",
    [
        ["sim", "serve", "--max-seconds", "nan"],
        ["sim", "serve", "--max-seconds", "0"],
        ["sim", "serve", "--seed", "-1"],
    ],
)
def test_the_command_line_refuses_out_of_range_values_before_starting(argv, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "must be from" in err and "serving on" not in err


@pytest.mark.parametrize(
    "argv,what",
    [
        (["eval", "--policy", "naive", "--cases", "100000000000000"], "--cases"),
        (["eval", "--policy", "naive", "--cases", "0"], "--cases"),
        (["eval", "--policy", "naive", "--cases", "1000001"], "--cases"),
        (["eval", "--policy", "naive", "--seed", "-1"], "--seed"),
        (["scenario", "--cases", "100001"], "--cases"),
        (["run", "--lockstep", "--episodes", "10000000000000"], "--episodes"),
        (["run", "--lockstep", "--episodes", "50001"], "--episodes"),
        (["run", "--seconds", "nan"], "--seconds"),
        (["run", "--reconnect-seconds", "-1"], "--reconnect-seconds"),
        (["run", "--reconnect-seconds", "3601"], "--reconnect-seconds"),
        (["run", "--reconnect-seconds", "nan"], "--reconnect-seconds"),
        (["soak", "--minutes", "-1"], "--minutes"),
        (["soak", "--minutes", "inf"], "--minutes"),
        (["soak", "--gap", "-0.1"], "--gap"),
        (["soak", "--seed", "-1"], "--seed"),
        (["drive", "tcp://127.0.0.1:5999", "--cycles", "0"], "--cycles"),
        (["replay", "x.log", "--tol", "-1"], "--tol"),
        (["conformance", "tcp://127.0.0.1:5999", "--timeout", "0"], "--timeout"),
        (["train", "--out", "x.policy", "--steps", "0"], "--steps"),
        (["train", "--out", "x.policy", "--seed", "-1"], "--seed"),
        (["train", "--out", "x.policy", "--restart", "1.01"], "--restart"),
        (["train", "--out", "x.policy", "--restart", "-0.01"], "--restart"),
        (["train", "--out", "x.policy", "--eval-every", "-1"], "--eval-every"),
        (["experiment", "paper", "--jobs", "0"], "--jobs"),
        (["sweep", "--out", "x", "--workers", "0"], "--workers"),
        (["sweep", "--out", "x", "--cases", "0"], "--cases"),
    ],
)
def test_each_command_refuses_its_out_of_range_numbers_at_once(argv, what, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"argument {what}" in err[0] and err[0].startswith("tribots ")


def test_the_largest_allowed_counts_are_taken_by_the_parser() -> None:
    """The limits themselves: eval's 10^6 cases and run's 50,000 episodes (the protocol's
    largest test set) parse; one more does not (above)."""
    from drivers.protocol import CASE_COUNT_MAX
    from tribots.cli import build_parser
    from tribots.cli.common import EVAL_CASES_MAX

    p = build_parser()
    assert p.parse_args(["eval", "--policy", "naive", "--cases", str(EVAL_CASES_MAX)]).cases == (
        EVAL_CASES_MAX
    )
    assert p.parse_args(["run", "--episodes", str(CASE_COUNT_MAX)]).episodes == CASE_COUNT_MAX
    assert p.parse_args(["run", "--reconnect-seconds", "0"]).reconnect_seconds == 0.0
    assert p.parse_args(["run"]).reconnect_seconds == 30.0


def test_recording_into_a_missing_folder_is_refused_before_any_work(tmp_path, capsys) -> None:
    assert main(["run", "--lockstep", "--record", str(tmp_path / "no" / "such" / "run.log")]) == 2
    assert "no such folder" in capsys.readouterr().err
