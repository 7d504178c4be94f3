"""The test scenarios of the closest peer, KIT-MRT/arbitration_graphs (``test/*.cpp``),
translated case for case to our API. Each test names the peer case it translates; where
the result differs, the difference is on purpose and stated in the test (docs/behaviours.md,
"Differences from arbitration_graphs").

The translation:

* the peer's ``DummyBehavior(invocation, commitment, name)`` is :class:`Dummy` here: a
  :class:`~behaviours.testing.Scripted` whose command names it (``ax`` is its tag);
* the peer's option flags: ``NO_FLAGS`` keeps a committed option in control (for the priority
  arbitrator that is our ``non_interruptible``; for cost and random it is our default),
  ``INTERRUPTABLE`` is our priority default and the cost and random arbitrators'
  ``interruptible``, ``FALLBACK`` is our ``fallback``;
* the peer's ``getCommand(time)`` at one time point is one tick here, each at a new world time
  (the peer caches commands per time point; we ask each option at most once per tick);
* the peer adds the same behaviour twice to one arbitrator; a behaviour has one place in our
  trees, so the second copy is a second behaviour of the same answers (``HighPriority2``);
* the peer's ``to_str``/``toYaml`` are our :func:`behaviours.display.render_tree` and
  :meth:`behaviours.base.Trace.to_dict` with the arbitrator's ``options``/``active``;
* the peer's command types (``SubCommandTypeDiffersFromCommandType``) have no counterpart: our
  behaviours all command a ``DriveCommand``.
"""

import math
from collections import Counter

import pytest

from behaviours.arbitration import Option
from behaviours.arbitrator import PriorityArbitrator
from behaviours.base import Trace
from behaviours.cost_arbitrator import CostArbitrator
from behaviours.display import render_tree
from behaviours.random_arbitrator import RandomArbitrator
from behaviours.testing import Scripted, world
from behaviours.ticker import TreeTicker
from tribots.core.types import DriveCommand

DT = 0.04

TAGS: dict[str, float] = {}


class Dummy(Scripted):
    """The peer's ``DummyBehavior``: fixed invocation and commitment answers, a command that
    names it, and counters of commands asked and of ``lose_control``."""

    def __init__(self, invocation: bool, commitment: bool, name: str) -> None:
        tag = TAGS.setdefault(name, float(len(TAGS) + 1))
        super().__init__(name, tag, invocation, commitment)

    @property
    def invocation_condition(self) -> bool:
        return self.inv

    @invocation_condition.setter
    def invocation_condition(self, v: bool) -> None:
        self.inv = v


class Broken(Dummy):
    """The peer's ``BrokenDummyBehavior``: its command raises once it has given
    ``until_throw`` commands."""

    def __init__(self, invocation: bool, commitment: bool, name: str, until_throw: int = 0):
        super().__init__(invocation, commitment, name)
        self.until_throw = until_throw

    def command(self, world):
        if self.commands >= self.until_throw:
            raise RuntimeError("BrokenDummyBehavior::getCommand() is broken")
        return super().command(world)


def named(cmd: DriveCommand) -> str:
    """The name of the behaviour whose command ``cmd`` is."""
    for name, tag in TAGS.items():
        if cmd.ax == tag and not cmd.brake:
            return name
    return "(stop)"


class Clock:
    """World time advancing one control cycle per tick (the peer's ``time``)."""

    def __init__(self) -> None:
        self.t = 0.0

    def tick(self, arbitrator) -> str:
        w = world(t=self.t)
        self.t += DT
        return named(arbitrator.command(w))


def verdicts(trace: Trace) -> dict[str, bool]:
    """The peer's per-option ``verificationResult_.cached(time)->isOk()``: the verdict on
    each command asked this tick (an option not asked has none)."""
    out: dict[str, bool] = {}
    for v in trace.verified:
        out[v.name] = v.ok
    return out


W = world()


# ---------------------------------------------------------------- priority_arbitrator.cpp


def priority_options():
    return (
        Dummy(False, False, "HighPriority"),
        Dummy(False, False, "HighPriority2"),
        Dummy(True, False, "MidPriority"),
        Dummy(True, True, "LowPriority"),
    )


