"""BatchSim and Episode: episode ends, time limit, the delay preset, determinism, bad input.

Expected values come from the spec (SPEC-intercept.md) by hand: a control cycle is 4 physics
steps of 0.01 s, an episode is scored over 3.0 s, and on `delay` a command issued at cycle t
acts during cycle t + 3 while the controller sees the state of cycle t - 1.
"""

import math

import numpy as np
import pytest

from sim.batch import BatchSim, Episode
from sim.cases import make_cases
from sim.presets import PRESETS
from tribots.core.state import (
    BSPEED,
    BUX,
    BUY,
    BX,
    BY,
    CONTACT,
    HEADING,
    INTERCEPT,
    RUNNING,
    RVX,
    RVY,
    RX,
    RY,
    STATE_SIZE,
    TIMEOUT,
)

DT = 0.01
CYCLE = 0.04
STEPS_PER_CYCLE = 4
MAX_TIME = 3.0
COMMAND_DELAY = 3  # spec: a command issued at cycle t acts during cycle t + 3
OBS_DELAY = 1  # spec: at cycle t the controller sees cycle t - 1
FRONT = 0.15 + 0.11

GRID, LATTICE, DELAY = PRESETS["grid"], PRESETS["lattice"], PRESETS["delay"]


def make_state(
    rx=0.0, ry=0.0, rvx=0.0, rvy=0.0, heading=0.0, bx=100.0, by=0.0, bux=1.0, buy=0.0, bspeed=0.0
) -> np.ndarray:
    s = np.zeros(STATE_SIZE)
    s[RX], s[RY], s[RVX], s[RVY], s[HEADING] = rx, ry, rvx, rvy, heading
    s[BX], s[BY], s[BUX], s[BUY], s[BSPEED] = bx, by, bux, buy, bspeed
    return s


def clip4(a):
    a = np.asarray(a, dtype=float)
    n = np.hypot(a[..., 0], a[..., 1])[..., None]
    return np.where(n > 4.0, a * 4.0 / np.maximum(n, 1e-300), a)


# ------------------------------------------------------------------ ends and time limit


def test_touch_inside_a_cycle_ends_the_episode_at_that_step():
    # Robot (grid, v_max 1) at 0.5 m/s toward a stopped ball 0.26 + 0.0275 ahead: it closes
    # 0.005 m per step, so the gap reaches 0.11 during step k = 5 (inside cycle 1):
    # outcome at (5 + 1) * 0.01 = 0.06 s, an intercept (relative speed 0.5).
    # Episode 1 is the same at 1.0 m/s (gap 0.0555): also k = 5, but a contact.
    s0 = make_state(rvx=0.5, bx=FRONT + 0.0275)
    s1 = make_state(rvx=1.0, bx=FRONT + 0.0555)
    s2 = make_state(bx=50.0)  # never touches
    sim = BatchSim(GRID, np.array([s0, s1, s2]))
    zero = np.zeros((3, 2))
    assert sim.step(zero) == 3
    assert not sim.done
    assert sim.step(zero) == 1
    assert list(sim.outcome) == [INTERCEPT, CONTACT, RUNNING]
    assert list(sim.active) == [False, False, True]
    t = sim.end_time()
    assert t[0] == pytest.approx(0.06, abs=1e-12)
    assert t[1] == pytest.approx(0.06, abs=1e-12)
    assert math.isnan(t[2])
    # the state is the one at the touch: 6 steps of motion, not the 8 of two cycles
    assert sim.states[0, RX] == pytest.approx(6 * 0.5 * DT, abs=1e-12)
    assert sim.states[1, RX] == pytest.approx(6 * 1.0 * DT, abs=1e-12)
    frozen = sim.states[:2].copy()
    # later cycles leave ended episodes alone, whatever they are told
    for _ in range(5):
        sim.step(np.array([[4.0, 0.0], [0.0, 4.0], [0.0, 0.0]]))
    assert np.array_equal(sim.states[:2], frozen)
    assert list(sim.outcome[:2]) == [INTERCEPT, CONTACT]
    assert sim.end_time()[0] == pytest.approx(0.06, abs=1e-12)


def test_episode_times_out_after_300_steps():
    # Ball 50 m away rolling away at 2 m/s, robot at rest: no touch. After 300 physics steps
    # (75 cycles) the ball's speed is 2 - 300*0.005 = 0.5 and it has rolled
    # 2*3 - 0.5*3^2/2 = 3.75 m (the trapezoid rule is exact for constant deceleration).
    ep = Episode(GRID, make_state(bx=50.0, bspeed=2.0))
    for c in range(74):
        assert ep.step(0.0, 0.0) == "running"
        assert ep.time == pytest.approx((c + 1) * CYCLE, abs=1e-12)
    assert not ep.done
    assert ep.time == pytest.approx(2.96, abs=1e-12)
    assert ep.step(0.0, 0.0) == "timeout"
    assert ep.done
    assert ep.cycle == 75
    assert ep.time == pytest.approx(MAX_TIME, abs=1e-12)
    st = ep.state
    assert st[BSPEED] == pytest.approx(0.5, abs=1e-12)
    assert st[BX] == pytest.approx(53.75, abs=1e-9)
    with pytest.raises(RuntimeError):
        ep.step(0.0, 0.0)


