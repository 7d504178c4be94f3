"""Robot filter: vision pose fused with odometry, the issued commands as the known input.

The robot is three independent axes (x, y, heading), each a two-state filter (position and
rate) measured directly: the pose gives the positions, odometry the rates. The axes only meet
in the speed limit and in the orientation controller, both of which act on the mean, not on
the covariance. So the filter is written out in closed form per axis on plain floats: for
2x2 matrices numpy's per-call cost is several times the arithmetic, and the whole update
must stay well inside its budget.

The mean moves with the reference model: the commanded acceleration (clipped to ``a_max``,
speed clipped to ``v_max``), integrated in steps of at most ``max_step`` as the simulator
does, and, in the forward prediction to command time, the orientation controller turning the
robot towards the ball. Which command acts when comes from :class:`CommandLog`; before the
first command takes effect the acceleration is zero, as on the simulator.
"""

import math
from bisect import bisect_right

from tribots.model import orientation_step, wrap_angle
from tribots.types import DriveCommand
from worldmodel.config import WorldModelConfig

Ball = tuple[float, float, float, float]
"""Ball position and velocity (x, y, vx, vy) the orientation controller aims at."""


class CommandLog:
    """The commands issued, keyed by the time they take effect (issue time + dead time)."""

    def __init__(self, config: WorldModelConfig) -> None:
        self.cfg = config
        self.t_effect: list[float] = []
        self.acc: list[tuple[float, float, bool]] = []
        self.t_issued = -math.inf
        self.accepted = 0
        self.dropped = 0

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
        if self.t_effect and te == self.t_effect[-1]:
            # two commands in one instant: the later one is what the drive ends up with
            self.acc[-1] = (ax, ay, brake)
        else:
            self.t_effect.append(te)
            self.acc.append((ax, ay, brake))
            if len(self.t_effect) > self.cfg.max_commands:
                del self.t_effect[0], self.acc[0]
        self.t_issued = t
        self.accepted += 1
        return True

    def forget_before(self, t: float) -> None:
        """Drop commands superseded before ``t``: nothing will be asked about earlier times."""
        k = bisect_right(self.t_effect, t) - 1
        if k > 0:
            del self.t_effect[:k]
            del self.acc[:k]

    def segments(self, t0: float, t1: float) -> list[tuple[float, float, float, bool]]:
        """Pieces ``(duration, ax, ay, brake)`` of constant command covering ``[t0, t1]``."""
        te, acc = self.t_effect, self.acc
        k = bisect_right(te, t0) - 1
        out = []
        t = t0
        while t < t1:
            nxt = te[k + 1] if k + 1 < len(te) else math.inf
            end = min(nxt, t1)
            ax, ay, brake = acc[k] if k >= 0 else (0.0, 0.0, False)
            out.append((end - t, ax, ay, brake))
            t = end
            k += 1
        return out


def propagate(
    s: list[float], t0: float, t1: float, log: CommandLog, ball: Ball | None
) -> list[float]:
    """Robot state ``[x, y, heading, vx, vy, omega]`` moved from ``t0`` to ``t1``.

    Step order as in the simulator: velocity, position, then the heading aimed at the ball's
    position before it moves. Without a ball the heading keeps its rate. Past
    ``max_horizon`` from ``t0`` the robot coasts (see the config).
    """
    cfg = log.cfg
    x, y, h, vx, vy, w = s
    coast = t1 - t0 - cfg.max_horizon
    if coast > 0.0:
        t1 = t0 + cfg.max_horizon
    bx = by = bux = buy = bs = 0.0
    if ball is not None:
        bx, by, bvx, bvy = ball
        bs = math.hypot(bvx, bvy)
        if bs > 0.0:
            bux, buy = bvx / bs, bvy / bs
    decel = cfg.ball_decel
    v_max = cfg.v_max if cfg.v_max is not None else math.inf
    for dur, ax, ay, brake in log.segments(t0, t1):
        n = max(1, math.ceil(dur / cfg.max_step - 1e-9))
        dt = dur / n
        # |v| along the segment is convex in time: if it is within the limit after the first
        # and the last step, the limit never acts and the steps need no clipping
        free = not brake and (
            math.hypot(vx + ax * dt, vy + ay * dt) <= v_max
            and math.hypot(vx + n * ax * dt, vy + n * ay * dt) <= v_max
        )
        if free and ball is None:
            # the sum of the steps in closed form
            m = 0.5 * n * (n + 1) * dt * dt
            x += n * dt * vx + m * ax
            y += n * dt * vy + m * ay
            vx += n * dt * ax
            vy += n * dt * ay
            h += w * dur
            continue
        for _ in range(n):
            if free:
                vx += ax * dt
                vy += ay * dt
            elif brake:
                v = math.hypot(vx, vy)
                dv = cfg.a_max * dt
                if v <= dv:
                    vx = vy = 0.0
                else:
                    vx -= vx / v * dv
                    vy -= vy / v * dv
            else:
                vx += ax * dt
                vy += ay * dt
                v = math.hypot(vx, vy)
                if v > v_max:
                    vx *= v_max / v
                    vy *= v_max / v
            x += vx * dt
            y += vy * dt
            if ball is None:
                h += w * dt
                continue
            h, w = orientation_step(h, w, math.atan2(by - y, bx - x), dt)
            if bs > 0.0:
                bs_new = max(0.0, bs - decel * dt)
                d = 0.5 * (bs + bs_new) * dt
                bx += bux * d
                by += buy * d
                bs = bs_new
    if coast > 0.0:
        x += vx * coast
        y += vy * coast
        h += w * coast
    return [x, y, wrap_angle(h), vx, vy, w]


