"""The cost and random arbitrators: their rules at the boundaries, their flags in tree files
(and the errors), an estimator or weight that is wrong, repeatable draws, how ``tribots
tree`` shows them, and the example strategy tree through ``tribots run``."""

import contextlib
import io
import json
import math
from collections import Counter
from pathlib import Path

import pytest

from behaviours.arbitration import Option
from behaviours.arbitrator import PriorityArbitrator
from behaviours.config import ConfigError, load_config, loads_config
from behaviours.cost_arbitrator import CostArbitrator
from behaviours.costs import effort
from behaviours.dot import tree_dot
from behaviours.random_arbitrator import RandomArbitrator
from behaviours.registry import BehaviourType, behaviour_types
from behaviours.testing import Scripted, world
from behaviours.ticker import TreeTicker
from tribots.cli import main
from tribots.core.constants import A_MAX
from tribots.core.types import DriveCommand

W = world()
DT = 0.04
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "trees" / "strategy.toml"


def ticks(root, n: int, t0: float = 0.0) -> list[float]:
    return [root.command(world(t=t0 + k * DT)).ax for k in range(n)]


# ---------------------------------------------------------------- cost


@pytest.mark.parametrize("delta, winner", [(-1e-9, "b"), (0.0, "a"), (1e-9, "a")])
def test_the_cheapest_wins_and_a_tie_goes_to_the_first(delta, winner):
    a, b = Scripted("a", 1.0, inv=True), Scripted("b", 2.0, inv=True)
    arb = CostArbitrator("c", [Option(a, cost=0.5), Option(b, cost=0.5 + delta)])
    arb.command(W)
    assert arb.active.name == winner


def test_an_estimator_prices_the_command_of_this_tick_and_knows_who_is_active():
    seen = []

    def by_speed(cmd, w, active):
        seen.append((cmd.ax, active))
        return abs(cmd.ax)

    a, b = Scripted("a", 3.0, inv=True), Scripted("b", -2.0, inv=True)
    arb = CostArbitrator(
        "c", [Option(a, cost=by_speed, interruptible=True), Option(b, cost=by_speed)]
    )
    assert arb.command(W).ax == -2.0  # |-2| < |3|: signs do not matter to this estimator
    assert seen == [(3.0, False), (-2.0, False)]
    seen.clear()
    b.set(False, True)  # committed, not invocable: kept, not priced (not interruptible)
    assert arb.command(world(t=DT)).ax == -2.0 and seen == []


def test_a_behaviour_may_price_itself():
    class Priced(Scripted):
        def estimate_cost(self, cmd, w, active):
            return 0.1 if active else 0.2

    a, b = Priced("a", 1.0, inv=True), Scripted("b", 2.0, inv=True)
    arb = CostArbitrator("c", [a, Option(b, cost=0.15)])
    assert arb.command(W).ax == 2.0  # 0.2 > 0.15 while a is not active


def test_an_estimator_that_raises_or_gives_nan_is_a_failed_check():
    def boom(cmd, w, active):
        raise KeyError("no map")

    a, b, c = (Scripted(n, t, inv=True) for n, t in (("a", 1.0), ("b", 2.0), ("c", 3.0)))
    arb = CostArbitrator(
        "c", [Option(a, cost=boom), Option(b, cost=lambda *_: math.nan), Option(c, cost=9.0)]
    )
    ticker = TreeTicker(arb)
    assert ticker.tick(W).ax == 3.0
    why = {p.name: p.reason for p in arb.last_trace.passed}
    assert why["a"] == "cost estimator raised KeyError: 'no map'"
    assert why["b"] == "cost estimator gave nan, not a number"
    assert ticker.failures.hooks == {("a", "cost"): 1}
    assert a.gains == a.losses == 1 and b.gains == b.losses == 1  # let go again
    ticker.tick(world(t=0.5))
    assert ticker.failures.total == 1  # a is held out (1 s)


@pytest.mark.parametrize(
    "flags, message",
    [
        ({}, "'a' needs a cost"),
        ({"cost": -0.1}, "must be a number >= 0"),
        ({"cost": math.inf}, "must be a number >= 0"),
        ({"cost": True}, "must be a number or a callable"),
        ({"cost": 1.0, "activation_cost": -1.0}, "activation_cost of 'a' must be a number >= 0"),
        ({"cost": 1.0, "interruptible": True, "non_interruptible": True}, "cannot be both"),
        ({"cost": "no_such_module:f"}, "cost estimator no_such_module:f: no module named"),
    ],
)
def test_cost_options_are_checked(flags, message):
    with pytest.raises(ValueError, match=message):
        CostArbitrator("c").add(Scripted("a"), **flags)