def test_priority_basic_functionality():
    """PriorityArbitratorTest.BasicFunctionality (options NO_FLAGS: non-interruptible)."""
    root = PriorityArbitrator("PriorityArbitrator")
    assert not root.invocation(W) and not root.commitment(W)
    high, high2, mid, low = priority_options()
    root.add(high, non_interruptible=True).add(high2, non_interruptible=True)
    assert not root.invocation(W) and not root.commitment(W)
    root.add(mid, non_interruptible=True).add(low, non_interruptible=True)
    assert root.invocation(W) and not root.commitment(W)
    root.gain_control(W)
    clock = Clock()
    assert clock.tick(root) == "MidPriority" and mid.losses == 0
    # the peer: MidPriority loses control (its commitment is false) and takes it again in the
    # same getCommand, "MidPriority". Ours on purpose: an option whose commitment fails hands
    # over to the next option in the same tick and is not a candidate again that tick
    assert clock.tick(root) == "LowPriority" and mid.losses == 1
    mid.invocation_condition = False
    assert root.invocation(W) and root.commitment(W)
    assert clock.tick(root) == "LowPriority" and low.losses == 0
    assert clock.tick(root) == "LowPriority" and low.losses == 0
    mid.invocation_condition = True
    assert root.invocation(W) and root.commitment(W)
    assert clock.tick(root) == "LowPriority"  # non-interruptible: Mid does not take over
    assert clock.tick(root) == "LowPriority"
    assert mid.gains == 1 and low.gains == 1 and low.losses == 0


def test_priority_printout():
    """PriorityArbitratorTest.Printout: the options in priority order; after a tick the
    active one marked (ours also says why each other one was passed over)."""
    root = PriorityArbitrator("PriorityArbitrator", [Option(b, True) for b in priority_options()])
    lines = render_tree(root, params=False)
    assert lines[0] == "PriorityArbitrator  [priority]"
    names = ["HighPriority", "HighPriority2", "MidPriority", "LowPriority"]
    assert [line.split("-- ")[1].split("  ")[0] for line in lines[1:]] == names
    root.gain_control(W)
    assert named(root.command(W)) == "MidPriority"
    marked = render_tree(root, root.last_trace, W, params=False)
    by_name = {n: line for n, line in zip(names, marked[1:], strict=True)}
    assert "=> started: first invocable" in by_name["MidPriority"]
    assert "- HighPriority says no" in by_name["HighPriority"]
    assert "- below MidPriority (invocable now: yes)" in by_name["LowPriority"]
    assert sum("=>" in line for line in marked) == 1


def test_priority_to_yaml():
    """PriorityArbitratorTest.ToYaml: type, name, conditions, the options with their flags,
    the active option (as ``to_dict`` of the trace and the arbitrator's ``options``)."""
    high, high2, mid, low = priority_options()
    # the peer's NO_FLAGS, NO_FLAGS, INTERRUPTABLE, NO_FLAGS
    root = PriorityArbitrator(
        "PriorityArbitrator",
        [Option(high, True), Option(high2, True), Option(mid, False), Option(low, True)],
    )
    assert root.kind == "priority" and root.name == "PriorityArbitrator"
    assert root.invocation(W) and not root.commitment(W)
    assert [o.behaviour.name for o in root.options] == [b.name for b in (high, high2, mid, low)]
    assert [o.non_interruptible for o in root.options] == [True, True, False, True]
    assert root.active is None and root.last_trace is None
    root.gain_control(W)
    root.command(W)
    assert root.invocation(W) and root.commitment(W)
    d = root.last_trace.to_dict()
    assert d["node"] == "PriorityArbitrator" and d["chosen"] == "MidPriority"
    assert root.current == 2 and root.active is mid


