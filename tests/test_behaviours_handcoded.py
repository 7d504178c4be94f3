"""Hand-coded behaviours: their conditions, bad input, the shared orientation controller, catch
as the kernel it wraps, and soft touches in the simulator."""

import math

import numpy as np
import pytest

from behaviours.arbitrator import PriorityArbitrator
from behaviours.catch import CatchIntercept
from behaviours.handcoded import (
    ApproachStillBall,
    ChaseBall,
    FaceBall,
    Stop,
    heading_error_after,
)
from behaviours.testing import rolling_at_robot, world
from sim import Episode, get_preset, make_cases
from sim.truth import world_state_from_row
from tribots.core.constants import CYCLE_STEPS, PHYSICS_DT
from tribots.core.model import orientation_step, wrap_angle
from tribots.core.state import BSPEED, BUX, BUY, STATE_SIZE
from tribots.core.steering import catch_kernel
from tribots.evaluation.scenario import run_episode

NAN = math.nan
BAD_WORLDS = {
    "no ball": world(ball=None),
    "nan ball": world(ball=(NAN, 0.0, -1.0, 0.0)),
    "inf ball speed": world(ball=(2.0, 0.0, math.inf, 0.0)),
    "nan robot": world(robot=(0.0, NAN, 0.0, 0.0, 0.0, 0.0)),
    "stale": world(stale=True),
}


def all_behaviours():
    return [ApproachStillBall(), ChaseBall(), CatchIntercept(), FaceBall(near=10.0)]


@pytest.mark.parametrize("case", sorted(BAD_WORLDS))
def test_bad_input_is_not_invocable_and_commands_stop(case):
    w = BAD_WORLDS[case]
    for b in all_behaviours():
        assert not b.invocation(w), (b.name, case)
        assert not b.commitment(w), (b.name, case)
        assert b.why, (b.name, case)
        assert b.command(w).brake, (b.name, case)
    assert Stop().invocation(w) and Stop().command(w).brake
    # a tree never crashes on it and ends in the stop
    root = PriorityArbitrator("root", [*all_behaviours(), Stop()])
    cmd = root.command(w)
    assert cmd.brake and root.last_trace.leaf == "stop"


def test_stop_faces_a_usable_ball_only():
    assert Stop().command(world()).face == (2.0, 0.0)
    assert Stop().command(world(ball=None)).face is None
    assert Stop().command(BAD_WORLDS["nan ball"]).face is None


def test_still_ball_conditions():
    b = ApproachStillBall(still_speed=0.1, release_speed=0.25)
    still = world(ball=(2.0, 0.0, 0.05, 0.0))
    slow = world(ball=(2.0, 0.0, 0.2, 0.0))
    fast = world(ball=(2.0, 0.0, 1.0, 0.0))
    assert b.invocation(still) and b.commitment(still)
    assert not b.invocation(slow) and b.commitment(slow)  # hysteresis
    assert not b.invocation(fast) and not b.commitment(fast)
    assert "1.00 m/s" in b.why
    cmd = b.command(still)
    assert cmd.ax > 0 and abs(cmd.ay) < 1e-9 and cmd.face == (2.0, 0.0)


def test_chase_conditions():
    c = ChaseBall(max_angle=60, release_angle=80)
    away = world(ball=(2.0, 0.0, 1.0, 0.0))
    across = world(ball=(2.0, 0.0, 1.0, 1.5))  # 56 deg off straight away
    wide = world(ball=(2.0, 0.0, 0.3, 1.0))  # 73 deg
    towards = rolling_at_robot()
    assert c.invocation(away) and c.invocation(across)
    assert not c.invocation(wide) and c.commitment(wide)
    assert not c.invocation(towards) and not c.commitment(towards)
    assert "off straight away" in c.why


def test_catch_conditions():
    c = CatchIntercept(max_angle=90, release_margin=20, slow_speed=0.2)
    assert c.invocation(rolling_at_robot(angle_deg=80))
    side = rolling_at_robot(angle_deg=100)
    assert not c.invocation(side) and c.commitment(side)
    assert not c.commitment(rolling_at_robot(angle_deg=120))
    still = world(ball=(2.0, 0.0, 0.0, 0.0))
    assert not c.invocation(still) and c.commitment(still)  # a ball come to rest stays catch's
    assert CatchIntercept().invocation(still)  # max_angle 180: any ball


def test_catch_commands_the_kernel():
    preset = get_preset("lattice")
    rows = make_cases(preset, 20, 11)
    out = np.zeros((1, 2))
    for row in rows:
        c = CatchIntercept(v_max=preset.v_max, horizon=preset.max_time)
        w = world_state_from_row(row, 0.0)
        cmd = c.command(w)
        catch_kernel(row[None, :], np.ones(1, bool), 2.5, 3.0, out)
        assert cmd.ax == pytest.approx(out[0, 0], abs=1e-9)
        assert cmd.ay == pytest.approx(out[0, 1], abs=1e-9)
        assert cmd.face == (row[6], row[7])


