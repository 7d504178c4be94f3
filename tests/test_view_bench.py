"""``tribots bench loop --view``: the loop publishes to the view in alternate blocks of cycles
and the compute p99 of the cycles that did is set beside that of those that did not, in the
same run (the issue's target: within 10%)."""

import json
import subprocess
import sys
from types import SimpleNamespace

import pytest

from tribots.benchmarks.loop import TARGETS, VIEW_BLOCK, Alternating, view_split
from tribots.cli import main
from tribots.runtime.cycle_stats import CycleStats


def fake_loop():
    return SimpleNamespace(stats=CycleStats())


def run_cycles(alt, loop, n, compute=lambda i: 0.001):
    """``n`` timed cycles: the observer, then the cycle's timing, as ``ControlLoop`` does."""
    for _ in range(n):
        i = len(loop.stats.compute)
        alt(None, None, None, loop)
        loop.stats.add_cycle((0.0, compute(i), 0.0, 0.0), compute(i))


def test_publishes_in_every_other_block_starting_without():
    published = []
    loop = fake_loop()
    alt = Alternating(lambda f, w, c, lp: published.append(len(lp.stats.compute)))
    run_cycles(alt, loop, 4 * VIEW_BLOCK + 1)
    b = VIEW_BLOCK
    assert published == [*range(b, 2 * b), *range(3 * b, 4 * b)]
    assert (alt.on[b - 1], alt.on[b], alt.on[2 * b - 1], alt.on[2 * b]) == (
        False,
        True,
        True,
        False,
    )
    assert len(alt.publish_s) == len(published)


def test_a_block_is_two_seconds_of_cycles():
    """Blocks long enough that a whole p99 is in each, short enough that load changes hit
    both: 50 cycles of 40 ms."""
    loop = fake_loop()
    alt = Alternating(lambda *a: None)
    run_cycles(alt, loop, 101)
    assert [alt.on[i] for i in (49, 50, 99, 100)] == [False, True, True, False]


def test_an_untimed_cycle_takes_the_next_timed_ones_index():
    loop = fake_loop()
    alt = Alternating(lambda *a: None, block=2)
    alt(None, None, None, loop)  # untimed: no add_cycle after it
    run_cycles(alt, loop, 4)
    assert alt.on == {0: False, 1: False, 2: True, 3: True}


def test_split_gives_each_cycle_to_its_side():
    loop = fake_loop()
    alt = Alternating(lambda *a: None, block=3)
    run_cycles(alt, loop, 9)
    on, off = alt.split([float(i) for i in range(9)])
    assert on == [3.0, 4.0, 5.0] and off == [0.0, 1.0, 2.0, 6.0, 7.0, 8.0]


def split_with(ratio):
    """A run whose publishing cycles take ``ratio`` times the others' compute."""
    loop = fake_loop()
    alt = Alternating(lambda *a: None, block=100)
    run_cycles(alt, loop, 400, lambda i: 0.001 * (ratio if (i // 100) % 2 else 1.0))
    return view_split(alt, loop.stats)


@pytest.mark.parametrize(
    ("ratio", "met"),
    [(1.0, True), (1.10 * (1 - 1e-6), True), (1.10 * (1 + 1e-3), False), (0.8, True), (2, False)],
)
def test_the_target_is_a_p99_within_ten_percent(ratio, met):
    f = split_with(ratio)
    assert f["view_ratio"] == pytest.approx(ratio, rel=1e-9)
    assert f["view_compute_ms_p99"] == pytest.approx(ratio, rel=1e-9)
    assert f["no_view_compute_ms_p99"] == pytest.approx(1.0, rel=1e-9)
    assert f["view_cycles"] == f["no_view_cycles"] == 200
    assert f["view_target_met"] is met
    assert TARGETS["view_ratio_max"] == pytest.approx(1.10)


def test_no_cycles_without_the_view_is_not_a_pass():
    loop = fake_loop()
    alt = Alternating(lambda *a: None, block=1)
    run_cycles(alt, loop, 1)  # cycle 0 is without; nothing with
    f = view_split(alt, loop.stats)
    assert f["view_cycles"] == 0 and f["view_target_met"] is False


def test_view_and_seconds_go_with_the_loop_only(capsys):
    for extra in (["--view"], ["--seconds", "5"]):
        assert main(["bench", "sim", *extra]) == 2
        err = capsys.readouterr().err
        assert "go with tribots bench loop" in err and "Traceback" not in err
    for bad in ("0.99", "nan", "3601"):
        assert main(["bench", "loop", "--seconds", bad]) == 2
        assert "--seconds: must be from 1 to 3600" in capsys.readouterr().err


def test_bench_loop_view_serves_a_viewer_and_splits_the_same_run():
    out = subprocess.run(
        [sys.executable, "-m", "tribots.cli", "bench", "loop", "--view", "--seconds", "5",
         "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["view_cycles"] > 0 and d["no_view_cycles"] > 0
    assert d["view_cycles"] + d["no_view_cycles"] == d["cycles"]
    assert d["view_sent_to_viewer"] > 0 and d["viewer_messages"] > 0
    assert d["viewer_kbytes"] > 0
    assert d["view_ratio"] == pytest.approx(d["view_compute_ms_p99"] / d["no_view_compute_ms_p99"])
    assert d["view_target_met"] == (d["view_ratio"] <= TARGETS["view_ratio_max"])
