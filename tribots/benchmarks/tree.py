"""Benchmark of the behaviour tree: wall time of one tick of the default tree, and of one
decision of the learned intercept planning ``lookahead`` actions ahead.

A tick is what the control loop spends deciding each 40 ms cycle:
``TreeTicker.tick(world)``. The world states are the true states of ``lattice`` test
episodes (the scenario runner's), so the mix of behaviours in control is the real one; the
default tree's learned intercept plans 3 actions ahead at every tick it is in control. If the
shipped policy file is missing, a stand-in of the same map shape is trained for a moment (the
cost of a tick does not depend on the weights) and the result says so.

A decision (one ``LearnedIntercept.command`` that decides) is timed on the states (a rolling
ball) a policy planning 3 ahead decides on in ``lattice`` test episodes: greedy (depth 0)
and at depths 3 and 4, in turn on each state, so that all see the same machine; in wall time,
and in the thread's CPU time, which a busy machine's preemptions do not inflate. Beside them,
the machine's bare physics rate in the same run (:mod:`tribots.benchmarks.floor`) and each
decision's p99 in those steps, which does not change with the machine's speed.
"""

import platform
import time

import numpy as np

from sim.cases import DEFAULT_TEST_SEED
from sim.presets import get_preset
from tribots.benchmarks.floor import physics_floor


def _stand_in_policy(path) -> None:
    from tribots.core.policyfile import PolicyFile, save_policy
    from tribots.learning.train import paper_map, train

    preset = get_preset("lattice")
    r = train(preset, paper_map(preset, "lattice"), 20_000, 1)
    save_policy(path, PolicyFile(r.qmap, r.spec.mirror, preset.name, {"steps": 20_000}))


def decision_states(policy_path, depth: int, cases: int, seed: int) -> np.ndarray:
    """The state rows a learned policy planning ``depth`` ahead decides on in ``cases``
    ``lattice`` test episodes (one row per decision)."""
    from sim.batch import BatchSim
    from sim.cases import make_cases
    from tribots.core.constants import ACTION_CYCLES
    from tribots.core.policyfile import load_policy_file
    from tribots.learning.batch_policy import LearnedPolicy

    preset = get_preset("lattice")
    policy = LearnedPolicy.from_file(load_policy_file(policy_path), lookahead=depth)
    sim = BatchSim(preset, make_cases(preset, cases, seed))
    policy.reset(preset, sim.n)
    seen = []
    while not sim.done:
        obs, active = sim.observe(), sim.active
        if sim.cycle % ACTION_CYCLES == 0:
            seen.append(obs[active].copy())
        sim.step(policy.act(obs, active, sim.cycle))
    return np.concatenate(seen)


def bench_decision(
    policy_path, depths: tuple[int, ...] = (3, 4), cases: int = 200, seed: int = DEFAULT_TEST_SEED
):
    """p50/p99 of a deciding ``LearnedIntercept.command`` at depth 0 and at each of ``depths``
    (us), on the states a policy planning ``depths[0]`` ahead decides on."""
    from behaviours.learned import LearnedIntercept
    from sim.truth import world_state_from_row
    from tribots.core.state import BSPEED

    v_max = get_preset("lattice").v_max
    rows = decision_states(policy_path, depths[0], cases, seed)
    worlds = [world_state_from_row(s, 0.0) for s in rows if s[BSPEED] > 0.0]
    levels = (0, *depths)
    deciders = [
        LearnedIntercept(policy=policy_path, gated=False, lookahead=k, v_max=v_max) for k in levels
    ]
    wall = np.zeros((len(levels), len(worlds)))
    cpu = np.zeros((len(levels), len(worlds)))
    clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    for i, w in enumerate(worlds):
        for j, b in enumerate(deciders):
            c0 = cpu_clock()
            t0 = clock()
            b.gain_control(w)  # the next command decides
            b.command(w)
            wall[j, i] = clock() - t0
            cpu[j, i] = cpu_clock() - c0
    # the numba roofline of the same run: each decision's p99 in bare physics steps, which
    # does not change with the machine's speed
    floor = physics_floor()
    out: dict = {"floor_physics_steps_per_s": floor}
    for j, k in enumerate(levels):
        us = wall[j] / 1e3
        out[f"decision_us_p50_depth{k}"] = float(np.percentile(us, 50))
        out[f"decision_us_p99_depth{k}"] = float(np.percentile(us, 99))
        out[f"decision_us_max_depth{k}"] = float(us.max())
        # the thread's CPU time leaves out the time the machine ran something else
        out[f"decision_cpu_us_p99_depth{k}"] = float(np.percentile(cpu[j] / 1e3, 99))
        out[f"decision_cpu_p99_depth{k}_in_floor_steps"] = float(
            np.percentile(cpu[j], 99) / 1e9 * floor
        )
    out["decision_target_us_p99"] = 2000.0
    out["decisions"] = len(worlds)
    out["decision_depths"] = list(depths)
    return out


def bench_tree(episodes: int = 400, seed: int = DEFAULT_TEST_SEED) -> dict:
    """Per-tick cost of the default tree (``tick_us_p99`` and friends) over ``episodes``, and
    the learned decision's at depth 0, 3 and 4 (``decision_us_p99_depth3``) over up to 200."""
    import tempfile
    from pathlib import Path

    from behaviours.base import package_data
    from behaviours.config import DEFAULT_TREE, load_config
    from behaviours.learned import DEFAULT_POLICY
    from behaviours.trees import preset_defaults
    from tribots.evaluation.scenario import run_scenarios

    preset = get_preset("lattice")
    policy = "shipped"
    with tempfile.TemporaryDirectory() as tmp:
        if not (package_data() / "intercept-lattice.policy").exists():
            policy = "stand-in (the shipped intercept-lattice.policy is missing)"
            stand_in = Path(tmp) / "stand-in.policy"
            _stand_in_policy(stand_in)
            text = (package_data() / "default-tree.toml").read_text()
            text = text.replace(DEFAULT_POLICY, stand_in.as_posix())
            tree_file = Path(tmp) / "tree.toml"
            tree_file.write_text(text)
            cfg = load_config(tree_file)
            policy_path = stand_in
        else:
            cfg = load_config(DEFAULT_TREE)
            policy_path = package_data() / "intercept-lattice.policy"
        defaults = preset_defaults(preset)
        # warm up: numba dispatch, caches, the interpreter's specialisations
        run_scenarios(lambda: cfg.build(defaults), preset, 20, seed + 1)
        ns: list[int] = []
        r = run_scenarios(lambda: cfg.build(defaults), preset, episodes, seed, tick_ns=ns)
        decision = bench_decision(policy_path, cases=min(episodes, 200), seed=seed)
    us = np.asarray(ns, dtype=np.float64) / 1e3
    return {
        "tick_us_p50": float(np.percentile(us, 50)),
        "tick_us_p90": float(np.percentile(us, 90)),
        "tick_us_p99": float(np.percentile(us, 99)),
        "tick_us_max": float(us.max()),
        "tick_us_mean": float(us.mean()),
        # the default tree plans 3 actions ahead every cycle the learned intercept is in
        # control, so a tick's budget is a depth-3 decision's
        "target_us_p99": 2000.0,
        "ticks": int(us.size),
        "episodes": episodes,
        "preset": preset.name,
        "tree": DEFAULT_TREE,
        "policy": policy,
        "in_control": {k: round(v, 4) for k, v in r.usage.items()},
        **decision,
        "python": platform.python_version(),
    }