def test_catch_decides_on_the_world_given():
    """No commands in flight of its own: what catch commands depends on the world alone."""
    c = CatchIntercept()
    for k in range(6):
        c.command(rolling_at_robot(d=1.0 + 0.2 * k))
    w = rolling_at_robot()
    assert c.command(w) == CatchIntercept().command(w)
    ahead = rolling_at_robot(d=1.8)  # the same ball, predicted on: another command
    assert c.command(ahead) != c.command(w)


@pytest.mark.parametrize("kind", [CatchIntercept, "learned"])
def test_delays_are_not_a_behaviour_parameter(kind):
    from behaviours.learned import LearnedIntercept

    factory = LearnedIntercept if kind == "learned" else kind
    for p in ("command_delay_cycles", "observation_delay_cycles"):
        with pytest.raises(TypeError, match=p):
            factory(**{p: 1})


def test_face_ball_uses_the_orientation_controller():
    f = FaceBall(near=1.5, tolerance=25, release_tolerance=5)
    for heading in np.linspace(-math.pi, math.pi, 37):
        for omega in (-3.0, 0.0, 2.0):
            w = world(robot=(0.0, 0.0, float(heading), 0.0, 0.0, omega), ball=(1.0, 0.5, 0, 0))
            bearing = math.atan2(0.5, 1.0)
            h, om = float(heading), omega
            for _ in range(CYCLE_STEPS):
                h, om = orientation_step(h, om, bearing, PHYSICS_DT)
            err = abs(wrap_angle(bearing - h))
            assert heading_error_after(w) == pytest.approx(err, abs=1e-12)
            assert f.invocation(w) == (math.degrees(err) > 25)
            assert f.commitment(w) == (math.degrees(err) > 5)
    far = world(robot=(0.0, 0.0, math.pi, 0, 0, 0), ball=(3.0, 0.0, 0.0, 0.0))
    assert not f.invocation(far) and "away" in f.why
    cmd = f.command(world(ball=(1.0, 0.5, 0, 0)))
    assert cmd.brake and cmd.face == (1.0, 0.5)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(still_speed=-1), "still_speed"),
        (dict(closing_speed=0.7), "intercept"),
        (dict(still_speed=0.3, release_speed=0.2), "release_speed"),
    ],
)
def test_bad_parameters_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ApproachStillBall(**kwargs)


def _episodes(kind: str, n: int) -> list[str]:
    preset = get_preset("lattice")
    rows = make_cases(preset, n, 21)
    outcomes = []
    for row in rows:
        row = row.copy()
        row[0:2] = 0.0
        row[6:8] *= 0.4  # within 2 m, so that most episodes end in a touch in 3 s
        if kind == "still":
            row[BSPEED] = 0.0
            tree = PriorityArbitrator("t", [FaceBall(), ApproachStillBall(), Stop()])
        else:  # rolling away from the robot, slower than it can drive
            row[BUX], row[BUY] = -row[BUX], -row[BUY]
            row[BSPEED] = min(row[BSPEED], 1.2)
            tree = PriorityArbitrator("t", [FaceBall(), ChaseBall(), ApproachStillBall(), Stop()])
        assert row.shape == (STATE_SIZE,)
        outcomes.append(run_episode(tree, Episode(preset, row)).outcome)
    return outcomes


@pytest.mark.parametrize("kind", ["still", "away"])
def test_approaches_touch_softly(kind):
    """Every touch of a still-ball approach or a chase is an intercept (a front touch within
    0.6 m/s), and most episodes end in a touch."""
    outcomes = _episodes(kind, 12)
    assert "contact" not in outcomes, outcomes
    assert outcomes.count("intercept") >= len(outcomes) // 2, outcomes


@pytest.mark.parametrize("angle", [0.0, 60.0, -60.0])
def test_catch_max_distance_invokes_inside_and_commits_to_its_release_distance(angle):
    """A finisher near the ball: invocable closer than ``max_distance``, committed closer
    than ``max_distance + release_distance``, each limit just inside and just outside (and
    at it: outside, both tests strict), on either side; no limit by default."""
    from behaviours.testing import world

    def ball_at(d: float):
        a = math.radians(angle)
        return world(ball=(d * math.cos(a), d * math.sin(a), -0.5, 0.0))

    c = CatchIntercept(max_angle=180.0, max_distance=0.6, release_distance=0.2)
    assert c.invocation(ball_at(0.6 * 0.99))
    assert not c.invocation(ball_at(0.6 * 1.01)) and "m away (>= 0.6)" in c.why
    assert not c.invocation(ball_at(0.6))
    assert c.commitment(ball_at(0.6 * 1.01)) and c.commitment(ball_at(0.8 * 0.99))
    assert not c.commitment(ball_at(0.8 * 1.01)) and "m away (>= 0.8)" in c.why
    assert CatchIntercept().invocation(ball_at(20.0))
    for kw in (dict(max_distance=-1.0), dict(release_distance=math.nan)):
        with pytest.raises(ValueError):
            CatchIntercept(**kw)
