"""Knot layouts: the contact map's knots, training with restarts near the ball, and the
commands that use them (``tribots train --map contact``, ``tribots experiment contact``)."""

import json

import numpy as np
import pytest

import sim
from sim import get_preset
from sim.policies import _REGISTRY
from tribots.cli import main
from tribots.core.policyfile import load_policy_file
from tribots.core.state import BX, BY, RX, RY, STATE_SIZE
from tribots.learning.layouts import (
    FACE_X,
    Focus,
    contact_map,
    focused_knots,
    map_spec,
)
from tribots.learning.qlearn import (
    CARRY_SIZE,
    N_STATS,
    ST_CONTACTS,
    ST_INTERCEPTS,
    ST_TRAJECTORIES,
    q_learn,
    seed_kernel_rng,
)
from tribots.learning.train import MapSpec, make_config, paper_map, train

LATTICE = get_preset("lattice")
DELAY = get_preset("delay")


def knots_of(spec: MapSpec) -> list[np.ndarray]:
    return spec.build().knots_list()


def spacing_at(knots: np.ndarray, x: float) -> float:
    """Width of the knot interval that holds ``x``."""
    i = int(np.clip(np.searchsorted(knots, x, side="right") - 1, 0, len(knots) - 2))
    return float(knots[i + 1] - knots[i])


# ---------------------------------------------------------------- the knots


def test_focused_knots_without_gain_are_even_and_with_gain_crowd_the_centre():
    even = focused_knots(-1.0, 2.0, 7, Focus(0.0, 0.5, 0.0))
    np.testing.assert_allclose(even, np.linspace(-1.0, 2.0, 7), atol=1e-9)
    crowded = focused_knots(-1.0, 2.0, 7, Focus(0.0, 0.5, 5.0))
    assert crowded[0] == -1.0 and crowded[-1] == 2.0
    assert np.all(np.diff(crowded) > 0)
    assert spacing_at(crowded, 0.0) < spacing_at(even, 0.0)
    assert spacing_at(crowded, 1.9) > spacing_at(even, 1.9)


@pytest.mark.parametrize("preset", [LATTICE, DELAY], ids=["lattice", "delay"])
def test_contact_map_is_sorted_inside_the_box_and_denser_at_contact(preset):
    paper = paper_map(preset, "lattice")
    spec = contact_map(preset)
    assert spec.kind == "lattice" and spec.mirror
    assert spec.sizes == paper.sizes  # the same budget of knots, moved
    contact = knots_of(spec)
    even = knots_of(paper)
    for d, k in enumerate(contact):
        assert np.all(np.diff(k) > 0), f"dimension {d} not strictly increasing"
        assert k[0] == paper.lo[d] and k[-1] == paper.hi[d], f"dimension {d} leaves the box"
    # where the intercept is decided: the ball just before the face, on the face's line,
    # the robot not drifting across the ball's path, a slow ball
    where = {0: FACE_X - 0.1, 1: 0.05, 3: 0.0, 4: 0.3}
    for d, x in where.items():
        assert spacing_at(contact[d], x) < 0.75 * spacing_at(even[d], x), f"dimension {d}"
    # and the knots came from somewhere: coarser far from the ball
    assert spacing_at(contact[0], -5.0) > spacing_at(even[0], -5.0)


def test_map_spec_names_the_layouts():
    assert map_spec(LATTICE, "lattice", "paper") == paper_map(LATTICE, "lattice")
    assert map_spec(LATTICE, "lattice", "contact") == contact_map(LATTICE)
    with pytest.raises(ValueError, match="layout"):
        map_spec(LATTICE, "lattice", "nosuch")
    with pytest.raises(ValueError, match="mirror"):
        map_spec(LATTICE, "lattice", "contact", mirror=False)


def test_map_spec_knots_must_agree_with_the_box():
    spec = contact_map(LATTICE)
    bad = list(spec.knots)
    bad[0] = bad[0][1:]
    with pytest.raises(ValueError, match="dimension 0"):
        MapSpec("lattice", spec.lo, spec.hi, spec.sizes, True, tuple(bad))


# ---------------------------------------------------------------- restarts near the ball


def tiny_lattice(preset) -> MapSpec:
    box = paper_map(preset, "lattice")
    return MapSpec("lattice", box.lo, box.hi, (3, 3, 3, 3, 3), True)


