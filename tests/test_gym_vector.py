"""The vector environment: the same episodes as N single environments, step for step;
Gymnasium's NEXT_STEP autoreset; make_vec; clear errors."""

import gymnasium as gym
import numpy as np
import pytest
from gym_support import greedy
from gymnasium.vector import AutoresetMode

from tribots.benchmarks.gym import bench_gym
from tribots.envs import ENV_ID
from tribots.envs.intercept import InterceptEnv
from tribots.envs.vector import InterceptVectorEnv

N = 24


@pytest.mark.parametrize("preset", ["lattice", "delay"])
def test_vector_agrees_with_single_envs_step_for_step(preset):
    """Each sub-environment plays case i as a single environment does: same observations,
    rewards and ends; the step after an end is the autoreset (a new case, reward 0)."""
    vec = InterceptVectorEnv(N, preset)
    singles = [InterceptEnv(preset) for _ in range(N)]
    obs, _ = vec.reset(options={"case": list(range(N)), "cases": N})
    single_obs = [e.reset(options={"case": i, "cases": N})[0] for i, e in enumerate(singles)]
    assert np.array_equal(obs, np.array(single_obs))
    done = np.zeros(N, dtype=bool)
    ended = np.zeros(N, dtype=bool)
    autoresets = 0
    ends = set()
    for _ in range(20):
        actions = np.array([greedy(o) for o in obs])
        actions[1::3] = 4  # some sub-environments run against the ball: exits and contacts
        obs, r, te, tr, info = vec.step(actions)
        for i, e in enumerate(singles):
            if done[i]:  # NEXT_STEP: this step reset sub-environment i
                assert (r[i], te[i], tr[i]) == (0.0, False, False)
                assert info["outcome"][i] == 0 and info["time"][i] == 0.0
                assert not np.array_equal(obs[i], single_obs[i])
                autoresets += not ended[i]
                ended[i] = True
            elif not ended[i]:
                o, ri, tei, tri, inf = e.step(int(actions[i]))
                assert np.array_equal(obs[i], o)
                assert (r[i], te[i], tr[i]) == (ri, tei, tri)
                assert info["time"][i] == pytest.approx(inf["time"])
                single_obs[i] = o
                if tei or tri:
                    ends.add(inf["outcome"])
        done = te | tr
        if ended.all():
            break
    assert ended.all() and autoresets == N
    assert len(ends) >= 2  # several kinds of end: on lattice, an intercept among them
    assert preset == "delay" or "intercept" in ends


def test_autoreset_draws_from_the_seeded_distribution():
    a, b = InterceptVectorEnv(64, "grid"), InterceptVectorEnv(64, "grid")
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    assert np.array_equal(oa, ob)
    c = InterceptVectorEnv(64, "grid")
    assert not np.array_equal(c.reset(seed=4)[0], oa)
    acts = np.full(64, 4)
    for _ in range(15):  # everything ends within 3 s; the autoresets repeat with the seed
        ra = a.step(acts)
        rb = b.step(acts)
        for x, y in zip(ra[:4], rb[:4], strict=True):
            assert np.array_equal(x, y)
        assert all(np.array_equal(ra[4][k], rb[4][k]) for k in ("outcome", "time"))


def test_metadata_and_spaces():
    vec = InterceptVectorEnv(8, "lattice")
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert vec.observation_space.shape == (8, 5) and vec.action_space.shape == (8,)
    obs, _ = vec.reset(seed=0)
    assert vec.observation_space.contains(obs)


def test_make_vec_gives_the_numba_vector_env():
    vec = gym.make_vec(ENV_ID, num_envs=16, preset="grid")
    assert isinstance(vec.unwrapped, InterceptVectorEnv) and vec.unwrapped.num_envs == 16
    assert vec.unwrapped.preset.name == "grid"


def test_bad_actions_and_arguments_are_clear_errors():
    vec = InterceptVectorEnv(4, "lattice")
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros(4, dtype=int))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must be 4 integers in 0\.\.7"):
        vec.step(np.zeros(3, dtype=int))
    with pytest.raises(ValueError, match=r"actions must be 4 integers"):
        vec.step(np.zeros(4))
    with pytest.raises(ValueError, match=r"in 0\.\.7, got 8"):
        vec.step(np.array([0, 8, 1, 2]))
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        InterceptVectorEnv(0)
    with pytest.raises(ValueError, match="unknown preset"):
        InterceptVectorEnv(2, "pitch")
    with pytest.raises(ValueError, match="one case per sub-environment"):
        vec.reset(options={"case": [0, 1]})


def test_bench_gym_reports_its_figures_beside_the_floor():
    r = bench_gym(num_envs=256, steps=5, single_steps=200, repeats=1)
    assert r["vector_steps_per_s"] > 0 and r["single_steps_per_s"] > 0
    assert r["vector_to_floor"] == pytest.approx(
        r["vector_steps_per_s"] / (r["floor_physics_steps_per_s"] / 24)
    )
    assert r["target_met"] == (r["vector_steps_per_s"] >= 500_000)


def test_same_step_autoreset():
    """SAME_STEP: the step that ends returns the new episode's first observation (the case a
    NEXT_STEP env resets to on the next step), the last observation in final_obs."""
    nxt = InterceptVectorEnv(32, "lattice")
    same = InterceptVectorEnv(32, "lattice", autoreset_mode=AutoresetMode.SAME_STEP)
    assert same.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    nxt.reset(seed=9)
    same.reset(seed=9)
    acts = np.full(32, 4)
    ended = 0
    for _ in range(14):
        o1, r1, te1, tr1, i1 = nxt.step(acts)
        o2, r2, te2, tr2, i2 = same.step(acts)
        done = te1 | tr1
        assert np.array_equal(done, i2["_final_obs"]) and np.array_equal(te1, te2)
        assert np.array_equal(r1, r2) and np.array_equal(i2["final_obs"], o1)
        assert np.array_equal(o2[~done], o1[~done])
        if done.any():
            ended += int(done.sum())
            o1n, r1n, _, _, _ = nxt.step(acts)  # NEXT_STEP's reset step: the same new cases
            assert np.array_equal(o1n[done], o2[done]) and (r1n[done] == 0).all()
            break
    assert ended > 0
    with pytest.raises(ValueError, match="autoreset_mode must be NEXT_STEP or SAME_STEP"):
        InterceptVectorEnv(2, autoreset_mode="Disabled")