def test_priority_basic_functionality_with_interruptable_options():
    """PriorityArbitratorTest.BasicFunctionalityWithInterruptableOptions (INTERRUPTABLE: our
    default)."""
    root = PriorityArbitrator("PriorityArbitrator")
    assert not root.invocation(W) and not root.commitment(W)
    high, high2, mid, low = priority_options()
    root.add(high).add(high2)
    assert not root.invocation(W) and not root.commitment(W)
    root.add(mid).add(low)
    assert root.invocation(W) and not root.commitment(W)
    root.gain_control(W)
    clock = Clock()
    assert clock.tick(root) == "MidPriority"
    # the peer: "MidPriority" again; ours: Mid's commitment failed, it hands over this tick
    assert clock.tick(root) == "LowPriority"
    mid.invocation_condition = False
    assert root.invocation(W) and root.commitment(W)
    assert clock.tick(root) == "LowPriority"
    assert clock.tick(root) == "LowPriority"
    mid.invocation_condition = True
    assert root.invocation(W) and root.commitment(W)
    assert clock.tick(root) == "MidPriority"  # interruptible: the higher option takes over
    # the peer: "MidPriority" again; ours: its commitment fails, Low takes over this tick
    assert clock.tick(root) == "LowPriority"


# ---------------------------------------------------------------- cost_arbitrator.cpp

COSTS = {"low_cost": 0.0, "mid_cost": 0.5, "high_cost": 1.0}


def cost_map(costs: dict[str, float], activation: float = 0.0):
    """The peer's ``CostEstimatorFromCostMap``: the cost of the command's behaviour, with
    activation costs ``(c + a) / (1 + a)`` when not active and ``c / (1 + a)`` when active."""

    def estimate(cmd: DriveCommand, w, active: bool) -> float:
        c = costs[named(cmd)]
        return c / (1 + activation) if active else (c + activation) / (1 + activation)

    return estimate


def cost_options():
    return (
        Dummy(False, False, "low_cost"),
        Dummy(False, False, "low_cost2"),
        Dummy(True, True, "high_cost"),
        Dummy(True, False, "mid_cost"),
    )


def cost_arbitrator(interruptible: bool = False, activation: float = 0.0):
    est = cost_map({**COSTS, "low_cost2": 0.0}, activation)
    opts = cost_options()
    arb = CostArbitrator(
        "CostArbitrator", [Option(b, cost=est, interruptible=interruptible) for b in opts]
    )
    return arb, opts


def test_cost_basic_functionality():
    """CostArbitratorTest.BasicFunctionality (NO_FLAGS: a committed option keeps control)."""
    empty = CostArbitrator("CostArbitrator")
    assert not empty.invocation(W) and not empty.commitment(W)
    arb, (low, low2, high, mid) = cost_arbitrator()
    assert arb.invocation(W) and not arb.commitment(W)
    arb.gain_control(W)
    clock = Clock()
    assert clock.tick(arb) == "mid_cost"
    # the peer counts 1 loseControl of mid_cost here and notes "this should be 0, if we
    # estimate costs without calling getCommand": ours gives the chosen option control once
    assert mid.losses == 0 and mid.gains == 1 and mid.commands == 1
    assert high.gains == high.losses == 1  # priced (given control, asked), not chosen
    # the peer: mid_cost again (its commitment fails, it is re-chosen); ours hands over
    assert clock.tick(arb) == "high_cost" and mid.losses == 1
    mid.invocation_condition = False
    assert arb.invocation(W) and arb.commitment(W)
    assert clock.tick(arb) == "high_cost"
    assert clock.tick(arb) == "high_cost"
    assert high.losses == 1  # kept since it took over: no lose while in control
    mid.invocation_condition = True
    assert arb.invocation(W) and arb.commitment(W)
    # high_cost is not interruptible: it stays active (as the peer)
    assert clock.tick(arb) == "high_cost"
    assert clock.tick(arb) == "high_cost"
    assert (
        "is in control and committed (not priced)"
        in {p.name: p.reason for p in arb.last_trace.passed}["mid_cost"]
    )


def test_cost_command_caching():
    """CostArbitratorTest.CommandCaching: pricing needs the command, yet each option's command
    is asked once per tick; a new tick asks again."""
    arb, (low, low2, high, mid) = cost_arbitrator()
    assert arb.invocation(W) and not arb.commitment(W)
    assert mid.commands == 0
    arb.gain_control(W)
    assert named(arb.command(world(t=0.0))) == "mid_cost"
    assert mid.commands == 1 and high.commands == 1
    # the peer calls getCommand twice at one time point and asks the behaviour once; a tick
    # is our time point, and the next asks again (mid's commitment fails: high takes over,
    # the in-control option's command asked once)
    assert named(arb.command(world(t=1.0))) == "high_cost"
    assert mid.commands == 1 and high.commands == 2


