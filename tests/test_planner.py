"""Planning at decision time (``tribots.core.planner``): depth 0 is the greedy policy, deeper
searches agree with a slow reference built on the simulator's own step, intercepting now wins
over a bump, the search respects the task's mirror symmetry, and ``lookahead`` reaches the
batch scorer, the behaviour, trees and the command line with its range checked."""

import math

import numpy as np
import pytest

from behaviours.config import ConfigError, load_config
from behaviours.learned import LearnedIntercept
from behaviours.testing import world
from sim import score_policy
from sim.physics import physics_step
from sim.presets import get_preset
from tribots.cli import main
from tribots.core.approx import FunctionMap
from tribots.core.mdp import (
    FAIL_VALUE,
    GAMMA,
    INTERCEPT_REWARD,
    STEP_REWARD,
    action_acceleration,
    canonical_state,
    mirror_action,
    row_mdp_state,
)
from tribots.core.model import clip_acceleration
from tribots.core.planner import (
    HOLD_STEPS,
    MAX_LOOKAHEAD,
    Planner,
    rollout_action,
    working_area_of,
)
from tribots.core.policyfile import PolicyFile, save_policy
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
)
from tribots.learning.batch_policy import LearnedPolicy, greedy_actions
from tribots.learning.train import paper_map

V_MAX = 2.5


def small_map(seed: int = 1) -> FunctionMap:
    """A coarse lattice over the paper's lattice working area, with seeded random values (so
    that greedy and planned choices differ and ties do not happen)."""
    paper = paper_map(get_preset("lattice"), "lattice")
    m = FunctionMap.lattice(paper.lo, paper.hi, (5, 4, 4, 4, 3), 8)
    m.W[:] = np.random.default_rng(seed).uniform(-2.0, 60.0, m.W.shape)
    return m


def rows(n: int, seed: int = 7) -> np.ndarray:
    """World-frame state rows near the test distribution: a ball 0.4-3 m away rolling roughly
    at the robot, which moves and turns, the ball frame not aligned with the world's."""
    rng = np.random.default_rng(seed)
    out = np.zeros((n, STATE_SIZE))
    for i in range(n):
        r = rng.uniform(0.4, 3.0)
        phi = rng.uniform(-0.8, 0.8)
        turn = rng.uniform(-math.pi, math.pi)
        bdir = phi + math.pi + rng.uniform(-0.3, 0.3)
        out[i, RX], out[i, RY] = rng.uniform(-1, 1, 2)
        out[i, BX] = out[i, RX] + r * math.cos(phi + turn)
        out[i, BY] = out[i, RY] + r * math.sin(phi + turn)
        out[i, BUX], out[i, BUY] = math.cos(bdir + turn), math.sin(bdir + turn)
        out[i, BSPEED] = rng.uniform(0.3, 2.5)
        out[i, RVX], out[i, RVY] = rng.uniform(-1.2, 1.2, 2)
        out[i, HEADING] = math.atan2(out[i, BY] - out[i, RY], out[i, BX] - out[i, RX])
        out[i, OMEGA] = rng.uniform(-1, 1)
    return out


# -- a slow reference: the simulator's physics_step, the MDP of training, plain recursion ----


def ref_leaf(m: FunctionMap, mirror: bool, s: np.ndarray) -> float:
    x = np.empty(5)
    row_mdp_state(s, x)
    if mirror:
        canonical_state(x)
    return float(m.values(x).max())


def ref_value(m: FunctionMap, mirror: bool, s: np.ndarray, a: int, depth: int) -> float:
    """Value of action ``a`` in ``s`` followed by the best ``depth - 1`` more actions."""
    x_lo, x_hi, y_max = working_area_of(m)
    s = s.copy()
    ax, ay = clip_acceleration(*action_acceleration(a, s[BUX], s[BUY]))
    o = RUNNING
    for _ in range(HOLD_STEPS):
        o = physics_step(s, ax, ay, V_MAX)
        if o != RUNNING:
            break
    if o == INTERCEPT:
        return STEP_REWARD + INTERCEPT_REWARD
    if o == CONTACT:
        return FAIL_VALUE
    x = np.empty(5)
    row_mdp_state(s, x)
    if not (x_lo <= x[0] <= x_hi and abs(x[1]) <= y_max):
        return FAIL_VALUE
    if depth == 1:
        return STEP_REWARD + GAMMA * ref_leaf(m, mirror, s)
    return STEP_REWARD + GAMMA * max(ref_value(m, mirror, s, b, depth - 1) for b in range(8))


