"""``tribots/Intercept-v0``: Gymnasium's API (check_env), the same episodes as the batch
scorer (``tribots eval``) case by case, the MDP's rewards and ends at their boundaries, seeded
resets from the test-case distribution, clear errors."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gym_support import always_zero, greedy
from gymnasium.utils.env_checker import check_env

from behaviours.base import package_data
from sim import get_preset, make_cases
from sim.scoring import run_policy
from tribots.core.mdp import FAIL_VALUE, INTERCEPT_REWARD, STEP_REWARD, row_mdp_state
from tribots.core.state import OUTCOME_NAMES
from tribots.envs import ENV_ID
from tribots.envs.intercept import InterceptEnv
from tribots.learning.policies import load_policy

N_CASES = 60


def play(env, act, **reset):
    """One episode: (steps, rewards, the last info, the last terminated, truncated)."""
    obs, info = env.reset(**reset)
    rewards, te, tr = [], False, False
    while not (te or tr):
        obs, r, te, tr, info = env.step(act(obs))
        rewards.append(r)
    return len(rewards), rewards, info, te, tr


def test_check_env_passes():
    check_env(gym.make(ENV_ID, preset="lattice").unwrapped)
    check_env(gym.make(ENV_ID, preset="delay", noisy=True).unwrapped)
    check_env(gym.make(ENV_ID, preset="grid", render_mode="rgb_array").unwrapped)


def test_make_by_id_in_a_fresh_process():
    """The id names the package that registers it: no import of tribots by the user."""
    code = (
        "import gymnasium as g\n"
        "e = g.make('tribots.envs:tribots/Intercept-v0', preset='grid')\n"
        "o, i = e.reset(seed=1)\n"
        "print(type(e.unwrapped).__name__, e.unwrapped.preset.name, o.shape, i['outcome'])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.split() == ["InterceptEnv", "grid", "(5,)", "running"]


def test_make_after_import_and_kwargs():
    env = gym.make(ENV_ID, preset="delay", noisy=True)
    assert env.unwrapped.preset.name == "delay" and env.unwrapped.config.noisy


@pytest.mark.parametrize(
    ("preset_name", "policy_file"),
    [("lattice", "lattice"), ("grid", "grid"), ("delay", "lattice")],
)
def test_episodes_match_the_batch_scorer(preset_name, policy_file):
    """The shipped policy's greedy action, played on the env on standard case i, ends as the
    batch scorer's episode of case i: same outcome, same time (a policy that does not predict
    through the delays, so that the two see the same thing on ``delay``)."""
    preset = get_preset(preset_name)
    policy, _ = load_policy(str(package_data() / f"intercept-{policy_file}.policy"))
    sim = run_policy(policy, preset, make_cases(preset, N_CASES))
    env = InterceptEnv(preset_name, exits_fail=False)
    got, want = [], []
    for i in range(N_CASES):
        _, _, info, _, _ = play(
            env, lambda o: greedy(o, policy_file), options={"case": i, "cases": N_CASES}
        )
        got.append((info["outcome"], round(info["time"], 9)))
        want.append((OUTCOME_NAMES[sim.outcome[i]], round(float(sim.end_time()[i]), 9)))
    assert got == want
    outcomes = {o for o, _ in want}
    assert "intercept" in outcomes and outcomes - {"intercept"}  # a success and a failure


def test_exits_end_as_failures_and_otherwise_agree():
    """With the working area (the default, as in training) an episode ends early where the
    ball leaves it; every episode that does not leave it ends as without the area."""
    env, free = InterceptEnv("lattice"), InterceptEnv("lattice", exits_fail=False)
    exits = 0
    for i in range(2 * N_CASES):
        act = greedy if i % 2 else (lambda o: 4)  # 4: straight against the ball's motion
        opts = {"options": {"case": i // 2, "cases": N_CASES}}
        n, rewards, info, te, tr = play(env, act, **opts)
        _, _, info_free, _, _ = play(free, act, **opts)
        if info["outcome"] == "exit":
            exits += 1
            assert te and not tr and rewards[-1] == FAIL_VALUE
            x_lo, x_hi, y_max = env.config.working_area
            x = env.unwrapped._batch.obs[0]
            assert x[0] < x_lo or x[0] > x_hi or abs(x[1]) > y_max
        else:
            assert info == info_free
    assert exits > 0


def test_rewards_at_the_end_of_an_intercept_and_a_contact():
    env = InterceptEnv("lattice", exits_fail=False)
    seen = set()
    for i in range(N_CASES):
        n, rewards, info, te, tr = play(env, greedy, options={"case": i, "cases": N_CASES})
        assert rewards[:-1] == [STEP_REWARD] * (n - 1)
        if info["outcome"] == "intercept":
            assert te and not tr and rewards[-1] == STEP_REWARD + INTERCEPT_REWARD
        elif info["outcome"] == "contact":
            assert te and not tr and rewards[-1] == FAIL_VALUE
        seen.add(info["outcome"])
        with pytest.raises(RuntimeError, match="call reset"):
            env.step(0)
    assert {"intercept", "contact"} <= seen


def test_truncated_exactly_at_the_time_limit():
    """3.0 s = 12.5 actions: steps 1..12 run 0.24 s each and are not truncated; the 13th is
    cut to 0.12 s and truncated, with the step's reward."""
    env = InterceptEnv("lattice", exits_fail=False)
    for i in range(N_CASES):
        n, rewards, info, te, tr = play(env, always_zero, options={"case": i, "cases": N_CASES})
        if tr:
            break
    else:
        pytest.fail("no case ran to the time limit")
    assert n == 13 and not te and info["outcome"] == "timeout"
    assert info["time"] == pytest.approx(3.0) and rewards[-1] == STEP_REWARD
    env.reset(options={"case": i, "cases": N_CASES})
    for k in range(1, 13):
        _, r, te, tr, info = env.step(0)
        assert (te, tr, r) == (False, False, STEP_REWARD)
        assert info["time"] == pytest.approx(0.24 * k)
    _, _, te, tr, _ = env.step(0)
    assert (te, tr) == (False, True)