@pytest.mark.parametrize("gap_steps, outcome", [(299.5, INTERCEPT), (300.5, TIMEOUT)])
def test_touch_on_the_last_step_beats_the_timeout(gap_steps, outcome):
    # The robot closes 0.001 m per step (0.1 m/s) on a stopped ball: with the gap at
    # 0.11 + 0.001*gap_steps the touch is at step ceil(gap_steps) - 1: 299 (the last step,
    # time 3.0 s) or 300 (too late: timeout at 3.0 s).
    sim = BatchSim(GRID, make_state(rvx=0.1, bx=FRONT + 0.001 * gap_steps)[None, :])
    while not sim.done:
        sim.step(np.zeros((1, 2)))
    assert sim.outcome[0] == outcome
    assert sim.cycle == 75
    assert sim.end_time()[0] == pytest.approx(MAX_TIME, abs=1e-12)
    assert sim.end_step[0] == 299


@pytest.mark.parametrize("preset", [GRID, LATTICE, DELAY])
def test_max_time_is_300_steps(preset):
    assert preset.max_time == MAX_TIME
    assert preset.max_steps == 300


# --------------------------------------------------------------------------- delays


SCHEDULE = [
    [(4.0, 0.0), (0.0, -4.0)],
    [(0.0, 4.0), (1.0, 1.0)],
    [(-8.0, 6.0), (0.0, 0.0)],  # clipped to (-3.2, 2.4)
    [(1.0, -3.0), (-3.0, 2.0)],
    [(0.0, 0.0), (30.0, -40.0)],  # clipped to (2.4, -3.2)
    [(2.0, 2.0), (0.0, 0.0)],
    [(0.0, 0.0), (0.0, 0.0)],
    [(0.0, 0.0), (0.0, 0.0)],
    [(0.0, 0.0), (0.0, 0.0)],
    [(0.0, 0.0), (0.0, 0.0)],
]


def delay_states():
    # two robots with different starting velocities, the ball far away and still
    return np.array(
        [make_state(rvx=0.5, rvy=-0.3, bx=40.0, by=40.0), make_state(rvx=-0.2, rvy=0.1, bx=-40.0)]
    )


def expected_motion(applied_per_cycle, v0, p0):
    """Robot velocity and position at the start of each cycle, from the spec's update.

    In a cycle with acceleration a (4 steps, v += a dt then p += v dt):
    v' = v + 4 a dt,  p' = p + 4 v dt + a dt^2 (1 + 2 + 3 + 4).
    """
    vs, ps = [np.array(v0, float)], [np.array(p0, float)]
    for a in applied_per_cycle:
        v, p = vs[-1], ps[-1]
        ps.append(p + 4 * v * DT + a * DT * DT * 10)
        vs.append(v + 4 * a * DT)
    return np.array(vs), np.array(ps)


@pytest.mark.parametrize("preset, delay", [(DELAY, COMMAND_DELAY), (LATTICE, 0), (GRID, 0)])
def test_command_delay(preset, delay):
    init = delay_states()
    sim = BatchSim(preset, init)
    cmds = np.array(SCHEDULE)
    n_cycles = len(SCHEDULE)
    applied = np.zeros_like(cmds)
    for t in range(n_cycles):
        if t - delay >= 0:
            applied[t] = clip4(cmds[t - delay])
    motion = [
        expected_motion(applied[:, i], init[i, [RVX, RVY]], init[i, [RX, RY]]) for i in range(2)
    ]
    v_all = np.stack([m[0] for m in motion], axis=1)  # (cycle, episode, xy)
    p_all = np.stack([m[1] for m in motion], axis=1)
    # the schedule stays under the speed cap, so the cap plays no part here
    assert np.all(np.hypot(v_all[..., 0], v_all[..., 1]) < preset.v_max)
    for t in range(n_cycles):
        assert np.allclose(sim.states[:, [RVX, RVY]], v_all[t], atol=1e-12, rtol=0), t
        assert np.allclose(sim.states[:, [RX, RY]], p_all[t], atol=1e-12, rtol=0), t
        sim.step(cmds[t])
    assert np.allclose(sim.states[:, [RVX, RVY]], v_all[n_cycles], atol=1e-12, rtol=0)
    if delay:
        # before the first command applies (cycles 0..2) the robot keeps its velocity
        assert np.array_equal(v_all[: delay + 1], np.broadcast_to(init[:, [RVX, RVY]], (4, 2, 2)))
        for t in range(delay):
            assert np.all(applied[t] == 0.0)