def kernel_run(restart: float, steps: int, seed: int = 3):
    spec = tiny_lattice(LATTICE)
    qmap = spec.build()
    cfg = make_config(LATTICE, steps, "trajectory", True, restart=restart, near=1.0, keep=0.5)
    seed_kernel_rng(seed)
    row, obs = np.zeros(STATE_SIZE), np.zeros(STATE_SIZE)
    carry, stats = np.zeros(CARRY_SIZE), np.zeros(N_STATS)
    pool = np.zeros((500, 2 * STATE_SIZE + 2))
    args = (qmap.kind, qmap.knots, qmap.counts, qmap.strides, qmap.W, cfg)
    q_learn(*args, steps, 0, row, obs, carry, stats, pool)
    return stats, carry, pool


def test_restarts_keep_states_near_the_ball_and_start_from_them():
    stats0, carry0, _ = kernel_run(0.0, 20_000)
    stats1, carry1, pool = kernel_run(1.0, 20_000)
    assert carry0[4] == 0  # without restarts nothing is kept
    kept = pool[: int(min(carry1[4], pool.shape[0]))]
    assert len(kept) > 100
    gap = np.hypot(kept[:, BX] - kept[:, RX], kept[:, BY] - kept[:, RY])
    assert np.all(gap < 1.0)

    # trajectories that start near the ball mostly end touching it (random starts: ~1 in 10)
    def touched(stats):
        return (stats[ST_INTERCEPTS] + stats[ST_CONTACTS]) / stats[ST_TRAJECTORIES]

    assert touched(stats1) > 3 * touched(stats0)
    assert stats1[ST_INTERCEPTS] > 10 * max(stats0[ST_INTERCEPTS], 1)


def test_restarts_give_the_same_run_however_it_is_cut():
    spec = tiny_lattice(DELAY)
    one = train(DELAY, spec, 9_000, seed=2, compensate=True, restart=0.5)
    cut = train(DELAY, spec, 9_000, seed=2, compensate=True, restart=0.5, chunk=1_234)
    np.testing.assert_array_equal(one.qmap.W, cut.qmap.W)
    assert one.stats == {**cut.stats, "transitions_per_s": one.stats["transitions_per_s"]}


# ---------------------------------------------------------------- the commands


def test_train_map_contact_writes_a_policy_with_its_knots(capsys, tmp_path):
    out = tmp_path / "contact.policy"
    argv = ["train", "--map", "contact", "--steps", "20000", "--eval-cases", "200"]
    rc = main([*argv, "--out", str(out), "--quiet", "--json"])
    stdout, err = capsys.readouterr()
    assert rc == 0, err
    data = json.loads(stdout)
    assert data["layout"] == "contact" and data["settings"]["restart"] > 0
    assert data["stats"]["trajectories"] > 0
    pf = load_policy_file(out)
    for got, want in zip(pf.qmap.knots_list(), knots_of(contact_map(LATTICE)), strict=True):
        np.testing.assert_array_equal(got, want)
    rc = main(["eval", "--policy", str(out), "--preset", "lattice", "--cases", "200", "--json"])
    stdout, err = capsys.readouterr()
    assert rc == 0, err
    assert 0.0 <= json.loads(stdout)["intercept"] <= 1.0


@pytest.mark.parametrize(
    "extra, fragment", [(["--no-mirror"], "mirror"), (["--restart", "1.5"], "--restart")]
)
def test_train_map_contact_usage_errors(capsys, tmp_path, extra, fragment):
    argv = ["train", "--map", "contact", "--steps", "100", "--out", str(tmp_path / "p"), *extra]
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    assert fragment in err and "Traceback" not in err


def test_experiment_contact_quick(capsys, tmp_path, monkeypatch):
    if "catch" not in sim.policy_names():
        from sim.baselines import NaivePolicy

        monkeypatch.setitem(_REGISTRY, "catch", NaivePolicy)
    argv = ["experiment", "contact", "--quick", "--only", "lattice-contact", "--jobs", "1"]
    rc = main([*argv, "--out", str(tmp_path), "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    summary = json.loads(out)
    (exp,) = summary["experiments"]
    assert exp["key"] == "lattice-contact" and exp["layout"] == "contact"
    assert "resolved at contact" in (tmp_path / "results.md").read_text()
    pf = load_policy_file(tmp_path / "lattice-contact.policy")
    assert pf.meta["layout"] == "contact"
    rc = main(["experiment", "paper", "--quick", "--only", "lattice-contact", "--out", "x"])
    out, err = capsys.readouterr()
    assert rc == 2  # the paper's set stays the paper's
