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
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "must be from" in err and "serving on" not in err