def test_cost_printout():
    """CostArbitratorTest.Printout: the options with their costs, the active one marked."""
    arb, _ = cost_arbitrator()
    lines = render_tree(arb, params=False)
    assert lines[0] == "CostArbitrator  [cost]"
    assert all("cost=" in line for line in lines[1:])
    arb.gain_control(W)
    assert named(arb.command(W)) == "mid_cost"
    reasons = {p.name: p.reason for p in arb.last_trace.passed}
    # the peer prints cost n.a. for low_cost (not applicable) and 1.000/0.500 for the others
    assert reasons["low_cost"] == "low_cost says no"
    assert reasons["high_cost"] == "cost 1, dearer than mid_cost (cost 0.5)"
    assert arb.last_trace.reason == "cheapest applicable (cost 0.5)"
    marked = render_tree(arb, arb.last_trace, W, params=False)
    assert "=> started: cheapest applicable (cost 0.5)" in marked[4]


def test_cost_to_yaml():
    """CostArbitratorTest.ToYaml: options, no flags, costs once priced, the active index."""
    arb, opts = cost_arbitrator()
    assert arb.kind == "cost" and arb.name == "CostArbitrator"
    assert [o.behaviour.name for o in arb.options] == [b.name for b in opts]
    assert not any(o.interruptible or o.fallback for o in arb.options)
    assert arb.active is None
    arb.gain_control(W)
    arb.command(W)
    assert arb.invocation(W) and arb.commitment(W)
    d = arb.last_trace.to_dict()
    assert d["chosen"] == "mid_cost" and arb.current == 3
    passed = {p["name"]: p["reason"] for p in d["passed"]}
    assert passed["low_cost"] == "low_cost says no" and "cost 1," in passed["high_cost"]


def test_cost_with_interruptable_options_and_activation_costs():
    """CostArbitratorTest.BasicFunctionalityWithInterruptableOptionsAndActivationCosts."""
    arb, (low, low2, high, mid) = cost_arbitrator(interruptible=True, activation=10.0)
    arb.gain_control(W)
    clock = Clock()
    assert clock.tick(arb) == "mid_cost"
    assert clock.tick(arb) == "high_cost"  # the peer: mid_cost (see BasicFunctionality)
    mid.invocation_condition = False
    assert clock.tick(arb) == "high_cost"
    assert clock.tick(arb) == "high_cost"
    mid.invocation_condition = True
    # interruptible, but switching costs: high active 1/11 < mid (0.5 + 10)/11 -> high stays
    assert clock.tick(arb) == "high_cost"
    assert clock.tick(arb) == "high_cost"


def test_cost_with_interruptable_options():
    """CostArbitratorTest.BasicFunctionalityWithInterruptableOptions."""
    arb, (low, low2, high, mid) = cost_arbitrator(interruptible=True)
    arb.gain_control(W)
    clock = Clock()
    assert clock.tick(arb) == "mid_cost"
    assert clock.tick(arb) == "high_cost"  # the peer: mid_cost (see BasicFunctionality)
    mid.invocation_condition = False
    assert clock.tick(arb) == "high_cost"
    assert clock.tick(arb) == "high_cost"
    mid.invocation_condition = True
    assert clock.tick(arb) == "mid_cost"  # interruptible: the cheaper one takes over
    assert clock.tick(arb) == "high_cost"  # the peer: mid_cost; ours: its commitment failed


@pytest.mark.parametrize(
    "activation, switches", [(0.4 * 0.99, True), (0.32, True), (0.4, False), (0.4 * 1.01, False)]
)
def test_cost_activation_cost_flag_is_the_hysteresis(activation, switches):
    """Our constant-cost form of the peer's activation costs: ``activation_cost`` on top while
    not in control; another option takes over only when its saving exceeds it (a tie keeps
    the first in the list, here the one in control)."""
    a, b = Dummy(True, True, "a"), Dummy(False, False, "b")
    arb = CostArbitrator(
        "c",
        [Option(a, cost=1.0, interruptible=True), Option(b, cost=0.6, activation_cost=activation)],
    )
    clock = Clock()
    assert clock.tick(arb) == "a"
    b.set(True, True)
    assert clock.tick(arb) == ("b" if switches else "a")


