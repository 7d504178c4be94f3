"""Hand-coded controllers on state rows: ``naive`` (the paper's reference strategy) and ``catch``.

They are numba kernels over rows in the layout of :mod:`tribots.core.state`, so that the simulator's
batch scorer (``sim.baselines``) and the behaviours on the robot run the very same code.
``naive`` is defined exactly by the spec so that its figures compare anywhere; ``catch`` is our
own interceptor and the bar the learned policy is held against.
"""

import math

import numpy as np
from numba import njit

from tribots.core.constants import (
    A_MAX,
    BALL_DECEL,
    BALL_RADIUS,
    CONTACT_FRONT_DISTANCE,
    CYCLE_DT,
    INTERCEPT_MAX_REL_SPEED,
    PHYSICS_DT,
    ROBOT_RADIUS,
)
from tribots.core.state import BSPEED, BUX, BUY, BX, BY, RVX, RVY, RX, RY


@njit(cache=True)
def naive_acceleration(
    dx: float, dy: float, vx: float, vy: float, v_max: float
) -> tuple[float, float]:
    """The naive strategy's law: drive at ``v_max`` towards a ball ``(dx, dy)`` away.

    Desired velocity ``v_max`` towards the ball (zero on top of it); acceleration
    ``(v_des - v) / dt`` from the robot's velocity ``(vx, vy)``, clipped to ``A_MAX`` (``dt``
    is the physics step, as the spec defines it). Every naive controller uses this one.
    """
    d = math.sqrt(dx * dx + dy * dy)
    if d > 0.0:
        vdx = v_max * dx / d
        vdy = v_max * dy / d
    else:
        vdx = 0.0
        vdy = 0.0
    ax = (vdx - vx) / PHYSICS_DT
    ay = (vdy - vy) / PHYSICS_DT
    a = math.sqrt(ax * ax + ay * ay)
    if a > A_MAX:
        ax *= A_MAX / a
        ay *= A_MAX / a
    return ax, ay


@njit(cache=True)
def naive_kernel(obs: np.ndarray, active: np.ndarray, v_max: float, out: np.ndarray) -> None:
    """Drive at ``v_max`` straight at the ball's current centre (:func:`naive_acceleration`),
    the acceleration held for the cycle."""
    for i in range(obs.shape[0]):
        if not active[i]:
            out[i, 0] = 0.0
            out[i, 1] = 0.0
            continue
        ax, ay = naive_acceleration(
            obs[i, BX] - obs[i, RX], obs[i, BY] - obs[i, RY], obs[i, RVX], obs[i, RVY], v_max
        )
        out[i, 0] = ax
        out[i, 1] = ay


# ----------------------------------------------------------------------------------------------
# catch: receding-horizon rendezvous with the rolling ball
#
# Every control cycle the planner looks for the earliest meeting time T (on a grid of CYCLE_DT,
# up to the preset's episode length) at which a linear-in-time acceleration a(t) = a0 + a1 t can
# bring the robot to where the ball's centre, predicted with the model's constant deceleration,
# touches the middle of the front face (CONTACT_FRONT_DISTANCE from the robot centre along the
# approach direction d), moving with the ball's velocity plus CATCH_CLOSING_SPEED along d. A plan
# is feasible if |a| <= A_MAX at both ends (the norm of a linear vector function is convex, so
# its ends bound it), the speed at sample times stays within CATCH_SPEED_SLACK * v_max, and the
# ball does not meet the body on the way (not within CATCH_CLEAR_RADIUS, and within
# CATCH_SIDE_RADIUS only in front of it). The search takes coarse steps of CATCH_COARSE cycles,
# checking only the acceleration there, and refines the steps before any coarse step that is
# nearly feasible. The feasible plan's a0 is commanded; if there is none, full acceleration
# along the least violating plan. Two approach directions are tried: against the ball's motion
# (get onto its path and let it roll in) and along the line from the robot to where the ball
# will be at T (the only one for a ball at rest).
# Within CATCH_TERMINAL_GAP of a touch a velocity tracker takes over: the ball's velocity plus
# CATCH_TERMINAL_CLOSING_SPEED towards the ball, so that the timing errors of the last plan do
# not show in the relative speed at the touch.
# With delays the caller predicts the rows to the time the command takes effect
# (tribots.core.latency), after catch_directions and before catch_planned.

