"""Q-learning kernel, training runs and the learned policy.

Reproducibility is checked bit for bit (a seed names one result, however the run is cut into
chunks); learning is checked by an effect far outside noise (an all-zero map never
intercepts; a little training makes it intercept a sizeable share); the acting side is
checked against the map's own values on the MDP state of :mod:`tribots.core.mdp`.
"""

import math

import numpy as np
import pytest

import tribots.core.mdp
import tribots.core.planner
import tribots.learning.batch_policy
import tribots.learning.qlearn
from sim import get_preset, score_policy
from sim.batch import BatchSim
from sim.cases import make_cases
from tribots.core.mdp import leaves_working_area, mdp_state, row_mdp_state
from tribots.core.state import (
    BSPEED,
    BUX,
    BUY,
    BX,
    BY,
    HEADING,
    OMEGA,
    RVX,
    RVY,
    RX,
    RY,
    STATE_SIZE,
)
from tribots.learning.batch_policy import LearnedPolicy, greedy_actions
from tribots.learning.qlearn import (
    CARRY_SIZE,
    N_STATS,
    ST_CONTACTS,
    ST_EXITS,
    ST_INTERCEPTS,
    ST_TRAJECTORIES,
    q_learn,
    seed_kernel_rng,
    state_row_from_mdp,
)
from tribots.learning.train import MapSpec, make_config, paper_map, train

GRID = get_preset("grid")
LATTICE = get_preset("lattice")
DELAY = get_preset("delay")
PRESETS = {"grid": GRID, "lattice": LATTICE, "delay": DELAY}
NO_POOL = np.zeros((0, 2 * STATE_SIZE + 2))


def small_spec(preset, kind="grid", sizes=(4, 4, 3, 3, 3), mirror=True) -> MapSpec:
    """The paper's working area at a tiny resolution."""
    base = paper_map(preset, kind, mirror)
    return MapSpec(kind, base.lo, base.hi, sizes, mirror)


def run_kernel(preset, spec, chunks, seed, mode="trajectory", qmap=None, **config):
    """Call the kernel once per chunk, carrying its state, as ``train`` does."""
    qmap = qmap or spec.build()
    steps = sum(chunks)
    cfg = make_config(preset, steps, mode, spec.mirror, **config)
    seed_kernel_rng(seed)
    row = np.zeros(STATE_SIZE)
    obs = np.zeros(STATE_SIZE)
    carry = np.zeros(CARRY_SIZE)
    stats = np.zeros(N_STATS)
    done = 0
    for n in chunks:
        q_learn(
            qmap.kind,
            qmap.knots,
            qmap.counts,
            qmap.strides,
            qmap.W,
            cfg,
            n,
            done,
            row,
            obs,
            carry,
            stats,
            NO_POOL,
        )
        done += n
    return qmap.W.copy(), stats.copy()


def expected_acc(k: int, ux: float, uy: float) -> tuple[float, float]:
    """Action k by hand: 4 m/s^2 at k * 45 degrees from the ball's direction (ux, uy)."""
    th = k * math.pi / 4
    return (
        4 * (math.cos(th) * ux - math.sin(th) * uy),
        4 * (math.cos(th) * uy + math.sin(th) * ux),
    )


def random_rows(rng: np.random.Generator, n: int) -> np.ndarray:
    """Observation rows anywhere on the field, ball in any direction, either side of the robot."""
    rows = np.zeros((n, STATE_SIZE))
    rows[:, RX] = rng.uniform(-4, 4, n)
    rows[:, RY] = rng.uniform(-3, 3, n)
    rows[:, RVX] = rng.uniform(-1, 1, n)
    rows[:, RVY] = rng.uniform(-1, 1, n)
    rows[:, HEADING] = rng.uniform(-math.pi, math.pi, n)
    rows[:, OMEGA] = rng.uniform(-3, 3, n)
    rows[:, BX] = rows[:, RX] + rng.uniform(-1.8, 1.8, n)
    rows[:, BY] = rows[:, RY] + rng.uniform(-1.8, 1.8, n)
    phi = rng.uniform(-math.pi, math.pi, n)
    rows[:, BUX] = np.cos(phi)
    rows[:, BUY] = np.sin(phi)
    rows[:, BSPEED] = rng.uniform(0, 0.5, n)
    return rows


