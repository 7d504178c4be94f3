"""The compiled robot motion and robot filter against the Python they replaced.

``propagate`` (and the robot filter's closed forms) used to be plain Python; they are numba
kernels now, on the reference model's shared motion law (``tribots.core.model.motion_dt``). The
old code is kept here, verbatim but for its inputs, as the reference: on random inputs the
two agree to 1e-9. The reference model's PHYSICS_DT functions must be bit for bit what they
were, now that they call their dt variants.
"""

import math
from bisect import bisect_right

import numpy as np
import pytest

from tribots.core.constants import BALL_DECEL, PHYSICS_DT
from tribots.core.model import (
    ball_roll_step,
    ball_roll_step_dt,
    motion,
    motion_dt,
    orientation_step,
    robot_velocity_step,
    robot_velocity_step_dt,
    wrap_angle,
)
from tribots.core.types import DriveCommand
from worldmodel import CommandLog, RobotFilter, WorldModelConfig
from worldmodel.propagate import propagate

TOL = 1e-9


# ---------------------------------------------------------------- the reference (old code)


class OldCommandLog:
    """The command log as it was: two lists."""

    def __init__(self, config):
        self.cfg = config
        self.t_effect = []
        self.acc = []
        self.t_issued = -math.inf

    def add(self, cmd, t):
        ax, ay, brake, t = float(cmd.ax), float(cmd.ay), bool(cmd.brake), float(t)
        if not (math.isfinite(t) and t >= self.t_issued):
            return False
        if not brake and not (math.isfinite(ax) and math.isfinite(ay)):
            return False
        if brake:
            ax = ay = 0.0
        a = math.hypot(ax, ay)
        if math.isinf(a):
            m = max(abs(ax), abs(ay))
            ax, ay = ax / m, ay / m
            a = math.hypot(ax, ay)
        if a > self.cfg.a_max:
            ax, ay = ax / a * self.cfg.a_max, ay / a * self.cfg.a_max
        te = t + self.cfg.command_dead_time
        if self.t_effect and te == self.t_effect[-1]:
            self.acc[-1] = (ax, ay, brake)
        else:
            self.t_effect.append(te)
            self.acc.append((ax, ay, brake))
            if len(self.t_effect) > self.cfg.max_commands:
                del self.t_effect[0], self.acc[0]
        self.t_issued = t
        return True

    def forget_before(self, t):
        k = bisect_right(self.t_effect, t) - 1
        if k > 0:
            del self.t_effect[:k]
            del self.acc[:k]

    def segments(self, t0, t1):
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


def old_propagate(s, t0, t1, log, ball):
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
        free = not brake and (
            math.hypot(vx + ax * dt, vy + ay * dt) <= v_max
            and math.hypot(vx + n * ax * dt, vy + n * ay * dt) <= v_max
        )
        if free and ball is None:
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


def _predict_axis(P, dt, q):
    pp, pv, vv = P
    P[0] = pp + 2.0 * dt * pv + dt * dt * vv + 0.25 * dt**4 * q
    P[1] = pv + dt * vv + 0.5 * dt**3 * q
    P[2] = vv + dt * dt * q


def _update_axis(s, i, j, P, yp, yv, rp, rv):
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


def _update_rate(s, i, j, P, yv, rv):
    a, b, c = P
    sc = c + rv
    s[i] += b / sc * yv
    s[j] += c / sc * yv
    P[0] = a - b * b / sc
    P[1] = b - b * c / sc
    P[2] = c - c * c / sc


