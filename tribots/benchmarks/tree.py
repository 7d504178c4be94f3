"""Benchmark of the behaviour tree: wall time of one tick of the default tree, and of one
decision of the learned intercept planning ``lookahead`` actions ahead.

A tick is what the control loop spends deciding each 40 ms cycle:
``TreeTicker.tick(world)``. The world states are the true states of ``lattice`` test
episodes (the scenario runner's), so the mix of behaviours in control is the real one. If the
shipped policy file is missing, a stand-in of the same map shape is trained for a moment (the
cost of a tick does not depend on the weights) and the result says so.

A decision (a ``LearnedIntercept.command`` that decides, every 0.24 s while it is in control)
is timed on the states (a rolling ball) the planning policy decides on in ``lattice`` test
episodes, greedy (depth 0: the
floor) and at ``depth`` alternately on each state, so that both see the same machine; in wall
time, and in the thread's CPU time, which a busy machine's preemptions do not inflate.
"""

import platform
import time

import numpy as np

from sim.cases import DEFAULT_TEST_SEED
from sim.presets import get_preset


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


def bench_decision(policy_path, depth: int = 3, cases: int = 200, seed: int = DEFAULT_TEST_SEED):
    """p50/p99 of a deciding ``LearnedIntercept.command`` at depth 0 and at ``depth`` (us)."""
    from behaviours.learned import LearnedIntercept
    from sim.truth import world_state_from_row
    from tribots.core.state import BSPEED

    v_max = get_preset("lattice").v_max
    rows = decision_states(policy_path, depth, cases, seed)
    worlds = [world_state_from_row(s, 0.0) for s in rows if s[BSPEED] > 0.0]
    deciders = [
        LearnedIntercept(policy=policy_path, gated=False, lookahead=k, v_max=v_max)
        for k in (0, depth)
    ]
    wall = np.zeros((2, len(worlds)))
    cpu = np.zeros((2, len(worlds)))
    clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    for i, w in enumerate(worlds):
        for j, b in enumerate(deciders):
            c0 = cpu_clock()
            t0 = clock()
            b.gain_control(w)  # the next command decides
            b.command(w)
            wall[j, i] = clock() - t0
            cpu[j, i] = cpu_clock() - c0
    out = {}
    for j, k in enumerate((0, depth)):
        us = wall[j] / 1e3
        out[f"decision_us_p50_depth{k}"] = float(np.percentile(us, 50))
        out[f"decision_us_p99_depth{k}"] = float(np.percentile(us, 99))
        out[f"decision_us_max_depth{k}"] = float(us.max())
        # the thread's CPU time leaves out the time the machine ran something else
        out[f"decision_cpu_us_p99_depth{k}"] = float(np.percentile(cpu[j] / 1e3, 99))
    out["decision_target_us_p99"] = 2000.0
    out["decisions"] = len(worlds)
    out["decision_depth"] = depth
    return out


def bench_tree(episodes: int = 400, seed: int = DEFAULT_TEST_SEED) -> dict:
    """Per-tick cost of the default tree (``tick_us_p99`` and friends) over ``episodes``, and
    the learned decision's at depth 0 and 3 (``decision_us_p99_depth3``) over up to 200."""
    import tempfile
    from pathlib import Path

    from behaviours.base import package_data
    from behaviours.config import DEFAULT_TREE, load_config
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
            text = text.replace("package:intercept-lattice.policy", stand_in.as_posix())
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
        "target_us_p99": 200.0,
        "ticks": int(us.size),
        "episodes": episodes,
        "preset": preset.name,
        "tree": DEFAULT_TREE,
        "policy": policy,
        "in_control": {k: round(v, 4) for k, v in r.usage.items()},
        **decision,
        "python": platform.python_version(),
    }
