"""Robot filter: vision pose fused with odometry, the issued commands as the known input.

The robot is three independent axes (x, y, heading), each a two-state filter (position and
rate) measured directly: the pose gives the positions, odometry the rates. The axes only meet
in the speed limit and in the orientation controller, both of which act on the mean, not on
the covariance. So the filter is written out in closed form per axis on plain floats: for
2x2 matrices numpy's per-call cost is several times the arithmetic, and the whole update
must stay well inside its budget.

The mean moves with the reference model's motion law (:func:`tribots.core.model.motion_dt`, the
simulator's step for any step length): the commanded acceleration (clipped to ``a_max``,
speed clipped to ``v_max``), integrated in steps of at most ``max_step`` as the simulator
does, and, in the forward prediction to command time, the orientation controller turning the
robot towards the ball. Which command acts when comes from :class:`CommandLog`; before the
first command takes effect the acceleration is zero, as on the simulator.

The stepping and the filter's arithmetic are numba kernels on one row of floats (mean and
covariances) and on the command log's rows: called from Python once per frame and once per
estimate, where a Python loop calling compiled steps paid the call overhead every step.
"""

import math

import numpy as np
from numba import njit

from tribots.core.model import motion_dt, robot_velocity_step_dt, wrap_angle
from tribots.core.types import DriveCommand
from worldmodel.config import WorldModelConfig

Ball = tuple[float, float, float, float]
"""Ball position and velocity (x, y, vx, vy) the orientation controller aims at."""


_ROWS = 64
"""Initial capacity of the command log's buffer."""


@njit(cache=True)
def _acting(rows: np.ndarray, lo: int, hi: int, t: float) -> int:
    """Index of the last command taking effect at or before ``t`` (``lo - 1`` if none)."""
    # binary search over rows[lo:hi, 0], which is sorted: bisect_right - 1
    a, b = lo, hi
    while a < b:
        m = (a + b) // 2
        if t < rows[m, 0]:
            b = m
        else:
            a = m + 1
    return a - 1


@njit(cache=True)
def _segment(
    rows: np.ndarray, lo: int, hi: int, k: int, t: float, t1: float
) -> tuple[float, float, float, bool]:
    """End, ax, ay, brake of the piece of constant command ``k`` starting at ``t``, up to
    ``t1`` (command ``lo - 1``: none has acted yet, zero acceleration)."""
    end = min(rows[k + 1, 0], t1) if k + 1 < hi else t1
    if k < lo:
        return end, 0.0, 0.0, False
    return end, rows[k, 1], rows[k, 2], rows[k, 3] != 0.0