# ---------------------------------------------------------------- random_arbitrator.cpp


def random_options():
    return (
        Dummy(False, False, "Unavailable"),
        Dummy(True, True, "HighWeight"),
        Dummy(True, True, "MidWeight"),
        Dummy(True, True, "LowWeight"),
    )


def test_random_basic_functionality():
    """RandomArbitratorTest.BasicFunctionality: 1000 draws near the weights' shares (0.1).

    The peer's options have commitment false and are drawn afresh each call; ours would hand
    over from the option whose commitment failed (not a candidate that tick), which skews the
    shares, so here they are committed and interruptible: drawn afresh each tick."""
    empty = RandomArbitrator("RandomArbitrator")
    assert not empty.invocation(W) and not empty.commitment(W)
    un, hi, mid, lo = random_options()
    arb = RandomArbitrator("RandomArbitrator", seed=1)
    arb.add(un)
    assert not arb.invocation(W) and not arb.commitment(W)
    arb.add(hi, weight=2.5, interruptible=True).add(mid, interruptible=True)
    arb.add(lo, weight=0.5, interruptible=True)
    total = 2.5 + 1.0 + 0.5
    assert arb.invocation(W) and not arb.commitment(W)
    arb.gain_control(W)
    clock = Clock()
    n = 1000
    counts = Counter(clock.tick(arb) for _ in range(n))
    assert counts["Unavailable"] == 0
    assert counts["HighWeight"] / n == pytest.approx(2.5 / total, abs=0.1)
    assert counts["MidWeight"] / n == pytest.approx(1.0 / total, abs=0.1)
    assert counts["LowWeight"] / n == pytest.approx(0.5 / total, abs=0.1)
    # tighter than the peer: 1000 draws of a fair generator are within 0.05 of each share
    assert counts["HighWeight"] / n == pytest.approx(2.5 / total, abs=0.05)
    assert counts["LowWeight"] / n == pytest.approx(0.5 / total, abs=0.05)


def test_random_printout():
    """RandomArbitratorTest.Printout: all applicable weights 0 but MidWeight's 2.5 -> Mid."""
    un, hi, mid, lo = random_options()
    hi2 = Dummy(True, False, "HighWeight2")
    arb = RandomArbitrator("RandomArbitrator")
    arb.add(un).add(hi, weight=0).add(hi2, weight=0).add(mid, weight=2.5).add(lo, weight=0)
    lines = render_tree(arb, params=False)
    assert [line.split("weight=")[1].rstrip("]") for line in lines[1:]] == [
        "1", "0", "0", "2.5", "0"
    ]  # fmt: skip
    arb.gain_control(W)
    assert named(arb.command(W)) == "MidWeight"
    assert arb.last_trace.reason == "drawn (weight 2.5)"
    marked = render_tree(arb, arb.last_trace, W, params=False)
    assert "=> started: drawn (weight 2.5)" in marked[4]


def test_random_to_yaml():
    """RandomArbitratorTest.ToYaml: options, the flagged one, the active index."""
    un, hi, mid, lo = random_options()
    hi2 = Dummy(True, False, "HighWeight2")
    arb = RandomArbitrator("RandomArbitrator")
    arb.add(un).add(hi, weight=0).add(hi2, weight=0).add(mid, interruptible=True)
    arb.add(lo, weight=0)
    assert arb.kind == "random" and len(arb.options) == 5
    assert [o.interruptible for o in arb.options] == [False, False, False, True, False]
    assert arb.invocation(W) and not arb.commitment(W) and arb.active is None
    arb.gain_control(W)
    arb.command(W)
    assert arb.invocation(W) and arb.commitment(W)
    assert arb.current == 3 and arb.last_trace.to_dict()["chosen"] == "MidWeight"


def test_random_is_repeatable_given_the_seed():
    """Ours, not the peer's (it seeds from std::random_device): the same seed, the same
    draws; another seed, other draws."""

    def draws(seed: int) -> list[str]:
        opts = [Dummy(True, True, n) for n in ("HighWeight", "MidWeight", "LowWeight")]
        weights = zip(opts, (2.5, 1, 0.5), strict=True)
        arb = RandomArbitrator(
            "r", [Option(b, weight=w, interruptible=True) for b, w in weights], seed=seed
        )
        clock = Clock()
        return [clock.tick(arb) for _ in range(50)]

    assert draws(7) == draws(7)
    assert draws(7) != draws(8)


