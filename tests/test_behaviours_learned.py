"""LearnedIntercept: the MDP state and the greedy action agree with training's, each action is
held for 240 ms, and it is invocable only where the policy was trained (with hysteresis)."""

import math

import numpy as np
import pytest
from behaviours_support import tiny_policy

from behaviours.base import describe_path, package_data, resolve_path
from behaviours.learned import DEFAULT_POLICY, LearnedIntercept, shipped_policy
from behaviours.testing import rolling_at_robot, world
from sim import get_preset, make_cases
from sim.truth import world_state_from_row
from tribots.core.constants import ACTION_CYCLES
from tribots.core.mdp import STATE_DIM, action_acceleration, row_mdp_state
from tribots.core.policyfile import PolicyFileError, load_policy_file
from tribots.core.state import BUX, BUY, BX, BY, RVX, RVY, RX, RY
from tribots.learning.batch_policy import greedy_actions
from tribots.learning.train import working_area


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return tiny_policy(tmp_path_factory.mktemp("learned") / "tiny.policy")


def situations(n: int = 300) -> np.ndarray:
    """Rows of the test distribution, moved and turned about the field, robots moving."""
    rng = np.random.default_rng(5)
    rows = make_cases(get_preset("lattice"), n, 17)
    shift = rng.uniform(-6, 6, (n, 2))
    rows[:, [RX, RY]] += shift
    rows[:, [BX, BY]] += shift
    a = rng.uniform(-math.pi, math.pi, n)
    for cols in ((BX, BY), (RVX, RVY), (BUX, BUY)):
        x, y = rows[:, cols[0]].copy(), rows[:, cols[1]].copy()
        if cols == (BX, BY):
            x, y = x - rows[:, RX], y - rows[:, RY]
        xr, yr = np.cos(a) * x - np.sin(a) * y, np.sin(a) * x + np.cos(a) * y
        if cols == (BX, BY):
            xr, yr = xr + rows[:, RX], yr + rows[:, RY]
        rows[:, cols[0]], rows[:, cols[1]] = xr, yr
    return rows


def test_mdp_state_agrees_with_training(policy):
    li = LearnedIntercept(policy=policy)
    want = np.empty(STATE_DIM)
    rows = situations()
    assert (rows[:, BY] - rows[:, RY] < 0).any() and (rows[:, BY] - rows[:, RY] > 0).any()
    for row in rows:
        row_mdp_state(row, want)
        got = li.mdp_state(world_state_from_row(row, 0.0))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_greedy_action_agrees_with_training(policy):
    pf = load_policy_file(policy)
    m = pf.qmap
    rows = situations()
    out = np.zeros((len(rows), 2))
    greedy_actions(
        m.kind, m.knots, m.counts, m.strides, m.W, 1, rows, np.ones(len(rows), bool), out
    )
    li = LearnedIntercept(policy=policy, gated=False)
    actions = set()
    for row, want in zip(rows, out, strict=True):
        a, u = li.greedy(world_state_from_row(row, 0.0))
        actions.add(a)
        np.testing.assert_allclose(action_acceleration(a, *u), want, atol=1e-9)
    assert len(actions) > 1  # the map is not flat: the comparison means something


def test_each_action_is_held_for_the_trained_time(policy):
    li = LearnedIntercept(policy=policy, gated=False)
    decisions = []
    greedy = li.greedy

    def counting(w):
        decisions.append(w.t)
        return greedy(w)

    li.greedy = counting  # type: ignore[method-assign]
    worlds = [rolling_at_robot(d=3.0 - 0.05 * k, speed=1.0 + 0.02 * k) for k in range(20)]
    worlds = [
        world(
            t=0.04 * k,
            robot=(0.0, 0.0, 0.0, 0.1 * (k % 5), 0.0, 0.0),
            ball=(w.ball.x, 0.2, w.ball.vx, w.ball.vy),
        )
        for k, w in enumerate(worlds)
    ]
    li.gain_control(worlds[0])
    cmds = [li.command(w) for w in worlds[:13]]
    assert ACTION_CYCLES == 6
    assert decisions == [worlds[0].t, worlds[6].t, worlds[12].t]
    for k in range(13):
        assert (cmds[k].ax, cmds[k].ay) == (cmds[k - k % 6].ax, cmds[k - k % 6].ay)
        assert math.isclose(math.hypot(cmds[k].ax, cmds[k].ay), 4.0)
    # a new grant of control decides at once
    li.lose_control(worlds[13])
    li.gain_control(worlds[13])
    li.command(worlds[13])
    assert decisions[-1] == worlds[13].t


