"""Command verification: the default verifier's limits at their boundaries, a tree's own
verifier (Python and TOML, inherited by nested arbitrators), a rejected command handing over
in the same tick, fallback options, and what the traces say."""

import math

import pytest

from behaviours.arbitration import Option
from behaviours.arbitrator import PriorityArbitrator
from behaviours.base import Trace
from behaviours.config import ConfigError, loads_config
from behaviours.registry import BehaviourType, behaviour_types
from behaviours.testing import FAULTS, BadCommand, Scripted, world
from behaviours.ticker import FORCED_STOP, TreeTicker
from behaviours.verification import ACC_LIMIT, accept_all, within_a_max, within_limits
from drivers.protocol import ACC_MAX_WIRE
from tribots.core.constants import A_MAX
from tribots.core.types import DriveCommand

W = world()
JUST = 1e-9


def test_the_default_limit_is_what_the_link_carries():
    """A command beyond it is refused by the robot side (the driver would brake instead), so
    the verifier hands over before that happens."""
    assert ACC_LIMIT == ACC_MAX_WIRE


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("axis", ["ax", "ay"])
def test_within_limits_at_the_boundary_both_signs(axis, sign):
    def cmd(a: float) -> DriveCommand:
        return DriveCommand(a, 0.0) if axis == "ax" else DriveCommand(0.0, a)

    assert within_limits(cmd(sign * ACC_LIMIT), W) is None  # at the limit
    assert within_limits(cmd(sign * ACC_LIMIT * (1 - JUST)), W) is None  # just inside
    why = within_limits(cmd(sign * ACC_LIMIT * (1 + JUST)), W)  # just outside
    assert why is not None and why.startswith(f"{axis} = {sign * ACC_LIMIT * (1 + JUST):.6g}")
    assert "beyond the robot's 20 m/s^2" in why
    assert within_limits(cmd(sign * ACC_LIMIT * 1.2), W) is not None


@pytest.mark.parametrize(
    "bad",
    [
        DriveCommand(math.nan, 0.0),
        DriveCommand(0.0, math.inf),
        DriveCommand(-math.inf, 0.0),
        DriveCommand(1.0, 0.0, face=(math.nan, 0.0)),
        DriveCommand(1.0, 0.0, face=(0.0, math.inf)),
        None,
        (1.0, 0.0),
        DriveCommand("1", 0.0),  # type: ignore[arg-type]
    ],
)
def test_within_limits_rejects_what_is_not_a_finite_drive_command(bad):
    why = within_limits(bad, W)
    assert why is not None and "is not a finite DriveCommand" in why


def test_within_limits_passes_a_brake_and_ordinary_commands():
    assert within_limits(DriveCommand.stop(), W) is None
    assert within_limits(DriveCommand(math.nan, math.nan, brake=True), W) is None  # ignored
    assert within_limits(DriveCommand(3.0, -4.0, face=(2.0, 0.0)), W) is None


@pytest.mark.parametrize("angle", [0.0, math.pi / 3, -2.0])
def test_within_a_max_at_the_boundary(angle):
    c, s = math.cos(angle), math.sin(angle)
    assert within_a_max(DriveCommand(A_MAX * c, A_MAX * s), W) is None
    over = A_MAX * (1 + 1e-5)
    why = within_a_max(DriveCommand(over * c, over * s), W)
    assert why is not None and "above the limit 4 m/s^2" in why
    assert within_a_max(DriveCommand(-A_MAX * 0.99, 0.0), W) is None


def test_accept_all_accepts_all():
    assert accept_all(DriveCommand(math.nan, 0.0), W) is None


class Commanding(Scripted):
    """Commands ``cmd`` (any value: a plug-in's bug)."""

    def __init__(self, name: str, cmd: object) -> None:
        super().__init__(name, inv=True)
        self.cmd = cmd

    def command(self, world):
        super().command(world)
        return self.cmd


