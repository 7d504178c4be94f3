"""``tribots sweep --ray``: the same runs as Ray tasks on a local Ray instance give the same
figures and the same policy files as in this process (the training seeds decide all).

Ray is the optional extra ``tribots[cluster]``; without it this test is skipped.
"""

import hashlib
import json

import pytest

from tribots.learning.sweep import expand, parse_experiments, parse_sets, run_sweep
from tribots.learning.sweep.store import policy_path, record_path

ray = pytest.importorskip("ray")


def test_ray_tasks_give_the_figures_and_policies_of_local_runs(tmp_path):
    runs = expand(parse_experiments("lattice"), [1, 2], parse_sets(["steps=20000"]), 200)
    local = run_sweep(runs, tmp_path / "local", varied=["steps"], workers=1, lookahead=[1])
    remote = run_sweep(
        runs, tmp_path / "ray", varied=["steps"], workers=2, ray="local", lookahead=[1]
    )
    assert remote["ran"] == 2 and remote["backend"] == "Ray at local"
    assert not ray.is_initialized()  # the instance the sweep started is shut down
    for run in runs:
        here = json.loads(record_path(tmp_path / "local", run).read_text())
        there = json.loads(record_path(tmp_path / "ray", run).read_text())
        assert there["score"] | {"seconds": 0} == here["score"] | {"seconds": 0}
        # the planned score too was made by a Ray task, on the policy the task trained
        assert there["lookahead"]["1"] | {"seconds": 0} == here["lookahead"]["1"] | {"seconds": 0}
        assert there["pid"] != here["pid"]  # it ran in a Ray worker
        digests = {
            hashlib.sha256(policy_path(tmp_path / d, run).read_bytes()).hexdigest()
            for d in ("local", "ray")
        }
        assert len(digests) == 1
    for f in ("intercept", "contact", "mean_time", "intercept_k1", "mean_time_k1"):
        assert remote["groups"][0]["figures"][f] == local["groups"][0]["figures"][f]
