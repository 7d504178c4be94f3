"""Ball filter: a linear Kalman filter (filterpy's, :mod:`worldmodel.kalman_filter`) over
position and velocity in the world frame.

The state is ``x = [px, py, vx, vy]``. Between frames the ball rolls as the reference model
says: it slows at a constant rate along its direction of motion and stops; it never rolls
back. That deceleration is known, so it enters as a known input ``u`` (with ``B = I``: ``u`` is
the change it makes over the step, worked out in closed form including the stop) rather than
as process noise. The covariance is propagated with the plain constant-velocity ``F``: the
stop is not linearised, which keeps the covariance on the safe side near zero speed.

Detections are tested against the prediction with the Mahalanobis distance before they are
used; a track starts tentative and is reported only once ``ball_confirm_after`` detections
agree, so a single false detection neither starts a track nor drags one away. A track that
goes ``ball_lost_after`` frames without an accepted detection is dropped and the next
detection starts a new one.

filterpy 2.0.0 pitfall: ``KalmanFilter.update(z, H=...)`` with a 1-D ``z`` broadcasts the
residual to (2, 2) and silently turns ``x`` into a (4, 2) array. Every measurement here is
made a (2, 1) column first and the state's shape is checked after each update.

``KalmanFilter.update`` also keeps a ``copy.deepcopy`` of each measurement, which costs more
than any other line of it (and raises and catches a KeyError inside ``copy``). A detection is
passed as a :class:`_Detection`, a fresh column nothing writes to afterwards, which declares
itself its own deep copy; it ranks below plain arrays, so filterpy's results stay plain.
"""

import math

import numpy as np

from worldmodel.config import WorldModelConfig
from worldmodel.kalman_filter import KalmanFilter

NONE, TENTATIVE, CONFIRMED = "none", "tentative", "confirmed"
"""Track status: no track, a track not yet reported, a reported track."""

Ball = tuple[float, float, float, float]
"""Ball position and velocity (x, y, vx, vy)."""

_H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])


def roll(
    px: float, py: float, vx: float, vy: float, dt: float, decel: float
) -> tuple[float, float, float, float]:
    """Where a ball rolling with constant deceleration is after ``dt``: it stops, never reverses.

    The closed form of the spec's per-step rule; the same for any ``dt``, so predictions do not
    depend on how time is cut up.
    """
    s = math.hypot(vx, vy)
    if s == 0.0 or decel <= 0.0:
        return px + vx * dt, py + vy * dt, vx, vy
    t_roll = s / decel
    if dt >= t_roll:
        d = 0.5 * s * t_roll
        return px + vx / s * d, py + vy / s * d, 0.0, 0.0
    s_new = s - decel * dt
    d = 0.5 * (s + s_new) * dt
    return px + vx / s * d, py + vy / s * d, vx / s * s_new, vy / s * s_new


def transition(dt: float) -> np.ndarray:
    """Constant-velocity transition over ``dt`` (the covariance's model)."""
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def process_noise(dt: float, sigma_a: float) -> np.ndarray:
    """Piecewise-constant white acceleration of spread ``sigma_a`` over ``dt``, per axis."""
    q = sigma_a * sigma_a
    pp, pv, vv = 0.25 * dt**4 * q, 0.5 * dt**3 * q, dt * dt * q
    return np.array(
        [[pp, 0.0, pv, 0.0], [0.0, pp, 0.0, pv], [pv, 0.0, vv, 0.0], [0.0, pv, 0.0, vv]]
    )


class _Detection(np.ndarray):
    """A measurement column that is its own deep copy (see the module notes)."""

    __array_priority__ = -1.0
    """Below a plain array's 0: the residual ``z - H x`` and what follows from it are plain."""

    def __deepcopy__(self, memo: dict) -> "_Detection":
        return self