def test_seeded_resets_draw_the_test_case_distribution():
    env = InterceptEnv("lattice")
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    c, _ = env.reset(seed=6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    # a seed names the case make_cases draws first with that seed
    x = np.empty(5)
    row_mdp_state(make_cases(env.preset, 1, 5)[0], x)
    assert np.array_equal(a, x)
    # unseeded resets go on drawing new cases
    d, _ = env.reset()
    assert not np.array_equal(d, a)


def test_named_case_is_the_standard_test_set():
    env = InterceptEnv("grid")
    obs, info = env.reset(options={"case": 7})
    x = np.empty(5)
    row_mdp_state(make_cases(get_preset("grid"), 50_000)[7], x)
    assert np.array_equal(obs, x) and info["case"] == 7


def test_noise_changes_the_observation_not_the_episode():
    clean, noisy = InterceptEnv("lattice"), InterceptEnv("lattice", noisy=True)
    o1, _ = clean.reset(options={"case": 2})
    o2, _ = noisy.reset(seed=3, options={"case": 2})
    assert not np.array_equal(o1, o2) and np.abs(o1 - o2).max() < 0.5
    assert np.array_equal(clean.state, noisy.state)
    o3, _ = noisy.reset(seed=3, options={"case": 2})
    assert np.array_equal(o2, o3)


def test_render_draws_the_field():
    env = InterceptEnv("lattice", render_mode="rgb_array")
    env.reset(options={"case": 0})
    env.step(0)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 0  # something is drawn


@pytest.mark.parametrize("bad", [8, -1, 1.5, True, "0", None, np.array([1, 2])])
def test_invalid_action_is_a_clear_error(bad):
    env = InterceptEnv("lattice")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be an integer in 0\.\.7"):
        env.step(bad)
    env.step(np.int64(7))  # numpy integers are actions


def test_bad_arguments_are_clear_errors():
    with pytest.raises(ValueError, match="unknown preset 'pitch'; known presets: delay, grid"):
        InterceptEnv("pitch")
    with pytest.raises(ValueError, match=r"command_delay_cycles must be in 0\.\.5, got 6"):
        InterceptEnv("lattice", command_delay_cycles=6)
    with pytest.raises(ValueError, match="render_mode"):
        InterceptEnv("lattice", render_mode="human")
    env = InterceptEnv("lattice")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    with pytest.raises(ValueError, match=r"case must be in 0\.\.9"):
        env.reset(options={"case": 10, "cases": 10})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"start": 1})