CATCH_CLOSING_SPEED = 0.35
"""Speed (m/s) at which a plan has the ball close on the front face at the meeting time."""
CATCH_TERMINAL_GAP = 0.12
"""Ball-to-face gap (m) below which the final approach is a velocity tracker, not a plan."""
CATCH_TERMINAL_CLOSING_SPEED = 0.45
"""Closing speed (m/s) of the final approach; it must stay below ``INTERCEPT_MAX_REL_SPEED``."""
CATCH_TERMINAL_TIME = 0.1
"""Time constant (s) of the final approach's velocity tracking."""
CATCH_COARSE = 4
"""Meeting times are searched in steps of ``CATCH_COARSE * CYCLE_DT``, then refined."""
CATCH_NEAR = 1.3
"""A coarse step whose plan violates the limits by less than this factor is refined."""
CATCH_SPEED_SLACK = 1.25
"""Factor by which a plan's speed may exceed v_max between its ends (the physics caps it)."""
CATCH_SAMPLE_DT = 0.15
"""Largest time (s) between the samples at which a plan's path and speed are checked."""
CATCH_MIN_SAMPLES = 4
CATCH_CLEAR_RADIUS = ROBOT_RADIUS
"""A plan may not bring the ball centre this close (m) to the robot centre before its end."""
CATCH_SIDE_RADIUS = ROBOT_RADIUS + BALL_RADIUS + 0.06
"""Within this distance (m) the ball must lie in the approach cone, or it would hit the side."""
CATCH_SIDE_COS = 0.8
"""Cosine of the half-angle of that cone."""

assert CATCH_CLOSING_SPEED < INTERCEPT_MAX_REL_SPEED
assert CATCH_TERMINAL_CLOSING_SPEED < INTERCEPT_MAX_REL_SPEED