def ref_plan(m: FunctionMap, mirror: bool, s: np.ndarray, depth: int) -> tuple[int, float]:
    """The best first action (the first of equals in the canonical frame) and its value."""
    x = np.empty(5)
    row_mdp_state(s, x)
    mirrored = mirror and canonical_state(x)
    best_a, best_v = 0, -math.inf
    for c in range(8):
        a = mirror_action(c) if mirrored else c
        v = ref_value(m, mirror, s, a, depth)
        if v > best_v:
            best_a, best_v = a, v
    return best_a, best_v


# -- the planner -----------------------------------------------------------------------------


def test_a_rollout_is_the_simulators_steps_bit_for_bit():
    """The planner's rollout and ``sim.physics.physics_step`` (24 steps, the clipped action):
    the same rows to the last bit and the same outcome, touches included."""
    obs = np.concatenate([rows(50), contact_state()[None, :]])
    outcomes = set()
    for s in obs:
        for a in range(8):
            ax, ay = action_acceleration(a, s[BUX], s[BUY])
            mine, sims = s.copy(), s.copy()
            o = rollout_action(mine, ax, ay, V_MAX, HOLD_STEPS)
            cx, cy = clip_acceleration(ax, ay)
            want = RUNNING
            for _ in range(HOLD_STEPS):
                if (want := physics_step(sims, cx, cy, V_MAX)) != RUNNING:
                    break
            assert o == want
            np.testing.assert_array_equal(mine, sims)
            outcomes.add(o)
    assert outcomes == {RUNNING, INTERCEPT, CONTACT}


def test_a_leaf_rollout_out_of_reach_is_the_full_rollout_but_the_heading():
    """The leaves' fast rollout: where the ball stays out of reach it gives the full rollout's
    position, velocity and ball to the last bit; where the ball comes within reach (the touches
    and the near passes) it declines, so the planner rolls that leaf out in full."""
    from tribots.core.constants import BALL_RADIUS, ROBOT_RADIUS
    from tribots.core.planner import rollout_out_of_reach

    REACH = ROBOT_RADIUS + BALL_RADIUS  # noqa: N806 - the touch test's radius

    obs = np.concatenate([rows(50), contact_state()[None, :]])
    taken = declined = 0
    moved = [RX, RY, RVX, RVY, BX, BY, BSPEED]
    for s in obs:
        for a in range(8):
            ax, ay = action_acceleration(a, s[BUX], s[BUY])
            full, fast, sims = s.copy(), s.copy(), s.copy()
            o = rollout_action(full, ax, ay, V_MAX, HOLD_STEPS)
            cx, cy = clip_acceleration(ax, ay)
            nearest = math.inf  # the ball's nearest approach to the centre, step by step
            for _ in range(HOLD_STEPS):
                done = physics_step(sims, cx, cy, V_MAX) != RUNNING
                nearest = min(nearest, math.hypot(sims[BX] - sims[RX], sims[BY] - sims[RY]))
                if done:
                    break
            if rollout_out_of_reach(fast, ax, ay, V_MAX, HOLD_STEPS):
                taken += 1
                assert o == RUNNING and nearest > REACH
                np.testing.assert_array_equal(fast[moved], full[moved])
                assert fast[HEADING] == s[HEADING]
            else:
                declined += 1
                assert nearest <= REACH * (1 + 1e-9)
    assert taken > 0 and declined > 0


@pytest.mark.parametrize("mirror", [True, False])
def test_depth_zero_is_the_greedy_policy(mirror):
    m = small_map()
    obs = rows(300)
    active = np.ones(len(obs), dtype=np.bool_)
    greedy = np.empty((len(obs), 2))
    greedy_actions(m.kind, m.knots, m.counts, m.strides, m.W, int(mirror), obs, active, greedy)
    p = Planner(m, mirror, V_MAX, 0)
    planned = np.empty_like(greedy)
    p.plan_batch(obs, active, planned)
    np.testing.assert_array_equal(planned, greedy)
    a, v = p.plan(obs[0])
    assert v == ref_leaf(m, mirror, obs[0])


@pytest.mark.parametrize("depth", [1, 2])
def test_the_plan_is_the_best_rollout_plus_discounted_leaf(depth):
    m = small_map()
    p = Planner(m, True, V_MAX, depth)
    for s in rows(6 if depth == 1 else 3, seed=depth):
        a, v = p.plan(s)
        ra, rv = ref_plan(m, True, s, depth)
        assert a == ra
        assert v == pytest.approx(rv, abs=1e-9)


