"""Latency compensation: a policy that knows its own commands predicts, with the model, the
exact state at the moment its next command takes effect (the delay preset's 40 ms + 120 ms)."""

import numpy as np

from sim import BatchSim, get_preset, make_cases
from tribots.core.approx import FunctionMap
from tribots.core.constants import ACTION_CYCLES
from tribots.core.latency import predict_rows
from tribots.core.mdp import N_ACTIONS
from tribots.learning.batch_policy import LearnedPolicy
from tribots.learning.train import paper_map, train


def _random_map(seed: int) -> FunctionMap:
    preset = get_preset("delay")
    spec = paper_map(preset, "lattice")
    m = FunctionMap.lattice(spec.lo, spec.hi, (4, 3, 3, 3, 3), N_ACTIONS)
    m.W[:] = np.random.default_rng(seed).normal(size=m.W.shape)
    return m


class _Recorder(LearnedPolicy):
    """Keeps the state each decision was made on."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.decided_on: dict[int, np.ndarray] = {}

    def act(self, obs, active, cycle):
        out = super().act(obs, active, cycle)
        if cycle % ACTION_CYCLES == 0:
            self.decided_on[cycle] = self._pred.copy()
        return out


def test_prediction_equals_the_true_state_when_the_command_acts():
    preset = get_preset("delay")
    cases = make_cases(preset, 64, seed=5)
    policy = _Recorder(_random_map(1), mirror=True, compensate=True)
    sim = BatchSim(preset, cases)
    policy.reset(preset, sim.n)
    truth: dict[int, np.ndarray] = {}
    running_at: dict[int, np.ndarray] = {}
    while not sim.done:
        truth[sim.cycle] = sim.states.copy()
        running_at[sim.cycle] = sim.active.copy()
        sim.step(policy.act(sim.observe(), sim.active, sim.cycle))
    checked = 0
    for cycle, predicted in policy.decided_on.items():
        acts_at = cycle + preset.command_delay_cycles
        if acts_at not in truth:
            continue
        alive = running_at[acts_at]
        np.testing.assert_allclose(predicted[alive], truth[acts_at][alive], rtol=0, atol=1e-12)
        checked += int(alive.sum())
    assert checked > 100


def test_without_delays_compensation_changes_nothing():
    preset = get_preset("lattice")
    cases = make_cases(preset, 200, seed=2)
    m = _random_map(3)
    a, b = LearnedPolicy(m, True), LearnedPolicy(m, True, compensate=True)
    sa, sb = BatchSim(preset, cases), BatchSim(preset, cases)
    a.reset(preset, 200)
    b.reset(preset, 200)
    while not sa.done:
        sa.step(a.act(sa.observe(), sa.active, sa.cycle))
        sb.step(b.act(sb.observe(), sb.active, sb.cycle))
    np.testing.assert_array_equal(sa.outcome, sb.outcome)
    np.testing.assert_array_equal(sa.states, sb.states)


def test_predict_rows_applies_each_command_for_one_cycle():
    preset = get_preset("delay")
    rows = make_cases(preset, 3, seed=9)
    issued = np.zeros((3, 4, 2))
    issued[:, 2] = [1.0, 0.0]  # one cycle of 1 m/s^2 along x, then nothing
    out = np.empty_like(rows)
    predict_rows(rows, np.ones(3, dtype=bool), issued, 1, preset.v_max, out)
    # velocity gains a*dt for the 4 physics steps of that cycle, unless capped at v_max
    gained = out[:, 2] - rows[:, 2]
    speed = np.hypot(out[:, 2], out[:, 3])
    ok = np.isclose(gained, 0.04, atol=1e-12) | np.isclose(speed, preset.v_max)
    assert ok.all()


def test_compensated_training_is_reproducible_in_chunks():
    preset = get_preset("delay")
    spec = paper_map(preset, "lattice")
    small = type(spec)("lattice", spec.lo, spec.hi, (4, 3, 3, 3, 3), True)
    one = train(preset, small, 6_000, seed=4, compensate=True, chunk=6_000)
    chunked = train(preset, small, 6_000, seed=4, compensate=True, chunk=1_000)
    np.testing.assert_array_equal(one.qmap.W, chunked.qmap.W)
    plain = train(preset, small, 6_000, seed=4, compensate=False, chunk=6_000)
    assert not np.array_equal(one.qmap.W, plain.qmap.W)
