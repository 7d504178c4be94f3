"""Baselines: ``naive`` against the spec's definition by hand; ``catch`` on what users rely on.

Expected values come from the spec (SPEC-intercept.md) by hand: ``naive`` commands
``(v_des - v) / 0.01 s`` clipped to 4 m/s^2, with ``v_des`` = ``v_max`` towards the ball's centre;
an intercept is a front-face touch (ball centre at x >= 0.15 m, |y| <= 0.2 m in the robot frame,
within 0.11 m of the face) with ``|v_ball - v_robot| <= 0.6 m/s``; the ball decelerates at
0.5 m/s^2. ``catch`` has no closed form, so it is held to properties: bounded finite commands, the
situations a hand computation settles, and intercept rates on small samples far from its
figures on the standard test set (about 100% on grid, 96% on lattice, 93% on delay).
"""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import Episode, make_cases, make_policy, policy_names, score_policy
from sim.baselines import CatchPolicy, NaivePolicy
from sim.presets import PRESETS
from sim.scoring import run_policy
from tribots.core.state import (
    BSPEED,
    BUX,
    BUY,
    BX,
    BY,
    HEADING,
    INTERCEPT,
    RVX,
    RVY,
    RX,
    RY,
    STATE_SIZE,
)

A_MAX = 4.0
DT = 0.01
BALL_DECEL = 0.5
FRONT = 0.15 + 0.11  # robot centre to ball centre at a straight front touch
MAX_REL = 0.6

GRID, LATTICE, DELAY = PRESETS["grid"], PRESETS["lattice"], PRESETS["delay"]


def make_state(
    rx=0.0, ry=0.0, rvx=0.0, rvy=0.0, heading=0.0, bx=100.0, by=0.0, bux=1.0, buy=0.0, bspeed=0.0
) -> np.ndarray:
    s = np.zeros(STATE_SIZE)
    s[RX], s[RY], s[RVX], s[RVY], s[HEADING] = rx, ry, rvx, rvy, heading
    s[BX], s[BY], s[BUX], s[BUY], s[BSPEED] = bx, by, bux, buy, bspeed
    return s


def run_episode(policy, preset, start) -> Episode:
    """One episode the way ``tribots run`` drives it (single rows, writable observations)."""
    ep = Episode(preset, start)
    policy.reset(preset, 1)
    active = np.ones(1, dtype=bool)
    while not ep.done:
        acc = policy.act(ep.observe()[None, :], active, ep.cycle)
        ep.step(float(acc[0, 0]), float(acc[0, 1]))
    return ep


def is_front_intercept(s: np.ndarray) -> bool:
    """The spec's intercept test on a final state, by hand."""
    c, sn = math.cos(s[HEADING]), math.sin(s[HEADING])
    dx, dy = s[BX] - s[RX], s[BY] - s[RY]
    cx, cy = c * dx + sn * dy, -sn * dx + c * dy
    front = cx >= 0.15 and abs(cy) <= 0.2 and cx - 0.15 <= 0.11 + 1e-12
    rel = math.hypot(s[BSPEED] * s[BUX] - s[RVX], s[BSPEED] * s[BUY] - s[RVY])
    return front and rel <= MAX_REL


def random_observations(rng: np.random.Generator, n: int) -> np.ndarray:
    """Observation rows far wider than the test sets: anywhere within 8 m, any velocities."""
    obs = np.zeros((n, STATE_SIZE))
    obs[:, RX] = rng.uniform(-4, 4, n)
    obs[:, RY] = rng.uniform(-4, 4, n)
    obs[:, RVX] = rng.uniform(-3, 3, n)
    obs[:, RVY] = rng.uniform(-3, 3, n)
    obs[:, HEADING] = rng.uniform(-math.pi, math.pi, n)
    obs[:, BX] = obs[:, RX] + rng.uniform(-4, 4, n)
    obs[:, BY] = obs[:, RY] + rng.uniform(-4, 4, n)
    ang = rng.uniform(-math.pi, math.pi, n)
    obs[:, BUX] = np.cos(ang)
    obs[:, BUY] = np.sin(ang)
    obs[:, BSPEED] = np.where(rng.random(n) < 0.2, 0.0, rng.uniform(0, 4, n))
    # some balls touching or inside the robot, some a hair from the face
    k = n // 10
    obs[:k, BX] = obs[:k, RX] + rng.uniform(-0.4, 0.4, k)
    obs[:k, BY] = obs[:k, RY] + rng.uniform(-0.4, 0.4, k)
    obs[k : 2 * k, BX] = obs[k : 2 * k, RX] + FRONT + rng.uniform(0, 0.2, k)
    obs[k : 2 * k, BY] = obs[k : 2 * k, RY]
    return obs


# ------------------------------------------------------------------ registry


def test_both_baselines_are_registered():
    assert {"naive", "catch"} <= set(policy_names())
    assert isinstance(make_policy("naive"), NaivePolicy)
    catch = make_policy("catch")
    assert isinstance(catch, CatchPolicy)
    assert catch.name == "catch"


