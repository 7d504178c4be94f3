"""Failure isolation: a behaviour that raises in any hook is a failed check for that tick; the
tree falls through to the next option in the same tick, the trace says why, the first
traceback of each behaviour is logged once, the raises are counted, and an option that
raised is held out for its ``hold_out`` seconds of world time."""

import logging
import math

import pytest

from behaviours.arbitration import DEFAULT_HOLD_OUT, Option
from behaviours.arbitrator import PriorityArbitrator
from behaviours.config import ConfigError, loads_config
from behaviours.failures import MAX_REASON, FailureLog, raised_reason
from behaviours.registry import BehaviourType, behaviour_types
from behaviours.testing import HOOKS, Raising, Scripted, world
from behaviours.ticker import FORCED_STOP, TreeTicker
from tribots.core.types import DriveCommand

DT = 0.04


def reasons(trace) -> dict[str, str]:
    return {p.name: p.reason for p in trace.passed}


def run_ticks(ticker, n, t0=0.0, before=None):
    out = []
    for k in range(n):
        if before is not None:
            before(k)
        out.append(ticker.tick(world(t=t0 + k * DT)))
    return out


@pytest.mark.parametrize("hook", HOOKS)
def test_a_plugin_raising_in_any_hook_leaves_the_robot_driving_under_a_lower_option(hook, caplog):
    bad = Raising("bad", hook, tag=1.0, inv=True)
    low = Scripted("low", 2.0, inv=True)
    ticker = TreeTicker(PriorityArbitrator("root", [bad, low]))
    # commitment, lose_control: the hook is only called once bad is in control
    in_control_first = hook in ("commitment", "lose_control")

    def before(k):
        if hook == "lose_control" and k == 1:
            bad.set(False)  # bad gives up: the tree takes control away, and lose_control raises

    with caplog.at_level(logging.ERROR, logger="behaviours"):
        cmds = run_ticks(ticker, 10, before=before)
    k_fail = 1 if in_control_first else 0
    if in_control_first:
        assert cmds[0].ax == 1.0
    # the failing tick itself is driven by the lower option, and every tick after it
    assert all(c.ax == 2.0 and not c.brake for c in cmds[k_fail:])
    assert ticker.leaf == "low" and low.in_control and not bad.in_control
    assert bad.calls == 1  # held out (1 s) after the raise: not asked again within 0.4 s
    assert ticker.failures.counts == {"bad": 1}
    assert ticker.failures.hooks == {("bad", hook): 1}
    # lose_control was called exactly once for every gain (itself guarded)
    assert bad.gains == bad.losses == (0 if hook == "invocation" else 1)
    errors = [r for r in caplog.records if r.levelno == logging.ERROR]
    assert len(errors) == 1 and errors[0].exc_info is not None
    assert "'bad'" in errors[0].getMessage() and hook in errors[0].getMessage()


@pytest.mark.parametrize("hook", ("invocation", "commitment", "command", "gain_control"))
def test_the_trace_records_the_raise_on_the_tick_it_happened(hook):
    bad = Raising("bad", hook, tag=1.0, inv=True)
    root = PriorityArbitrator("root", [bad, Scripted("low", 2.0, inv=True)])
    ticker = TreeTicker(root)
    if hook == "commitment":
        ticker.tick(world(t=0.0))
    ticker.tick(world(t=DT))
    why = reasons(ticker.trace)["bad"]
    assert why == f"raised ValueError: bad broke in {hook}"
    assert ticker.trace.chosen == "low"
    assert "passed over bad: raised ValueError: bad broke in" in "\n".join(ticker.trace.lines())


def test_the_first_traceback_of_each_behaviour_is_logged_once(caplog):
    a = Raising("a", "command", inv=True)
    b = Raising("b", "invocation")
    for o in (a, b):
        o.armed = True
    root = PriorityArbitrator(
        "root", [Option(a, hold_out=0.0), Option(b, hold_out=0.0), Scripted("low", 2.0, inv=True)]
    )
    ticker = TreeTicker(root)
    with caplog.at_level(logging.ERROR, logger="behaviours"):
        run_ticks(ticker, 5)
    assert ticker.failures.counts == {"a": 5, "b": 5}  # hold_out 0: asked (and raising) again
    logged = [r.getMessage() for r in caplog.records if r.levelno == logging.ERROR]
    assert len(logged) == 2 and "'a'" in logged[0] and "'b'" in logged[1]


