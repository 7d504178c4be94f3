"""Policies trained outside, ``module:callable`` from the environment's observation to an
action: scored by ``tribots eval --policy`` as the batch scorer scores our own, and played in
trees by ``external_intercept``; clear one-line errors for a bad name or a bad action."""

import json

import pytest

from behaviours.arbitrator import PriorityArbitrator
from behaviours.base import package_data
from behaviours.config import ConfigError, loads_config
from behaviours.external import ExternalIntercept
from behaviours.handcoded import Stop
from behaviours.testing import rolling_at_robot
from sim import get_preset, make_cases
from sim.scoring import run_policy
from tribots.cli import main
from tribots.core.state import OUTCOME_NAMES
from tribots.evaluation.scenario import run_scenarios
from tribots.learning.external import CallablePolicy, ExternalPolicyError

CASES = "200"
FIGURES = ("intercepts", "bumps", "timeouts", "mean_time")


def eval_json(capsys, policy: str, *extra: str) -> dict:
    assert main(["eval", "--policy", policy, "--cases", CASES, "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def test_eval_scores_a_callable_as_the_policy_it_plays(capsys):
    """The shipped policy's greedy action as a callable scores exactly what the shipped
    policy file scores, one observation at a time or all at once."""
    want = eval_json(
        capsys, str(package_data() / "intercept-lattice.policy"), "--preset", "lattice"
    )
    one = eval_json(capsys, "gym_support:learned")
    batch = eval_json(capsys, "gym_support:learned_batch")
    assert one["policy"] == "gym_support:learned" and one["preset"] == "lattice"
    for k in FIGURES:
        assert one[k] == want[k] == batch[k]
    other = eval_json(capsys, "gym_support:always_zero")
    assert other["intercepts"] != want["intercepts"]


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("no_such_module:act", "no module named 'no_such_module'"),
        ("gym_support:missing", "gym_support has no attribute 'missing'"),
        ("gym_support:NOT_CALLABLE", "NOT_CALLABLE is not callable"),
        ("gym_support:out_of_range", "returned 8; an action is an index 0..7"),
        ("gym_support:not_an_index", "returned 1.5; an action is an index 0..7"),
    ],
)
def test_eval_bad_callables_are_one_line_errors(capsys, spec, message):
    assert main(["eval", "--policy", spec, "--cases", "5"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert err.startswith("tribots eval: error: ") and message in err


def test_external_intercept_plays_the_callable_as_the_batch_scorer():
    """A tree of the callable alone (no gate, the 0.24 s hold) ends every case as the batch
    scorer's episode of the same callable."""
    preset = get_preset("lattice")
    cases = make_cases(preset, 20, 5)
    sim = run_policy(CallablePolicy.load("gym_support:learned"), preset, cases)
    want = [OUTCOME_NAMES[o] for o in sim.outcome]

    def tree():
        ext = ExternalIntercept("ext", policy="gym_support:learned", gated=False)
        return PriorityArbitrator("alone", [ext, Stop()])

    got = run_scenarios(tree, preset, cases)
    assert got.outcomes == want and "intercept" in want


TREE = """
[tree]
name = "ball"
options = ["ext", "stop"]

[behaviours.ext]
type = "external_intercept"
policy = "{policy}"
hold_cycles = 6

[behaviours.stop]
type = "stop"
"""


def test_tree_files_name_a_callable():
    cfg = loads_config(TREE.format(policy="gym_support:learned_batch"))
    root = cfg.build()
    assert root.options[0].behaviour.parameters()["policy"] == "gym_support:learned_batch"
    for spec, message in [
        ("no_such_module:act", "no module named 'no_such_module'"),
        ("not a spec", "policy must be 'module:callable'"),
    ]:
        with pytest.raises(ConfigError, match=message) as e:
            loads_config(TREE.format(policy=spec))
        assert "\n" not in str(e.value)


def test_a_bad_action_in_a_tree_names_the_policy():
    b = ExternalIntercept("ext", policy="gym_support:out_of_range", gated=False)
    world = rolling_at_robot()
    assert b.invocation(world)
    with pytest.raises(ExternalPolicyError, match="gym_support:out_of_range returned 8"):
        b.command(world)


def test_the_gate_takes_balls_rolling_at_the_robot():
    b = ExternalIntercept("ext", policy="gym_support:learned")
    assert b.invocation(rolling_at_robot(2.0, 1.5, 10.0))
    assert not b.invocation(rolling_at_robot(2.0, 1.5, 60.0)) and "deg off" in b.why
    assert not b.invocation(rolling_at_robot(2.0, 0.1)) and "rolls at 0.10" in b.why
    assert b.commitment(rolling_at_robot(2.0, 0.1))
    assert b.command(rolling_at_robot()).ax != 0.0