@pytest.mark.parametrize(
    "bad", [DriveCommand(math.nan, 0.0), DriveCommand(ACC_LIMIT * 1.01, 0.0), None, 3.0]
)
def test_a_rejected_command_hands_over_in_the_same_tick(bad):
    top = Commanding("top", bad)
    low = Scripted("low", 2.0, inv=True)
    ticker = TreeTicker(PriorityArbitrator("root", [top, low]))
    for k in range(3):
        cmd = ticker.tick(world(t=k * 0.04))
        assert cmd.ax == 2.0 and not cmd.brake  # the robot drives under low every tick
    assert ticker.leaf == "low" and not top.in_control and top.gains == top.losses == 3
    assert ticker.failures.total == 0  # a rejection is not an exception
    tr = ticker.trace
    assert [(v.name, v.ok) for v in tr.verified] == [("top", False), ("low", True)]


def test_a_tree_verifier_is_inherited_and_an_own_one_wins():
    strict = "behaviours.verification:within_a_max"
    fast = Scripted("fast", A_MAX * 1.5, inv=True)
    slow = Scripted("slow", 1.0, inv=True)
    inner = PriorityArbitrator("inner", [fast, slow])
    root = PriorityArbitrator("root", [inner], verifier=strict)
    assert inner.verifier is within_a_max  # the parent's
    assert root.command(W).ax == 1.0 and inner.active is slow
    # each arbitrator checks its options' commands with its verifier: own passes fast2's,
    # the root above it then rejects own's (the same command), and stops
    fast2 = Scripted("fast2", A_MAX * 1.5, inv=True)
    own = PriorityArbitrator("own", [fast2], verifier="behaviours.verification:within_limits")
    root2 = PriorityArbitrator("root2", [own], verifier=strict)
    assert root2.command(W) == DriveCommand.stop()
    assert [(v.name, v.ok) for v in own.last_trace.verified] == [("fast2", True)]
    assert [(v.name, v.ok) for v in root2.last_trace.verified] == [("own", False)]
    own2 = PriorityArbitrator("own2", [Scripted("f3", A_MAX * 1.5, inv=True)], verifier=strict)
    root3 = PriorityArbitrator("root3", [own2])  # the default above a strict one
    assert root3.command(W) == DriveCommand.stop() and own2.active is None
    assert PriorityArbitrator("bare").verifier is within_limits  # the default


def test_a_verifier_that_raises_rejects_and_is_counted():
    def broken(cmd, world):
        raise ZeroDivisionError("oops")

    a, b = Scripted("a", 1.0, inv=True), Scripted("b", 2.0, inv=True)
    ticker = TreeTicker(PriorityArbitrator("root", [a, b], verifier=broken))
    cmd = ticker.tick(W)
    assert cmd == DriveCommand.stop() and ticker.leaf == FORCED_STOP
    assert ticker.failures.counts == {"root (verifier)": 2}
    assert ticker.trace.verified[0].reason == "the verifier raised ZeroDivisionError: oops"


def test_a_fallback_is_taken_only_when_nothing_else_passes():
    fb = Scripted("fb", 5.0, inv=True)
    a = Scripted("a", 1.0, inv=True)
    root = PriorityArbitrator("root", [Option(fb, fallback=True), a])
    assert root.command(W).ax == 1.0 and root.active is a  # though listed first
    assert fb.gains == 0 and fb.commands == 0
    assert {p.name: p.reason for p in root.last_trace.passed}["fb"] == (
        "a fallback: taken only when no other option passes"
    )
    a.set(False)
    assert root.command(world(t=0.04)).ax == 5.0 and root.active is fb
    assert root.last_trace.reason == "fallback: no other option passed"
    assert a.losses == 1


def test_a_fallback_whose_command_is_rejected_is_used_if_finite_but_never_nan():
    wild = Commanding("wild", DriveCommand(ACC_LIMIT * 2, 0.0))
    root = PriorityArbitrator("root", [Option(wild, fallback=True)])
    assert root.command(W).ax == ACC_LIMIT * 2  # the peer's rule: a fallback need not pass
    assert root.last_trace.verified[0].reason.endswith("; used as the fallback")
    nan = Commanding("nan", DriveCommand(math.nan, 0.0))
    root = PriorityArbitrator("root", [Option(nan, fallback=True)])
    assert root.command(W) == DriveCommand.stop() and root.active is None  # ours: never NaN
    assert not root.last_trace.verified[0].ok