def _predict_axis(P: list[float], dt: float, q: float) -> None:
    # P = F P F' + Q for F = [[1, dt], [0, 1]], Q of white acceleration with variance q
    pp, pv, vv = P
    P[0] = pp + 2.0 * dt * pv + dt * dt * vv + 0.25 * dt**4 * q
    P[1] = pv + dt * vv + 0.5 * dt**3 * q
    P[2] = vv + dt * dt * q


def _update_axis(
    s: list[float], i: int, j: int, P: list[float], yp: float, yv: float, rp: float, rv: float
) -> None:
    # both components measured, H = I: gain K = P (P + R)^-1, P = P - K P
    a, b, c = P
    sa, sc = a + rp, c + rv
    det = sa * sc - b * b
    k11 = (a * sc - b * b) / det
    k12 = b * rp / det
    k21 = b * rv / det
    k22 = (c * sa - b * b) / det
    s[i] += k11 * yp + k12 * yv
    s[j] += k21 * yp + k22 * yv
    P[0] = a - (k11 * a + k12 * b)
    P[1] = b - (k11 * b + k12 * c)
    P[2] = c - (k21 * b + k22 * c)


def _update_rate(s: list[float], i: int, j: int, P: list[float], yv: float, rv: float) -> None:
    # only the rate measured (no pose this frame)
    a, b, c = P
    sc = c + rv
    s[i] += b / sc * yv
    s[j] += c / sc * yv
    P[0] = a - b * b / sc
    P[1] = b - b * c / sc
    P[2] = c - c * c / sc


class RobotFilter:
    """Pose and velocity of the robot; see the module notes."""

    def __init__(self, config: WorldModelConfig) -> None:
        self.cfg = config
        self.ready = False
        """False until the first vision pose: there is no position to start from before."""
        self.t = math.nan
        self.s = [0.0] * 6
        """Mean: x, y, heading, vx, vy, omega."""
        self.Px = [0.0, 0.0, 0.0]
        """Covariance of (x, vx) as (var x, cov, var vx); the same for y and heading."""
        self.Py = [0.0, 0.0, 0.0]
        self.Ph = [0.0, 0.0, 0.0]

    def start(
        self, t: float, pose: tuple[float, float, float], odometry: tuple[float, float, float]
    ) -> None:
        c = self.cfg
        self.t = t
        self.s = [pose[0], pose[1], wrap_angle(pose[2]), odometry[0], odometry[1], odometry[2]]
        rp, rv = c.pose_sigma**2, c.odometry_sigma**2
        self.Px = [rp, 0.0, rv]
        self.Py = [rp, 0.0, rv]
        self.Ph = [c.heading_sigma**2, 0.0, c.odometry_omega_sigma**2]
        self.ready = True

    def predict(self, t: float, log: CommandLog) -> None:
        """Move to ``t`` under the commands in ``log``.

        The heading keeps its rate here: the next pose measures it anyway, and the orientation
        controller aimed at the estimated ball predicts it worse than a constant rate does
        (the ball's noise, times the controller's gain, shows in the rate). Only the forward
        prediction, where no measurement follows, runs the controller (:meth:`predicted`).
        """
        dt = t - self.t
        if not (self.ready and dt > 0.0):
            return
        self.s = propagate(self.s, self.t, t, log, None)
        self.t = t
        qa = self.cfg.robot_accel_sigma**2
        _predict_axis(self.Px, dt, qa)
        _predict_axis(self.Py, dt, qa)
        _predict_axis(self.Ph, dt, self.cfg.robot_alpha_sigma**2)

    def predicted(
        self, t: float, log: CommandLog, ball: Ball | None
    ) -> tuple[list[float], list[list[float]]]:
        """Mean and per-axis covariances ``[Px, Py, Ph]`` at ``t``, leaving the filter as it is."""
        dt = t - self.t
        if not dt > 0.0:
            return list(self.s), [list(self.Px), list(self.Py), list(self.Ph)]
        s = propagate(self.s, self.t, t, log, ball)
        Px, Py, Ph = list(self.Px), list(self.Py), list(self.Ph)
        qa = self.cfg.robot_accel_sigma**2
        _predict_axis(Px, dt, qa)
        _predict_axis(Py, dt, qa)
        _predict_axis(Ph, dt, self.cfg.robot_alpha_sigma**2)
        return s, [Px, Py, Ph]

    def update(
        self, pose: tuple[float, float, float] | None, odometry: tuple[float, float, float]
    ) -> None:
        """Fold in this frame's pose (or None) and odometry; call after :meth:`predict`."""
        c, s = self.cfg, self.s
        rv, rw = c.odometry_sigma**2, c.odometry_omega_sigma**2
        if pose is None:
            _update_rate(s, 0, 3, self.Px, odometry[0] - s[3], rv)
            _update_rate(s, 1, 4, self.Py, odometry[1] - s[4], rv)
            _update_rate(s, 2, 5, self.Ph, odometry[2] - s[5], rw)
        else:
            rp = c.pose_sigma**2
            _update_axis(s, 0, 3, self.Px, pose[0] - s[0], odometry[0] - s[3], rp, rv)
            _update_axis(s, 1, 4, self.Py, pose[1] - s[1], odometry[1] - s[4], rp, rv)
            yh = wrap_angle(pose[2] - s[2])
            _update_axis(s, 2, 5, self.Ph, yh, odometry[2] - s[5], c.heading_sigma**2, rw)
        s[2] = wrap_angle(s[2])