def test_delay_first_command_acts_in_cycle_3_only():
    ep = Episode(DELAY, make_state(rvx=0.4, rvy=0.0, bx=-30.0))
    ep.step(4.0, 0.0)  # cycle 0: issued
    for _ in range(2):  # cycles 1, 2: nothing yet
        ep.step(0.0, 0.0)
        assert ep.state[RVX] == 0.4
    ep.step(0.0, 0.0)  # cycle 3: the command of cycle 0 acts
    assert ep.state[RVX] == pytest.approx(0.4 + 4 * 4.0 * DT, abs=1e-12)
    ep.step(0.0, 0.0)  # cycle 4: the (zero) command of cycle 1
    assert ep.state[RVX] == pytest.approx(0.4 + 4 * 4.0 * DT, abs=1e-12)


@pytest.mark.parametrize("preset, age", [(DELAY, OBS_DELAY), (LATTICE, 0), (GRID, 0)])
def test_observation_delay(preset, age):
    init = make_cases(preset, 8, seed=5)
    init[:, BX] += 20.0  # keep the balls away so no episode ends in the test
    sim = BatchSim(preset, init)
    ep = Episode(preset, init[3])
    rng = np.random.default_rng(1)
    history = []
    for t in range(10):
        history.append(sim.states.copy())  # the state at the start of cycle t
        obs = sim.observe()
        want = history[max(t - age, 0)]
        assert np.array_equal(obs, want), t
        assert np.array_equal(ep.observe(), want[3]), t
        if t == 0:
            assert np.array_equal(obs, init)
        cmd = rng.uniform(-4, 4, size=(8, 2))
        sim.step(cmd)
        ep.step(*cmd[3])
    assert sim.running == 8
    assert np.array_equal(ep.state, sim.states[3])


# ---------------------------------------------------------------------- determinism


def chase(obs: np.ndarray) -> np.ndarray:
    d = obs[:, [BX, BY]] - obs[:, [RX, RY]]
    n = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
    return 4.0 * d / n


def run_chase(preset, seed, n=300):
    sim = BatchSim(preset, make_cases(preset, n, seed))
    while not sim.done:
        sim.step(chase(sim.observe()))
    return sim


@pytest.mark.parametrize("preset", [GRID, LATTICE, DELAY])
def test_same_seed_same_outcomes(preset):
    a = run_chase(preset, 11)
    b = run_chase(preset, 11)
    assert np.array_equal(a.outcome, b.outcome)
    assert np.array_equal(a.end_step, b.end_step)
    assert np.array_equal(a.states, b.states)
    c = run_chase(preset, 12)
    assert not np.array_equal(a.end_step, c.end_step)
    # a sane mix: every episode ended, with a legal code and time
    assert np.all(a.outcome != RUNNING)
    t = a.end_time()
    assert np.all((t > 0) & (t <= MAX_TIME + 1e-12))
    assert np.allclose(t[a.outcome == TIMEOUT], MAX_TIME, atol=1e-12, rtol=0)


def test_batch_matches_single_episodes():
    init = make_cases(DELAY, 20, seed=3)
    sim = BatchSim(DELAY, init)
    eps = [Episode(DELAY, s) for s in init]
    while not sim.done:
        obs = sim.observe()
        cmd = chase(obs)
        for i, ep in enumerate(eps):
            if not ep.done:  # (an ended Episode is no longer stepped, so its view stops)
                assert np.array_equal(ep.observe(), obs[i])
                ep.step(*cmd[i])
        sim.step(cmd)
    for i, ep in enumerate(eps):
        assert np.array_equal(ep.state, sim.states[i])
        assert ep.time == sim.end_time()[i]
        assert ep.outcome == ("running", "intercept", "contact", "timeout")[sim.outcome[i]]


