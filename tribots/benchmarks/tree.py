"""Benchmark of the behaviour tree: wall time of one tick of the default tree.

A tick is what the control loop spends deciding each 40 ms cycle:
``TreeTicker.tick(world)``. The world states are the true states of ``lattice`` test
episodes (the scenario runner's), so the mix of behaviours in control is the real one. If the
shipped policy file is missing, a stand-in of the same map shape is trained for a moment (the
cost of a tick does not depend on the weights) and the result says so.
"""

import platform

import numpy as np

from sim.cases import DEFAULT_TEST_SEED
from sim.presets import get_preset


def _stand_in_policy(path) -> None:
    from tribots.core.policyfile import PolicyFile, save_policy
    from tribots.learning.train import paper_map, train

    preset = get_preset("lattice")
    r = train(preset, paper_map(preset, "lattice"), 20_000, 1)
    save_policy(path, PolicyFile(r.qmap, r.spec.mirror, preset.name, {"steps": 20_000}))


def bench_tree(episodes: int = 400, seed: int = DEFAULT_TEST_SEED) -> dict:
    """Per-tick cost of the default tree (``tick_us_p99`` and friends) over ``episodes``."""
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
        else:
            cfg = load_config(DEFAULT_TREE)
        defaults = preset_defaults(preset)
        # warm up: numba dispatch, caches, the interpreter's specialisations
        run_scenarios(lambda: cfg.build(defaults), preset, 20, seed + 1)
        ns: list[int] = []
        r = run_scenarios(lambda: cfg.build(defaults), preset, episodes, seed, tick_ns=ns)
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
        "python": platform.python_version(),
    }