# ------------------------------------------------------------------ naive, by hand


def test_naive_matches_the_spec_on_hand_computed_rows():
    obs = np.stack(
        [
            # at rest, ball at (3, 4): v_des = 2.5 * (0.6, 0.8) = (1.5, 2.0);
            # (v_des - v) / 0.01 = (150, 200), clipped to 4 along it: (2.4, 3.2)
            make_state(bx=3.0, by=4.0),
            # at (1, 1) moving (0.5, 0), ball at (1, 3): v_des = (0, 2.5);
            # raw (-50, 250), |raw| = sqrt(65000): 4 * (-50, 250) / sqrt(65000)
            make_state(rx=1.0, ry=1.0, rvx=0.5, bx=1.0, by=3.0),
            # moving (2.49, 0) at a ball straight ahead: raw (1.0, 0), under the clip
            make_state(rvx=2.49, bx=5.0),
            # ended episode: command zero whatever the state
            make_state(rvx=1.0, bx=-3.0),
        ]
    )
    active = np.array([True, True, True, False])
    pol = make_policy("naive")
    pol.reset(LATTICE, 4)
    a = pol.act(obs, active, 0)
    r = math.sqrt(65000.0)
    expected = [(2.4, 3.2), (-200.0 / r, 1000.0 / r), (1.0, 0.0), (0.0, 0.0)]
    np.testing.assert_allclose(a, expected, rtol=1e-9, atol=1e-9)


def test_naive_takes_v_max_from_the_preset():
    # moving (0, 0.98) at a ball straight ahead: on grid (v_max 1.0) raw (0, 2.0) is under the
    # clip; on lattice (v_max 2.5) raw (0, 152) clips to (0, 4)
    obs = make_state(rvy=0.98, bx=0.0, by=2.0)[None, :]
    active = np.ones(1, dtype=bool)
    pol = make_policy("naive")
    pol.reset(GRID, 1)
    np.testing.assert_allclose(pol.act(obs, active, 0), [[0.0, 2.0]], atol=1e-9)
    pol.reset(LATTICE, 1)
    np.testing.assert_allclose(pol.act(obs, active, 0), [[0.0, 4.0]], atol=1e-9)


# ------------------------------------------------------------------ catch: commands


@pytest.mark.parametrize("preset", [GRID, LATTICE, DELAY], ids=lambda p: p.name)
def test_catch_commands_are_finite_and_within_the_limit(preset):
    rng = np.random.default_rng(7)
    n = 3000
    pol = make_policy("catch")
    pol.reset(preset, n)
    for cycle in range(6):  # past the delays, so the predicted states are used too
        obs = random_observations(rng, n)
        active = rng.random(n) < 0.9
        a = pol.act(obs, active, cycle)
        assert a.shape == (n, 2)
        assert np.all(np.isfinite(a))
        assert np.all(np.hypot(a[:, 0], a[:, 1]) <= A_MAX * (1 + 1e-12))
        assert np.all(a[~active] == 0.0)


def test_catch_commands_zero_for_a_non_finite_row_and_leaves_the_others_alone():
    good = make_state(rvx=0.3, bx=2.0, by=0.5, bux=-1.0, bspeed=1.0)
    bad = good.copy()
    bad[BX] = math.nan
    worse = good.copy()
    worse[RVY] = math.inf
    pol = make_policy("catch")
    pol.reset(LATTICE, 3)
    a = pol.act(np.stack([bad, good, worse]), np.ones(3, dtype=bool), 0)
    pol.reset(LATTICE, 1)
    alone = pol.act(good[None, :], np.ones(1, dtype=bool), 0)
    np.testing.assert_array_equal(a[[0, 2]], 0.0)
    np.testing.assert_array_equal(a[1], alone[0])


@settings(max_examples=150, deadline=None)
@given(
    st.floats(-6, 6),
    st.floats(-6, 6),
    st.floats(-4, 4),
    st.floats(-4, 4),
    st.floats(-6, 6),
    st.floats(-6, 6),
    st.floats(-math.pi, math.pi),
    st.floats(0, 5),
    st.sampled_from(["grid", "lattice", "delay"]),
)
def test_catch_command_is_bounded_for_any_single_observation(rx, ry, vx, vy, bx, by, ang, sp, p):
    obs = make_state(rx, ry, vx, vy, 0.0, bx, by, math.cos(ang), math.sin(ang), sp)[None, :]
    pol = make_policy("catch")
    pol.reset(PRESETS[p], 1)
    for cycle in range(5):
        a = pol.act(obs, np.ones(1, dtype=bool), cycle)
        assert np.all(np.isfinite(a))
        assert math.hypot(a[0, 0], a[0, 1]) <= A_MAX * (1 + 1e-12)


def test_catch_rows_do_not_depend_on_each_other():
    rng = np.random.default_rng(3)
    obs = random_observations(rng, 40)
    active = np.ones(40, dtype=bool)
    pol = make_policy("catch")
    pol.reset(LATTICE, 40)
    batch = pol.act(obs, active, 0).copy()
    pol.reset(LATTICE, 1)
    for i in range(40):
        np.testing.assert_array_equal(pol.act(obs[i : i + 1], active[:1], 0)[0], batch[i])


