"""The intercept MDP (SPEC-intercept.md, "The MDP"): ball-frame state, actions, mirror symmetry.

Expected values are worked out by hand from the spec's definition of the frame (x along the
ball's motion, y 90 degrees counter-clockwise from it), or are geometric identities (rotating
or reflecting the whole world), never read off a run of the code.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.cases import make_cases
from sim.physics import physics_step
from sim.presets import PRESETS
from tribots.core.mdp import (
    FAIL_VALUE,
    GAMMA,
    INTERCEPT_REWARD,
    N_ACTIONS,
    STATE_DIM,
    STEP_REWARD,
    action_acceleration,
    canonical_state,
    mdp_state,
    mirror_action,
)
from tribots.core.model import clip_acceleration
from tribots.core.state import (
    BSPEED,
    BUX,
    BUY,
    BX,
    BY,
    COLUMNS,
    CONTACT,
    HEADING,
    INTERCEPT,
    OMEGA,
    RUNNING,
    RVX,
    RVY,
    RX,
    RY,
)

FAST = settings(max_examples=100, deadline=None)

coord = st.floats(-5.0, 5.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
speed = st.floats(0.0, 3.5, allow_nan=False)


def state(rel, rv, u, sp) -> np.ndarray:
    out = np.full(STATE_DIM, np.nan)
    mdp_state(rel[0], rel[1], rv[0], rv[1], u[0], u[1], sp, out)
    return out


def rot(v, th):
    c, s = math.cos(th), math.sin(th)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def ball_frame(vec, u):
    """Components of a world vector along u and along u turned 90 degrees CCW, (-uy, ux)."""
    return (vec[0] * u[0] + vec[1] * u[1], -vec[0] * u[1] + vec[1] * u[0])


# ---------------------------------------------------------------- constants of the spec


def test_spec_constants():
    assert STATE_DIM == 5
    assert N_ACTIONS == 8
    assert GAMMA == pytest.approx(0.92)
    assert STEP_REWARD == pytest.approx(-0.2)
    assert INTERCEPT_REWARD == pytest.approx(500.0)
    # endless punishment: -0.2 / (1 - 0.92)
    assert FAIL_VALUE == pytest.approx(-2.5)


# ---------------------------------------------------------------- the state


@pytest.mark.parametrize(
    "rel, rv, u, sp, expected",
    [
        # ball rolling along world +x: the ball frame is the world frame
        ((-1.2, 0.3), (0.4, -0.5), (1.0, 0.0), 0.7, (-1.2, 0.3, 0.4, -0.5, 0.7)),
        # ball rolling along world +y: x axis = world +y, y axis = world -x
        ((1.0, 2.0), (3.0, 0.5), (0.0, 1.0), 0.2, (2.0, -1.0, 0.5, -3.0, 0.2)),
        # ball at (2, 1) rolling along world -x (towards the robot): x axis = -x, y axis = -y
        ((2.0, 1.0), (-0.5, 0.25), (-1.0, 0.0), 1.5, (-2.0, -1.0, 0.5, -0.25, 1.5)),
        # u = (0.6, 0.8), y axis (-0.8, 0.6): rel (2, 1) -> (1.2 + 0.8, -1.6 + 0.6)
        ((2.0, 1.0), (-1.0, 2.0), (0.6, 0.8), 3.0, (2.0, -1.0, 1.0, 2.0, 3.0)),
    ],
)
def test_mdp_state_by_hand(rel, rv, u, sp, expected):
    np.testing.assert_allclose(state(rel, rv, u, sp), expected, atol=1e-12)


def test_ball_coming_at_the_robot_is_at_negative_x():
    # ball 2 m ahead of the robot (world +x) rolling straight at it: it has not reached the
    # robot yet, so it lies behind the origin along its own motion, on the x axis
    x = state((2.0, 0.0), (0.0, 0.0), (-1.0, 0.0), 1.0)
    assert x[0] == pytest.approx(-2.0)
    assert x[1] == pytest.approx(0.0, abs=1e-12)
    # ball to the robot's right of its line (world -y, rolling -x): y axis is world -y
    x = state((2.0, -0.5), (0.0, 0.0), (-1.0, 0.0), 1.0)
    assert x[1] == pytest.approx(0.5)


@FAST
@given(coord, coord, coord, coord, angle, speed, angle)
def test_rotating_the_world_leaves_the_state_unchanged(rx, ry, vx, vy, phi, sp, th):
    u = (math.cos(phi), math.sin(phi))
    before = state((rx, ry), (vx, vy), u, sp)
    after = state(rot((rx, ry), th), rot((vx, vy), th), rot(u, th), sp)
    np.testing.assert_allclose(after, before, atol=1e-9)


@FAST
@given(coord, coord, coord, coord, angle, speed)
def test_state_is_the_ball_frame_projection(rx, ry, vx, vy, phi, sp):
    u = (math.cos(phi), math.sin(phi))
    x = state((rx, ry), (vx, vy), u, sp)
    # lengths are preserved (a rotation), and rotating the ball frame back gives the world
    assert math.hypot(x[0], x[1]) == pytest.approx(math.hypot(rx, ry), abs=1e-9)
    assert math.hypot(x[2], x[3]) == pytest.approx(math.hypot(vx, vy), abs=1e-9)
    np.testing.assert_allclose(rot((x[0], x[1]), phi), (rx, ry), atol=1e-9)
    np.testing.assert_allclose(rot((x[2], x[3]), phi), (vx, vy), atol=1e-9)
    assert x[4] == sp


# ---------------------------------------------------------------- the actions


@pytest.mark.parametrize("k", range(8))
@pytest.mark.parametrize("phi", [0.0, 0.3, math.pi / 2, -2.0, math.pi])
def test_action_is_4_m_s2_at_k_times_45_degrees_in_the_ball_frame(k, phi):
    u = (math.cos(phi), math.sin(phi))
    a = action_acceleration(k, u[0], u[1])
    assert math.hypot(*a) == pytest.approx(4.0, rel=1e-12)
    th = math.radians(45.0 * k)
    np.testing.assert_allclose(ball_frame(a, u), (4 * math.cos(th), 4 * math.sin(th)), atol=1e-12)
    # the world direction is the ball's direction turned by k * 45 degrees
    np.testing.assert_allclose(a, (4 * math.cos(phi + th), 4 * math.sin(phi + th)), atol=1e-12)


def test_named_actions_for_a_ball_rolling_along_world_x():
    np.testing.assert_allclose(action_acceleration(0, 1.0, 0.0), (4.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(action_acceleration(2, 1.0, 0.0), (0.0, 4.0), atol=1e-12)
    np.testing.assert_allclose(action_acceleration(4, 1.0, 0.0), (-4.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(action_acceleration(6, 1.0, 0.0), (0.0, -4.0), atol=1e-12)
    r = 4.0 / math.sqrt(2.0)
    np.testing.assert_allclose(action_acceleration(3, 1.0, 0.0), (-r, r), atol=1e-12)


def test_actions_are_within_the_acceleration_limit():
    for k in range(8):
        a = action_acceleration(k, 0.6, -0.8)
        np.testing.assert_allclose(clip_acceleration(*a), a, atol=1e-12)


# ---------------------------------------------------------------- the mirror


def test_mirror_action_table():
    # k * 45 degrees mirrors in the x axis to -k * 45 degrees = (8 - k) * 45 degrees
    assert [mirror_action(k) for k in range(8)] == [0, 7, 6, 5, 4, 3, 2, 1]
    for k in range(8):
        assert mirror_action(mirror_action(k)) == k


@pytest.mark.parametrize("k", range(8))
def test_mirror_action_reflects_the_acceleration_in_the_ball_frame(k):
    u = (math.cos(1.1), math.sin(1.1))
    ax, ay = ball_frame(action_acceleration(k, *u), u)
    mx, my = ball_frame(action_acceleration(mirror_action(k), *u), u)
    assert mx == pytest.approx(ax, abs=1e-12)
    assert my == pytest.approx(-ay, abs=1e-12)


def test_canonical_state_flips_y_and_vy_when_y_is_negative():
    x = np.array([1.0, -2.0, 3.0, -4.0, 5.0])
    assert canonical_state(x) is True
    np.testing.assert_array_equal(x, [1.0, 2.0, 3.0, 4.0, 5.0])
    x = np.array([-1.0, -0.1, -3.0, 4.0, 0.5])
    assert canonical_state(x) is True
    np.testing.assert_array_equal(x, [-1.0, 0.1, -3.0, -4.0, 0.5])


@pytest.mark.parametrize("y", [2.0, 1e-9, 0.0])
def test_canonical_state_leaves_y_ge_0_alone(y):
    x = np.array([1.0, y, 3.0, -4.0, 5.0])
    assert canonical_state(x) is False
    np.testing.assert_array_equal(x, [1.0, y, 3.0, -4.0, 5.0])


@FAST
@given(st.lists(st.floats(-5, 5, allow_nan=False), min_size=5, max_size=5))
def test_canonical_state_is_idempotent_and_lands_in_y_ge_0(vals):
    x = np.array(vals)
    was = x.copy()
    flipped = canonical_state(x)
    assert x[1] >= 0.0
    assert flipped == (was[1] < 0.0)
    np.testing.assert_array_equal(x[[0, 2, 4]], was[[0, 2, 4]])
    np.testing.assert_array_equal(np.abs(x[[1, 3]]), np.abs(was[[1, 3]]))
    again = x.copy()
    assert canonical_state(again) is False
    np.testing.assert_array_equal(again, x)


# ---------------------------------------------------------------- the physics is mirror symmetric


def reflect(row: np.ndarray, p: tuple[float, float], u: tuple[float, float]) -> np.ndarray:
    """The world reflected across the line through ``p`` along the unit vector ``u``."""
    R = np.array(
        [[u[0] ** 2 - u[1] ** 2, 2 * u[0] * u[1]], [2 * u[0] * u[1], u[1] ** 2 - u[0] ** 2]]
    )
    out = row.copy()
    for ix, iy in ((RX, RY), (BX, BY)):
        d = R @ np.array([row[ix] - p[0], row[iy] - p[1]])
        out[ix], out[iy] = p[0] + d[0], p[1] + d[1]
    for ix, iy in ((RVX, RVY), (BUX, BUY)):
        out[ix], out[iy] = R @ np.array([row[ix], row[iy]])
    out[HEADING] = math.remainder(2 * math.atan2(u[1], u[0]) - row[HEADING], 2 * math.pi)
    out[OMEGA] = -row[OMEGA]
    return out


def assert_mirrored(a: np.ndarray, b: np.ndarray, p, u) -> None:
    """``b`` is the reflection of ``a`` (headings compared modulo a turn)."""
    m = reflect(a, p, u)
    cols = [RX, RY, RVX, RVY, OMEGA, BX, BY, BUX, BUY, BSPEED]
    np.testing.assert_allclose(b[cols], m[cols], atol=1e-7)
    assert abs(math.remainder(b[HEADING] - m[HEADING], 2 * math.pi)) < 1e-7


def tracking_action(row: np.ndarray, closing: float) -> int:
    """The action closest to the velocity change that rolls along with the ball while closing
    in at ``closing`` m/s: a crude interceptor (slow) or bumper (fast)."""
    dx, dy = row[BX] - row[RX], row[BY] - row[RY]
    d = math.hypot(dx, dy)
    wx = row[BUX] * row[BSPEED] + closing * dx / d - row[RVX]
    wy = row[BUY] * row[BSPEED] + closing * dy / d - row[RVY]
    best, best_dot = 0, -math.inf
    for k in range(8):
        ax, ay = action_acceleration(k, row[BUX], row[BUY])
        if ax * wx + ay * wy > best_dot:
            best, best_dot = k, ax * wx + ay * wy
    return best


def test_physics_is_symmetric_under_reflection_in_the_ball_line():
    """Mirror the world across the ball's line and play the mirrored actions: every state is
    the mirror image of the original's, every outcome the same, and the MDP state is the
    original's with y and vy negated. This is what lets one half-map serve both halves."""
    rng = np.random.default_rng(11)
    outcomes = {RUNNING: 0, INTERCEPT: 0, CONTACT: 0}
    hold = 4  # decide every control cycle: more decisions, more chances to break symmetry
    for preset in ("grid", "lattice"):
        p = PRESETS[preset]
        for start in make_cases(p, 60, seed=5):
            a = start.copy()
            # not facing the ball and turning: touches land on every part of the body
            a[HEADING] = math.remainder(a[HEADING] + rng.uniform(-2.0, 2.0), 2 * math.pi)
            a[OMEGA] = rng.uniform(-3.0, 3.0)
            line_p = (a[BX], a[BY])
            line_u = (a[BUX], a[BUY])
            b = reflect(a, line_p, line_u)
            closing = rng.choice([0.4, 2.0])
            # the reflection moved the robot off the origin: a test of translation too
            o_a = RUNNING
            for _ in range(300 // hold):
                xa = state((a[BX] - a[RX], a[BY] - a[RY]), (a[RVX], a[RVY]), line_u, a[BSPEED])
                xb = state((b[BX] - b[RX], b[BY] - b[RY]), (b[RVX], b[RVY]), line_u, b[BSPEED])
                np.testing.assert_allclose(xb, xa * [1, -1, 1, -1, 1], atol=1e-7)
                k = tracking_action(a, closing) if rng.random() < 0.8 else int(rng.integers(8))
                acc_a = clip_acceleration(*action_acceleration(k, a[BUX], a[BUY]))
                acc_b = clip_acceleration(*action_acceleration(mirror_action(k), b[BUX], b[BUY]))
                for _ in range(hold):
                    o_a = physics_step(a, acc_a[0], acc_a[1], p.v_max)
                    o_b = physics_step(b, acc_b[0], acc_b[1], p.v_max)
                    assert o_a == o_b
                    assert_mirrored(a, b, line_p, line_u)
                    if o_a != RUNNING:
                        break
                if o_a != RUNNING:
                    break
            outcomes[o_a] += 1
    # the touch logic was exercised, not only free motion
    assert outcomes[INTERCEPT] >= 5
    assert outcomes[CONTACT] >= 5


def test_touches_all_around_the_body_are_mirror_symmetric():
    """Balls rolled at the robot from every side, at every offset, hitting face, corners and
    back: the mirrored world touches in the mirrored place with the same outcome."""
    outcomes = {RUNNING: 0, INTERCEPT: 0, CONTACT: 0}
    touches = 0
    for bearing in np.linspace(-math.pi, math.pi, 48, endpoint=False):
        for offset in (-0.3, -0.18, -0.05, 0.1, 0.22):
            for sp in (0.6, 1.5):
                a = np.zeros(len(COLUMNS))
                a[HEADING] = 0.4
                # ball 0.45 m away at this bearing from the heading, rolling past the robot
                # centre at the given offset
                th = 0.4 + bearing
                a[BX], a[BY] = 0.45 * math.cos(th), 0.45 * math.sin(th)
                a[BUX], a[BUY] = -math.cos(th), -math.sin(th)
                a[BX] += -offset * a[BUY]
                a[BY] += offset * a[BUX]
                a[BSPEED] = sp
                line_p, line_u = (a[BX], a[BY]), (a[BUX], a[BUY])
                b = reflect(a, line_p, line_u)
                for _ in range(200):
                    o = physics_step(a, 0.0, 0.0, 2.5)
                    assert physics_step(b, 0.0, 0.0, 2.5) == o
                    assert_mirrored(a, b, line_p, line_u)
                    if o != RUNNING:
                        touches += 1
                        break
                outcomes[o] += 1
    assert touches > 400
    assert outcomes[INTERCEPT] > 50
    assert outcomes[CONTACT] > 300
