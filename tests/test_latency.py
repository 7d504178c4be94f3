"""The one prediction through the commands in flight (tribots.core.latency)."""

import numpy as np

from sim import get_preset, make_cases
from tribots.core.latency import CommandsInFlight, predict_rows


def test_first_counts_the_commands_acting_after_the_observation():
    f = CommandsInFlight(1, 3, 1)
    assert f.depth == 4
    assert f.first() == 1  # nothing issued: the observation is the initial state itself
    f.issued(np.array([1.0, 0.0]))
    assert f.first() == 0  # from now on the observation is one cycle old
    f.issued(np.array([2.0, 0.0]))
    assert f.first() == 0
    assert f.accelerations[0, :, 0].tolist() == [0.0, 0.0, 1.0, 2.0]


def test_predict_runs_the_rows_through_the_newest_commands():
    preset = get_preset("delay")
    rows = make_cases(preset, 3, 5)
    active = np.ones(3, dtype=bool)
    f = CommandsInFlight(3, 3, 1)
    for k in range(5):
        f.issued(np.full((3, 2), 0.5 * k))
    out = np.empty_like(rows)
    f.predict(rows, active, preset.v_max, out)
    want = np.empty_like(rows)
    predict_rows(rows, active, f.accelerations, 0, preset.v_max, want)
    assert np.array_equal(out, want)
    assert not np.array_equal(out, rows)


def test_no_delays_predict_nothing():
    preset = get_preset("lattice")
    rows = make_cases(preset, 2, 5)
    f = CommandsInFlight(2, 0, 0)
    f.issued(np.ones((2, 2)))
    out = np.empty_like(rows)
    f.predict(rows, np.ones(2, dtype=bool), preset.v_max, out)
    assert f.depth == 0 and np.array_equal(out, rows)