# ------------------------------------------------------------------ catch: closed-form cases


def test_a_fast_ball_rolling_at_a_resting_robot_is_caught_not_bumped():
    # ball 3 m ahead rolling straight at the robot at 3 m/s. Standing still, its centre reaches
    # the face after 2.74 m: 3 t - 0.25 t^2 = 2.74, t = (3 - sqrt(9 - 2.74)) / 0.5 = 0.996 s, at
    # 3 - 0.5 t = 2.50 m/s: a bump. Catching it means running away along -x.
    start = make_state(bx=3.0, bux=-1.0, bspeed=3.0)
    t = (3.0 - math.sqrt(9.0 - 2.74)) / 0.5
    assert 3.0 - BALL_DECEL * t > MAX_REL
    still = Episode(LATTICE, start)
    while not still.done:
        still.step(0.0, 0.0)
    assert still.outcome == "contact"
    assert still.time == pytest.approx(t, abs=0.011)

    ep = run_episode(make_policy("catch"), LATTICE, start)
    assert ep.outcome == "intercept"
    assert is_front_intercept(ep.state)
    assert ep.state[RX] < -0.5  # it did run away from the ball


def test_a_slow_ball_rolling_at_a_resting_robot_is_caught():
    # ball 1 m ahead at 0.9 m/s: standing still it would arrive at 0.9 - 0.5 t with
    # 0.9 t - 0.25 t^2 = 0.74, t = (0.9 - sqrt(0.81 - 0.74)) / 0.5 = 1.27 s, at 0.26 m/s
    start = make_state(bx=1.0, bux=-1.0, bspeed=0.9)
    for preset in (GRID, LATTICE, DELAY):
        ep = run_episode(make_policy("catch"), preset, start)
        assert ep.outcome == "intercept", preset.name
        assert is_front_intercept(ep.state)


def test_a_ball_that_stops_short_is_fetched():
    # 0.5 m/s from 1.5 m away stops after 0.5^2 / (2 * 0.5) = 0.25 m, 1.25 m from the robot:
    # the robot has to go and get it (and must not ram it at its grid speed of 1 m/s)
    start = make_state(bx=1.5, bux=-1.0, bspeed=0.5)
    ep = run_episode(make_policy("catch"), GRID, start)
    assert ep.outcome == "intercept"
    assert is_front_intercept(ep.state)
    assert ep.state[RX] > 0.5


def test_a_ball_rolling_away_is_caught_from_behind():
    # the robot is behind a ball rolling away from it at 1 m/s (it stops after 1 m); moving
    # with the ball and closing gently is an intercept too
    start = make_state(bx=1.0, bux=1.0, bspeed=1.0)
    ep = run_episode(make_policy("catch"), LATTICE, start)
    assert ep.outcome == "intercept"
    assert is_front_intercept(ep.state)


# ------------------------------------------------------------------ catch: small samples


def test_catch_intercepts_on_grid():
    s = score_policy(make_policy("catch"), GRID, 300, seed=11)
    assert s.intercept >= 0.97


def test_catch_beats_naive_on_lattice():
    catch = score_policy(make_policy("catch"), LATTICE, 300, seed=11)
    naive = score_policy(make_policy("naive"), LATTICE, 300, seed=11)
    assert catch.intercept >= 0.85
    assert catch.intercept >= naive.intercept + 0.5


class _BlindCatch(CatchPolicy):
    """``catch`` told the preset has no delays: plans on stale observations."""

    def reset(self, preset, n):
        super().reset(
            dataclasses.replace(preset, command_delay_cycles=0, observation_delay_cycles=0), n
        )


def test_catch_compensates_the_delays():
    seen = score_policy(make_policy("catch"), DELAY, 300, seed=11)
    blind = score_policy(_BlindCatch(), DELAY, 300, seed=11)
    assert seen.intercept >= 0.8
    assert seen.intercept >= blind.intercept + 0.2


# ------------------------------------------------------------------ catch: runners agree


@pytest.mark.parametrize("preset", [LATTICE, DELAY], ids=lambda p: p.name)
def test_batch_and_single_episodes_agree(preset):
    cases = make_cases(preset, 6, seed=5)
    pol = make_policy("catch")
    sim = run_policy(pol, preset, cases)
    for i, start in enumerate(cases):
        ep = run_episode(pol, preset, start)
        assert (sim.outcome[i] == INTERCEPT) == (ep.outcome == "intercept")
        assert sim.end_time()[i] == pytest.approx(ep.time, abs=1e-9)
        np.testing.assert_array_equal(sim.states[i], ep.state)


def test_reset_starts_afresh():
    cases = make_cases(DELAY, 50, seed=9)
    pol = make_policy("catch")
    first = run_policy(pol, DELAY, cases)
    again = run_policy(pol, DELAY, cases)
    np.testing.assert_array_equal(first.outcome, again.outcome)
    np.testing.assert_array_equal(first.states, again.states)