@njit(cache=True)
def _catch_plan(
    px: float,
    py: float,
    vx: float,
    vy: float,
    bx: float,
    by: float,
    ux: float,
    uy: float,
    s: float,
    v_max: float,
    T: float,
    k: int,
    bound: float,
    full: bool,
) -> tuple[float, float, float]:
    """Plan to meet the ball at time ``T`` from approach direction ``k``.

    ``k = 0``: against the ball's direction of motion ``u`` (unit, or zero for a ball at rest);
    ``k = 1``: along the line from the robot to the ball's position at ``T``. Returns
    ``(violation, a0x, a0y)``: the violation is the largest ratio of a planned quantity to its
    limit (<= 1 is feasible) and ``a0`` the plan's acceleration now. ``full=False`` checks only
    the speed at ``T`` and the acceleration, not the samples inside the plan. Once the
    violation exceeds ``bound`` the plan is abandoned: the violation so far (a lower bound)
    comes back with a zero acceleration.
    """
    # ball at T (constant deceleration until it stops)
    ts = s / BALL_DECEL
    if T < ts:
        dist = s * T - 0.5 * BALL_DECEL * T * T
        sT = s - BALL_DECEL * T
    else:
        dist = 0.5 * s * ts
        sT = 0.0
    btx = bx + ux * dist
    bty = by + uy * dist
    if k == 0:
        dx = -ux
        dy = -uy
    else:
        ex = btx - px
        ey = bty - py
        en = math.sqrt(ex * ex + ey * ey)
        if en < 1e-9:
            return math.inf, 0.0, 0.0
        dx = ex / en
        dy = ey / en
    # the target: front face on the ball, the ball's velocity plus a closing speed along d
    tvx = ux * sT + CATCH_CLOSING_SPEED * dx
    tvy = uy * sT + CATCH_CLOSING_SPEED * dy
    viol = math.sqrt(tvx * tvx + tvy * tvy) / v_max
    if viol > bound:
        return viol, 0.0, 0.0
    dpx = btx - CONTACT_FRONT_DISTANCE * dx - px - vx * T
    dpy = bty - CONTACT_FRONT_DISTANCE * dy - py - vy * T
    dvx = tvx - vx
    dvy = tvy - vy
    # a(t) = a0 + a1 t with p(T), v(T) on target: a0 = (6 dp - 2 dv T) / T^2,
    # a(T) = (4 dv T - 6 dp) / T^2
    iT2 = 1.0 / (T * T)
    a0x = (6.0 * dpx - 2.0 * dvx * T) * iT2
    a0y = (6.0 * dpy - 2.0 * dvy * T) * iT2
    aTx = (4.0 * dvx * T - 6.0 * dpx) * iT2
    aTy = (4.0 * dvy * T - 6.0 * dpy) * iT2
    a2 = max(a0x * a0x + a0y * a0y, aTx * aTx + aTy * aTy)
    viol = max(viol, math.sqrt(a2) / A_MAX)
    if viol > bound:
        return viol, 0.0, 0.0
    if not full:
        return viol, a0x, a0y
    a1x = (aTx - a0x) / T
    a1y = (aTy - a0y) / T
    # speed and path at sample times inside the plan (square roots only where they matter)
    ns = max(CATCH_MIN_SAMPLES, int(T / CATCH_SAMPLE_DT) + 1)
    v_lim = CATCH_SPEED_SLACK * v_max
    for j in range(1, ns):
        t = T * j / ns
        wx = vx + (a0x + 0.5 * a1x * t) * t
        wy = vy + (a0y + 0.5 * a1y * t) * t
        w2 = wx * wx + wy * wy
        if w2 > (viol * v_lim) ** 2:
            viol = math.sqrt(w2) / v_lim
        qx = px + (vx + (0.5 * a0x + a1x * t / 6.0) * t) * t
        qy = py + (vy + (0.5 * a0y + a1y * t / 6.0) * t) * t
        if t < ts:
            dj = s * t - 0.5 * BALL_DECEL * t * t
        else:
            dj = 0.5 * s * ts
        rx = bx + ux * dj - qx
        ry = by + uy * dj - qy
        r2 = rx * rx + ry * ry
        if r2 < CATCH_SIDE_RADIUS * CATCH_SIDE_RADIUS:
            rn = math.sqrt(r2)
            if rx * dx + ry * dy < CATCH_SIDE_COS * rn:
                viol = max(viol, 1.0 + (CATCH_SIDE_RADIUS - rn))
            if rn < CATCH_CLEAR_RADIUS:
                viol = max(viol, 1.0 + (CATCH_CLEAR_RADIUS - rn))
        if viol > bound:
            return viol, 0.0, 0.0
    return viol, a0x, a0y


@njit(cache=True)
def catch_directions(obs: np.ndarray, active: np.ndarray, out: np.ndarray) -> None:
    """``out`` = the rows of ``obs`` as ``catch`` plans on them: the ball's direction of motion
    made unit, or zero with the speed for a ball without one. Non-finite rows are copied as
    they are (the planner commands nothing for them).

    A caller that predicts the rows to command time (:mod:`tribots.core.latency`) does it on
    these, so that the prediction and the plan use the very same direction.
    """
    # the rows copied element by element: a slice copy compiles numba's shape error message
    # (about 4 s on a fresh cache); the check is the one the slice copy made
    m = obs.shape[1]
    if out.shape[1] != m:
        raise ValueError("catch_directions: out's rows are not obs's")
    for i in range(obs.shape[0]):
        for j in range(m):
            out[i, j] = obs[i, j]
        if not active[i]:
            continue
        o = obs[i]
        ux = o[BUX]
        uy = o[BUY]
        s = o[BSPEED]
        if not math.isfinite(o[RX] + o[RY] + o[RVX] + o[RVY] + o[BX] + o[BY] + ux + uy + s):
            continue
        un = math.sqrt(ux * ux + uy * uy)
        if un > 1e-12 and s > 0.0:
            out[i, BUX] = ux / un
            out[i, BUY] = uy / un
        else:
            out[i, BUX] = 0.0
            out[i, BUY] = 0.0
            out[i, BSPEED] = 0.0


