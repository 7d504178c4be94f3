"""Physics of the reference model (SPEC-intercept.md) checked against closed-form results.

Every expected value here is derived from the spec's update rules by hand, never read off a
run of the code. The kernels are called directly on single state rows.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.physics import advance_cycle, physics_step
from tribots.core.contact import body_distance
from tribots.core.model import clip_acceleration, orientation_step, wrap_angle
from tribots.core.state import (
    BSPEED,
    BUX,
    BUY,
    BX,
    BY,
    CONTACT,
    HEADING,
    INTERCEPT,
    OMEGA,
    RUNNING,
    RVX,
    RVY,
    RX,
    RY,
    STATE_SIZE,
    TIMEOUT,
)

# The spec's numbers, written out rather than imported, so that a wrong constant fails.
DT = 0.01
BALL_R = 0.11
DECEL = 0.5
A_LIM = 4.0
W_MAX = 3.0
W_DOT = 12.0
GAIN = 8.0
FACE = 0.15
HALF_W = 0.2
RADIUS = 0.25
REL_MAX = 0.6
BIG_VMAX = 10.0  # a speed cap that never binds, for tests that are not about the cap

FAST = settings(max_examples=150, deadline=None)


def make_state(
    rx=0.0,
    ry=0.0,
    rvx=0.0,
    rvy=0.0,
    heading=0.0,
    omega=0.0,
    bx=100.0,
    by=0.0,
    bux=1.0,
    buy=0.0,
    bspeed=0.0,
) -> np.ndarray:
    s = np.zeros(STATE_SIZE)
    s[RX], s[RY], s[RVX], s[RVY] = rx, ry, rvx, rvy
    s[HEADING], s[OMEGA] = heading, omega
    s[BX], s[BY], s[BUX], s[BUY], s[BSPEED] = bx, by, bux, buy, bspeed
    return s


def py_wrap(a: float) -> float:
    """The spec's wrap to [-pi, pi), written independently of the kernel (exact remainder)."""
    w = math.remainder(a, 2.0 * math.pi)
    return -math.pi if w >= math.pi else w


def spec_controller(heading: float, omega: float, bearing: float) -> tuple[float, float]:
    """One step of the spec's orientation controller (heading left unwrapped)."""
    w_cmd = min(max(GAIN * py_wrap(bearing - heading), -W_MAX), W_MAX)
    omega = omega + min(max(w_cmd - omega, -W_DOT * DT), W_DOT * DT)
    return heading + omega * DT, omega


def robot_frame(s: np.ndarray) -> tuple[float, float]:
    dx, dy = s[BX] - s[RX], s[BY] - s[RY]
    c, sn = math.cos(s[HEADING]), math.sin(s[HEADING])
    return c * dx + sn * dy, -sn * dx + c * dy


