"""The ball filter's thresholds at their boundaries (issue 12: mutations of these lines passed
the whole suite): the Mahalanobis gate just inside and just outside, on both sides of the
track, and a track confirmed on exactly the ``ball_confirm_after``-th agreeing detection."""

import math

import pytest
from scipy.stats import chi2

from worldmodel import BallFilter, WorldModelConfig

SIGMA = 0.05
DT = 0.04
GATE = 13.8
"""The gate the world model is designed with (``WorldModelConfig.ball_gate``): d² of 13.8,
the chi-square quantile of 99.9% for 2 degrees of freedom, so a true detection is gated once
in a thousand frames. Written here, not read from the config, so that a changed default
fails."""


def settled_track(cfg: WorldModelConfig) -> BallFilter:
    """A confirmed track of a ball at rest at the origin, predicted to the next frame."""
    bf = BallFilter(cfg)
    for k in range(6):
        bf.predict(k * DT)
        bf.update((0.0, 0.0), SIGMA)
    assert bf.confirmed
    bf.predict(6 * DT)
    return bf


def offset_at(bf: BallFilter, d2: float, axis: int) -> float:
    """The offset along ``axis`` (0: x, 1: y) of a detection at Mahalanobis distance² ``d2``
    from the track, with the filter's own innovation covariance."""
    P = bf.P
    r = SIGMA * SIGMA
    a, b, d = P[0, 0] + r, P[0, 1], P[1, 1] + r
    det = a * d - b * b
    # d2 = (d yx² - 2 b yx yy + a yy²) / det with the other offset zero
    return math.sqrt(d2 * det / (d if axis == 0 else a))


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("factor,outcome", [(0.9, "accepted"), (1.1, "gated")])
def test_the_gate_takes_a_detection_just_inside_and_refuses_one_just_outside(
    axis: int, sign: float, factor: float, outcome: str
) -> None:
    cfg = WorldModelConfig()
    bf = settled_track(cfg)
    assert chi2.ppf(0.999, 2) == pytest.approx(GATE, abs=0.02)
    off = sign * offset_at(bf, factor * GATE, axis)
    z = (off, 0.0) if axis == 0 else (0.0, off)
    hits, gated = bf.hits, bf.gated
    assert bf.update(z, SIGMA) == outcome
    assert bf.last_d2 == pytest.approx(factor * GATE, rel=1e-9)
    if outcome == "accepted":
        assert bf.hits == hits + 1 and bf.gated == gated
    else:
        assert bf.hits == hits and bf.gated == gated + 1
        assert bf.x[axis] == pytest.approx(0.0, abs=1e-9)  # the outlier moved nothing


@pytest.mark.parametrize("confirm_after", [1, 2, 3])
def test_a_track_is_confirmed_on_exactly_the_nth_agreeing_detection(confirm_after: int) -> None:
    bf = BallFilter(WorldModelConfig(ball_confirm_after=confirm_after))
    confirmed_at = None
    for k in range(5):
        bf.predict(k * DT)
        bf.update((1.0, 0.5), SIGMA)
        if bf.confirmed and confirmed_at is None:
            confirmed_at = k + 1
    assert confirmed_at == confirm_after