def test_an_option_that_raised_is_held_out_until_its_time_on_the_world_clock():
    bad = Raising("bad", "invocation", tag=1.0)
    root = PriorityArbitrator("root", [Option(bad, hold_out=0.5), Scripted("low", 2.0, inv=True)])
    ticker = TreeTicker(root)
    t0 = 10.0
    ticker.tick(world(t=t0))
    assert bad.calls == 1
    for t in (t0, t0 + 0.25, t0 + 0.5 - 1e-9):  # just inside the hold-out
        assert ticker.tick(world(t=t)).ax == 2.0
        assert bad.calls == 1
        assert reasons(ticker.trace)["bad"].startswith("held out until t=10.500 s: raised")
    bad.armed = False
    bad.set(True)
    assert ticker.tick(world(t=t0 + 0.5)).ax == 1.0  # at it: asked again, and it works now
    assert bad.calls == 2 and ticker.leaf == "bad"


def test_hold_out_just_outside_and_a_clock_that_went_back():
    bad = Raising("bad", "invocation", tag=1.0)
    root = PriorityArbitrator("root", [Option(bad, hold_out=0.5), Scripted("low", 2.0, inv=True)])
    ticker = TreeTicker(root)
    ticker.tick(world(t=1.0))
    ticker.tick(world(t=0.2))  # earlier than the raise: still held out
    assert bad.calls == 1
    ticker.tick(world(t=1.5 + 1e-9))
    assert bad.calls == 2  # just outside: asked (and it raises again: held out anew)
    ticker.tick(world(t=1.9))
    assert bad.calls == 2 and reasons(ticker.trace)["bad"].startswith("held out until t=2.000 s")


def test_the_default_hold_out_is_one_second():
    assert DEFAULT_HOLD_OUT == 1.0
    bad = Raising("bad", "invocation")
    ticker = TreeTicker(PriorityArbitrator("root", [bad, Scripted("low", 2.0, inv=True)]))
    ticker.tick(world(t=0.0))
    ticker.tick(world(t=0.99))
    assert bad.calls == 1  # 20% shorter would have asked it by now
    ticker.tick(world(t=1.0))
    assert bad.calls == 2


def test_hold_out_zero_asks_again_on_the_next_tick():
    bad = Raising("bad", "invocation")
    ticker = TreeTicker(PriorityArbitrator("root", [Option(bad, hold_out=0.0), Scripted("low")]))
    run_ticks(ticker, 3)
    assert bad.calls == 3


@pytest.mark.parametrize("bad", [-0.01, math.nan, math.inf, "1"])
def test_hold_out_is_checked(bad):
    with pytest.raises(ValueError, match="hold_out"):
        PriorityArbitrator("root").add(Scripted("a"), hold_out=bad)


TYPES = {
    **behaviour_types(plugins=False),
    "raising": BehaviourType("raising", "behaviours.testing:Raising", "built-in"),
}


def test_hold_out_is_a_flag_in_a_tree_file():
    text = (
        "[tree]\noptions = ['bad', 'stop']\n"
        "[behaviours.bad]\ntype = 'raising'\nhook = 'invocation'\nhold_out = 0.25\n"
    )
    root = loads_config(text, types_=TYPES).build()
    assert root.options[0].hold_out == 0.25 and root.options[1].hold_out == DEFAULT_HOLD_OUT
    ticker = TreeTicker(root)
    ticker.tick(world(t=0.0))
    ticker.tick(world(t=0.24))
    ticker.tick(world(t=0.25))
    assert root.options[0].behaviour.calls == 2
    for v in ("-1.0", "true", "'x'"):
        with pytest.raises(ConfigError, match="'hold_out' must be a number >= 0"):
            loads_config(text.replace("0.25", v), types_=TYPES)
    with pytest.raises(ConfigError, match="unknown parameter 'hold_out'"):
        loads_config("[tree]\noptions = ['stop']\nhold_out = 1.0\n", types_=TYPES)


def test_a_raising_root_commands_a_stop_and_the_ticker_goes_on():
    for hook in ("command", "gain_control"):
        root = Raising("solo", hook, tag=1.0)
        ticker = TreeTicker(root)
        cmd = ticker.tick(world())
        if hook == "command":
            assert cmd.brake and ticker.leaf == FORCED_STOP and ticker.trace is None
        else:
            assert cmd.ax == 1.0  # raised in gain_control: counted, the command is still used
        assert ticker.failures.counts == {"solo": 1}
    root = Raising("solo", "lose_control")
    ticker = TreeTicker(root)
    ticker.tick(world())
    ticker.stop()
    assert ticker.failures.counts == {"solo": 1} and not ticker.in_control


def test_nested_raise_counts_under_the_leaf_and_the_outer_tree_goes_on():
    bad = Raising("bad", "invocation")
    inner = PriorityArbitrator("inner", [bad, Scripted("x", 1.0, inv=True)])
    ticker = TreeTicker(PriorityArbitrator("root", [inner, Scripted("z", 3.0, inv=True)]))
    assert ticker.tick(world()).ax == 1.0
    assert ticker.trace.path == ["root", "inner", "x"]
    assert ticker.failures.counts == {"bad": 1}  # one log for the whole tree