# ---------------------------------------------------------------- verification.cpp


def reject(name: str):
    """The peer's ``DummyVerifier``: rejects the command of ``name``."""

    def verifier(cmd, w):
        return f"{name}'s command is wrong" if named(cmd) == name else None

    return verifier


def verification_options():
    return (
        Dummy(False, False, "HighPriority"),
        Dummy(False, False, "HighPriority2"),
        Dummy(True, False, "MidPriority"),
        Dummy(True, True, "LowPriority"),
    )


@pytest.mark.parametrize("verifier", [None, "behaviours.verification:accept_all"])
def test_verification_default_and_placebo_verifier(verifier):
    """CommandVerificationTest.DefaultVerifier and .PlaceboVerifier: Mid chosen, verified ok;
    the options above it were not asked. (Ours: Low, below the chosen one, is not asked.)"""
    arb = PriorityArbitrator(
        "PriorityArbitrator", [Option(b, True) for b in verification_options()], verifier
    )
    assert arb.invocation(W)
    arb.gain_control(W)
    assert named(arb.command(W)) == "MidPriority"
    assert verdicts(arb.last_trace) == {"MidPriority": True}


def test_verification_dummy_verifier_in_priority_arbitrator():
    """CommandVerificationTest.DummyVerifierInPriorityArbitrator: Mid rejected, Low passes and
    takes control; the trace strikes Mid through (its verdict and reason). Then with Low not
    invocable nothing passes: the peer throws NoApplicableOptionPassedVerificationError, ours
    on purpose commands a stop and says why."""
    high, high2, mid, low = verification_options()
    arb = PriorityArbitrator(
        "PriorityArbitrator", [Option(b, True) for b in (high, high2, mid, low)],
        verifier=reject("MidPriority"),
    )  # fmt: skip
    arb.gain_control(W)
    assert named(arb.command(W)) == "LowPriority"
    tr = arb.last_trace
    assert verdicts(tr) == {"MidPriority": False, "LowPriority": True}
    assert {p.name: p.reason for p in tr.passed}["MidPriority"] == (
        "command rejected: MidPriority's command is wrong"
    )
    assert "command of MidPriority rejected: MidPriority's command is wrong" in "\n".join(
        tr.lines()
    )
    d = tr.to_dict()
    assert [(v["name"], v["ok"]) for v in d["verified"]] == [
        ("MidPriority", False), ("LowPriority", True)
    ]  # fmt: skip
    assert mid.gains == mid.losses == 1 and low.in_control
    arb.lose_control(W)
    low.invocation_condition = False
    assert arb.invocation(W)
    arb.gain_control(W)
    cmd = arb.command(world(t=DT))
    assert cmd == DriveCommand.stop() and arb.active is None
    assert arb.last_trace.event == "none"
    assert "MidPriority: command rejected" in arb.last_trace.reason


def test_verification_dummy_verifier_in_priority_arbitrator_with_fallback():
    """CommandVerificationTest.DummyVerifierInPriorityArbitratorWithFallback: the fallback
    copy of Mid is used though rejected; Low, below it, is not asked.

    Ours on purpose: a fallback is tried only when no other option passed, so Low (which
    passes) would win over it; to translate the peer's case Low is not invocable here, and the
    case with Low invocable follows."""
    TAGS["MidPriority2"] = TAGS["MidPriority"]  # the same command as Mid: rejected too

    def build(low_invocable: bool):
        high, high2, mid, low = verification_options()
        mid_fb = Dummy(True, False, "MidPriority2")
        low.invocation_condition = low_invocable
        arb = PriorityArbitrator(
            "PriorityArbitrator",
            [Option(high, True), Option(high2, True), Option(mid, True),
             Option(mid_fb, True, fallback=True), Option(low, True)],
            verifier=reject("MidPriority"),
        )  # fmt: skip
        arb.gain_control(W)
        return arb, mid_fb

    arb, mid_fb = build(low_invocable=False)
    assert arb.command(W).ax == TAGS["MidPriority"] and arb.active is mid_fb
    tr = arb.last_trace
    assert verdicts(tr) == {"MidPriority": False, "MidPriority2": False}
    assert tr.reason == "fallback: no other option passed"
    assert tr.verified[-1].reason.endswith("; used as the fallback")
    # ours: with Low invocable, Low passes and the fallback is not taken
    arb, mid_fb = build(low_invocable=True)
    assert named(arb.command(W)) == "LowPriority"
    assert verdicts(arb.last_trace) == {"MidPriority": False, "LowPriority": True}
    passed = {p.name: p.reason for p in arb.last_trace.passed}
    assert passed["MidPriority2"] == "a fallback: taken only when no other option passes"
    assert mid_fb.gains == 0