def test_the_plan_differs_from_greedy_somewhere():
    """Not a test that cannot fail: on these states depth 1 changes some decisions."""
    m = small_map()
    g, p = Planner(m, True, V_MAX, 0), Planner(m, True, V_MAX, 1)
    obs = rows(40)
    assert any(g.plan(s)[0] != p.plan(s)[0] for s in obs)


def contact_state() -> np.ndarray:
    """Ball 4 cm in front of the face rolling at the robot at 0.6 m/s, the robot moving at it
    at 0.2 m/s: backing off along the ball's path (action 0) intercepts within the action,
    every other action bumps the ball."""
    s = np.zeros(STATE_SIZE)
    s[BX], s[BUX], s[BSPEED], s[RVX] = 0.30, -1.0, 0.6, 0.2
    return s


def test_an_intercept_now_beats_a_bump_the_map_prefers():
    m = small_map()
    m.W[:] = 0.0
    m.W[:, 4] = 100.0  # the map says: drive at the ball (a bump)
    s = contact_state()
    outcomes = []
    for a in range(8):
        r = s.copy()
        ax, ay = clip_acceleration(*action_acceleration(a, -1.0, 0.0))
        o = RUNNING
        for _ in range(HOLD_STEPS):
            if (o := physics_step(r, ax, ay, V_MAX)) != RUNNING:
                break
        outcomes.append(o)
    assert outcomes[0] == INTERCEPT and outcomes[4] == CONTACT
    assert Planner(m, True, V_MAX, 0).plan(s)[0] == 4
    for depth in (1, 2, 3):
        a, v = Planner(m, True, V_MAX, depth).plan(s)
        assert a == 0
        assert v == STEP_REWARD + INTERCEPT_REWARD


def mirrored(s: np.ndarray) -> np.ndarray:
    """``s`` reflected in the world's x axis (ball rolling along -x: the ball frame's axis)."""
    t = s.copy()
    for c in (RY, RVY, HEADING, OMEGA, BY, BUY):
        t[c] = -t[c]
    return t


@pytest.mark.parametrize("depth", [0, 1, 2])
def test_a_mirrored_state_gets_the_mirrored_action(depth):
    m = small_map(3)
    p = Planner(m, True, V_MAX, depth)
    rng = np.random.default_rng(5)
    for _ in range(8):
        s = np.zeros(STATE_SIZE)
        s[BX], s[BY] = rng.uniform(0.8, 2.5), rng.uniform(0.1, 0.8)
        s[BUX], s[BSPEED] = -1.0, rng.uniform(0.5, 2.0)
        s[RVX], s[RVY] = rng.uniform(-1, 1, 2)
        s[HEADING] = math.atan2(s[BY], s[BX])
        a, v = p.plan(s)
        b, w = p.plan(mirrored(s))
        assert b == mirror_action(a)
        assert w == pytest.approx(v, abs=1e-9)


def test_lookahead_range():
    m = small_map()
    Planner(m, True, V_MAX, MAX_LOOKAHEAD)
    for bad in (-1, MAX_LOOKAHEAD + 1, 1.5, True):
        with pytest.raises(ValueError, match="lookahead"):
            Planner(m, True, V_MAX, bad)


# -- wiring ----------------------------------------------------------------------------------


@pytest.mark.parametrize("preset_name,compensate", [("lattice", False), ("delay", True)])
def test_learned_policy_plans_in_the_batch_scorer(preset_name, compensate):
    """Depth 0 scores exactly as the greedy policy; depth 1 runs (from the predicted state
    with a compensated policy on the delay preset) and scores differently."""
    m = small_map()
    preset = get_preset(preset_name)
    greedy = score_policy(LearnedPolicy(m, True, "g", compensate), preset, 60, 3)
    zero = score_policy(LearnedPolicy(m, True, "g", compensate, lookahead=0), preset, 60, 3)
    one = score_policy(LearnedPolicy(m, True, "g", compensate, lookahead=1), preset, 60, 3)
    assert (zero.intercepts, zero.bumps, zero.mean_time) == (
        greedy.intercepts,
        greedy.bumps,
        greedy.mean_time,
    )
    assert one.policy == "g lookahead 1"
    assert (one.intercepts, one.bumps, one.timeouts) != (
        greedy.intercepts,
        greedy.bumps,
        greedy.timeouts,
    ) or one.mean_time != greedy.mean_time


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("planner") / "small.policy"
    save_policy(path, PolicyFile(small_map(), True, "lattice", {"name": "small"}))
    return path