def random_map(spec: MapSpec, seed: int):
    qmap = spec.build()
    qmap.W[:] = np.random.default_rng(seed).normal(size=qmap.W.shape)
    return qmap


# ---------------------------------------------------------------- reproducibility


@pytest.mark.parametrize(
    "preset, kind, mode",
    [
        ("grid", "grid", "trajectory"),
        ("delay", "lattice", "trajectory"),
        ("lattice", "lattice", "transition"),
    ],
)
def test_chunks_give_the_same_run_as_one_call(preset, kind, mode):
    p = PRESETS[preset]
    sizes = (4, 4, 3, 3, 3) if kind == "grid" else (3, 3, 3, 3, 3)
    spec = small_spec(p, kind, sizes)
    W1, s1 = run_kernel(p, spec, [12_000], seed=3, mode=mode)
    W2, s2 = run_kernel(p, spec, [1, 2, 997, 4_000, 7_000], seed=3, mode=mode)
    assert np.count_nonzero(W1) > 0
    assert s1[ST_INTERCEPTS] + s1[ST_CONTACTS] + s1[ST_EXITS] > 0
    np.testing.assert_array_equal(W1, W2)
    np.testing.assert_array_equal(s1, s2)


def test_same_seed_same_map_other_seed_other_map():
    spec = small_spec(GRID)
    a = train(GRID, spec, 8_000, seed=4).qmap.W
    b = train(GRID, spec, 8_000, seed=4).qmap.W
    c = train(GRID, spec, 8_000, seed=5).qmap.W
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_train_chunking_and_scoring_do_not_change_the_run():
    # scoring in between chunks must not touch the kernel's random state
    spec = small_spec(DELAY, "lattice", (3, 3, 3, 3, 3))
    one = train(DELAY, spec, 9_000, seed=2, eval_every=0)
    cut = train(DELAY, spec, 9_000, seed=2, eval_every=4_000, eval_cases=40, chunk=1_234)
    np.testing.assert_array_equal(one.qmap.W, cut.qmap.W)
    assert [c["steps"] for c in cut.curve] == [4_000, 8_000, 9_000]
    assert one.stats["trajectories"] == cut.stats["trajectories"]
    assert one.stats["intercepts"] == cut.stats["intercepts"]


# ---------------------------------------------------------------- learning


def test_training_learns_to_intercept():
    spec = small_spec(GRID)
    untrained = score_policy(LearnedPolicy(spec.build(), True, "zero"), GRID, 300, seed=77)
    result = train(GRID, spec, 50_000, seed=1)
    trained = score_policy(result.policy(), GRID, 300, seed=77)
    # all-zero Q: always action 0, accelerating with the ball, away from it: no intercepts
    assert untrained.intercept < 0.05
    assert trained.intercept > untrained.intercept + 0.10
    assert result.stats["intercepts"] > 0
    # the ball 0.35 m ahead, slow, robot at rest and facing it: an intercept in reach,
    # worth more than endless punishment and in fact positive
    q = result.qmap.values(np.array([-0.35, 0.05, 0.0, 0.0, 0.25]))
    assert q.max() > 0.0


def test_transition_mode_trains_and_reports():
    spec = small_spec(GRID)
    r = train(GRID, spec, 5_000, seed=1, mode="transition")
    assert np.count_nonzero(r.qmap.W) > 0
    assert r.stats["trajectories"] == 0
    assert r.stats["intercepts"] + r.stats["touches"] + r.stats["exits"] <= 5_000
    with pytest.raises(ValueError, match="mode"):
        train(GRID, spec, 10, seed=1, mode="nosuch")
    with pytest.raises(ValueError, match="steps"):
        train(GRID, spec, 0, seed=1)


