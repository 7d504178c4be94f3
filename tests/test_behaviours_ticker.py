"""The one tree ticker: control handed over once, the leaf in control, the forced stop, usage
and switches counted, and the same ticker under the runtime controller and the offline runner."""

from behaviours.arbitrator import PriorityArbitrator
from behaviours.testing import Scripted, world
from behaviours.ticker import FORCED_STOP, LeafUsage, TreeTicker

W = world()


def test_root_gains_control_on_the_first_tick_and_loses_it_on_stop():
    a = Scripted("a", 1, inv=True)
    root = PriorityArbitrator("root", [a])
    t = TreeTicker(root)
    assert not t.in_control and t.leaf == FORCED_STOP and t.trace is None
    for _ in range(3):
        assert t.tick(W).ax == 1
    assert a.events == ["gain"] and t.in_control
    t.stop()
    t.stop()  # a second stop does nothing
    assert a.events == ["gain", "lose"] and not t.in_control
    t.tick(W)
    assert a.events == ["gain", "lose", "gain"]  # ticking again hands control back


def test_leaf_trace_and_forced_stop():
    a, b = Scripted("a", 1, inv=True), Scripted("b", 2, inv=False)
    inner = PriorityArbitrator("inner", [b, a])
    t = TreeTicker(PriorityArbitrator("root", [inner]))
    t.tick(W)
    assert t.leaf == "a" and t.trace.path == ["root", "inner", "a"]
    a.set(False)
    cmd = t.tick(W)
    assert cmd.brake and t.leaf == FORCED_STOP and t.trace.leaf is None


def test_usage_and_switches():
    a, b = Scripted("a", 1, inv=True), Scripted("b", 2, inv=True)
    t = TreeTicker(PriorityArbitrator("root", [a, b]))
    t.tick(W)
    a.set(False)
    t.tick(W)
    t.tick(W)
    a.set(True)
    t.tick(W)
    assert dict(t.usage.ticks) == {"a": 2, "b": 2}
    assert t.usage.switches == 2 and t.usage.total == 4 and t.usage.last == "a"


def test_a_leaf_root_is_its_own_leaf():
    s = Scripted("solo", 3, inv=True)
    t = TreeTicker(s)
    assert t.tick(W).ax == 3 and t.leaf == "solo" and s.gains == 1


def test_leaf_usage_counts_switches_only_between_leaves():
    u = LeafUsage()
    for leaf in ["x", "x", "y", "y", "x"]:
        u.count(leaf)
    assert u.switches == 2 and u.total == 5 and dict(u.ticks) == {"x": 3, "y": 2}


def test_runtime_controller_ticks_through_the_ticker():
    from tribots.runtime.controller import Controller, ControllerConfig

    c = Controller(ControllerConfig(policy="catch"))
    assert c.leaf == FORCED_STOP
    w = world()
    c.decide(w)
    assert c.ticker.in_control and c.leaf == "catch" and c.ticker.usage.total == 1
    old = c.ticker
    c.reset()
    assert not old.in_control and c.ticker is not old and c.ticker.root is c.tree


class Listening(Scripted):
    """A behaviour that still defines the removed ``sent`` hook."""

    def sent(self, command, world):
        raise AssertionError("behaviours are given the world, not told what was sent")


def test_behaviours_are_given_the_world_and_told_nothing_else():
    leaves = [Listening("a", 1, inv=True), Listening("b", 2, inv=True)]
    t = TreeTicker(PriorityArbitrator("root", leaves))
    for k in range(5):
        leaves[0].set(k % 2 == 0)
        t.tick(W)
    assert t.usage.switches == 4
