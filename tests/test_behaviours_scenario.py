"""The scenario runner: trees against the single-episode simulator. A tree of one policy
scores, case by case, what the batch scorer gives that policy; the world source is
pluggable; ``tribots scenario`` and ``tribots bench tree`` report consistent figures."""

import json

import numpy as np
import pytest
from behaviours_support import tiny_policy, toml_str

from behaviours.base import drive_acceleration, package_data
from behaviours.config import load_config
from behaviours.learned import DEFAULT_POLICY
from behaviours.trees import catch_alone, learned_alone, preset_defaults
from sim import get_preset, make_cases, make_policy
from sim.scoring import run_policy
from tribots.benchmarks.tree import bench_tree
from tribots.cli import main
from tribots.core.constants import CYCLE_DT
from tribots.core.policyfile import load_policy_file
from tribots.core.state import OUTCOME_NAMES
from tribots.evaluation.scenario import TruthSource, run_episode, run_scenarios
from tribots.learning.batch_policy import LearnedPolicy


@pytest.fixture(scope="module")
def policies(tmp_path_factory):
    d = tmp_path_factory.mktemp("scenario")
    return {
        "lattice": tiny_policy(d / "lattice.policy"),
        "delay": tiny_policy(d / "delay.policy", "delay", compensate=True),
    }


def batch_outcomes(policy, preset, cases) -> list[str]:
    sim = run_policy(policy, preset, cases)
    return [OUTCOME_NAMES[o] for o in sim.outcome]


@pytest.mark.parametrize("preset_name", ["lattice", "delay"])
def test_catch_alone_matches_the_batch_policy(preset_name):
    preset = get_preset(preset_name)
    cases = make_cases(preset, 30, 3)
    want = batch_outcomes(make_policy("catch"), preset, cases)
    got = run_scenarios(lambda: catch_alone(preset), preset, cases)
    assert got.outcomes == want
    assert got.usage == {"catch": 1.0}


@pytest.mark.parametrize("preset_name", ["lattice", "delay"])
def test_learned_alone_matches_the_batch_policy(policies, preset_name):
    """The same MDP state, greedy action, 240 ms hold and (on delay, for a compensating
    policy) the same prediction through the commands in flight as the batch LearnedPolicy."""
    preset = get_preset(preset_name)
    pf = load_policy_file(policies[preset_name])
    assert pf.compensate == (preset_name == "delay")
    cases = make_cases(preset, 30, 4)
    want = batch_outcomes(LearnedPolicy.from_file(pf), preset, cases)
    got = run_scenarios(lambda: learned_alone(policies[preset_name]), preset, cases)
    assert got.outcomes == want
    assert len(set(want)) > 1  # not all alike: the comparison means something


def test_tree_run_is_consistent(policies, tmp_path):
    text = (package_data() / "default-tree.toml").read_text()
    tree = tmp_path / "tree.toml"
    tree.write_text(text.replace(f'"{DEFAULT_POLICY}"', toml_str(policies["lattice"])))
    preset = get_preset("lattice")
    cfg = load_config(tree)
    r = run_scenarios(lambda: cfg.build(preset_defaults(preset)), preset, 12, 9, name="t")
    assert r.cases == 12 == r.intercepts + r.bumps + r.timeouts
    assert r.intercept == r.intercepts / 12 and r.contact == (r.intercepts + r.bumps) / 12
    assert r.intercept_ci95[0] <= r.intercept <= r.intercept_ci95[1]
    assert sum(r.usage.values()) == pytest.approx(1.0)
    assert set(r.usage) <= {"learned", "catch", "face", "chase", "approach", "stop", "(stop)"}
    assert "learned" in r.usage  # these cases all start rolling at the robot
    assert r.to_dict()["tree"] == "t" and "outcomes" not in r.to_dict()


class Recording(TruthSource):
    """The truth, recording what the runner asks and sends."""

    name = "recording"

    def __init__(self, stale: bool = False) -> None:
        self.worlds = []
        self.sent_log = []
        self.stale = stale

    def world(self, episode):
        w = super().world(episode)
        if self.stale:
            from dataclasses import replace

            w = replace(w, stale=True)
        self.worlds.append(w)
        return w

    def sent(self, command, acceleration):
        self.sent_log.append((command, acceleration))


def test_world_source_is_pluggable():
    from sim import Episode

    preset = get_preset("lattice")
    start = make_cases(preset, 1, 5)[0]
    src = Recording()
    res = run_episode(catch_alone(preset), Episode(preset, start), src)
    assert len(src.worlds) == len(src.sent_log) == res.ticks == res.usage["catch"]
    assert [w.t for w in src.worlds] == pytest.approx([k * CYCLE_DT for k in range(res.ticks)])
    for w, (cmd, acc) in zip(src.worlds, src.sent_log, strict=True):
        assert acc == drive_acceleration(cmd, w.robot.vx, w.robot.vy)
    # what the source says is what the tree acts on: a stale world only ever stops
    stale = Recording(stale=True)
    res = run_episode(catch_alone(preset), Episode(preset, start), stale)
    assert res.usage == {"stop": res.ticks}
    assert all(cmd.brake for cmd, _ in stale.sent_log)