def exact_distance(px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Euclidean distance from points (robot frame) to the convex body; 0 inside.

    Computed as the minimum over the body's two boundary pieces (the face segment and the
    round arc), which is a different route from the spec's three-case rule.
    """
    px = np.asarray(px, dtype=float)
    py = np.asarray(py, dtype=float)
    # face segment x = 0.15, |y| <= 0.2
    d_face = np.hypot(px - FACE, np.maximum(np.abs(py) - HALF_W, 0.0))
    # arc |p| = 0.25 with x <= 0.15, i.e. polar angle |theta| >= acos(0.6)
    r = np.hypot(px, py)
    theta = np.abs(np.arctan2(py, px))
    on_arc = theta >= math.acos(FACE / RADIUS)
    d_corner = np.hypot(px - FACE, np.abs(py) - HALF_W)
    d_arc = np.where(on_arc, np.abs(r - RADIUS), d_corner)
    inside = (r <= RADIUS) & (px <= FACE)
    return np.where(inside, 0.0, np.minimum(d_face, d_arc))


def rotate(x: float, y: float, a: float) -> tuple[float, float]:
    c, s = math.cos(a), math.sin(a)
    return c * x - s * y, s * x + c * y


def one_step_at(cx: float, cy: float) -> tuple[int, np.ndarray]:
    """Put a stopped ball where it will be at robot-frame (cx, cy) after one step.

    Robot at rest at the origin, heading 0, omega 0. The heading turns slightly in the step
    (the controller aims at the ball), so the world position is solved by fixed-point
    iteration on the spec's controller; the residual is far below 1e-9 m.
    """
    bx, by = cx, cy
    for _ in range(8):
        h1, _ = spec_controller(0.0, 0.0, math.atan2(by, bx))
        bx, by = rotate(cx, cy, h1)
    s = make_state(bx=bx, by=by)
    return physics_step(s, 0.0, 0.0, BIG_VMAX), s


# --------------------------------------------------------------------------------------- ball


def ball_run(speed: float, steps: int, angle: float = 0.3) -> np.ndarray:
    """States of a lone ball (robot far away) after 0..steps physics steps."""
    s = make_state(
        rx=-500.0,
        ry=-500.0,
        bx=1.0,
        by=2.0,
        bux=math.cos(angle),
        buy=math.sin(angle),
        bspeed=speed,
    )
    out = [s.copy()]
    for _ in range(steps):
        assert physics_step(s, 0.0, 0.0, BIG_VMAX) == RUNNING
        out.append(s.copy())
    return np.array(out)


def travelled(run: np.ndarray, angle: float = 0.3) -> np.ndarray:
    return (run[:, BX] - 1.0) * math.cos(angle) + (run[:, BY] - 2.0) * math.sin(angle)


@pytest.mark.parametrize("m", [1, 7, 20, 100, 700])
def test_ball_stop_distance_exact_when_speed_is_whole_number_of_steps(m):
    # v = m*a*dt: the trapezoid rule integrates constant deceleration exactly, and the ball
    # stops exactly at the end of step m, so the distance is v^2/(2a).
    v = m * DECEL * DT
    run = ball_run(v, m + 20)
    d = travelled(run)
    assert d[-1] == pytest.approx(v * v / (2 * DECEL), abs=1e-9)
    # stopped at the end of step m (allow one extra step of a rounding residue)
    assert run[m + 1, BSPEED] == 0.0
    assert np.all(run[m + 1 :, BX] == run[m + 1, BX])


@pytest.mark.parametrize("v", [0.0031, 0.1234, 0.5023, 1.00037, 2.3456, 3.4981, 5.9937])
def test_ball_stop_distance_discrete_formula(v):
    # With v = (m + f)*a*dt, 0 < f < 1: m full steps of constant deceleration then one step
    # from speed f*a*dt to 0 with the trapezoid rule. Summing gives
    #   D = v^2/(2a) + a*dt^2 * f*(1-f)/2   (so 0 <= D - v^2/(2a) <= a*dt^2/8).
    q = v / (DECEL * DT)
    m = math.floor(q)
    f = q - m
    assert 1e-6 < f < 1 - 1e-6  # the parametrised speeds are not whole numbers of steps
    expected = v * v / (2 * DECEL) + DECEL * DT * DT * f * (1 - f) / 2
    run = ball_run(v, m + 10)
    d = travelled(run)
    assert d[-1] == pytest.approx(expected, abs=1e-9)
    assert 0.0 <= d[-1] - v * v / (2 * DECEL) <= DECEL * DT * DT / 8 + 1e-12
    # it moves during step m (index m+1) and never after
    assert run[m, BSPEED] > 0.0
    assert run[m + 1, BSPEED] == 0.0
    assert np.all(d[m + 1 :] == d[m + 1])
    # before the stop, position = v t - a t^2 / 2 at t = k dt exactly (trapezoid rule)
    t = np.arange(m + 1) * DT
    assert np.allclose(d[: m + 1], v * t - DECEL * t * t / 2, atol=1e-9, rtol=0)


def test_ball_speed_drops_by_half_dt_per_step_then_stays_zero():
    v = 0.8
    run = ball_run(v, 200)
    sp = run[:, BSPEED]
    k = np.arange(len(sp))
    assert np.allclose(sp, np.maximum(0.0, v - DECEL * DT * k), atol=1e-12, rtol=0)
    drops = sp[:-1] - sp[1:]
    moving = sp[:-1] >= DECEL * DT
    assert np.allclose(drops[moving], DECEL * DT, atol=1e-12, rtol=0)
    assert np.all(sp >= 0.0)
    assert sp[-1] == 0.0


@FAST
@given(
    speed=st.floats(0.0, 8.0),
    angle=st.floats(-math.pi, math.pi),
)
def test_ball_never_reverses_and_keeps_direction(speed, angle):
    run = ball_run(speed, 40, angle)
    step = np.diff(travelled(run, angle))
    assert np.all(step >= -1e-12)
    # sideways drift is nil: motion is along u only
    side = (run[:, BX] - 1.0) * -math.sin(angle) + (run[:, BY] - 2.0) * math.cos(angle)
    assert np.all(np.abs(side) < 1e-12)
    assert np.all(run[:, BUX] == math.cos(angle))
    assert np.all(run[:, BUY] == math.sin(angle))
    assert np.all(np.diff(run[:, BSPEED]) <= 0.0)
    assert np.all(run[:, BSPEED] >= 0.0)


# ------------------------------------------------------------------------- robot translation


def robot_run(v0, acc, steps, v_max, p0=(0.0, 0.0)) -> np.ndarray:
    s = make_state(rx=p0[0], ry=p0[1], rvx=v0[0], rvy=v0[1], bx=1e4, by=1e4)
    out = [s.copy()]
    for _ in range(steps):
        physics_step(s, acc[0], acc[1], v_max)
        out.append(s.copy())
    return np.array(out)


def test_robot_position_closed_form_under_the_cap():
    # v_k = v0 + k a dt; p_k = p0 + dt * sum_{j=1..k} v_j = p0 + v0 t + a dt^2 k(k+1)/2
    #     = p0 + v0 t + a t^2/2 + a t dt/2   (semi-implicit Euler: velocity first).
    p0, v0, a = (0.3, -0.7), (0.2, -0.1), (1.2, 3.2)  # |a| = 3.417 <= 4
    run = robot_run(v0, a, 50, BIG_VMAX, p0)
    k = np.arange(51)
    t = k * DT
    for pc, vc, p_0, v_0, a_ in ((RX, RVX, p0[0], v0[0], a[0]), (RY, RVY, p0[1], v0[1], a[1])):
        assert np.allclose(run[:, vc], v_0 + a_ * t, atol=1e-12, rtol=0)
        closed = p_0 + v_0 * t + a_ * t * t / 2 + a_ * t * DT / 2
        assert np.allclose(run[:, pc], closed, atol=1e-12, rtol=0)
        # and it differs from the continuous p0 + v0 t + a t^2/2 by exactly a t dt / 2
        cont = p_0 + v_0 * t + a_ * t * t / 2
        assert np.allclose(run[:, pc] - cont, a_ * t * DT / 2, atol=1e-12, rtol=0)


def test_speed_cap_is_reached_and_never_exceeded():
    v_max = 2.5
    run = robot_run((0.0, 0.0), (A_LIM, 0.0), 200, v_max)
    speed = np.hypot(run[:, RVX], run[:, RVY])
    k = np.arange(201)
    # 4 m/s^2 from rest: v_k = 0.04 k until it would pass 2.5 (step 63), then 2.5
    assert np.allclose(speed, np.minimum(A_LIM * DT * k, v_max), atol=1e-12, rtol=0)
    assert np.all(speed <= v_max * (1 + 1e-12))
    assert speed[-1] == pytest.approx(v_max, abs=1e-12)
    # position: closed form until step 62, then v_max per step
    x62 = A_LIM * DT * DT * 62 * 63 / 2
    assert run[62, RX] == pytest.approx(x62, abs=1e-12)
    assert np.allclose(run[62:, RX], x62 + v_max * DT * (k[62:] - 62), atol=1e-10, rtol=0)


def test_speed_cap_scales_the_velocity_vector():
    # at the cap, sideways acceleration turns the velocity: v = (0.04, v_max) scaled to v_max
    v_max = 1.0
    run = robot_run((0.0, v_max), (A_LIM, 0.0), 300, v_max)
    n = math.hypot(A_LIM * DT, v_max)
    assert run[1, RVX] == pytest.approx(A_LIM * DT * v_max / n, abs=1e-14)
    assert run[1, RVY] == pytest.approx(v_max * v_max / n, abs=1e-14)
    assert run[1, RX] == pytest.approx(run[1, RVX] * DT, abs=1e-15)
    speed = np.hypot(run[1:, RVX], run[1:, RVY])
    assert np.allclose(speed, v_max, atol=1e-12, rtol=0)
    assert run[-1, RVX] == pytest.approx(v_max, abs=1e-6)  # turned fully into +x


@FAST
@given(
    ax=st.floats(-1e6, 1e6),
    ay=st.floats(-1e6, 1e6),
)
def test_clip_acceleration_scales_to_the_limit(ax, ay):
    cx, cy = clip_acceleration(ax, ay)
    n = math.hypot(ax, ay)
    if n <= A_LIM * (1 - 1e-12):
        assert (cx, cy) == (ax, ay)
    else:
        assert math.hypot(cx, cy) == pytest.approx(A_LIM, rel=1e-12)
        # same direction
        assert cx * ay - cy * ax == pytest.approx(0.0, abs=1e-9 * n)
        assert cx * ax + cy * ay > 0


@pytest.mark.parametrize(
    "a, expected",
    [
        ((8.0, 0.0), (4.0, 0.0)),
        ((0.0, -40.0), (0.0, -4.0)),
        ((30.0, 40.0), (2.4, 3.2)),
        ((-3.0, 2.0), (-3.0, 2.0)),
        ((1e200, 0.0), (4.0, 0.0)),
        ((-1e300, 1e300), (-4.0 / math.sqrt(2), 4.0 / math.sqrt(2))),
        ((1.7e308, 0.0), (4.0, 0.0)),
    ],
)
def test_clip_acceleration_examples(a, expected):
    assert clip_acceleration(*a) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    "a", [(math.nan, 0.0), (0.0, math.nan), (math.inf, 0.0), (1.0, -math.inf), (math.nan, math.inf)]
)
def test_non_finite_commands_are_zero(a):
    assert clip_acceleration(*a) == (0.0, 0.0)
    # through the cycle kernel: the robot keeps its velocity for the whole cycle
    states = make_state(rvx=0.3, rvy=-0.2, bx=1e4)[None, :].copy()
    outcome = np.zeros(1, dtype=np.int8)
    end = np.full(1, -1, dtype=np.int64)
    advance_cycle(states, np.array([a], dtype=float), BIG_VMAX, outcome, end, 0, 300)
    assert states[0, RVX] == 0.3 and states[0, RVY] == -0.2
    assert states[0, RX] == pytest.approx(4 * 0.3 * DT, abs=1e-15)
    assert states[0, RY] == pytest.approx(-4 * 0.2 * DT, abs=1e-15)


def test_cycle_kernel_scales_large_commands_and_holds_them():
    # a command of (30, 40) acts as (2.4, 3.2) for the 4 steps: dv = 4 * a dt
    states = np.array([make_state(bx=1e4), make_state(bx=1e4)])
    acc = np.array([[30.0, 40.0], [3.0, 0.0]])
    outcome = np.zeros(2, dtype=np.int8)
    end = np.full(2, -1, dtype=np.int64)
    assert advance_cycle(states, acc, BIG_VMAX, outcome, end, 0, 300) == 2
    assert states[0, RVX] == pytest.approx(4 * 2.4 * DT, abs=1e-14)
    assert states[0, RVY] == pytest.approx(4 * 3.2 * DT, abs=1e-14)
    assert states[1, RVX] == pytest.approx(4 * 3.0 * DT, abs=1e-14)
    # p after 4 steps from rest = a dt^2 (1+2+3+4)
    assert states[0, RX] == pytest.approx(2.4 * DT * DT * 10, abs=1e-14)
    assert states[0, RY] == pytest.approx(3.2 * DT * DT * 10, abs=1e-14)


# ---------------------------------------------------------------------- orientation control


@pytest.mark.parametrize(
    "a, expected",
    [
        (0.0, 0.0),
        (math.pi, -math.pi),
        (-math.pi, -math.pi),
        (1.5 * math.pi, -0.5 * math.pi),
        (-1.5 * math.pi, 0.5 * math.pi),
        (2 * math.pi, 0.0),
        (7.0, 7.0 - 2 * math.pi),
        (-7.0, -7.0 + 2 * math.pi),
    ],
)
def test_wrap_examples(a, expected):
    assert wrap_angle(a) == pytest.approx(expected, abs=1e-12)


@settings(max_examples=400, deadline=None)
@given(
    a=st.one_of(
        st.floats(-50.0, 50.0),
        st.integers(-12, 12).map(lambda k: k * math.pi),
        st.integers(-12, 12).map(lambda k: float(np.nextafter(k * math.pi, -np.inf))),
        st.integers(-12, 12).map(lambda k: float(np.nextafter(k * math.pi, np.inf))),
    )
)
def test_wrap_range_and_congruence(a):
    w = wrap_angle(a)
    assert -math.pi <= w < math.pi
    turns = (a - w) / (2 * math.pi)
    assert turns == pytest.approx(round(turns), abs=1e-9)


@FAST
@given(
    heading=st.floats(-math.pi, math.pi, exclude_max=True),
    omega=st.floats(-W_MAX, W_MAX),
    bearing=st.floats(-math.pi, math.pi),
)
def test_orientation_step_limits(heading, omega, bearing):
    h1, w1 = orientation_step(heading, omega, bearing, DT)
    assert abs(w1) <= W_MAX
    assert abs(w1 - omega) <= W_DOT * DT * (1 + 1e-12)
    assert -math.pi <= h1 < math.pi
    exp_h, exp_w = spec_controller(heading, omega, bearing)
    assert w1 == pytest.approx(exp_w, abs=1e-12)
    assert py_wrap(h1 - exp_h) == pytest.approx(0.0, abs=1e-12)


def test_orientation_ramp_then_rate_cap_closed_form():
    # Fixed bearing 1.5 rad, heading 0, omega 0. While 8*err >= 3 the command is 3 rad/s;
    # omega ramps by 12*dt = 0.12 per step to 3 after 25 steps, then holds:
    #   k <= 25: omega_k = 0.12 k,  heading_k = 0.0012 k(k+1)/2
    #   k >  25: omega_k = 3,       heading_k = 0.39 + 0.03 (k - 25)
    # valid while the error before step k is >= 0.375, i.e. heading_{k-1} <= 1.125 (k <= 50).
    h, w = 0.0, 0.0
    for k in range(1, 51):
        h, w = orientation_step(h, w, 1.5, DT)
        if k <= 25:
            assert w == pytest.approx(0.12 * k, abs=1e-12)
            assert h == pytest.approx(0.0012 * k * (k + 1) / 2, abs=1e-12)
        else:
            assert w == pytest.approx(3.0, abs=1e-12)
            assert h == pytest.approx(0.39 + 0.03 * (k - 25), abs=1e-12)


def converge(heading, omega, bearing, steps=500):
    h, w = heading, omega
    net = 0.0
    for _ in range(steps):
        h1, w1 = orientation_step(h, w, bearing, DT)
        assert abs(w1) <= W_MAX
        assert abs(w1 - w) <= W_DOT * DT * (1 + 1e-12)
        assert -math.pi <= h1 < math.pi
        h, w = h1, w1
        net += w * DT
    return h, w, net


@FAST
@given(
    heading=st.floats(-math.pi, math.pi, exclude_max=True),
    bearing=st.floats(-math.pi, math.pi, exclude_max=True),
    omega=st.floats(-W_MAX, W_MAX),
)
def test_orientation_converges_to_the_bearing(heading, bearing, omega):
    h, w, _ = converge(heading, omega, bearing)
    assert abs(py_wrap(h - bearing)) < 1e-6
    assert abs(w) < 1e-4


@FAST
@given(
    heading=st.floats(-math.pi, math.pi, exclude_max=True),
    bearing=st.floats(-math.pi, math.pi, exclude_max=True),
)
def test_orientation_turns_the_short_way(heading, bearing):
    # from rest, the net rotation is the wrapped error: the short way, never the long way
    err0 = py_wrap(bearing - heading)
    _, _, net = converge(heading, 0.0, bearing)
    assert net == pytest.approx(err0, abs=1e-6)


def test_turning_the_short_way_across_pi():
    # heading 3.0, bearing -3.0: the short way is +0.2832 rad through pi, not -6 rad
    h, w = orientation_step(3.0, 0.0, -3.0, DT)
    assert w == pytest.approx(W_DOT * DT, abs=1e-12)  # positive, ramp-limited
    # keep going: it crosses pi and wraps to just above -pi
    crossed = False
    for _ in range(300):
        h_prev = h
        h, w = orientation_step(h, w, -3.0, DT)
        assert -math.pi <= h < math.pi
        if h_prev > 0 > h:
            crossed = True
    assert crossed
    assert h == pytest.approx(-3.0, abs=1e-6)


def test_physics_step_turns_the_robot_to_the_ball():
    # a stopped ball at bearing 2.0 rad: the robot (at rest) ends up facing it
    s = make_state(bx=2.0 * math.cos(2.0), by=2.0 * math.sin(2.0))
    for _ in range(300):
        assert physics_step(s, 0.0, 0.0, BIG_VMAX) == RUNNING
        assert abs(s[OMEGA]) <= W_MAX
    assert s[HEADING] == pytest.approx(2.0, abs=1e-6)


# --------------------------------------------------------------------------- step order


def test_step_order_heading_uses_new_robot_and_old_ball_position():
    # Robot at the origin moving +y at 1 m/s, ball at (1, 0) rolling +y at 1 m/s.
    # Spec order: robot moves to (0, 0.01), heading aims at the ball *before* it moves,
    # (1, 0): bearing = atan2(-0.01, 1). Other orders give 0, atan2(0.01 - d, 1) or atan2(d, 1)
    # with d = 0.009975 the ball's advance.
    s = make_state(rvy=1.0, bx=1.0, by=0.0, bux=0.0, buy=1.0, bspeed=1.0)
    assert physics_step(s, 0.0, 0.0, BIG_VMAX) == RUNNING
    bearing = math.atan2(-0.01, 1.0)
    assert s[OMEGA] == pytest.approx(GAIN * bearing, rel=1e-12)
    assert s[HEADING] == pytest.approx(GAIN * bearing * DT, rel=1e-12)
    assert s[RY] == pytest.approx(0.01, abs=1e-15)
    assert s[BY] == pytest.approx(0.5 * (1.0 + 0.995) * DT, abs=1e-15)
    assert s[BSPEED] == pytest.approx(0.995, abs=1e-15)


def test_step_order_velocity_before_position():
    # from rest with a = 4: v = 0.04 after the step, and p = v * dt = 0.0004 (not 0)
    s = make_state()
    physics_step(s, 4.0, 0.0, BIG_VMAX)
    assert s[RVX] == pytest.approx(0.04, abs=1e-15)
    assert s[RX] == pytest.approx(0.0004, abs=1e-15)
    # at the cap, the capped velocity moves the robot
    s = make_state(rvx=1.0)
    physics_step(s, 4.0, 0.0, 1.0)
    assert s[RVX] == 1.0
    assert s[RX] == pytest.approx(0.01, abs=1e-15)


def first_touch(s: np.ndarray, steps: int = 100) -> tuple[int, int]:
    for k in range(steps):
        o = physics_step(s, 0.0, 0.0, BIG_VMAX)
        if o != RUNNING:
            return o, k
    return RUNNING, steps


def test_touch_step_ball_moving_in():
    # Robot at rest facing +x; ball on the axis rolling at it at 1 m/s from x0 = 0.26 + 0.055.
    # After n steps it has come D_n = 0.01 n - 0.25 (0.01 n)^2; D_5 = 0.049375 < 0.055 <=
    # D_6 = 0.0591, so the touch is at step k = 5 (time 0.06 s), a contact (rel. speed ~0.97).
    s = make_state(bx=FACE + BALL_R + 0.055, bux=-1.0, bspeed=1.0)
    o, k = first_touch(s)
    assert (o, k) == (CONTACT, 5)
    assert s[BX] == pytest.approx(FACE + BALL_R + 0.055 - 0.0591, abs=1e-12)


@pytest.mark.parametrize("v, outcome", [(0.5, INTERCEPT), (1.0, CONTACT)])
def test_touch_step_robot_moving_in(v, outcome):
    # Ball stopped at 0.26 + 5.5 v dt ahead; the robot (constant v) closes v dt per step, so the
    # gap reaches 0.11 during step k = 5, with relative speed v.
    s = make_state(rvx=v, bx=FACE + BALL_R + 5.5 * v * DT)
    o, k = first_touch(s)
    assert (o, k) == (outcome, 5)
    assert s[RX] == pytest.approx(6 * v * DT, abs=1e-12)


# ------------------------------------------------------------------------ contact geometry


@pytest.mark.parametrize("y", [-0.2, -0.13, 0.0, 0.07, 0.2])
def test_body_distance_face(y):
    for d in (0.0, 0.05, BALL_R, 0.3):
        dist, front = body_distance(FACE + d, y)
        assert front
        assert dist == pytest.approx(d, abs=1e-15)
    # at x = 0.15 + 0.11 the distance is the ball radius: a front touch (up to rounding)
    dist, front = body_distance(FACE + BALL_R, y)
    assert front and dist == pytest.approx(BALL_R, abs=1e-15)


@pytest.mark.parametrize("sign", [-1.0, 1.0])
@pytest.mark.parametrize("alpha_deg", [1.0, 20.0, 45.0, 53.0])
@pytest.mark.parametrize("d", [0.01, 0.1, BALL_R, 0.2])
def test_body_distance_corner(sign, alpha_deg, d):
    # points corner + d (cos a, sin a), 0 < a < atan2(0.2, 0.15) = 53.13 deg: the nearest
    # body point is the corner (0.15, +-0.2)
    a = math.radians(alpha_deg)
    cx, cy = FACE + d * math.cos(a), sign * (HALF_W + d * math.sin(a))
    dist, front = body_distance(cx, cy)
    assert not front
    assert dist == pytest.approx(d, abs=1e-12)


@pytest.mark.parametrize("theta_deg", [54.0, 60.0, 90.0, 135.0, 180.0, -180.0, -100.0, -54.0])
@pytest.mark.parametrize("r", [0.26, 0.3, 0.36, 0.5])
def test_body_distance_round_part(theta_deg, r):
    t = math.radians(theta_deg)
    dist, front = body_distance(r * math.cos(t), r * math.sin(t))
    assert not front
    assert dist == pytest.approx(r - RADIUS, abs=1e-12)


def test_body_distance_matches_brute_force_distance():
    # Independent check: distance to a dense sampling of the body's boundary.
    rng = np.random.default_rng(12345)
    pts = rng.uniform(-0.7, 0.7, size=(3000, 2))
    r = np.hypot(pts[:, 0], pts[:, 1])
    outside = ~((r <= RADIUS) & (pts[:, 0] <= FACE))
    pts = pts[outside][:600]
    th0 = math.acos(FACE / RADIUS)
    th = np.linspace(th0, 2 * math.pi - th0, 8000)
    arc = np.stack([RADIUS * np.cos(th), RADIUS * np.sin(th)], axis=1)
    fy = np.linspace(-HALF_W, HALF_W, 3000)
    face = np.stack([np.full_like(fy, FACE), fy], axis=1)
    boundary = np.concatenate([arc, face])
    brute = np.min(
        np.hypot(pts[:, None, 0] - boundary[None, :, 0], pts[:, None, 1] - boundary[None, :, 1]),
        axis=1,
    )
    got = np.array([body_distance(x, y)[0] for x, y in pts])
    assert np.allclose(got, brute, atol=2e-4, rtol=0)
    assert np.allclose(exact_distance(pts[:, 0], pts[:, 1]), brute, atol=2e-4, rtol=0)
    fronts = np.array([body_distance(x, y)[1] for x, y in pts])
    expected_front = (pts[:, 0] >= FACE) & (np.abs(pts[:, 1]) <= HALF_W)
    assert np.array_equal(fronts, expected_front)


M = 1e-6  # margin from a boundary, far above the solver's residual


def polar(r: float, t: float) -> tuple[float, float]:
    return r * math.cos(t), r * math.sin(t)


@pytest.mark.parametrize(
    "c, outcome",
    [
        # front face: touch just inside 0.11, none just outside; zero relative speed -> intercept
        ((FACE + BALL_R - M, 0.0), INTERCEPT),
        ((FACE + BALL_R - M, 0.2 - M), INTERCEPT),
        ((FACE + BALL_R - M, -0.2 + M), INTERCEPT),
        ((FACE + BALL_R - M, 0.1), INTERCEPT),
        ((FACE + BALL_R + M, 0.0), RUNNING),
        ((FACE + BALL_R + M, 0.19), RUNNING),
        ((FACE + BALL_R + M, -0.19), RUNNING),
        # beyond the face's edge: the corner decides, and it is never a front touch
        ((0.25, 0.21), CONTACT),
        ((0.25, -0.21), CONTACT),
        ((FACE + (BALL_R - M) * math.cos(0.5), 0.2 + (BALL_R - M) * math.sin(0.5)), CONTACT),
        ((FACE + (BALL_R + M) * math.cos(0.5), 0.2 + (BALL_R + M) * math.sin(0.5)), RUNNING),
        ((FACE + (BALL_R - M) * math.cos(0.8), -0.2 - (BALL_R - M) * math.sin(0.8)), CONTACT),
        ((FACE + (BALL_R + M) * math.cos(0.8), -0.2 - (BALL_R + M) * math.sin(0.8)), RUNNING),
        # round part: sides, back, and the front-side where x >= 0.15 but the ray is on the arc
        ((0.0, RADIUS + BALL_R - M), CONTACT),
        ((0.0, RADIUS + BALL_R + M), RUNNING),
        ((0.0, -(RADIUS + BALL_R - M)), CONTACT),
        # (just off the axis behind: straight behind, the turn's direction is a tie)
        (polar(RADIUS + BALL_R - M, math.pi - 0.05), CONTACT),
        (polar(RADIUS + BALL_R + M, math.pi - 0.05), RUNNING),
        (polar(RADIUS + BALL_R - M, 2.4), CONTACT),
        (polar(RADIUS + BALL_R + M, 2.4), RUNNING),
        (polar(RADIUS + BALL_R - M, -1.2), CONTACT),
        (polar(RADIUS + BALL_R + M, -1.2), RUNNING),
        ((0.358 * math.cos(math.pi / 3), 0.358 * math.sin(math.pi / 3)), CONTACT),
        ((0.358 * math.cos(math.pi / 3), -0.358 * math.sin(math.pi / 3)), CONTACT),
    ],
)
def test_contact_regions_through_physics_step(c, outcome):
    o, s = one_step_at(*c)
    got = robot_frame(s)
    assert got == pytest.approx(c, abs=1e-9)  # the ball is where the case says
    assert o == outcome


@pytest.mark.parametrize(
    "robot_v, ball_v, outcome",
    [
        # (robot velocity, ball velocity after the step) in the world frame, robot facing +x
        ((0.6 - 1e-9, 0.0), (0.0, 0.0), INTERCEPT),
        ((0.6 + 1e-9, 0.0), (0.0, 0.0), CONTACT),
        ((0.35, 0.0), (-0.2, 0.0), INTERCEPT),  # |-0.2 - 0.35| = 0.55
        ((0.45, 0.0), (-0.2, 0.0), CONTACT),  # 0.65
        ((0.5, 0.0), (0.0, 0.5), CONTACT),  # each speed <= 0.6 but |difference| = 0.707
        ((0.0, 0.3), (-0.2, 0.0), INTERCEPT),  # sqrt(0.04 + 0.09) = 0.36
        ((0.0, 0.5), (-0.4, 0.0), CONTACT),  # sqrt(0.16 + 0.25) = 0.64
        ((0.2, 0.0), (0.0, 0.0), INTERCEPT),
    ],
)
def test_intercept_needs_low_relative_speed(robot_v, ball_v, outcome):
    # Ball ends the step 0.108 m in front of the face (margin 2 mm >> the step's turn).
    vb = math.hypot(*ball_v)
    u = (ball_v[0] / vb, ball_v[1] / vb) if vb > 0 else (1.0, 0.0)
    sp0 = vb + DECEL * DT if vb > 0 else 0.0
    adv = 0.5 * (sp0 + vb) * DT
    end = (robot_v[0] * DT + FACE + BALL_R - 0.002, robot_v[1] * DT + 0.0)
    s = make_state(
        rvx=robot_v[0],
        rvy=robot_v[1],
        bx=end[0] - u[0] * adv,
        by=end[1] - u[1] * adv,
        bux=u[0],
        buy=u[1],
        bspeed=sp0,
    )
    o = physics_step(s, 0.0, 0.0, BIG_VMAX)
    cx, cy = robot_frame(s)
    assert cx == pytest.approx(FACE + BALL_R - 0.002, abs=5e-4)
    assert abs(cy) < 0.01
    assert s[BSPEED] == pytest.approx(vb, abs=1e-12)
    assert o == outcome


@pytest.mark.parametrize(
    "c", [(0.0, 0.35), (0.0, -0.35), (-0.35, 0.0), (-0.25, -0.25), (0.25, 0.205), (0.2, -0.28)]
)
@pytest.mark.parametrize("rel", [(0.0, 0.0), (0.3, 0.0), (0.0, -0.3)])
def test_side_and_back_touch_is_never_an_intercept(c, rel):
    # robot and ball both still (or slowly moving): relative speed <= 0.6, but not the face
    o, s = one_step_at(*c)
    assert o == CONTACT
    # with a slow relative velocity too: ball stopped, robot drifting by `rel`
    s = make_state(rvx=rel[0], rvy=rel[1], bx=c[0] + rel[0] * DT, by=c[1] + rel[1] * DT)
    assert physics_step(s, 0.0, 0.0, BIG_VMAX) == CONTACT


# ----------------------------------------------------------------------------- tunnelling


def line_state(psi: float, b: float, heading0: float | None, v_robot: float = 0.0):
    """A ball at 6 m/s relative speed on a line with offset b from the robot centre.

    The ball rolls along u = (cos psi, sin psi) at 6 - v_robot; the robot drives at v_robot
    straight against it (-u), so the relative motion is a straight line in the robot's
    (translating) frame. By default the robot faces the ball's start.
    """
    u = np.array([math.cos(psi), math.sin(psi)])
    nrm = np.array([-u[1], u[0]])
    start = b * nrm - 1.2 * u
    if heading0 is None:
        heading0 = math.atan2(start[1], start[0])
    return make_state(
        rvx=-v_robot * u[0],
        rvy=-v_robot * u[1],
        heading=heading0,
        bx=start[0],
        by=start[1],
        bux=u[0],
        buy=u[1],
        bspeed=6.0 - v_robot,
    )


def run_line(psi: float, b: float, heading0: float | None, v_robot: float = 0.0):
    """Run a line step by step: the outcome, the touch step, and the ball's robot-frame
    positions before the first step and after each step."""
    s = line_state(psi, b, heading0, v_robot)
    pts = [robot_frame(s)]
    for k in range(60):
        o = physics_step(s, 0.0, 0.0, BIG_VMAX)
        pts.append(robot_frame(s))
        if o != RUNNING:
            return o, k, np.array(pts), s
    return RUNNING, None, np.array(pts), s


def polyline_min_distance(pts: np.ndarray) -> float:
    """Smallest distance to the body along the straight segments between samples (>= true)."""
    t = np.linspace(0.0, 1.0, 65)[None, :, None]
    seg = pts[:-1, None, :] + t * (pts[1:, None, :] - pts[:-1, None, :])
    return float(exact_distance(seg[..., 0], seg[..., 1]).min())


def check_line(psi, b, heading0, v_robot):
    o, k, pts, s = run_line(psi, b, heading0, v_robot)
    d = exact_distance(pts[:, 0], pts[:, 1])
    # world-frame facts that do not depend on the heading: the body contains the disc of
    # radius 0.15 and lies inside the disc of radius 0.25 about the centre
    if abs(b) <= FACE + 0.10:
        assert o != RUNNING, (psi, b)
    if abs(b) > RADIUS + BALL_R + 1e-3:
        assert o == RUNNING, (psi, b)
    if o == RUNNING:
        # no tunnelling: every sample is out of reach, and the path never came within 0.10
        assert np.all(d > BALL_R)
        assert polyline_min_distance(pts) > 0.10, (psi, b, heading0)
    else:
        assert o == CONTACT  # relative speed ~6 m/s: never an intercept
        assert d[-1] <= BALL_R + 1e-12
        assert np.all(d[:-1] > BALL_R - 1e-12)
        # the ball stops where the kernel found it
        assert len(pts) == k + 2
    return o


def test_no_tunnelling_grid():
    touched = 0
    for psi in np.linspace(-math.pi, math.pi, 12, endpoint=False):
        for b in np.linspace(-0.45, 0.45, 37):
            touched += check_line(float(psi), float(b), None, 0.0) != RUNNING
    # |b| <= 0.25 (21 offsets) must touch, |b| > 0.361 (8 offsets) must not
    assert 12 * 21 <= touched <= 12 * (37 - 8)


def test_no_tunnelling_random_lines():
    rng = np.random.default_rng(7)
    kinds = set()
    for _ in range(300):
        psi = float(rng.uniform(-math.pi, math.pi))
        b = float(rng.uniform(-0.42, 0.42))
        heading = float(rng.uniform(-math.pi, math.pi))
        v_robot = float(rng.choice([0.0, 1.0, 2.5]))
        kinds.add(check_line(psi, b, heading, v_robot))
    assert kinds == {RUNNING, CONTACT}


def test_no_tunnelling_through_the_cycle_kernel():
    # the same lines run as one batch through the cycle kernel: the same touches, same steps
    lines = [
        (float(psi), float(b), v_robot)
        for psi in np.linspace(-math.pi, math.pi, 8, endpoint=False)
        for b in np.linspace(-0.4, 0.4, 33)
        for v_robot in (0.0, 2.5)
    ]
    states = np.array([line_state(psi, b, None, v) for psi, b, v in lines])
    outcome = np.zeros(len(lines), dtype=np.int8)
    end = np.full(len(lines), -1, dtype=np.int64)
    acc = np.zeros((len(lines), 2))
    for c in range(16):  # 64 steps: every ball is far past the robot by then
        advance_cycle(states, acc, BIG_VMAX, outcome, end, 4 * c, 10**6)
    for i, (psi, b, v) in enumerate(lines):
        o, k, _, s = run_line(psi, b, None, v)
        assert outcome[i] == o, (psi, b, v)
        if o != RUNNING:
            assert end[i] == k
            assert np.array_equal(states[i], s)
        if abs(b) <= FACE + 0.10:
            assert outcome[i] == CONTACT
        if abs(b) > RADIUS + BALL_R + 1e-3:
            assert outcome[i] == RUNNING


@FAST
@given(
    psi=st.floats(-math.pi, math.pi),
    b=st.floats(-0.4, 0.4),
    heading=st.floats(-math.pi, math.pi, exclude_max=True),
)
def test_no_tunnelling_hypothesis(psi, b, heading):
    check_line(psi, b, heading, 0.0)


def test_timeout_code_is_the_cycle_kernels():
    # the cycle kernel stops at max_steps with TIMEOUT and the last step's index
    states = make_state(bx=1e4)[None, :].copy()
    outcome = np.zeros(1, dtype=np.int8)
    end = np.full(1, -1, dtype=np.int64)
    left = 1
    first = 0
    while left:
        left = advance_cycle(states, np.zeros((1, 2)), BIG_VMAX, outcome, end, first, 10)
        first += 4
    assert outcome[0] == TIMEOUT
    assert end[0] == 9
    assert first == 12  # 10 steps end inside the third cycle


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_speed_limit_binds_just_over_it_and_not_at_or_under_it(sign):
    """The velocity step takes its root only where the limit may bind (over 0.9999 of it
    squared): a speed just under the limit, inside that band, is left alone; one at it too;
    one just over it is scaled to it, whichever the direction."""
    from tribots.core.model import robot_velocity_step_dt

    v_max = 2.5
    for factor, scaled in ((0.99990, False), (0.999999, False), (1.0, False), (1.00001, True)):
        v = sign * v_max * factor
        vx, vy = robot_velocity_step_dt(v * 0.6, v * 0.8, 0.0, 0.0, v_max, 0.01)
        if scaled:
            assert math.hypot(vx, vy) == pytest.approx(v_max, rel=1e-15)
            assert math.copysign(1.0, vx) == sign
        else:
            assert (vx, vy) == (v * 0.6, v * 0.8)


@pytest.mark.parametrize("angle", [0.0, 1.0, -2.5])
def test_out_of_reach_at_the_touch_radius(angle):
    """A ball centre just beyond body radius + ball radius cannot touch; at or just inside it
    the touch test must look (any direction)."""
    from tribots.core.constants import BALL_RADIUS, ROBOT_RADIUS
    from tribots.core.contact import out_of_reach

    r = ROBOT_RADIUS + BALL_RADIUS
    c, s = math.cos(angle), math.sin(angle)
    assert out_of_reach(r * 1.000001 * c, r * 1.000001 * s)
    assert not out_of_reach(r * c, r * s)
    assert not out_of_reach(r * 0.999999 * c, r * 0.999999 * s)