class CommandLog:
    """The commands issued, keyed by the time they take effect (issue time + dead time).

    They are kept as rows ``(t_effect, ax, ay, brake)`` of ``rows[lo:hi]``, sorted by time,
    for the compiled :func:`propagate` to read without conversion.
    """

    def __init__(self, config: WorldModelConfig) -> None:
        self.cfg = config
        self.rows = np.zeros((min(_ROWS, config.max_commands + 1), 4))
        v_max = config.v_max if config.v_max is not None else math.inf
        self.motion = np.array(
            [v_max, config.a_max, config.ball_decel, config.max_step, config.max_horizon]
        )
        """How the robot moves under the commands: v_max, a_max, ball_decel, max_step and
        max_horizon of the config."""
        self.lo = 0
        self.hi = 0
        self.t_issued = -math.inf
        self.accepted = 0
        self.dropped = 0

    @property
    def t_effect(self) -> list[float]:
        """Times the commands take effect, oldest first."""
        return self.rows[self.lo : self.hi, 0].tolist()

    @property
    def acc(self) -> list[tuple[float, float, bool]]:
        """``(ax, ay, brake)`` of each command, as in :attr:`t_effect`."""
        return [(ax, ay, b != 0.0) for ax, ay, b in self.rows[self.lo : self.hi, 1:].tolist()]

    def add(self, cmd: DriveCommand, t: float) -> bool:
        """Log ``cmd`` issued at ``t``; False (and counted) if it cannot be used."""
        try:
            ax, ay, brake, t = float(cmd.ax), float(cmd.ay), bool(cmd.brake), float(t)
        except (AttributeError, TypeError, ValueError):
            self.dropped += 1
            return False
        if not (math.isfinite(t) and t >= self.t_issued):
            self.dropped += 1
            return False
        if not brake and not (math.isfinite(ax) and math.isfinite(ay)):
            self.dropped += 1
            return False
        if brake:
            ax = ay = 0.0
        a = math.hypot(ax, ay)
        if math.isinf(a):
            # the squares overflowed: scale down first to keep the direction, as the sim does
            m = max(abs(ax), abs(ay))
            ax, ay = ax / m, ay / m
            a = math.hypot(ax, ay)
        if a > self.cfg.a_max:
            ax, ay = ax / a * self.cfg.a_max, ay / a * self.cfg.a_max
        te = t + self.cfg.command_dead_time
        rows, hi = self.rows, self.hi
        if hi > self.lo and te == rows[hi - 1, 0]:
            # two commands in one instant: the later one is what the drive ends up with
            hi -= 1
        elif hi == len(rows):
            rows = self._make_room()
            hi = self.hi
        rows[hi] = (te, ax, ay, 1.0 if brake else 0.0)
        self.hi = hi = hi + 1
        if hi - self.lo > self.cfg.max_commands:
            self.lo += 1
        self.t_issued = t
        self.accepted += 1
        return True

    def _make_room(self) -> np.ndarray:
        # move the live rows to the front, in a buffer twice as large if they fill half of it
        n = self.hi - self.lo
        live = self.rows[self.lo : self.hi].copy()
        if 2 * n > len(self.rows):
            self.rows = np.zeros((2 * len(self.rows), 4))
        self.rows[:n] = live
        self.lo, self.hi = 0, n
        return self.rows

    def forget_before(self, t: float) -> None:
        """Drop commands superseded before ``t``: nothing will be asked about earlier times."""
        k = _acting(self.rows, self.lo, self.hi, t)
        if k > self.lo:
            self.lo = k

    def segments(self, t0: float, t1: float) -> list[tuple[float, float, float, bool]]:
        """Pieces ``(duration, ax, ay, brake)`` of constant command covering ``[t0, t1]``."""
        rows, lo, hi = self.rows, self.lo, self.hi
        k = _acting(rows, lo, hi, t0)
        out = []
        t = t0
        while t < t1:
            end, ax, ay, brake = _segment(rows, lo, hi, k, t, t1)
            out.append((end - t, ax, ay, brake))
            t = end
            k += 1
        return out


@njit(cache=True)
def _brake_step(vx: float, vy: float, dv: float) -> tuple[float, float]:
    # braking: the speed falls by dv towards rest along the direction of motion
    v = math.hypot(vx, vy)
    if v <= dv:
        return 0.0, 0.0
    return vx - vx / v * dv, vy - vy / v * dv


@njit(cache=True)
def _propagate(
    x: float,
    y: float,
    h: float,
    vx: float,
    vy: float,
    w: float,
    t0: float,
    t1: float,
    rows: np.ndarray,
    lo: int,
    hi: int,
    motion: np.ndarray,
    has_ball: bool,
    bx: float,
    by: float,
    bux: float,
    buy: float,
    bs: float,
) -> tuple[float, float, float, float, float, float]:
    # propagate on scalars (see there): rows[lo:hi] is the command log, motion its
    # CommandLog.motion, the ball is position, unit direction of motion and speed
    v_max, a_max, decel, max_step, max_horizon = (
        motion[0],
        motion[1],
        motion[2],
        motion[3],
        motion[4],
    )
    coast = t1 - t0 - max_horizon
    if coast > 0.0:
        t1 = t0 + max_horizon
    k = _acting(rows, lo, hi, t0)
    t = t0
    while t < t1:
        end, ax, ay, brake = _segment(rows, lo, hi, k, t, t1)
        dur = end - t
        t = end
        k += 1
        n = max(1, math.ceil(dur / max_step - 1e-9))
        dt = dur / n
        # |v| along the segment is convex in time: if it is within the limit after the first
        # and the last step, the limit never acts and the steps need no clipping
        free = not brake and (
            math.hypot(vx + ax * dt, vy + ay * dt) <= v_max
            and math.hypot(vx + n * ax * dt, vy + n * ay * dt) <= v_max
        )
        if free and not has_ball:
            # the sum of the steps in closed form
            m = 0.5 * n * (n + 1) * dt * dt
            x += n * dt * vx + m * ax
            y += n * dt * vy + m * ay
            vx += n * dt * ax
            vy += n * dt * ay
            h += w * dur
            continue
        # a brake step sets the velocity itself; the motion law then moves on a zero command,
        # without the speed limit (braking only slows)
        if brake:
            ax = ay = 0.0
        vm = math.inf if brake else v_max
        dv = a_max * dt
        for _ in range(n):
            if brake:
                vx, vy = _brake_step(vx, vy, dv)
            if has_ball:
                x, y, vx, vy, h, w, bx, by, bs = motion_dt(
                    x, y, vx, vy, h, w, bx, by, bux, buy, bs, ax, ay, vm, decel, dt
                )
            else:
                vx, vy = robot_velocity_step_dt(vx, vy, ax, ay, vm, dt)
                x += vx * dt
                y += vy * dt
                h += w * dt
    if coast > 0.0:
        x += vx * coast
        y += vy * coast
        h += w * coast
    return x, y, wrap_angle(h), vx, vy, w