class OldRobotFilter:
    def __init__(self, config):
        self.cfg = config
        self.ready = False
        self.t = math.nan
        self.s = [0.0] * 6
        self.Px = [0.0, 0.0, 0.0]
        self.Py = [0.0, 0.0, 0.0]
        self.Ph = [0.0, 0.0, 0.0]

    def start(self, t, pose, odometry):
        c = self.cfg
        self.t = t
        self.s = [pose[0], pose[1], wrap_angle(pose[2]), odometry[0], odometry[1], odometry[2]]
        rp, rv = c.pose_sigma**2, c.odometry_sigma**2
        self.Px = [rp, 0.0, rv]
        self.Py = [rp, 0.0, rv]
        self.Ph = [c.heading_sigma**2, 0.0, c.odometry_omega_sigma**2]
        self.ready = True

    def predict(self, t, log):
        dt = t - self.t
        if not (self.ready and dt > 0.0):
            return
        self.s = old_propagate(self.s, self.t, t, log, None)
        self.t = t
        qa = self.cfg.robot_accel_sigma**2
        _predict_axis(self.Px, dt, qa)
        _predict_axis(self.Py, dt, qa)
        _predict_axis(self.Ph, dt, self.cfg.robot_alpha_sigma**2)

    def predicted(self, t, log, ball):
        dt = t - self.t
        if not dt > 0.0:
            return list(self.s), [list(self.Px), list(self.Py), list(self.Ph)]
        s = old_propagate(self.s, self.t, t, log, ball)
        Px, Py, Ph = list(self.Px), list(self.Py), list(self.Ph)
        qa = self.cfg.robot_accel_sigma**2
        _predict_axis(Px, dt, qa)
        _predict_axis(Py, dt, qa)
        _predict_axis(Ph, dt, self.cfg.robot_alpha_sigma**2)
        return s, [Px, Py, Ph]

    def update(self, pose, odometry):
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


# ---------------------------------------------------------------- random inputs


def assert_state_close(got, want):
    assert len(got) == len(want) == 6
    for i, (a, b) in enumerate(zip(got, want, strict=True)):
        d = wrap_angle(a - b) if i == 2 else a - b
        assert abs(d) <= TOL * max(1.0, abs(b)), (i, got, want)


def random_config(rng):
    return WorldModelConfig(
        command_dead_time=float(rng.choice([0.0, 0.04, 0.12])),
        v_max=None if rng.random() < 0.2 else float(rng.uniform(0.5, 3.0)),
        max_step=float(rng.choice([PHYSICS_DT, 0.007, 0.025])),
        max_horizon=float(rng.choice([1.0, 0.45])),
        ball_decel=float(rng.choice([BALL_DECEL, 0.8])),
        max_commands=int(rng.choice([3, 1000])),
    )


def random_commands(rng, cfg, logs, n):
    """Feed the same random commands (some braking, some in one instant) to every log."""
    t = float(rng.uniform(-0.1, 0.1))
    for _ in range(n):
        r = rng.random()
        if r < 0.15:
            cmd = DriveCommand.stop()
        else:
            a = rng.normal(0.0, 4.0, 2)
            cmd = DriveCommand(float(a[0]), float(a[1]))
        for log in logs:
            log.add(cmd, t)
        if rng.random() > 0.1:  # else the next one is issued in the same instant
            t += float(rng.choice([0.04, rng.uniform(0.0, 0.1)]))
    return t


def random_state(rng):
    s = rng.normal(0.0, 1.0, 6)
    s[2] = rng.uniform(-math.pi, math.pi)
    s[3:5] *= 1.5
    s[5] *= 2.0
    return s.tolist()


def random_ball(rng):
    r = rng.random()
    if r < 0.3:
        return None
    b = rng.normal(0.0, 2.0, 4)
    if r < 0.4:
        b[2:] = 0.0
    return tuple(b.tolist())


@pytest.mark.parametrize("seed", range(8))
def test_propagate_equals_the_python_it_replaced(seed):
    rng = np.random.default_rng(seed)
    for _ in range(40):
        cfg = random_config(rng)
        new, old = CommandLog(cfg), OldCommandLog(cfg)
        t_end = random_commands(rng, cfg, (new, old), int(rng.integers(0, 12)))
        for _ in range(10):
            t0 = float(rng.uniform(-0.2, t_end + 0.1))
            t1 = t0 + float(rng.choice([0.0, 0.04, 0.16, rng.uniform(0.0, 1.5)]))
            s, ball = random_state(rng), random_ball(rng)
            assert_state_close(propagate(s, t0, t1, new, ball), old_propagate(s, t0, t1, old, ball))