class _Inv2:
    """Closed-form 2x2 inverse into a buffer of its own: np.linalg.inv costs more than the
    rest of the update, a new array per call a fair part of it. The filter keeps the result
    only as ``SI``, until the next update overwrites both."""

    def __init__(self) -> None:
        self.out = np.zeros((2, 2))

    def __call__(self, S: np.ndarray) -> np.ndarray:
        (a, b), (c, d) = S.tolist()
        det = a * d - b * c
        out = self.out
        out[0, 0] = d / det
        out[0, 1] = -b / det
        out[1, 0] = -c / det
        out[1, 1] = a / det
        return out


_MATS: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}


def _matrices(dt: float, sigma_a: float) -> tuple[np.ndarray, np.ndarray]:
    # F and Q (read-only) for dt, kept for the few intervals that recur (the frame interval,
    # the prediction horizon), and shared by every filter: a process runs one world model
    # after another (one per episode in the benchmarks and the scenarios), and building the
    # two costs more than the rest of a prediction. Frame times like k * 0.04 differ from
    # 0.04 in the last bits: the caller rounds dt to the nanosecond, which is nothing in the
    # covariance's model; rebuilding it each frame is not
    key = (dt, sigma_a)
    m = _MATS.get(key)
    if m is None:
        if len(_MATS) >= 16:
            _MATS.clear()
        F, Q = transition(dt), process_noise(dt, sigma_a)
        F.flags.writeable = Q.flags.writeable = False
        m = _MATS[key] = (F, Q)
    return m