def _ball_args(ball: Ball | None) -> tuple[bool, float, float, float, float, float]:
    # (has_ball, x, y, unit direction x, y, speed) of the ball the orientation controller aims at
    if ball is None:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    bx, by, bvx, bvy = ball
    bs = math.hypot(bvx, bvy)
    if bs > 0.0:
        return True, bx, by, bvx / bs, bvy / bs, bs
    return True, bx, by, 0.0, 0.0, 0.0


def propagate(
    s: list[float], t0: float, t1: float, log: CommandLog, ball: Ball | None
) -> list[float]:
    """Robot state ``[x, y, heading, vx, vy, omega]`` moved from ``t0`` to ``t1``.

    The reference model's motion law (:func:`tribots.core.model.motion_dt`): per step velocity,
    position, then the heading aimed at the ball's position before it moves, the ball rolling
    on. Steps are at most ``max_step`` long, evenly cut between command changes. Braking takes
    the speed down by ``a_max`` towards rest, never past it. Without a ball the heading keeps
    its rate. Past ``max_horizon`` from ``t0`` the robot coasts (see the config).
    """
    x, y, h, vx, vy, w = s
    return list(
        _propagate(
            x, y, h, vx, vy, w, t0, t1, log.rows, log.lo, log.hi, log.motion, *_ball_args(ball)
        )
    )


# The filter's state is one row of floats: the mean (x, y, heading, vx, vy, omega), then per
# axis the covariance of (position, rate) as (var position, cov, var rate).
_PX, _PY, _PH = 6, 9, 12
_ROW = 15


@njit(cache=True)
def _predict_axis(src: np.ndarray, dst: np.ndarray, i: int, dt: float, q: float) -> None:
    # P = F P F' + Q for F = [[1, dt], [0, 1]], Q of white acceleration with variance q
    # (float exponents: compiled, an integer power is not the interpreter's pow to the bit)
    pp, pv, vv = src[i], src[i + 1], src[i + 2]
    dst[i] = pp + 2.0 * dt * pv + dt * dt * vv + 0.25 * dt**4.0 * q
    dst[i + 1] = pv + dt * vv + 0.5 * dt**3.0 * q
    dst[i + 2] = vv + dt * dt * q


@njit(cache=True)
def _update_axis(
    s: np.ndarray, i: int, j: int, p: int, yp: float, yv: float, rp: float, rv: float
) -> None:
    # both components measured, H = I: gain K = P (P + R)^-1, P = P - K P
    a, b, c = s[p], s[p + 1], s[p + 2]
    sa, sc = a + rp, c + rv
    det = sa * sc - b * b
    k11 = (a * sc - b * b) / det
    k12 = b * rp / det
    k21 = b * rv / det
    k22 = (c * sa - b * b) / det
    s[i] += k11 * yp + k12 * yv
    s[j] += k21 * yp + k22 * yv
    s[p] = a - (k11 * a + k12 * b)
    s[p + 1] = b - (k11 * b + k12 * c)
    s[p + 2] = c - (k21 * b + k22 * c)


@njit(cache=True)
def _update_rate(s: np.ndarray, i: int, j: int, p: int, yv: float, rv: float) -> None:
    # only the rate measured (no pose this frame)
    a, b, c = s[p], s[p + 1], s[p + 2]
    sc = c + rv
    s[i] += b / sc * yv
    s[j] += c / sc * yv
    s[p] = a - b * b / sc
    s[p + 1] = b - b * c / sc
    s[p + 2] = c - c * c / sc