def test_effort_is_the_acceleration_over_the_limit():
    assert effort(DriveCommand(A_MAX * 0.5, 0.0), W, False) == pytest.approx(0.5)
    assert effort(DriveCommand(0.0, -A_MAX * 2), W, False) == 1.0
    assert effort(DriveCommand.stop(), W, True) == 0.0  # at rest
    moving = world(robot=(0.0, 0.0, 0.0, 1.0, 0.0, 0.0))
    assert effort(DriveCommand.stop(), moving, True) == 1.0


# ---------------------------------------------------------------- random


def test_weight_zero_is_drawn_only_when_no_positive_weight_is_applicable():
    a, b = Scripted("a", 1.0, inv=True), Scripted("b", 2.0, inv=True)
    arb = RandomArbitrator(
        "r", [Option(a, weight=0.0, interruptible=True), Option(b, weight=1e-9, interruptible=True)]
    )
    assert set(ticks(arb, 50)) == {2.0}
    b.set(False)
    assert arb.command(world(t=5.0)).ax == 1.0


def test_a_kept_option_draws_nothing_and_the_draws_are_repeatable():
    def build(seed):
        opts = [Scripted(n, t, inv=True) for n, t in (("a", 1.0), ("b", 2.0), ("c", 3.0))]
        return RandomArbitrator("r", [Option(o, interruptible=True) for o in opts], seed=seed)

    assert ticks(build(3), 40) == ticks(build(3), 40)
    assert ticks(build(3), 40) != ticks(build(4), 40)
    kept = RandomArbitrator("r", [Scripted("a", 1.0, inv=True), Scripted("b", 2.0, inv=True)])
    kept.command(W)
    state = kept.rng.getstate()
    ticks(kept, 10, t0=DT)
    assert kept.rng.getstate() == state  # committed, not interruptible: no draw


def test_the_shares_follow_the_weights():
    opts = [Scripted(n, t, inv=True) for n, t in (("a", 1.0), ("b", 2.0))]
    arb = RandomArbitrator(
        "r", [Option(opts[0], weight=3.0, interruptible=True),
              Option(opts[1], weight=1.0, interruptible=True)], seed=11,
    )  # fmt: skip
    counts = Counter(ticks(arb, 4000))
    assert counts[1.0] / 4000 == pytest.approx(0.75, abs=0.03)  # 20% off (0.6/0.9) fails


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf, True])
def test_weights_are_checked(bad):
    with pytest.raises(ValueError, match="weight of 'a' must be a number >= 0"):
        RandomArbitrator("r").add(Scripted("a"), weight=bad)


@pytest.mark.parametrize("bad", [1.5, "1", True])
def test_the_seed_is_an_integer(bad):
    with pytest.raises(ValueError, match="seed must be an integer"):
        RandomArbitrator("r", seed=bad)


# ---------------------------------------------------------------- tree files

TYPES = {
    **behaviour_types(plugins=False),
    "scripted": BehaviourType("scripted", "behaviours.testing:Scripted", "built-in"),
}

TREE = """
[tree]
options = ["pick", "lot"]
[behaviours.pick]
type = "cost"
options = ["a", "b"]
[behaviours.a]
type = "scripted"
tag = 1.0
cost = 0.7
[behaviours.b]
type = "scripted"
tag = 2.0
inv = true
cost = "behaviours.costs:effort"
activation_cost = 0.25
interruptible = true
[behaviours.lot]
type = "random"
seed = 5
options = ["c", "d"]
[behaviours.c]
type = "scripted"
tag = 3.0
inv = true
weight = 2
[behaviours.d]
type = "scripted"
tag = 4.0
inv = true
weight = 0.5
fallback = true
"""


def test_cost_and_random_in_a_tree_file():
    root = loads_config(TREE, types_=TYPES).build()
    pick, lot = (o.behaviour for o in root.options)
    assert isinstance(pick, CostArbitrator) and isinstance(lot, RandomArbitrator)
    a, b = pick.options
    assert (a.cost, a.activation_cost, a.interruptible) == (0.7, 0.0, False)
    assert (b.cost, b.activation_cost, b.interruptible) == ("behaviours.costs:effort", 0.25, True)
    assert lot.seed == 5 and [o.weight for o in lot.options] == [2, 0.5]
    assert lot.options[1].fallback
    ticker = TreeTicker(root)
    assert ticker.tick(W).ax == 2.0 and ticker.trace.path == ["root", "pick", "b"]
    # effort(2 m/s^2) = 0.5, + 0.25 activation = 0.75 (a is not invocable)
    assert ticker.trace.sub.reason == "cheapest applicable (cost 0.75)"