@njit(cache=True)
def catch_kernel(
    obs: np.ndarray,
    active: np.ndarray,
    v_max: float,
    horizon: float,
    out: np.ndarray,
) -> None:
    """Commands of the ``catch`` policy for every active row of ``obs`` into ``out``.

    The rows are the state the command is for (with delays: predicted to the moment it takes
    effect, by the caller). ``horizon`` is the latest meeting time considered (s).
    """
    rows = np.empty_like(obs)
    catch_directions(obs, active, rows)
    catch_planned(rows, active, v_max, horizon, out)


@njit(cache=True)
def catch_planned(
    rows: np.ndarray,
    active: np.ndarray,
    v_max: float,
    horizon: float,
    out: np.ndarray,
) -> None:
    """:func:`catch_kernel` on rows that :func:`catch_directions` made (and a caller may have
    predicted since): the plan without the directions made unit again."""
    step = CATCH_COARSE * CYCLE_DT
    full = bool(1)  # plain bools, not literals: one compiled _catch_plan (True/False made two)
    coarse = not full
    n_coarse = max(1, int(math.ceil(horizon / step - 1e-9)))
    for i in range(rows.shape[0]):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
        if not active[i]:
            continue
        px = rows[i, RX]
        py = rows[i, RY]
        vx = rows[i, RVX]
        vy = rows[i, RVY]
        bx = rows[i, BX]
        by = rows[i, BY]
        ux = rows[i, BUX]
        uy = rows[i, BUY]
        s = rows[i, BSPEED]
        if not math.isfinite(px + py + vx + vy + bx + by + ux + uy + s):
            continue
        rx = bx - px
        ry = by - py
        dist = math.sqrt(rx * rx + ry * ry)
        if dist < CONTACT_FRONT_DISTANCE + CATCH_TERMINAL_GAP:
            # final approach: hold the ball's velocity plus a closing speed towards it
            ex = rx / dist if dist > 1e-9 else 0.0
            ey = ry / dist if dist > 1e-9 else 0.0
            decel = BALL_DECEL if s > 0.0 else 0.0
            ax = (
                -decel * ux
                + (ux * s + CATCH_TERMINAL_CLOSING_SPEED * ex - vx) / CATCH_TERMINAL_TIME
            )
            ay = (
                -decel * uy
                + (uy * s + CATCH_TERMINAL_CLOSING_SPEED * ey - vy) / CATCH_TERMINAL_TIME
            )
        else:
            k0 = 0 if s > 0.0 else 1  # a ball at rest has no direction of motion to face
            best = math.inf
            ax = 0.0
            ay = 0.0
            found = False
            # earliest feasible meeting time: coarse steps, refined where nearly feasible
            for it in range(n_coarse):
                tc = step * (it + 1)
                cv = math.inf
                for k in range(k0, 2):
                    cv = min(
                        cv,
                        _catch_plan(
                            px, py, vx, vy, bx, by, ux, uy, s, v_max, tc, k, CATCH_NEAR, coarse
                        )[0],
                    )
                if cv > CATCH_NEAR:
                    continue
                for f in range(CATCH_COARSE - 1, -1, -1):
                    T = tc - f * CYCLE_DT
                    for k in range(k0, 2):
                        viol, a0x, a0y = _catch_plan(
                            px, py, vx, vy, bx, by, ux, uy, s, v_max, T, k, 1.0, full
                        )
                        if viol <= 1.0 and viol < best:
                            best = viol
                            ax = a0x
                            ay = a0y
                            found = True
                    if found:
                        break
                if found:
                    break
            if not found:
                # nothing feasible: full acceleration along the least violating plan
                for it in range(n_coarse - 1, -1, -1):
                    T = step * (it + 1)
                    for k in range(k0, 2):
                        viol, a0x, a0y = _catch_plan(
                            px, py, vx, vy, bx, by, ux, uy, s, v_max, T, k, best, coarse
                        )
                        if viol < best:
                            best = viol
                            ax = a0x
                            ay = a0y
                a = math.sqrt(ax * ax + ay * ay)
                if a > 0.0:
                    ax *= A_MAX / a
                    ay *= A_MAX / a
        a = math.sqrt(ax * ax + ay * ay)
        if not math.isfinite(a):
            continue
        if a > A_MAX:
            ax *= A_MAX / a
            ay *= A_MAX / a
        out[i, 0] = ax
        out[i, 1] = ay