def test_verification_dummy_verifier_in_cost_arbitrator():
    """CommandVerificationTest.DummyVerifierInCostArbitrator: Mid (cheaper) rejected, Low
    taken; then nothing passes: the peer throws, ours stops."""
    high, high2, mid, low = verification_options()
    est = cost_map({"HighPriority": 0, "HighPriority2": 0, "MidPriority": 0.5, "LowPriority": 1})
    arb = CostArbitrator(
        "CostArbitrator", [Option(b, cost=est) for b in (high, high2, mid, low)],
        verifier=reject("MidPriority"),
    )  # fmt: skip
    arb.gain_control(W)
    assert named(arb.command(W)) == "LowPriority"
    assert verdicts(arb.last_trace) == {"MidPriority": False, "LowPriority": True}
    passed = {p.name: p.reason for p in arb.last_trace.passed}
    assert passed["MidPriority"] == "command rejected: MidPriority's command is wrong"
    arb.lose_control(W)
    low.invocation_condition = False
    assert arb.invocation(W)
    arb.gain_control(W)
    assert arb.command(world(t=DT)) == DriveCommand.stop() and arb.last_trace.event == "none"


# ---------------------------------------------------------------- handle_exceptions.cpp


def test_handle_exception_in_priority_arbitrator():
    """ExceptionHandlingTest.HandleExceptionInPriorityArbitrator: High raises, Low takes over
    in the same tick; with Low not invocable, the peer throws, ours stops."""
    high = Broken(True, True, "HighPriority")
    low = Dummy(True, True, "LowPriority")
    arb = PriorityArbitrator("PriorityArbitrator", [Option(high, True), Option(low, True)])
    ticker = TreeTicker(arb)
    assert arb.invocation(W)
    assert named(ticker.tick(W)) == "LowPriority"
    passed = {p.name: p.reason for p in arb.last_trace.passed}
    assert passed["HighPriority"] == (
        "raised RuntimeError: BrokenDummyBehavior::getCommand() is broken"
    )
    assert verdicts(arb.last_trace) == {"LowPriority": True}  # High never got to a verdict
    assert ticker.failures.counts == {"HighPriority": 1}
    ticker.stop(W)
    low.invocation_condition = False
    # held out for 1 s after raising (ours): not invocable until then; the peer's case is a
    # fresh try, so at 1 s
    assert not arb.invocation(world(t=1.0 - 1e-9)) and arb.invocation(world(t=1.0))
    cmd = ticker.tick(world(t=1.0))
    assert cmd == DriveCommand.stop() and arb.last_trace.event == "none"
    assert ticker.failures.counts == {"HighPriority": 2}


def test_handle_exception_in_committed_behavior():
    """ExceptionHandlingTest.HandleExceptionInCommitedBehavior: High works once, then raises
    in its command while in control: Low takes over in that tick."""
    high = Broken(True, True, "HighPriority", until_throw=1)
    low = Dummy(True, True, "LowPriority")
    arb = PriorityArbitrator("PriorityArbitrator", [Option(high, True), Option(low, True)])
    ticker = TreeTicker(arb)
    assert named(ticker.tick(world(t=0.0))) == "HighPriority"
    assert verdicts(arb.last_trace) == {"HighPriority": True}
    assert named(ticker.tick(world(t=1.0))) == "LowPriority"
    assert verdicts(arb.last_trace) == {"LowPriority": True}
    assert high.gains == high.losses == 1 and low.in_control