@pytest.mark.parametrize("kind", ["grid", "lattice"])
def test_transition_mode_updates_one_node_row_per_step(kind):
    """A transition starts exactly at a node: one row (its own) and one action change.

    With alpha = 1 and W = 0 before each step, the changed entry is the target itself:
    -0.2 + 0.92 * 0 going on, -2.5 failing, -0.2 + 500 intercepting.
    """
    sizes = (4, 4, 3, 3, 3) if kind == "grid" else (3, 3, 3, 3, 3)
    spec = small_spec(GRID, kind, sizes)
    qmap = spec.build()
    cfg = make_config(GRID, 1, "transition", True, alpha0=1.0, alpha1=1.0)
    seed_kernel_rng(9)
    row, obs, carry, stats = (
        np.zeros(STATE_SIZE),
        np.zeros(STATE_SIZE),
        np.zeros(CARRY_SIZE),
        np.zeros(N_STATS),
    )
    seen = []
    for t in range(300):
        qmap.W[:] = 0.0
        before = stats[ST_INTERCEPTS]
        q_learn(
            qmap.kind,
            qmap.knots,
            qmap.counts,
            qmap.strides,
            qmap.W,
            cfg,
            1,
            t,
            row,
            obs,
            carry,
            stats,
            NO_POOL,
        )
        nz = np.argwhere(qmap.W != 0.0)
        assert len(nz) == 1, f"step {t} changed {len(nz)} entries"
        v = qmap.W[tuple(nz[0])]
        assert min(abs(v - t_) for t_ in (-0.2, -2.5, 499.8)) < 1e-9, v
        assert (abs(v - 499.8) < 1e-9) == (stats[ST_INTERCEPTS] == before + 1)
        seen.append(round(v, 6))
    assert stats[ST_TRAJECTORIES] == 0
    assert {-0.2, -2.5} <= set(seen)


@pytest.mark.parametrize("kind", ["grid", "lattice"])
def test_a_step_that_goes_on_is_discounted(kind):
    """With every weight 1 and alpha = 1 the changed entry is the target itself, and going on
    it is -0.2 + 0.92 * 1 (the successor's value discounted): a changed GAMMA or a dropped
    discount fails this (with W = 0, as above, the discount multiplies nothing)."""
    sizes = (4, 4, 3, 3, 3) if kind == "grid" else (3, 3, 3, 3, 3)
    qmap = small_spec(GRID, kind, sizes).build()
    cfg = make_config(GRID, 1, "transition", True, alpha0=1.0, alpha1=1.0)
    seed_kernel_rng(9)
    row, obs, carry, stats = (
        np.zeros(STATE_SIZE),
        np.zeros(STATE_SIZE),
        np.zeros(CARRY_SIZE),
        np.zeros(N_STATS),
    )
    going_on = -0.2 + 0.92 * 1.0
    seen = []
    for t in range(200):
        qmap.W[:] = 1.0
        q_learn(
            qmap.kind, qmap.knots, qmap.counts, qmap.strides, qmap.W, cfg, 1, t,
            row, obs, carry, stats, NO_POOL,
        )  # fmt: skip
        nz = np.argwhere(qmap.W != 1.0)
        assert len(nz) == 1, f"step {t} changed {len(nz)} entries"
        v = float(qmap.W[tuple(nz[0])])
        assert min(abs(v - t_) for t_ in (going_on, -2.5, 499.8)) < 1e-9, v
        seen.append(round(v, 9))
    assert round(going_on, 9) in seen and -2.5 in seen


def test_the_working_area_ends_at_the_same_distance_on_either_side_of_y():
    """A state just beyond y_max on the -y side leaves the working area as on the +y side;
    just inside it does not (and the same at both ends of x)."""
    x_lo, x_hi, y_max = -1.8, 0.5, 1.2
    e = 1e-9

    def leaves(x: float, y: float) -> bool:
        return bool(leaves_working_area(np.array([x, y, 0.0, 0.0, 0.0]), x_lo, x_hi, y_max))

    for y in (y_max - e, -(y_max - e), 0.0, y_max, -y_max):
        assert not leaves(0.0, y), y
    for y in (y_max + e, -(y_max + e)):
        assert leaves(0.0, y), y
    assert not leaves(x_lo + e, 0.0) and not leaves(x_hi - e, 0.0)
    assert leaves(x_lo - e, 0.0) and leaves(x_hi + e, 0.0)
    # training and the lookahead fail a trajectory by this one test
    assert tribots.learning.qlearn.leaves_working_area is leaves_working_area
    assert tribots.core.planner.leaves_working_area is leaves_working_area