def test_the_behaviour_decides_as_the_planner(policy_file):
    s = contact_state()
    s[BY], s[RVY] = 0.05, 0.1
    w = world(robot=(0.0, 0.0, 0.0, s[RVX], s[RVY], 0.0), ball=(s[BX], s[BY], -s[BSPEED], 0.0))
    for k in (0, 2):
        b = LearnedIntercept(policy=policy_file, gated=False, lookahead=k, v_max=V_MAX)
        b.command(w)
        assert b.action == Planner(b.pf.qmap, True, V_MAX, k).plan(s)[0]
    with pytest.raises(ValueError, match="lookahead"):
        LearnedIntercept(policy=policy_file, lookahead=MAX_LOOKAHEAD + 1)


def tree(policy_file, k: int | None) -> str:
    """A tree of the learned intercept (its table setting ``lookahead = k`` unless None)."""
    own = "" if k is None else f"lookahead = {k}\n"
    return (
        "[tree]\noptions = ['l', 's']\n"
        f"[behaviours.l]\ntype = 'learned_intercept'\npolicy = '{policy_file.as_posix()}'\n"
        f"{own}[behaviours.s]\ntype = 'stop'\n"
    )


def test_lookahead_is_a_tree_parameter(tmp_path, policy_file):
    f = tmp_path / "t.toml"
    f.write_text(tree(policy_file, 3))
    learned = next(b for b in load_config(f).build().walk() if isinstance(b, LearnedIntercept))
    assert learned.lookahead == 3
    f.write_text(tree(policy_file, 5))
    with pytest.raises(ConfigError, match="lookahead"):
        load_config(f).build()


def run_cli(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("k", [0, MAX_LOOKAHEAD])
def test_eval_accepts_the_lookahead_range(capsys, policy_file, k):
    rc, out, err = run_cli(
        capsys, "eval", "--policy", str(policy_file), "--cases", "3", "--lookahead", str(k)
    )
    assert rc == 0, err
    assert "intercept" in out


@pytest.mark.parametrize("command", ["eval", "scenario", "run"])
@pytest.mark.parametrize("k", [-1, MAX_LOOKAHEAD + 1])
def test_lookahead_outside_the_range_is_a_usage_error(capsys, policy_file, command, k):
    argv = [command, "--lookahead", str(k)]
    argv += ["--policy", str(policy_file)] if command != "scenario" else []
    rc, out, err = run_cli(capsys, *argv)
    assert rc == 2
    assert out == ""
    assert err.count("\n") == 1 and "--lookahead" in err and "Traceback" not in err


def test_scenario_accepts_the_lookahead_range(capsys, policy_file):
    for k in (0, MAX_LOOKAHEAD):
        rc, out, err = run_cli(
            capsys, "scenario", "--policy", str(policy_file), "--cases", "1", "--quiet",
            "--compare", "learned", "--lookahead", str(k), "--json",
        )  # fmt: skip
        assert rc == 0, err


def test_baselines_do_not_plan(capsys):
    rc, out, err = run_cli(capsys, "eval", "--policy", "catch", "--lookahead", "1")
    assert rc == 2 and "learned" in err


def test_the_controller_builds_a_planning_learned_intercept(policy_file, tmp_path):
    from tribots.runtime.controller import ControllerConfig

    c = ControllerConfig(v_max=2.0, policy=str(policy_file), lookahead=2)
    learned = next(b for b in c.build_tree().walk() if isinstance(b, LearnedIntercept))
    assert (learned.lookahead, learned.v_max) == (2, 2.0)
    assert "lookahead 2" in c.describe()
    f = tmp_path / "t.toml"
    # the runner's lookahead is the tree's default; the behaviour's own table wins over it
    for own, k, want in ((None, None, 0), (None, 3, 3), (1, None, 1), (1, 3, 1)):
        f.write_text(tree(policy_file, own))
        c = ControllerConfig(tree=str(f), lookahead=k)
        learned = next(b for b in c.build_tree().walk() if isinstance(b, LearnedIntercept))
        assert learned.lookahead == want
    for bad in ({"lookahead": 5}, {"lookahead": -1}, {"policy": "catch", "lookahead": 1}):
        with pytest.raises(ValueError, match="lookahead"):
            ControllerConfig(**bad)