@pytest.mark.parametrize(
    "edit, message",
    [
        (("cost = 0.7", "cost = -1"), "'cost' must be a number >= 0 or a non-empty string"),
        (("cost = 0.7\n", ""), r"\[behaviours.a\]: as an option of 'pick': 'a' needs a cost"),
        (("weight = 2\n", "weight = 'x'\n"), "'weight' must be a number >= 0"),
        (("seed = 5", "seed = 1.5"), "seed"),
        (("interruptible = true", "interruptible = 1"), "'interruptible' must be true or false"),
        (('options = ["pick", "lot"]', 'options = ["pick", "lot"]\nweight = 1'),
         "unknown parameter 'weight'"),
    ],
)  # fmt: skip
def test_tree_file_errors(edit, message):
    with pytest.raises(ConfigError, match=message):
        loads_config(TREE.replace(*edit), types_=TYPES).build()


def test_a_priority_option_takes_no_cost_or_weight():
    text = "[tree]\noptions = ['a']\n[behaviours.a]\ntype = 'scripted'\nweight = 1.0\n"
    with pytest.raises(ConfigError, match="unknown parameter 'weight'"):
        loads_config(text, types_=TYPES)
    with pytest.raises(TypeError, match="priority options take no flag 'cost'"):
        PriorityArbitrator("p").add(Scripted("a"), cost=1.0)


# ---------------------------------------------------------------- display, the example


def test_tribots_tree_shows_the_kinds_and_their_flags(capsys):
    assert main(["tree", "--config", str(EXAMPLE), "--no-params"]) == 0
    out = capsys.readouterr().out
    assert "rolling  [cost]" in out and "loose  [random]" in out
    assert "chase  [chase_ball, cost=behaviours.costs:effort, activation_cost=0.1]" in out
    assert "approach  [approach_still_ball, weight=3]" in out
    assert "chase_any  [chase_ball, interruptible, weight=1]" in out
    assert "stop  [stop, fallback]" in out
    assert main(["tree", "--config", str(EXAMPLE), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["root"]["options"][2]["flags"] == ["fallback"]


def test_dot_edges_of_cost_and_random_carry_flags_not_ranks():
    dot = tree_dot(load_config(EXAMPLE).build(), params=False)
    assert 'label="cost=behaviours.costs:effort"' in dot
    assert 'label="weight=3"' in dot and 'label="interruptible weight=1"' in dot
    assert 'label="3 fallback"' in dot and 'label="1"' in dot  # the priority root ranks


def test_the_example_strategy_tree_runs_through_tribots_run():
    out, err = io.StringIO(), io.StringIO()
    argv = ["run", "--lockstep", "--episodes", "2", "--config", str(EXAMPLE), "--json",
            "--no-plots"]  # fmt: skip
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    assert rc == 0, err.getvalue()
    d = json.loads(out.getvalue())
    assert len(d["episode_results"]) == 2
    assert all(e["outcome"] in ("intercept", "contact") for e in d["episode_results"])
    assert d["behaviour_failures"] == {}
    assert set(d["usage"]["share_of_ticks"]) <= {"catch", "chase", "approach", "chase_any", "stop"}


@pytest.mark.parametrize(
    ("value", "ok"),
    [
        (0, True),
        (0.0, True),
        (5e-324, True),
        (1e308, True),
        (-5e-324, False),  # just below 0
        (-0.1, False),
        (math.inf, False),
        (math.nan, False),
        (True, False),  # a bool is no number here
        ("1", False),
        (None, False),
    ],
)
def test_the_number_checks_of_weights_costs_and_flags(value, ok):
    """One check (``behaviours.params.is_nonnegative``) serves a weight, an activation cost,
    a fixed cost and a tree file's number flags: at 0 and just below, inf, NaN, a bool."""
    from behaviours.params import is_nonnegative, nonnegative

    assert is_nonnegative(value) is ok
    b = Scripted("a", 1.0, inv=True)
    if ok:
        assert nonnegative("weight", value) == float(value)
        RandomArbitrator("r", [Option(b, weight=value)])
    else:
        with pytest.raises(ValueError, match="weight of 'a' must be a number >= 0"):
            RandomArbitrator("r", [Option(b, weight=value)])