@pytest.mark.parametrize("fault", ["not_numbers", "face_short", "nan"])
def test_a_fallback_or_a_root_commanding_no_numbers_is_a_stop_not_an_exception(fault):
    """A plug-in's ``DriveCommand("1", 0)`` is a wrong command like NaN: the fallback is not
    used, and a tree whose root gives it out sends a stop (the check once raised TypeError
    there, past the arbitrator's guard)."""
    root = PriorityArbitrator("root", [Option(BadCommand("bad", fault), fallback=True)])
    assert root.command(W) == DriveCommand.stop() and root.active is None
    assert not root.last_trace.verified[0].ok
    ticker = TreeTicker(PriorityArbitrator("root", [BadCommand("bad", fault)], accept_all))
    assert ticker.tick(W) == DriveCommand.stop()
    assert ticker.leaf == "bad"  # the option chose it; the ticker's last guard stopped it


def test_trace_to_dict_keeps_its_keys_and_adds_the_verdicts():
    a = Commanding("a", DriveCommand(math.nan, 0.0))
    root = PriorityArbitrator("root", [a, Scripted("b", 1.0, inv=True)])
    root.command(W)
    d = root.last_trace.to_dict()
    assert set(d) == {
        "node", "t", "chosen", "event", "reason", "previous", "passed", "sub", "verified"
    }  # fmt: skip
    assert d["verified"][0] == {
        "name": "a", "ok": False, "reason": "DriveCommand(ax=nan, ay=0.0, brake=False, "
        "face=None) is not a finite DriveCommand",
    }  # fmt: skip
    assert d["verified"][1] == {"name": "b", "ok": True, "reason": "passed"}
    assert isinstance(root.last_trace, Trace)


TYPES = {
    **behaviour_types(plugins=False),
    "scripted": BehaviourType("scripted", "behaviours.testing:Scripted", "built-in"),
}

TREE = """
[tree]
options = ["inner", "stop"]
verifier = "behaviours.verification:within_a_max"
[behaviours.inner]
type = "priority"
options = ["fast", "slow"]
[behaviours.fast]
type = "scripted"
tag = 6.0
inv = true
[behaviours.slow]
type = "scripted"
tag = 1.0
inv = true
[behaviours.stop]
fallback = true
"""


def test_verifier_and_fallback_in_a_tree_file():
    root = loads_config(TREE, types_=TYPES).build()
    ticker = TreeTicker(root)
    assert ticker.tick(W).ax == 1.0 and ticker.trace.path == ["root", "inner", "slow"]
    inner_tr = ticker.trace.sub
    assert (inner_tr.verified[0].name, inner_tr.verified[0].ok) == ("fast", False)
    assert root.options[1].fallback and not root.options[0].fallback
    assert root.parameters() == {"verifier": "behaviours.verification:within_a_max"}


@pytest.mark.parametrize(
    "edit, message",
    [
        (('verifier = "behaviours.verification:within_a_max"', 'verifier = "nope"'),
         r"\[tree\]: .*verifier 'nope' is not of the form module:callable"),
        (('verifier = "behaviours.verification:within_a_max"', 'verifier = "no.such:thing"'),
         "no module named 'no'"),
        (("fallback = true", "fallback = 1"), "'fallback' must be true or false"),
    ],
)  # fmt: skip
def test_tree_file_errors_name_the_table(edit, message):
    with pytest.raises(ConfigError, match=message):
        loads_config(TREE.replace(*edit), types_=TYPES).build()


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_every_fault_of_the_bad_command_double_is_rejected(fault):
    bad = BadCommand("bad", fault, inv=True)
    ticker = TreeTicker(
        PriorityArbitrator("root", [Option(bad, True), Scripted("low", 2.0, inv=True)])
    )
    assert [ticker.tick(world(t=k * 0.04)).ax for k in range(3)] == [2.0] * 3
    assert bad.commands == 3 and not bad.in_control


def test_the_bad_command_double_is_checked():
    with pytest.raises(ValueError, match="fault must be one of"):
        BadCommand("x", "subtle")
