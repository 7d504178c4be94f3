"""The priority arbitrator: priority, commitment, non-interruptible options, nesting, the stop
fallback, hooks once per switch, and the decision trace."""

import math
import random

import pytest

from behaviours.arbitrator import Option, PriorityArbitrator
from behaviours.base import Behaviour, drive_acceleration
from behaviours.testing import Scripted, world
from tribots.core.constants import A_MAX
from tribots.core.types import DriveCommand

W = world()


def tick(root: PriorityArbitrator, w=W) -> DriveCommand:
    return root.command(w)


def test_first_invocable_option_takes_control():
    a, b, c = Scripted("a", 1), Scripted("b", 2, inv=True), Scripted("c", 3, inv=True)
    root = PriorityArbitrator("root", [a, b, c])
    cmd = tick(root)
    assert cmd.ax == 2 and root.active is b
    assert (a.gains, b.gains, c.gains) == (0, 1, 0)
    assert (a.commands, b.commands, c.commands) == (0, 1, 0)
    tr = root.last_trace
    assert tr.event == "started" and tr.chosen == "b" and tr.path == ["root", "b"]
    reasons = {p.name: p.reason for p in tr.passed}
    assert reasons == {"a": "a says no", "c": "below b"}


def test_commitment_keeps_control_without_invocation():
    """Hysteresis: a looser commitment keeps an option that could not start now."""
    a, b = Scripted("a", 1, inv=False), Scripted("b", 2, inv=True)
    root = PriorityArbitrator("root", [a, b])
    tick(root)
    b.set(inv=False, com=True)
    for _ in range(3):
        assert tick(root).ax == 2
    assert root.last_trace.event == "kept"
    assert b.gains == 1 and b.losses == 0
    b.set(inv=False, com=False)
    cmd = tick(root)
    assert cmd == DriveCommand.stop() and root.active is None
    assert b.losses == 1


def test_lower_priority_does_not_interrupt():
    a, b = Scripted("a", 1, inv=True), Scripted("b", 2, inv=True)
    root = PriorityArbitrator("root", [a, b])
    tick(root)
    a.set(inv=False, com=True)
    tick(root)
    assert root.active is a and b.gains == 0


def test_higher_priority_interrupts():
    a, b = Scripted("a", 1), Scripted("b", 2, inv=True)
    root = PriorityArbitrator("root", [a, b])
    tick(root)
    a.set(inv=True)
    cmd = tick(root)
    assert cmd.ax == 1 and root.active is a
    assert b.events == ["gain", "lose"] and a.events == ["gain"]
    tr = root.last_trace
    assert tr.event == "switched" and tr.previous == "b"
    assert {p.name: p.reason for p in tr.passed} == {"b": "interrupted by a"}


def test_non_interruptible_option_keeps_control_while_committed():
    a, b, c = Scripted("a", 1), Scripted("b", 2, inv=True), Scripted("c", 3)
    root = PriorityArbitrator("root", [a, Option(b, non_interruptible=True), c])
    tick(root)
    a.set(inv=True)
    for _ in range(3):
        assert tick(root).ax == 2
    tr = root.last_trace
    assert tr.event == "kept" and "non-interruptible" in tr.reason
    assert {p.name: p.reason for p in tr.passed}["a"] == "b is non-interruptible"
    assert a.gains == 0
    b.set(inv=False, com=False)  # the commitment ends: now the higher option takes over
    assert tick(root).ax == 1
    assert b.losses == 1 and a.gains == 1


def test_failed_commitment_falls_to_lower_option():
    a, b, c = Scripted("a", 1), Scripted("b", 2, inv=True), Scripted("c", 3, inv=True)
    root = PriorityArbitrator("root", [a, b, c])
    tick(root)
    b.set(inv=True, com=False)  # invocable but not committed: it gave up, c takes over
    assert tick(root).ax == 3
    reasons = {p.name: p.reason for p in root.last_trace.passed}
    assert reasons["b"] == "commitment failed: b gives up"
    assert reasons["a"] == "a says no"


def test_stop_when_nothing_is_invocable():
    a, b = Scripted("a", 1), Scripted("b", 2)
    root = PriorityArbitrator("root", [a, b])
    cmd = tick(root)
    assert cmd.brake and root.active is None
    tr = root.last_trace
    assert tr.event == "none" and tr.chosen is None and tr.leaf is None
    assert tr.path == ["root"]
    assert [p.name for p in tr.passed] == ["a", "b"]
    assert a.commands == b.commands == 0