@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("y_max,exits", [(0.5, True), (1.5, False)])
def test_the_kernel_counts_a_ball_beyond_either_side_as_an_exit(side, y_max, exits):
    """Transitions from nodes 0.7 to 1.0 m to one side of the ball's path, ball and robot all
    but still: an action (0.24 s at 4 m/s^2) moves the robot under 0.12 m, so each step ends
    beyond y_max = 0.5 (an exit, the failing target) or inside y_max = 1.5 (going on)."""
    ys = sorted((side * 0.7, side * 1.0))
    knots = ((-1.5, -1.2), tuple(ys), (-0.01, 0.01), (-0.01, 0.01), (0.0, 0.01))
    lo, hi = tuple(k[0] for k in knots), tuple(k[-1] for k in knots)
    qmap = MapSpec("lattice", lo, hi, (2, 2, 2, 2, 2), False, knots).build()
    n = 100
    cfg = make_config(GRID, n, "transition", False, alpha0=1.0, alpha1=1.0)._replace(y_max=y_max)
    seed_kernel_rng(5)
    row, obs, carry, stats = (
        np.zeros(STATE_SIZE),
        np.zeros(STATE_SIZE),
        np.zeros(CARRY_SIZE),
        np.zeros(N_STATS),
    )
    q_learn(
        qmap.kind, qmap.knots, qmap.counts, qmap.strides, qmap.W, cfg, n, 0,
        row, obs, carry, stats, NO_POOL,
    )  # fmt: skip
    assert stats[ST_CONTACTS] == stats[ST_INTERCEPTS] == 0
    assert stats[ST_EXITS] == (n if exits else 0)


def test_trajectory_mode_on_a_lattice_spreads_updates_over_a_simplex():
    # the contrast to the test above: off-node states touch several lattice rows at once
    spec = small_spec(GRID, "lattice", (3, 3, 3, 3, 3))
    qmap = spec.build()
    cfg = make_config(GRID, 1, "trajectory", True, alpha0=1.0, alpha1=1.0)
    seed_kernel_rng(9)
    row, obs, carry, stats = (
        np.zeros(STATE_SIZE),
        np.zeros(STATE_SIZE),
        np.zeros(CARRY_SIZE),
        np.zeros(N_STATS),
    )
    most = 0
    for t in range(50):
        qmap.W[:] = 0.0
        q_learn(
            qmap.kind,
            qmap.knots,
            qmap.counts,
            qmap.strides,
            qmap.W,
            cfg,
            1,
            t,
            row,
            obs,
            carry,
            stats,
            NO_POOL,
        )
        most = max(most, np.count_nonzero(qmap.W))
    assert most > 1


def test_transition_start_rows_have_the_node_as_mdp_state():
    x = np.array([-0.7, 0.4, 0.3, -0.6, 0.25])
    row = np.full(STATE_SIZE, np.nan)
    state_row_from_mdp(x, row)
    out = np.empty(5)
    row_mdp_state(row, out)
    np.testing.assert_allclose(out, x, atol=1e-12)
    # robot facing the ball, not turning
    assert row[HEADING] == pytest.approx(math.atan2(0.4, -0.7))
    assert row[OMEGA] == 0.0


# ---------------------------------------------------------------- acting


def test_training_and_acting_share_the_mdp_state():
    # training and acting call the one MDP state function of a row
    assert tribots.learning.qlearn.row_mdp_state is tribots.core.mdp.row_mdp_state
    assert tribots.learning.batch_policy.row_mdp_state is tribots.core.mdp.row_mdp_state
    rng = np.random.default_rng(3)
    for r in random_rows(rng, 200):
        got = np.empty(5)
        row_mdp_state(r, got)
        want = np.empty(5)
        mdp_state(r[BX] - r[RX], r[BY] - r[RY], r[RVX], r[RVY], r[BUX], r[BUY], r[BSPEED], want)
        np.testing.assert_array_equal(got, want)
        # and it is translation invariant: move robot and ball together
        moved = r.copy()
        moved[[RX, BX]] += 2.5
        moved[[RY, BY]] -= 1.5
        row_mdp_state(moved, got)
        np.testing.assert_allclose(got, want, atol=1e-12)