class BallFilter:
    """Track of one ball; see the module notes for the model and the track rules."""

    def __init__(self, config: WorldModelConfig) -> None:
        self.cfg = config
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.H = _H.copy()
        kf.B = np.eye(4)
        kf.inv = _Inv2()
        # F, Q and R change with the frame interval and the distance: they are updated in
        # place on the filter (the object form), not passed per call, which costs more
        kf.F = transition(0.0)
        kf.Q = process_noise(0.0, config.ball_accel_sigma)
        self.kf = kf
        self.status = NONE
        self.t = math.nan
        """Time the state refers to."""
        self.hits = 0
        """Detections accepted by the current track."""
        self.missed = 0
        """Frames in a row without an accepted detection."""
        self.t_hit = math.nan
        """Time of the last accepted detection."""
        self.t_start = math.nan
        self.gated = 0
        self.started = 0
        self.lost = 0
        self.last_d2 = math.nan
        """Mahalanobis distance squared of the last detection tested against a track."""
        self.last_outcome = "missed"
        self._u = np.zeros((4, 1))
        self._mats: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def confirmed(self) -> bool:
        return self.status == CONFIRMED

    @property
    def x(self) -> np.ndarray:
        """State (4,) at ``self.t``."""
        return self.kf.x[:, 0]

    @property
    def P(self) -> np.ndarray:
        return self.kf.P

    def predict(self, t: float) -> None:
        """Move the track to time ``t`` (no-op without a track or for ``t`` not later)."""
        if self.status == NONE:
            self.t = t
            return
        dt = t - self.t
        if not dt > 0.0:
            return
        px, py, vx, vy = self.kf.x[:, 0].tolist()
        nx, ny, nvx, nvy = roll(px, py, vx, vy, dt, self.cfg.ball_decel)
        # u: what the deceleration adds to the constant-velocity prediction F x
        u = self._u
        u[0, 0] = nx - (px + vx * dt)
        u[1, 0] = ny - (py + vy * dt)
        u[2, 0] = nvx - vx
        u[3, 0] = nvy - vy
        self.kf.F, self.kf.Q = self._matrices(dt)
        self.kf.predict(u=u)
        self.t = t

    def _matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        # by the interval as it comes: a dict lookup by float costs less than the rounding
        m = self._mats.get(dt)
        if m is None:
            if len(self._mats) >= 16:
                self._mats.clear()
            m = self._mats[dt] = _matrices(round(dt, 9), self.cfg.ball_accel_sigma)
        return m

    def predicted(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """State (4,) and covariance (4, 4) predicted to ``t``, leaving the track as it is."""
        _, x, P = self.prediction(t)
        return np.array(x), P

    def prediction(self, t: float) -> tuple[Ball, Ball, np.ndarray]:
        """State now, state at ``t`` (both ``(x, y, vx, vy)``) and covariance at ``t``."""
        px, py, vx, vy = x = tuple(self.kf.x[:, 0].tolist())
        dt = t - self.t
        if self.status == NONE or not dt > 0.0:
            return x, x, self.kf.P.copy()
        F, Q = self._matrices(dt)
        # np.dot: the same product as the @ operator, for less per call
        P = np.dot(np.dot(F, self.kf.P), F.T) + Q
        return x, roll(px, py, vx, vy, dt, self.cfg.ball_decel), P

    def update(self, z: tuple[float, float] | None, sigma: float) -> str:
        """Fold in this frame's detection ``z`` (or None) of position noise ``sigma``.

        Call after :meth:`predict` to the frame's time. Returns what became of it (also kept
        in ``last_outcome``): ``missed``, ``gated``, ``accepted``, ``started`` (a new
        tentative track) or ``lost`` (this frame ended the track).
        """
        self.last_outcome = self._update(z, sigma)
        return self.last_outcome

    def _update(self, z: tuple[float, float] | None, sigma: float) -> str:
        cfg = self.cfg
        if self.status == NONE:
            if z is None:
                return "missed"
            self._start(z, sigma)
            return "started"
        if z is None:
            return self._miss()
        zx, zy = float(z[0]), float(z[1])
        x, P = self.kf.x, self.kf.P
        r = sigma * sigma
        # on Python floats (item), which are the same doubles as numpy's scalars, for less
        yx, yy = zx - x.item(0, 0), zy - x.item(1, 0)
        a, b, d = P.item(0, 0) + r, P.item(0, 1), P.item(1, 1) + r
        d2 = (d * yx * yx - 2.0 * b * yx * yy + a * yy * yy) / (a * d - b * b)
        self.last_d2 = d2
        if not d2 <= cfg.ball_gate:
            self.gated += 1
            if self.status == TENTATIVE:
                # the tentative track disagrees with this one: one of them was false; the
                # newer is the better bet (a false start would otherwise block the real ball)
                self._start(z, sigma)
                return "started"
            return self._miss(z, sigma)
        R = self.kf.R
        R[0, 0] = R[1, 1] = r
        # H given: filterpy then takes z as the column it is, without reshaping it
        self.kf.update(np.array([[zx], [zy]]).view(_Detection), H=self.kf.H)
        if self.kf.x.shape != (4, 1):
            raise AssertionError(f"ball state lost its column shape: {self.kf.x.shape}")
        self.hits += 1
        self.missed = 0
        self.t_hit = self.t
        if self.status == TENTATIVE and self.hits >= cfg.ball_confirm_after:
            self.status = CONFIRMED
        return "accepted"

    def _start(self, z: tuple[float, float], sigma: float) -> None:
        s2 = self.cfg.ball_init_speed_sigma**2
        r = sigma * sigma
        self.kf.x = np.array([[float(z[0])], [float(z[1])], [0.0], [0.0]])
        self.kf.P = np.diag([r, r, s2, s2])
        self.status = CONFIRMED if self.cfg.ball_confirm_after <= 1 else TENTATIVE
        self.hits = 1
        self.missed = 0
        self.t_hit = self.t_start = self.t
        self.started += 1

    def _miss(self, z: tuple[float, float] | None = None, sigma: float = 0.0) -> str:
        self.missed += 1
        cfg = self.cfg
        if self.missed >= cfg.ball_lost_after or self.t - self.t_hit > cfg.ball_max_coast:
            if self.status == CONFIRMED:
                self.lost += 1
            self.status = NONE
            self.hits = 0
            if z is not None:
                self._start(z, sigma)
            return "lost"
        return "gated" if z is not None else "missed"