def test_nested_arbitrators():
    x, y = Scripted("x", 1, inv=True), Scripted("y", 2, inv=True)
    z = Scripted("z", 3, inv=True)
    inner = PriorityArbitrator("inner", [x, y])
    root = PriorityArbitrator("root", [inner, z])
    assert tick(root).ax == 1
    tr = root.last_trace
    assert tr.path == ["root", "inner", "x"] and tr.leaf == "x"
    assert tr.sub is not None and tr.sub.node == "inner"
    # x gives up: inner goes on with y; the root keeps inner (its commitment holds)
    x.set(inv=False)
    assert tick(root).ax == 2
    assert root.last_trace.event == "kept" and root.last_trace.path == ["root", "inner", "y"]
    # nothing inside is committed or invocable: the root moves to z, inner hands y back
    y.set(inv=False)
    assert tick(root).ax == 3
    assert y.events == ["gain", "lose"] and z.gains == 1
    assert inner.active is None
    # inner becomes invocable again: it interrupts z (higher priority)
    x.set(inv=True)
    assert tick(root).ax == 1
    assert z.losses == 1 and x.gains == 2 and x.losses == 1


def test_outer_switch_takes_control_from_inner_option():
    x = Scripted("x", 1, inv=True)
    inner = PriorityArbitrator("inner", [x])
    top = Scripted("top", 9)
    root = PriorityArbitrator("root", [top, inner])
    tick(root)
    assert x.in_control
    top.set(inv=True)
    assert tick(root).ax == 9
    assert x.losses == 1 and not x.in_control and inner.active is None


def test_hooks_once_per_switch_random_schedules():
    """Random invocation/commitment schedules over a two-level tree: every option has a gain
    and a lose per switch shown in the traces, never two gains in a row, and only the option
    in control is asked for a command."""
    rng = random.Random(7)
    leaves = [Scripted(n, i) for i, n in enumerate("abcde")]
    inner = PriorityArbitrator("inner", [leaves[1], Option(leaves[2], non_interruptible=True)])
    root = PriorityArbitrator("root", [leaves[0], inner, leaves[3], leaves[4]])
    prev_leaf = None
    switches = {n: 0 for n in "abcde"}
    for _ in range(400):
        for s in leaves:
            s.set(rng.random() < 0.3, rng.random() < 0.7)
        before = {s.name: s.commands for s in leaves}
        cmd = tick(root)
        leaf = root.last_trace.leaf
        for s in leaves:
            assert s.gains - s.losses in (0, 1)
            assert s.in_control == (s.name == leaf), (s.name, leaf)
            assert s.commands - before[s.name] == (1 if s.name == leaf else 0)
        if leaf is None:
            assert cmd.brake
        else:
            assert cmd.ax == "abcde".index(leaf)
        if leaf != prev_leaf:
            if prev_leaf is not None:
                switches[prev_leaf] += 1
            if leaf is not None:
                switches[leaf] += 1
        prev_leaf = leaf
    for s in leaves:
        assert s.gains + s.losses == switches[s.name]
    assert sum(switches.values()) > 50  # the schedule did switch


def test_non_finite_command_becomes_stop():
    class Broken(Behaviour):
        def command(self, world):
            return DriveCommand(math.nan, 0.0)

    root = PriorityArbitrator("root", [Broken("broken")])
    cmd = tick(root)
    assert cmd.brake
    assert "not a finite" in root.last_trace.reason


def test_options_are_checked():
    a = Scripted("a")
    root = PriorityArbitrator("root", [a])
    with pytest.raises(ValueError, match="already"):
        root.add(a)
    with pytest.raises(ValueError, match="already has an option named"):
        root.add(Scripted("a"))
    with pytest.raises(ValueError, match="already in the tree"):
        PriorityArbitrator("other", [root]).add(root)
    with pytest.raises(TypeError):
        root.add("stop")  # type: ignore[arg-type]


def test_trace_lines_name_everything():
    a, b = Scripted("a", 1), Scripted("b", 2, inv=True)
    root = PriorityArbitrator("root", [a, b])
    tick(root)
    text = "\n".join(root.last_trace.lines())
    assert "root > b" in text and "passed over a: a says no" in text
    d = root.last_trace.to_dict()
    assert d["chosen"] == "b" and d["passed"] == [{"name": "a", "reason": "a says no"}]


def test_drive_acceleration():
    assert drive_acceleration(DriveCommand(1.0, 2.0), 0.0, 0.0) == (1.0, 2.0)
    ax, ay = drive_acceleration(DriveCommand(30.0, 40.0), 0.0, 0.0)
    assert math.isclose(math.hypot(ax, ay), A_MAX) and math.isclose(ax / ay, 0.75)
    ax, ay = drive_acceleration(DriveCommand.stop(), 0.08, 0.0)
    assert ax < 0 and ay == 0 and abs(ax) <= A_MAX
    assert drive_acceleration(DriveCommand(math.nan, 0.0), 0.0, 0.0) == (0.0, 0.0)
