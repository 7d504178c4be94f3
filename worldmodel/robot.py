"""Robot filter: vision pose fused with odometry, the issued commands as the known input.

The robot is three independent axes (x, y, heading), each a two-state filter (position and
rate) measured directly: the pose gives the positions, odometry the rates. The axes only meet
in the speed limit and in the orientation controller, both of which act on the mean, not on
the covariance. So the filter is written out in closed form per axis on plain floats: for
2x2 matrices numpy's per-call cost is several times the arithmetic, and the whole update
must stay well inside its budget.

The mean moves with the reference model's motion law through the commands in the
:class:`~worldmodel.command_log.CommandLog` (:func:`worldmodel.propagate.propagate`). The
filter's arithmetic is numba kernels on one row of floats (mean and covariances) and on the
command log's rows, called from Python once per frame and once per estimate.
"""

import math

import numpy as np
from numba import njit

from tribots.core.model import wrap_angle
from worldmodel.command_log import CommandLog
from worldmodel.config import WorldModelConfig
from worldmodel.propagate import Ball, ball_args, propagate_kernel

# The filter's state is one row of floats: the mean (x, y, heading, vx, vy, omega), then per
# axis the covariance of (position, rate) as (var position, cov, var rate).
# The per-axis helpers are inlined into their callers (numba's inline="always"): called with
# the axes' offsets as constants, numba would compile a version of each for each axis (three
# compilations each on a fresh cache, for the same machine code LLVM inlines anyway).
_PX, _PY, _PH = 6, 9, 12
_ROW = 15


@njit(cache=True, inline="always")
def _predict_axis(src: np.ndarray, dst: np.ndarray, i: int, dt: float, q: float) -> None:
    # P = F P F' + Q for F = [[1, dt], [0, 1]], Q of white acceleration with variance q
    # (float exponents: compiled, an integer power is not the interpreter's pow to the bit)
    pp, pv, vv = src[i], src[i + 1], src[i + 2]
    dst[i] = pp + 2.0 * dt * pv + dt * dt * vv + 0.25 * dt**4.0 * q
    dst[i + 1] = pv + dt * vv + 0.5 * dt**3.0 * q
    dst[i + 2] = vv + dt * dt * q


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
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
    (out[0], out[1], out[2], out[3], out[4], out[5]) = propagate_kernel(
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
    else:  # an element copy: a slice copy compiles numba's shape error (~4 s, a fresh cache)
        if out.shape[0] != st.shape[0]:
            raise ValueError("_predicted: out is not a filter row")
        for j in range(st.shape[0]):
            out[j] = st[j]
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
            *ball_args(ball),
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