@njit(cache=True)
def _predict_row(
    st: np.ndarray,
    out: np.ndarray,
    t0: float,
    t1: float,
    rows: np.ndarray,
    lo: int,
    hi: int,
    motion: np.ndarray,
    noise: np.ndarray,
    has_ball: bool,
    bx: float,
    by: float,
    bux: float,
    buy: float,
    bs: float,
) -> None:
    # the filter row st moved from t0 to t1 > t0, into out (which may be st)
    (out[0], out[1], out[2], out[3], out[4], out[5]) = _propagate(
        st[0],
        st[1],
        st[2],
        st[3],
        st[4],
        st[5],
        t0,
        t1,
        rows,
        lo,
        hi,
        motion,
        has_ball,
        bx,
        by,
        bux,
        buy,
        bs,
    )
    dt = t1 - t0
    _predict_axis(st, out, _PX, dt, noise[0])
    _predict_axis(st, out, _PY, dt, noise[0])
    _predict_axis(st, out, _PH, dt, noise[1])


@njit(cache=True)
def _robot_cov(r: np.ndarray, cov: np.ndarray) -> None:
    # covariance of (x, y, heading, vx, vy) of a filter row into cov, zero (5, 5); the axes are
    # independent, so only these are non-zero
    cov[0, 0], cov[3, 3] = r[_PX], r[_PX + 2]
    cov[0, 3] = cov[3, 0] = r[_PX + 1]
    cov[1, 1], cov[4, 4] = r[_PY], r[_PY + 2]
    cov[1, 4] = cov[4, 1] = r[_PY + 1]
    cov[2, 2] = r[_PH]


@njit(cache=True)
def _predicted(
    st: np.ndarray,
    out: np.ndarray,
    cov: np.ndarray,
    t0: float,
    t1: float,
    rows: np.ndarray,
    lo: int,
    hi: int,
    motion: np.ndarray,
    noise: np.ndarray,
    has_ball: bool,
    bx: float,
    by: float,
    bux: float,
    buy: float,
    bs: float,
) -> None:
    # the filter row at t1 into out, its (x, y, heading, vx, vy) covariance into cov
    if t1 - t0 > 0.0:
        _predict_row(st, out, t0, t1, rows, lo, hi, motion, noise, has_ball, bx, by, bux, buy, bs)
    else:
        out[:] = st
    _robot_cov(out, cov)


@njit(cache=True)
def _update(
    s: np.ndarray,
    noise: np.ndarray,
    has_pose: bool,
    px: float,
    py: float,
    ph: float,
    ox: float,
    oy: float,
    ow: float,
) -> None:
    # RobotFilter.update on the filter row s
    rv, rw = noise[3], noise[5]
    if not has_pose:
        _update_rate(s, 0, 3, _PX, ox - s[3], rv)
        _update_rate(s, 1, 4, _PY, oy - s[4], rv)
        _update_rate(s, 2, 5, _PH, ow - s[5], rw)
    else:
        rp = noise[2]
        _update_axis(s, 0, 3, _PX, px - s[0], ox - s[3], rp, rv)
        _update_axis(s, 1, 4, _PY, py - s[1], oy - s[4], rp, rv)
        yh = wrap_angle(ph - s[2])
        _update_axis(s, 2, 5, _PH, yh, ow - s[5], noise[4], rw)
    s[2] = wrap_angle(s[2])


@njit(cache=True)
def _step(
    st: np.ndarray,
    t0: float,
    t1: float,
    rows: np.ndarray,
    lo: int,
    hi: int,
    motion: np.ndarray,
    noise: np.ndarray,
    has_pose: bool,
    px: float,
    py: float,
    ph: float,
    ox: float,
    oy: float,
    ow: float,
) -> tuple[float, float]:
    # RobotFilter.step: predict to t1, then update; the new position
    if t1 - t0 > 0.0:
        _predict_row(st, st, t0, t1, rows, lo, hi, motion, noise, False, 0.0, 0.0, 0.0, 0.0, 0.0)
    _update(st, noise, has_pose, px, py, ph, ox, oy, ow)
    return st[0], st[1]


