"""Absolute deadlines: computed from t0 (never accumulated), missed ones skipped."""

import pytest

from tribots.runtime.deadlines import Deadlines

P = 0.04


def test_deadlines_are_absolute():
    d = Deadlines(P, 10.0)
    for k in range(1000):
        assert d.next == 10.0 + k * P  # computed from t0, never accumulated
        assert d.advance(d.next + 0.001) == 0
    assert d.k == 1000


def test_deadlines_skip_missed_ones():
    d = Deadlines(P, 0.0)
    assert d.advance(0.5 * P) == 0 and d.k == 1  # on time
    assert d.advance(3.5 * P) == 2 and d.k == 4  # ran past t_2 and t_3: both skipped
    assert d.next > 3.5 * P
    # ending exactly on a deadline misses it: the next one is strictly ahead
    assert d.advance(d.at(6)) == 2 and d.k == 7
    with pytest.raises(ValueError):
        Deadlines(0.0, 0.0)