def test_a_shared_log_counts_over_several_trees():
    log = FailureLog()
    for _ in range(3):
        TreeTicker(PriorityArbitrator("root", [Raising("bad"), Scripted("low")]), log).tick(world())
    assert log.counts == {"bad": 3} and log.total == 3


def test_raised_reason_cuts_long_messages():
    assert raised_reason(ValueError("x")) == "raised ValueError: x"
    assert raised_reason(KeyError()) == "raised KeyError"
    msg = "m" * MAX_REASON
    assert raised_reason(RuntimeError(msg)) == f"raised RuntimeError: {msg}"
    cut = raised_reason(RuntimeError(msg + "m"))
    assert cut.endswith("...") and len(cut) == len("raised RuntimeError: ") + MAX_REASON


def test_base_exceptions_are_not_swallowed():
    """Ctrl-C and exit are not a behaviour's bug: they go through."""
    bad = Raising("bad", "command", exc=KeyboardInterrupt)
    ticker = TreeTicker(PriorityArbitrator("root", [bad, Scripted("low")]))
    with pytest.raises(KeyboardInterrupt):
        ticker.tick(world())


def test_raising_double_is_checked():
    with pytest.raises(ValueError, match="hook must be one of"):
        Raising("x", "sent")


def test_a_committed_option_commanding_nan_hands_over_in_the_same_tick():
    class Nan(Scripted):
        def command(self, world):
            super().command(world)
            return DriveCommand(math.nan, 0.0) if self.broken else DriveCommand(1.0, 0.0)

    nan = Nan("nan", inv=True)
    nan.broken = False
    low = Scripted("low", 2.0, inv=True)
    ticker = TreeTicker(PriorityArbitrator("root", [Option(nan, non_interruptible=True), low]))
    assert ticker.tick(world(t=0.0)).ax == 1.0
    nan.broken = True
    cmds = run_ticks(ticker, 5, t0=DT)
    assert all(c.ax == 2.0 for c in cmds)  # before: a stop every tick, nan kept control
    # nan is still invocable above low: asked each tick (control given and taken back at
    # once, a gain and a lose each), rejected each tick; low keeps control throughout
    assert nan.gains == nan.losses == 5 and not nan.in_control  # 1 + 4 retries
    assert low.gains == 1 and low.in_control
    tr = ticker.trace
    assert tr.chosen == "low" and tr.event == "kept"
    assert reasons(tr)["nan"].startswith("command rejected: DriveCommand(ax=nan")
    assert [(v.name, v.ok) for v in tr.verified] == [("nan", False), ("low", True)]
    assert "command of nan rejected: DriveCommand(ax=nan" in "\n".join(tr.lines())


def test_in_the_simulator_a_raising_plugin_changes_nothing_but_the_count():
    """The scenario runner: a plug-in that raises in its command every time it is asked, above
    catch, and the episode goes as catch alone plays it."""
    from behaviours.catch import CatchIntercept
    from behaviours.handcoded import Stop
    from behaviours.trees import catch_alone
    from sim import Episode, get_preset, make_cases
    from tribots.evaluation.scenario import run_episode

    preset = get_preset("lattice")
    start = make_cases(preset, 1, 3)[0]
    alone = run_episode(catch_alone(preset), Episode(preset, start))
    bad = Raising("bad", "command", inv=True)
    catch = CatchIntercept("catch", v_max=preset.v_max, horizon=preset.max_time)
    root = PriorityArbitrator("root", [Option(bad, hold_out=0.2), catch, Stop()])
    res = run_episode(root, Episode(preset, start))
    assert (res.outcome, res.time, res.usage) == (alone.outcome, alone.time, alone.usage)
    assert alone.outcome in ("intercept", "contact")  # the robot got to the ball
    # asked once per 0.2 s of the episode (hold-out), raising each time
    assert bad.calls == math.ceil(res.ticks * DT / 0.2 - 1e-9) and bad.gains == bad.losses


def test_printing_a_tree_survives_a_behaviour_that_raises():
    """``tribots tree --world`` probes the options the arbitrator did not ask: a raising one
    reads as not invocable, with the reason."""
    from behaviours.display import render_tree

    bad = Raising("bad", "invocation")
    root = PriorityArbitrator("root", [Scripted("a", 1.0, inv=True), bad])
    root.command(world())
    lines = render_tree(root, root.last_trace, world())
    assert lines[2].endswith(
        "- below a (invocable now: no, raised ValueError: bad broke in invocation)"
    )