@pytest.mark.parametrize("mirror", [True, False])
@pytest.mark.parametrize("kind", ["grid", "lattice"])
def test_greedy_actions_are_the_argmax_of_the_map(kind, mirror):
    spec = small_spec(GRID, kind, (4, 4, 3, 3, 3), mirror)
    qmap = random_map(spec, 1)
    rng = np.random.default_rng(5)
    obs = random_rows(rng, 400)
    active = rng.random(400) < 0.9
    out = np.full((400, 2), np.nan)
    greedy_actions(
        qmap.kind, qmap.knots, qmap.counts, qmap.strides, qmap.W, int(mirror), obs, active, out
    )
    X = np.empty((400, 5))
    for i, r in enumerate(obs):
        mdp_state(r[BX] - r[RX], r[BY] - r[RY], r[RVX], r[RVY], r[BUX], r[BUY], r[BSPEED], X[i])
    flip = (X[:, 1] < 0) & mirror
    if mirror:
        assert 50 < flip.sum() < 350
    Xc = X.copy()
    Xc[flip, 1] *= -1
    Xc[flip, 3] *= -1
    a = np.argmax(qmap.values_batch(Xc), axis=1)
    a = np.where(flip, (8 - a) % 8, a)
    for i in range(400):
        if active[i]:
            np.testing.assert_allclose(
                out[i], expected_acc(a[i], obs[i, BUX], obs[i, BUY]), atol=1e-12
            )
        else:
            np.testing.assert_array_equal(out[i], [0.0, 0.0])


def test_mirrored_policy_mirrors_its_commands():
    # with the mirror, the world reflected in the ball's line gets the reflected command
    qmap = random_map(small_spec(GRID, "lattice", (4, 4, 3, 3, 3), True), 2)
    rng = np.random.default_rng(8)
    obs = random_rows(rng, 100)
    ref = obs.copy()
    # reflect in the line through the ball along its motion: a point p -> b + R (p - b)
    ux, uy = obs[:, BUX], obs[:, BUY]
    dx, dy = obs[:, RX] - obs[:, BX], obs[:, RY] - obs[:, BY]
    c2, s2 = ux * ux - uy * uy, 2 * ux * uy
    ref[:, RX] = obs[:, BX] + c2 * dx + s2 * dy
    ref[:, RY] = obs[:, BY] + s2 * dx - c2 * dy
    ref[:, RVX] = c2 * obs[:, RVX] + s2 * obs[:, RVY]
    ref[:, RVY] = s2 * obs[:, RVX] - c2 * obs[:, RVY]
    active = np.ones(100, dtype=bool)
    out = np.empty((100, 2))
    out_ref = np.empty((100, 2))
    for o, dest in ((obs, out), (ref, out_ref)):
        greedy_actions(qmap.kind, qmap.knots, qmap.counts, qmap.strides, qmap.W, 1, o, active, dest)
    np.testing.assert_allclose(out_ref[:, 0], c2 * out[:, 0] + s2 * out[:, 1], atol=1e-9)
    np.testing.assert_allclose(out_ref[:, 1], s2 * out[:, 0] - c2 * out[:, 1], atol=1e-9)


def test_learned_policy_holds_each_action_for_six_cycles():
    qmap = random_map(small_spec(GRID), 3)
    policy = LearnedPolicy(qmap, True)
    n = 60
    policy.reset(GRID, n)
    rng = np.random.default_rng(4)
    active = np.ones(n, dtype=bool)
    held = None
    changed_by_obs = 0
    for cycle in range(14):
        obs = random_rows(rng, n)
        fresh = np.empty((n, 2))
        greedy_actions(
            qmap.kind, qmap.knots, qmap.counts, qmap.strides, qmap.W, 1, obs, active, fresh
        )
        got = policy.act(obs, active, cycle).copy()
        if cycle % 6 == 0:
            np.testing.assert_array_equal(got, fresh)
            held = got
        else:
            np.testing.assert_array_equal(got, held)
            changed_by_obs += int(np.any(fresh != held))
    # the new observations would have changed the command: holding it is what kept it
    assert changed_by_obs > 0


def test_learned_policy_commands_change_only_every_six_cycles_in_the_sim():
    policy = LearnedPolicy(random_map(small_spec(GRID), 4), True)
    sim = BatchSim(GRID, make_cases(GRID, 30, seed=6))
    policy.reset(GRID, sim.n)
    commands = []
    while not sim.done and sim.cycle < 40:
        acc = policy.act(sim.observe(), sim.active, sim.cycle)
        commands.append(acc.copy())
        sim.step(acc)
    assert len(commands) > 12
    for c in range(1, len(commands)):
        if c % 6:
            np.testing.assert_array_equal(commands[c], commands[c - 1])
    assert any(not np.array_equal(commands[c], commands[c - 1]) for c in range(6, len(commands), 6))