@pytest.mark.parametrize("preset_name", sorted(PRESETS))
@pytest.mark.parametrize("policy", ["chase", "random"])
def test_episode_is_batchsim_bit_for_bit(preset_name, policy):
    """Episode steps one row without BatchSim (the server's path): every cycle of every case,
    its state, observation, cycle, outcome and time are BatchSim's exactly, with commands
    past the acceleration limit (clipped by the kernel) and the integer and float32 kinds of
    number a caller may pass."""
    preset = PRESETS[preset_name]
    init = make_cases(preset, 12, seed=23)
    init[:4, BX] += 6.0  # some run to the time limit
    sim = BatchSim(preset, init)
    eps = [Episode(preset, s) for s in init]
    rng = np.random.default_rng(7)
    while not sim.done:
        obs = sim.observe()
        cmd = chase(obs) if policy == "chase" else rng.uniform(-6.0, 6.0, size=(len(eps), 2))
        cmd[0] = np.round(cmd[0])
        for i, ep in enumerate(eps):
            assert ep.done == (sim.outcome[i] != RUNNING)
            if ep.done:
                continue
            assert np.array_equal(ep.observe(), obs[i])
            assert np.array_equal(ep.state, sim.states[i])
            assert ep.cycle == sim.cycle
            ax, ay = cmd[i]
            if i == 0:
                ax, ay = int(ax), int(ay)
            elif i == 1:
                ax, ay = np.float32(ax), np.float32(ay)
                cmd[i] = (np.float64(ax), np.float64(ay))
            ep.step(ax, ay)
        sim.step(cmd)
    names = ("running", "intercept", "contact", "timeout")
    assert len(set(sim.outcome.tolist())) > 1
    for i, ep in enumerate(eps):
        assert np.array_equal(ep.state, sim.states[i])
        assert ep.time == sim.end_time()[i]
        assert ep.outcome == names[sim.outcome[i]]


def test_a_copied_episode_steps_on_its_own():
    """``copy.deepcopy`` of an Episode (the scenario's look ahead through the commands in
    flight) runs on as the original would, and leaves the original where it was."""
    import copy

    ep = Episode(DELAY, make_cases(DELAY, 1, seed=5)[0])
    for k in range(4):
        ep.step(2.0 * math.cos(k), 2.0)
    ahead, twin = copy.deepcopy(ep), copy.deepcopy(ep)
    before = ep.state
    for _ in range(3):
        ahead.step(0.0, 0.0)
        ep.step(0.0, 0.0)
    assert np.array_equal(ahead.state, ep.state) and not np.array_equal(ahead.state, before)
    assert np.array_equal(twin.state, before) and np.array_equal(ahead.observe(), ep.observe())


# ------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "shape", [(STATE_SIZE,), (3, STATE_SIZE - 1), (2, STATE_SIZE + 1), (2, STATE_SIZE, 1), (0,)]
)
def test_rejects_wrong_state_shapes(shape):
    with pytest.raises(ValueError):
        BatchSim(GRID, np.zeros(shape))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("col", [RX, RVY, HEADING, BX, BUY, BSPEED])
def test_rejects_non_finite_states(bad, col):
    s = make_cases(GRID, 3, seed=1)
    s[1, col] = bad
    with pytest.raises(ValueError):
        BatchSim(GRID, s)
    with pytest.raises(ValueError):
        Episode(GRID, s[1])


def test_episode_rejects_wrong_state_size():
    with pytest.raises(ValueError):
        Episode(GRID, np.zeros(STATE_SIZE - 1))


@pytest.mark.parametrize("shape", [(3,), (3, 3), (4, 2), (2, 3), (3, 2, 1), (6,)])
def test_rejects_wrong_command_shapes(shape):
    sim = BatchSim(GRID, make_cases(GRID, 3, seed=1))
    before = sim.states.copy()
    with pytest.raises(ValueError):
        sim.step(np.zeros(shape))
    assert sim.cycle == 0
    assert np.array_equal(sim.states, before)


def test_non_finite_commands_only_rejected_for_running_episodes():
    # episode 0 touches in the first cycle (ball right at the face), episode 1 keeps running
    init = np.array([make_state(bx=FRONT - 0.001), make_state(bx=50.0)])
    for preset in (GRID, DELAY):
        sim = BatchSim(preset, init)
        sim.step(np.zeros((2, 2)))
        assert list(sim.active) == [False, True]
        sim.step(np.array([[math.nan, math.inf], [0.0, 0.0]]))  # ended episode: ignored
        cycle = sim.cycle
        for bad in ([0.0, math.nan], [math.inf, 0.0], [-math.inf, 1.0]):
            with pytest.raises(ValueError):
                sim.step(np.array([[0.0, 0.0], bad]))
        assert sim.cycle == cycle
    ep = Episode(GRID, init[1])
    with pytest.raises(ValueError):
        ep.step(math.nan, 0.0)
    assert ep.cycle == 0


def test_episode_step_after_end_raises():
    ep = Episode(GRID, make_state(bx=FRONT - 0.001))
    assert ep.step(0.0, 0.0) == "intercept"
    assert ep.done
    assert ep.time == pytest.approx(DT, abs=1e-15)  # first step: (0 + 1) * dt
    for _ in range(2):
        with pytest.raises(RuntimeError):
            ep.step(0.0, 0.0)
    assert ep.outcome == "intercept"