@pytest.mark.parametrize("seed", range(4))
def test_command_log_equals_the_lists_it_replaced(seed):
    rng = np.random.default_rng(100 + seed)
    cfg = WorldModelConfig(command_dead_time=0.08, max_commands=int(rng.choice([1, 5, 200])))
    new, old = CommandLog(cfg), OldCommandLog(cfg)
    t = 0.0
    for _ in range(600):  # enough to grow and compact the buffer
        cmd = DriveCommand.stop() if rng.random() < 0.1 else DriveCommand(*rng.normal(0, 3, 2))
        assert new.add(cmd, t) == old.add(cmd, t)
        if rng.random() < 0.7:
            tf = t - float(rng.uniform(0.0, 0.3))
            new.forget_before(tf)
            old.forget_before(tf)
        assert new.t_effect == old.t_effect
        assert new.acc == old.acc
        t0 = t - float(rng.uniform(0.0, 0.3))
        assert new.segments(t0, t + 0.2) == old.segments(t0, t + 0.2)
        if rng.random() > 0.05:
            t += float(rng.uniform(0.0, 0.06))


@pytest.mark.parametrize("seed", range(4))
def test_robot_filter_equals_the_python_it_replaced(seed):
    rng = np.random.default_rng(200 + seed)
    cfg = random_config(rng)
    new_log, old_log = CommandLog(cfg), OldCommandLog(cfg)
    new, old = RobotFilter(cfg), OldRobotFilter(cfg)
    t = 0.0
    for k in range(150):
        s = random_state(rng)
        pose = None if rng.random() < 0.2 else (s[0], s[1], s[2] + 6.0 * rng.random())
        odo = (s[3], s[4], s[5])
        if k == 0:
            new.start(t, (0.0, 0.0, 3.0), odo)
            old.start(t, (0.0, 0.0, 3.0), odo)
        elif k % 2:
            new.predict(t, new_log)
            new.update(pose, odo)
            old.predict(t, old_log)
            old.update(pose, odo)
        else:
            new.step(t, new_log, pose, odo)
            old.predict(t, old_log)
            old.update(pose, odo)
        assert_state_close(new.s, old.s)
        for got, want in zip((new.Px, new.Py, new.Ph), (old.Px, old.Py, old.Ph), strict=True):
            assert got == pytest.approx(want, rel=TOL, abs=TOL)
        ball = random_ball(rng)
        target = t + float(rng.choice([0.0, 0.16, 0.3]))
        (s_new, P_new), (s_old, P_old) = (
            new.predicted(target, new_log, ball),
            old.predicted(target, old_log, ball),
        )
        assert_state_close(s_new, s_old)
        assert np.array(P_new) == pytest.approx(np.array(P_old), rel=TOL, abs=TOL)
        s_est, cov = new.predicted_state(target, new_log, ball)
        assert s_est == s_new
        assert cov[0, 0] == P_new[0][0] and cov[3, 0] == cov[0, 3] == P_new[0][1]
        assert cov[4, 4] == P_new[1][2] and cov[2, 2] == P_new[2][0]
        a = rng.normal(0.0, 4.0, 2)
        new_log.add(DriveCommand(float(a[0]), float(a[1])), t)
        old_log.add(DriveCommand(float(a[0]), float(a[1])), t)
        t += 0.04
        new_log.forget_before(t - 0.04)
        old_log.forget_before(t - 0.04)


def test_physics_dt_functions_are_their_dt_variants_to_the_bit():
    rng = np.random.default_rng(7)
    for _ in range(2000):
        rx, ry, vx, vy, h, w, bx, by, ax, ay = (rng.normal(0.0, 2.0, 10) * 2.0).tolist()
        ang = float(rng.uniform(-math.pi, math.pi))
        ux, uy = math.cos(ang), math.sin(ang)
        speed = float(rng.choice([0.0, 0.003, rng.uniform(0.0, 5.0)]))
        v_max = float(rng.uniform(0.5, 4.0))
        assert robot_velocity_step(vx, vy, ax, ay, v_max) == robot_velocity_step_dt(
            vx, vy, ax, ay, v_max, PHYSICS_DT
        )
        assert ball_roll_step(speed) == ball_roll_step_dt(speed, BALL_DECEL, PHYSICS_DT)
        args = (rx, ry, vx, vy, h, w, bx, by, ux, uy, speed, ax, ay, v_max)
        assert motion(*args) == motion_dt(*args, BALL_DECEL, PHYSICS_DT)