def test_cli_scenario(capsys, policies, tmp_path):
    tree = tmp_path / "tree.toml"
    tree.write_text(
        f"[tree]\noptions = ['l', 'stop']\n[behaviours.l]\ntype = 'learned_intercept'\n"
        f"policy = {toml_str(policies['lattice'])}\n"
    )
    argv = ["scenario", "--config", str(tree), "--cases", "6", "--seed", "3", "--quiet"]
    assert main([*argv, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    names = [r["tree"] for r in data["runs"]]
    assert names == [f"tree {tree}", "learned alone", "catch alone"]
    for r in data["runs"]:
        assert r["cases"] == 6 and r["preset"] == "lattice" and r["source"] == "truth"
        assert r["intercepts"] + r["bumps"] + r["timeouts"] == 6
    assert main([*argv, "--compare", "none"]) == 0
    out = capsys.readouterr().out
    assert "learned alone" not in out and "in control (share of ticks)" in out
    assert main([*argv, "--compare", "kick"]) == 2
    assert "--compare" in capsys.readouterr().err


def test_bench_tree_reports_percentiles():
    r = bench_tree(episodes=5)
    assert r["ticks"] > 5 and r["episodes"] == 5
    assert 0 < r["tick_us_p50"] <= r["tick_us_p90"] <= r["tick_us_p99"] <= r["tick_us_max"]
    assert r["target_us_p99"] == 2000.0
    assert r["policy"] == "shipped" or r["policy"].startswith("stand-in")
    assert sum(r["in_control"].values()) == pytest.approx(1.0, abs=1e-3)
    assert np.isfinite(r["tick_us_mean"])
    assert r["decisions"] > 5 and r["decision_depths"] == [3, 4]
    assert r["decision_target_us_p99"] == 2000.0
    assert r["floor_physics_steps_per_s"] > 0
    for k in (0, 3, 4):
        p50, p99 = r[f"decision_us_p50_depth{k}"], r[f"decision_us_p99_depth{k}"]
        assert 0 < p50 <= p99 <= r[f"decision_us_max_depth{k}"]
        steps = r[f"decision_cpu_p99_depth{k}_in_floor_steps"]
        assert steps == pytest.approx(
            r[f"decision_cpu_us_p99_depth{k}"] * 1e-6 * r["floor_physics_steps_per_s"]
        )
    # a deeper search costs more: 8 times the leaves
    assert r["decision_cpu_p99_depth4_in_floor_steps"] > r["decision_cpu_p99_depth3_in_floor_steps"]


def test_truth_source_predicts_to_command_time():
    """On delay the tree gets the observation predicted through the accelerations sent (the
    core helper the batch scorer uses), stamped with the time the command acts."""
    from sim import Episode
    from sim.truth import world_state_from_row
    from tribots.core.latency import CommandsInFlight

    preset = get_preset("delay")
    start = make_cases(preset, 1, 5)[0]
    src, plain = TruthSource(), TruthSource(compensate=False)
    ep = Episode(preset, start)
    src.reset(ep)
    plain.reset(ep)
    f = CommandsInFlight(1, preset.command_delay_cycles, preset.observation_delay_cycles)
    for k in range(6):
        w = src.world(ep)
        obs = ep.observe()
        want = np.empty((1, obs.size))
        f.predict(obs[None, :], np.ones(1, bool), preset.v_max, want)
        assert w == world_state_from_row(want[0], (k + preset.command_delay_cycles) * CYCLE_DT)
        age = min(k, preset.observation_delay_cycles)
        pw = plain.world(ep)
        assert pw == world_state_from_row(obs, (k - age) * CYCLE_DT)
        assert w != pw  # the prediction changes what the tree sees
        acc = (1.0 + 0.3 * k, -0.5)
        src.sent(None, acc)
        f.issued(np.asarray(acc))
        ep.step(*acc)


def test_tree_and_batch_scores_are_one_record_of_figures():
    """ScenarioResult and the batch scorer's Score hold the same figures (one definition),
    and print them under the keys and in the order ``--json`` always had."""
    from sim.scoring import FIGURE_KEYS, OutcomeFigures, Score, score_policy
    from tribots.evaluation.scenario import ScenarioResult

    preset = get_preset("lattice")
    s = score_policy(make_policy("catch"), preset, 8, 3)
    r = run_scenarios(lambda: catch_alone(preset), preset, 8, 3)
    assert isinstance(s, OutcomeFigures) and isinstance(r, OutcomeFigures)
    assert issubclass(Score, OutcomeFigures) and issubclass(ScenarioResult, OutcomeFigures)
    assert {k: s.to_dict()[k] for k in FIGURE_KEYS} == {k: r.to_dict()[k] for k in FIGURE_KEYS}
    assert list(s.to_dict()) == ["policy", "preset", "cases", "seed", *FIGURE_KEYS, "seconds"]
    head = ["tree", "preset", "source", "cases", "seed", *FIGURE_KEYS]
    assert list(r.to_dict()) == [*head, "usage", "switches_per_episode", "seconds"]
    assert list(r.to_dict(outcomes=True))[-1] == "outcomes"