def test_invocation_is_strict_commitment_looser(policy):
    li = LearnedIntercept(policy=policy, min_speed=0.3, max_angle=45, margin=0.05)
    x_lo, x_hi, y_max = working_area(get_preset("lattice"))
    assert li.lo[0] == pytest.approx(x_lo) and li.hi[0] == pytest.approx(x_hi)
    assert li.hi[1] == pytest.approx(y_max)
    inside = rolling_at_robot(d=2.0, speed=1.5)
    assert li.invocation(inside) and li.commitment(inside)
    cases = {
        "rolling away": (world(ball=(2.0, 0.0, 1.0, 0.0)), "not rolling towards", False),
        "60 deg off": (rolling_at_robot(d=2.0, speed=1.5, angle_deg=60), "deg off", True),
        "slow": (rolling_at_robot(d=2.0, speed=0.2), "0.20 m/s", True),
        "at the edge": (rolling_at_robot(d=-x_lo - 0.1, speed=1.5), "working area", True),
        "too far": (rolling_at_robot(d=-x_lo + 0.5, speed=1.5), "working area", False),
        "robot too fast": (
            world(robot=(0.0, 0.0, 0.0, 0.0, 2.6, 0.0), ball=(2.0, 0.0, -1.5, 0.0)),
            "robot vy",
            False,
        ),
    }
    for name, (w, why, committed) in cases.items():
        assert not li.invocation(w), name
        assert why in li.why, (name, li.why)
        assert li.commitment(w) == committed, name
    # a ball that has rolled past the robot: not invocable, but committed while inside the
    # area (x up to x_hi > 0 in the ball frame), where training still played
    coming = world(ball=(0.5, 0.3, -1.0, 0.0))  # ball frame x = -0.5: still coming
    assert li.invocation(coming)
    passed = world(ball=(-0.5, 0.3, -1.0, 0.0))  # ball frame x = +0.5 < x_hi
    assert not li.invocation(passed) and li.commitment(passed)


@pytest.mark.parametrize("angle", [0.0, 30.0, -30.0])
def test_max_distance_gates_invocation_at_its_boundary_not_commitment(policy, angle):
    """The final approach only: a ball just inside ``max_distance`` (either side of the robot's
    line) invokes, one just outside does not, and a committed behaviour keeps control."""
    li = LearnedIntercept(policy=policy, max_distance=1.2)
    near = rolling_at_robot(d=1.2 * 0.99, speed=1.5, angle_deg=angle)
    far = rolling_at_robot(d=1.2 * 1.01, speed=1.5, angle_deg=angle)
    assert li.invocation(near)
    assert li.invocation(rolling_at_robot(d=1.2, speed=1.5, angle_deg=angle))  # at it: inside
    assert not li.invocation(far) and "m away (> 1.2)" in li.why
    assert li.commitment(far)
    assert LearnedIntercept(policy=policy).invocation(rolling_at_robot(d=3.0, speed=1.5))


def test_ungated_plays_everywhere(policy):
    li = LearnedIntercept(policy=policy, gated=False)
    assert li.invocation(world(ball=(2.0, 0.0, 1.0, 0.0)))
    assert li.invocation(rolling_at_robot(d=20.0))
    # a ball at rest has no MDP frame until it has been seen rolling
    li = LearnedIntercept(policy=policy, gated=False)
    rest = world(ball=(2.0, 0.0, 0.0, 0.0))
    assert not li.invocation(rest) and "never seen rolling" in li.why
    assert li.command(rest).brake
    li.commitment(rolling_at_robot())  # reading a rolling ball is enough to keep its frame
    assert li.invocation(rest)
    np.testing.assert_allclose(li.mdp_state(rest), [-2.0, 0.0, 0.0, 0.0, 0.0], atol=1e-12)


def test_bad_input_never_crashes(policy):
    li = LearnedIntercept(policy=policy)
    for w in (
        world(ball=None),
        world(ball=(math.nan, 0.0, -1.0, 0.0)),
        world(robot=(0.0, 0.0, 0.0, math.inf, 0.0, 0.0)),
        world(stale=True),
    ):
        assert not li.invocation(w) and not li.commitment(w)
        assert li.command(w).brake
        assert li.mdp_state(w) is None


def test_parameters_are_checked(policy):
    for kw, match in (
        (dict(hold_cycles=0), "hold_cycles"),
        (dict(max_angle=120), "max_angle"),
        (dict(min_speed=0.1, release_speed=0.2), "looser"),
        (dict(margin=0.5), "margin"),
        (dict(max_distance=-1.0), "max_distance"),
        (dict(max_distance=math.nan), "max_distance"),
    ):
        with pytest.raises(ValueError, match=match):
            LearnedIntercept(policy=policy, **kw)


def test_policy_paths(tmp_path):
    assert resolve_path("package:x.policy") == package_data() / "x.policy"
    assert describe_path(package_data() / "x.policy") == "package:x.policy"
    assert resolve_path("a/b.policy", tmp_path) == tmp_path / "a" / "b.policy"
    with pytest.raises(ValueError, match="package path"):
        resolve_path("package:../secret")
    with pytest.raises(PolicyFileError, match="nothing.policy"):
        LearnedIntercept(policy=tmp_path / "nothing.policy")
    bad = tmp_path / "bad.policy"
    bad.write_bytes(b"not a policy")
    with pytest.raises(PolicyFileError, match="not a Tribots policy"):
        LearnedIntercept(policy=bad)