def test_handle_exceptions_in_cost_arbitrator():
    """ExceptionHandlingTest.HandleExceptionsInCostArbitrator: the cheaper option raises
    while being priced; the dearer one is taken."""
    low_cost = Broken(True, True, "LowCost")
    high_cost = Dummy(True, True, "HighCost")
    est = cost_map({"LowCost": 0, "HighCost": 1})
    arb = CostArbitrator(
        "CostArbitrator", [Option(low_cost, cost=est), Option(high_cost, cost=est)]
    )
    ticker = TreeTicker(arb)
    assert named(ticker.tick(W)) == "HighCost"
    assert verdicts(arb.last_trace) == {"HighCost": True}
    assert {p.name: p.reason for p in arb.last_trace.passed}["LowCost"].startswith(
        "raised RuntimeError"
    )
    assert low_cost.gains == low_cost.losses == 1


# ---------------------------------------------------------------- nested_arbitrators.cpp


def nested():
    high = Dummy(False, False, "HighPriority")
    low = Dummy(True, True, "LowPriority")
    low_cost = Dummy(False, False, "low_cost")
    high_cost = Dummy(True, True, "high_cost")
    est = cost_map(COSTS)
    cost = CostArbitrator(
        "CostArbitrator", [Option(low_cost, cost=est), Option(high_cost, cost=est)]
    )
    prio = PriorityArbitrator("PriorityArbitrator", [Option(high, True), Option(low, True)])
    root = PriorityArbitrator("root priority arbitrator", [Option(cost, True), Option(prio, True)])
    return root, cost, prio


def test_nested_printout():
    """NestedArbitratorsTest.Printout: the nested tree; after a tick the active path marked
    down to high_cost."""
    root, cost, prio = nested()
    lines = render_tree(root, params=False)
    assert [line.strip("|-` ").split("  ")[0] for line in lines] == [
        "root priority arbitrator", "CostArbitrator", "low_cost", "high_cost",
        "PriorityArbitrator", "HighPriority", "LowPriority",
    ]  # fmt: skip
    assert root.invocation(W) and not root.commitment(W)
    ticker = TreeTicker(root)
    assert named(ticker.tick(W)) == "high_cost"
    assert ticker.trace.path == ["root priority arbitrator", "CostArbitrator", "high_cost"]
    marked = render_tree(root, ticker.trace, W, params=False)
    assert "* started: first invocable" in marked[1]
    assert "=> started: cheapest applicable (cost 1)" in marked[3]
    assert "- below CostArbitrator" in marked[4]


def test_nested_to_yaml():
    """NestedArbitratorsTest.ToYaml: the structure, and the active option at each level."""
    root, cost, prio = nested()
    assert [o.behaviour for o in root.options] == [cost, prio]
    assert [o.behaviour.name for o in cost.options] == ["low_cost", "high_cost"]
    assert [o.behaviour.name for o in prio.options] == ["HighPriority", "LowPriority"]
    assert root.active is None and cost.active is None and prio.active is None
    ticker = TreeTicker(root)
    ticker.tick(W)
    assert root.invocation(W) and root.commitment(W)
    assert root.current == 0 and cost.current == 1 and prio.active is None
    d = ticker.trace.to_dict()
    assert d["chosen"] == "CostArbitrator" and d["sub"]["chosen"] == "high_cost"
    assert d["sub"]["sub"] is None


def test_nested_arbitrator_without_a_passing_option_is_passed_over():
    """The peer's getAndVerifyCommand catches a nested arbitrator's VerificationError and
    tries the next option; ours: the nested arbitrator's stop is not a command, the parent
    goes on to the next option in the same tick."""
    a = Dummy(True, True, "a")
    inner = PriorityArbitrator("inner", [a], verifier=reject("a"))
    b = Dummy(True, True, "b")
    root = PriorityArbitrator("root", [inner, b])
    ticker = TreeTicker(root)
    assert named(ticker.tick(W)) == "b"
    why = {p.name: p.reason for p in ticker.trace.passed}["inner"]
    assert why.startswith("none of its options passed") and "a: command rejected" in why
    assert math.isfinite(ticker.tick(world(t=DT)).ax) and not inner.active