class RobotFilter:
    """Pose and velocity of the robot; see the module notes."""

    def __init__(self, config: WorldModelConfig) -> None:
        c = self.cfg = config
        self.ready = False
        """False until the first vision pose: there is no position to start from before."""
        self.t = math.nan
        self.st = np.zeros(_ROW)
        """Mean and covariances in one row, for the compiled kernels (see :attr:`s`, :attr:`Px`)."""
        self.noise = np.array(
            [
                c.robot_accel_sigma**2,
                c.robot_alpha_sigma**2,
                c.pose_sigma**2,
                c.odometry_sigma**2,
                c.heading_sigma**2,
                c.odometry_omega_sigma**2,
            ]
        )
        """Variances: acceleration, angular acceleration, pose, odometry, heading, omega."""
        self._out = np.zeros(_ROW)

    @property
    def s(self) -> list[float]:
        """Mean: x, y, heading, vx, vy, omega."""
        return self.st[:6].tolist()

    def position(self) -> tuple[float, float]:
        """Mean x, y."""
        x, y = self.st[:2].tolist()
        return x, y

    @property
    def Px(self) -> list[float]:
        """Covariance of (x, vx) as (var x, cov, var vx); the same for y and heading."""
        return self.st[_PX : _PX + 3].tolist()

    @property
    def Py(self) -> list[float]:
        return self.st[_PY : _PY + 3].tolist()

    @property
    def Ph(self) -> list[float]:
        return self.st[_PH : _PH + 3].tolist()

    def start(
        self, t: float, pose: tuple[float, float, float], odometry: tuple[float, float, float]
    ) -> None:
        c = self.cfg
        self.t = t
        rp, rv = c.pose_sigma**2, c.odometry_sigma**2
        self.st[:] = (
            pose[0],
            pose[1],
            wrap_angle(pose[2]),
            odometry[0],
            odometry[1],
            odometry[2],
            rp,
            0.0,
            rv,
            rp,
            0.0,
            rv,
            c.heading_sigma**2,
            0.0,
            c.odometry_omega_sigma**2,
        )
        self.ready = True

    def predict(self, t: float, log: CommandLog) -> None:
        """Move to ``t`` under the commands in ``log``.

        The heading keeps its rate here: the next pose measures it anyway, and the orientation
        controller aimed at the estimated ball predicts it worse than a constant rate does
        (the ball's noise, times the controller's gain, shows in the rate). Only the forward
        prediction, where no measurement follows, runs the controller (:meth:`predicted`).
        """
        if not (self.ready and t - self.t > 0.0):
            return
        st = self.st
        _predict_row(
            st,
            st,
            self.t,
            t,
            log.rows,
            log.lo,
            log.hi,
            log.motion,
            self.noise,
            False,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        )
        self.t = t

    def predicted(
        self, t: float, log: CommandLog, ball: Ball | None
    ) -> tuple[list[float], list[list[float]]]:
        """Mean and per-axis covariances ``[Px, Py, Ph]`` at ``t``, leaving the filter as it is."""
        r = self._predicted(t, log, ball, np.zeros((5, 5))).tolist()
        return r[:6], [r[_PX : _PX + 3], r[_PY : _PY + 3], r[_PH : _PH + 3]]

    def predicted_state(
        self, t: float, log: CommandLog, ball: Ball | None
    ) -> tuple[list[float], np.ndarray]:
        """Mean at ``t`` and the covariance (5, 5) of (x, y, heading, vx, vy) there."""
        cov = np.zeros((5, 5))
        return self._predicted(t, log, ball, cov)[:6].tolist(), cov

    def _predicted(
        self, t: float, log: CommandLog, ball: Ball | None, cov: np.ndarray
    ) -> np.ndarray:
        if not t - self.t > 0.0:
            # nothing to predict (no latency to compensate): the filter as it is
            _robot_cov(self.st, cov)
            return self.st
        out = self._out
        _predicted(
            self.st,
            out,
            cov,
            self.t,
            t,
            log.rows,
            log.lo,
            log.hi,
            log.motion,
            self.noise,
            *_ball_args(ball),
        )
        return out

    def step(
        self,
        t: float,
        log: CommandLog,
        pose: tuple[float, float, float] | None,
        odometry: tuple[float, float, float],
    ) -> tuple[float, float]:
        """:meth:`predict` to the frame's time ``t``, then :meth:`update` with its readings, in
        one compiled call (a started filter only). Returns the new :meth:`position`."""
        ox, oy, ow = odometry
        has_pose = pose is not None
        px, py, ph = pose if has_pose else (0.0, 0.0, 0.0)
        x, y = _step(
            self.st,
            self.t,
            t,
            log.rows,
            log.lo,
            log.hi,
            log.motion,
            self.noise,
            has_pose,
            px,
            py,
            ph,
            ox,
            oy,
            ow,
        )
        if t - self.t > 0.0:
            self.t = t
        return x, y

    def update(
        self, pose: tuple[float, float, float] | None, odometry: tuple[float, float, float]
    ) -> None:
        """Fold in this frame's pose (or None) and odometry; call after :meth:`predict`."""
        ox, oy, ow = odometry
        if pose is None:
            _update(self.st, self.noise, False, 0.0, 0.0, 0.0, ox, oy, ow)
        else:
            _update(self.st, self.noise, True, pose[0], pose[1], pose[2], ox, oy, ow)