@pytest.mark.parametrize("preset", ["grid", "lattice", "delay"])
def test_shipped_policy(preset):
    assert DEFAULT_POLICY.replace("{preset}", preset) == shipped_policy(preset)
    li = LearnedIntercept(preset=preset, v_max=get_preset(preset).v_max)
    assert li.policy_path == resolve_path(f"package:intercept-{preset}.policy")
    assert li.pf.preset == preset
    x_lo, x_hi, y_max = working_area(get_preset(preset))
    np.testing.assert_allclose(li.lo[:2], [x_lo, 0.0])
    np.testing.assert_allclose(li.hi[:2], [x_hi, y_max])
    assert li.invocation(rolling_at_robot(d=-x_lo / 2, speed=0.4)), li.why


def rolling_with_robot(d: float, rel: float, y: float = 0.0) -> "object":
    """Ball at (d, y) rolling at 0.6 m/s towards the robot at the origin, the robot backing
    away at 0.6 - ``rel`` (``rel`` > 0: closing in; < 0: falling behind)."""
    return world(robot=(0.0, 0.0, 0.0, -0.6 + rel, 0.0, 0.0), ball=(d, y, -0.6, 0.0))


@pytest.mark.parametrize("y", [0.0, 0.05, -0.05])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_hand_over_once_close_and_rolling_with_the_ball_at_both_boundaries(y, sign):
    """Closer than ``hand_over_within`` and slower than ``hand_over_speed`` relative to the
    ball: neither invocable nor committed (the next option makes the touch); just outside
    either limit, or with hand-over off (the default), the learned intercept plays on."""
    li = LearnedIntercept(preset="lattice", hand_over_within=0.45, hand_over_speed=0.5)
    plain = LearnedIntercept(preset="lattice")
    d_in, d_out = (0.45**2 - y * y) ** 0.5 * 0.99, (0.45**2 - y * y) ** 0.5 * 1.01
    handed = rolling_with_robot(d_in, sign * 0.5 * 0.99, y)
    assert not li.invocation(handed) and "handed over" in li.why
    assert not li.commitment(handed) and "handed over" in li.why
    assert plain.invocation(handed) and plain.commitment(handed), plain.why
    for w in (
        rolling_with_robot(d_out, sign * 0.5 * 0.99, y),  # just too far
        rolling_with_robot(d_in, sign * 0.5 * 1.01, y),  # just too fast
    ):
        assert plain.invocation(w), plain.why
        assert li.invocation(w) and li.commitment(w), li.why
    # at either limit exactly: not handed over (both tests are strict)
    assert li.commitment(rolling_with_robot(0.45, 0.0)), li.why
    assert li.commitment(rolling_with_robot(0.3, sign * 0.5)), li.why
    assert not li.commitment(rolling_with_robot(0.3, sign * 0.5 * 0.99))


def test_hand_over_limits_are_checked():
    for kw, match in (
        (dict(hand_over_within=-0.1), "hand_over_within"),
        (dict(hand_over_within=math.nan), "hand_over_within"),
        (dict(hand_over_speed=-0.1), "hand_over_speed"),
        (dict(hand_over_speed=math.inf), "hand_over_speed"),
    ):
        with pytest.raises(ValueError, match=match):
            LearnedIntercept(preset="lattice", **kw)


def test_the_default_tree_hands_the_final_touch_to_finish_and_takes_it_back_when_far():
    """Arbitration order in the shipped tree: the learned intercept leads the approach; close
    and rolling with the ball it hands over, to catch if the ball still rolls at the robot,
    else to ``finish`` (catch for any ball, near it only); the same ball farther off is the
    learned intercept's again."""
    from behaviours import TreeTicker, load_tree
    from behaviours.trees import preset_defaults

    ticker = TreeTicker(load_tree(None, preset_defaults(get_preset("lattice"))))
    far = rolling_at_robot(d=2.0, speed=1.0)
    ticker.tick(far)
    assert ticker.leaf == "learned", ticker.trace.lines()
    ticker.tick(rolling_with_robot(0.35, 0.1))
    assert ticker.leaf == "catch", ticker.trace.lines()
    ticker.tick(far)
    assert ticker.leaf == "learned", ticker.trace.lines()
    # matched beside a ball that rolls across, a little away: catch (90 deg) may not take it
    across = world(robot=(0.0, 0.0, 0.0, 0.1, 0.55, 0.0), ball=(0.35, 0.0, 0.1, 0.6))
    ticker.tick(across)
    assert ticker.leaf == "finish", ticker.trace.lines()
