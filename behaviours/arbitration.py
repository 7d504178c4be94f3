"""The :class:`Arbitrator` base: one decision procedure, a policy per kind.

Every arbitrator decides each tick in the same steps (after the peer's
``Arbitrator::getCommand``, KIT-MRT/arbitration_graphs), so that a new kind only says how it
orders its options (:meth:`Arbitrator.order`) and whether it keeps its option in control
while that is committed (:meth:`Arbitrator.keeps`):

1. **the active option**: if an option is in control and its commitment holds, and the
   arbitrator keeps it (priority: flagged ``non_interruptible``; cost and random: unless
   flagged ``interruptible``), its command is used if it passes verification. An option whose
   commitment fails loses control at once and is not a candidate again this tick (the
   Tribots rule: it hands over to the next option in the same tick);
2. **the applicable options**: those invocable, and the option in control while committed;
3. **the order**: the kind's policy (priority order, cost, weighted draw); the first option
   in that order whose command passes verification takes control;
4. **the fallbacks**: options flagged ``fallback`` are tried only when no other option passed
   (in the same order); their command is used even if the verifier rejects it, so long as it
   is a finite ``DriveCommand``;
5. nothing passed: the arbitrator commands a stop and no option is in control.

An option is asked for a command only once it holds control (``gain_control`` first); one
whose command is rejected loses control again (``lose_control``, once), and the old option
loses control only once a new one has passed, so a switch is one lose and one gain. Any
exception from an option's hooks is a failed check (:mod:`behaviours.failures`): the option
loses control, the next is tried, and it is held out for its ``hold_out`` seconds of the
world's clock. The decision, the options passed over and why, and each verification are in
:attr:`Arbitrator.last_trace`.
"""

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from behaviours.base import Behaviour, Passed, Trace, Verdict, finite_command
from behaviours.failures import FailureLog, Raised
from behaviours.verification import Verifier, load_verifier, within_limits
from tribots.core.types import DriveCommand, WorldState

__all__ = ["DEFAULT_HOLD_OUT", "Arbitrator", "Option", "Tick"]

DEFAULT_HOLD_OUT = 1.0
"""Seconds (world time) an option that raised is not asked again."""


@dataclass(frozen=True, slots=True)
class Option:
    """A behaviour in an arbitrator's list, with its flags there."""

    behaviour: Behaviour
    non_interruptible: bool = False
    """Once in control, keep it while its commitment holds, whatever becomes invocable above."""
    fallback: bool = False
    """Tried only when no other option passed; its command is used even if rejected."""
    hold_out: float = DEFAULT_HOLD_OUT
    """Seconds (world time) the option is not asked again after it raised."""
    cost: Any = None
    """The cost arbitrator's estimator for this option (a number, a callable, a method)."""
    weight: float = 1.0
    """The random arbitrator's weight for this option."""
    interruptible: bool = False
    """Cost and random arbitrators: reconsider this option every tick even while it is
    committed (the peer's ``INTERRUPTABLE``); by default a committed option keeps control."""
    activation_cost: float = 0.0
    """The cost arbitrator's extra cost of this option while it is not in control (switching
    to it must pay off by that much: hysteresis)."""


def _why(b: Behaviour, default: str) -> str:
    return b.why or default


class Tick:
    """What one decision gathers on its way: reasons, verifications, the fallbacks put off;
    a kind's :meth:`Arbitrator.order` reads and notes in it (``notes``: what it based the
    order on, shown in the trace)."""

    __slots__ = (
        "prev", "committed", "step1", "passed", "verified", "fallbacks", "tried", "notes",
        "held", "verifier",
    )  # fmt: skip

    def __init__(self, prev: int | None) -> None:
        self.prev = prev
        self.committed = False
        """The option in control at the start is committed (and still a candidate)."""
        self.step1 = False
        """The option in control kept control in step 1, the others not looked at."""
        self.passed: dict[int, str] = {}
        self.verified: list[Verdict] = []
        self.fallbacks: list[int] = []
        self.tried: list[str] = []
        """``name: why`` of every option that was tried and failed (for a stop's reason)."""
        self.notes: dict[int, str] = {}
        """Per option, what the policy said of it (its cost, its weight)."""
        self.verifier: Verifier | None = None
        """The arbitrator's verifier, looked up once per tick."""
        self.held: dict[int, DriveCommand] = {}
        """Options a policy gave control to and got a passing command from while ordering
        (the cost arbitrator's estimate needs the command): used, not asked again, if chosen;
        losing control at the end of the tick if not."""


class Arbitrator(Behaviour):
    """The parent class of arbitrators (module docstring); a kind overrides :meth:`order`
    and, if it needs to, :meth:`keeps` and the reasons it gives.

    Args:
        name: the arbitrator's name in the tree
        options: behaviours (or :class:`Option` with flags)
        verifier: ``module:callable`` (or a callable) checking each command; None: the
            parent's, and at the root :func:`behaviours.verification.within_limits`
    """

    OPTION_FLAGS: dict[str, type] = {"non_interruptible": bool, "fallback": bool, "hold_out": float}
    """Keys of an option's table in a tree file that are its flags here (type to check)."""

    def __init__(
        self,
        name: str | None = None,
        options: Sequence[Behaviour | Option] = (),
        verifier: str | None = None,
    ) -> None:
        super().__init__(name)
        self.options: list[Option] = []
        self._option_names: set[str] = set()
        self.current: int | None = None
        """Index of the option in control, or None."""
        self.last_trace: Trace | None = None
        self.failures = FailureLog()
        """Where exceptions of the options are counted (a tree shares one: the ticker's)."""
        self.verifier_spec = verifier
        self._verifier: Verifier | None = load_verifier(verifier)
        self._held: dict[int, tuple[float, str]] = {}
        """Option index -> (world time it may be asked again, why it is held out)."""
        for o in options:
            if isinstance(o, Option):
                self.add(
                    o.behaviour, o.non_interruptible, fallback=o.fallback, hold_out=o.hold_out,
                    **self._extra_flags(o),
                )  # fmt: skip
            else:
                self.add(o)

    def _extra_flags(self, o: Option) -> dict[str, Any]:
        """The flags of ``o`` this kind takes besides the common ones (cost, weight ...)."""
        common = ("non_interruptible", "fallback", "hold_out")
        return {k: getattr(o, k) for k in self.OPTION_FLAGS if k not in common}

    # -- building ----------------------------------------------------------------------------

    def add(
        self,
        behaviour: Behaviour,
        non_interruptible: bool = False,
        *,
        fallback: bool = False,
        hold_out: float = DEFAULT_HOLD_OUT,
        **flags: Any,
    ) -> "Arbitrator":
        """Append an option (last in priority order); returns the arbitrator."""
        if not isinstance(behaviour, Behaviour):
            raise TypeError(f"options must be behaviours, got {type(behaviour).__name__}")
        # a behaviour has one place: it has no parent yet and is not above this arbitrator
        # (checked up the parent chain, so that building a tree stays linear in its size)
        ancestor: Behaviour | None = self
        while ancestor is not None and ancestor is not behaviour:
            ancestor = ancestor._parent
        if ancestor is behaviour or behaviour._parent is not None:
            raise ValueError(f"{behaviour.name!r} is already in the tree of {self.name!r}")
        if behaviour.name in self._option_names:
            raise ValueError(f"{self.name!r} already has an option named {behaviour.name!r}")
        if not (isinstance(hold_out, int | float) and math.isfinite(hold_out) and hold_out >= 0):
            raise ValueError(f"hold_out of {behaviour.name!r} must be >= 0 s, got {hold_out!r}")
        unknown = sorted(set(flags) - set(self.OPTION_FLAGS))
        if unknown:
            raise TypeError(
                f"{self.kind or type(self).__name__} options take no flag {unknown[0]!r}"
            )
        opt = Option(behaviour, bool(non_interruptible), bool(fallback), float(hold_out), **flags)
        if opt.non_interruptible and opt.interruptible:
            raise ValueError(
                f"{behaviour.name!r} cannot be both interruptible and non_interruptible"
            )
        self.options.append(self._check_option(opt))
        self._option_names.add(behaviour.name)
        behaviour._parent = self
        return self

    def _check_option(self, o: Option) -> Option:
        """A kind's check of an option's own flags (cost, weight); returns the option."""
        return o

    def children(self) -> tuple[Behaviour, ...]:
        return tuple(o.behaviour for o in self.options)

    @property
    def active(self) -> Behaviour | None:
        """The option in control, or None."""
        return None if self.current is None else self.options[self.current].behaviour

    @property
    def verifier(self) -> Verifier:
        """This arbitrator's verifier, else its parent's, else the default."""
        a: Behaviour | None = self
        while a is not None:
            v = getattr(a, "_verifier", None)
            if v is not None:
                return v
            a = a._parent
        return within_limits

    def parameters(self) -> dict[str, object]:
        return {} if self.verifier_spec is None else {"verifier": self.verifier_spec}

    # -- guarded calls -----------------------------------------------------------------------

    def _call(self, i: int, hook: str, world: WorldState, fn: Any, *args: Any) -> Any:
        """``fn(*args)`` for option ``i``'s ``hook``; if it raised, a :class:`Raised` (falsy),
        counted, and the option held out (the :class:`FailureLog` rule, inlined: this is the
        path of every hook of every option, every tick)."""
        try:
            return fn(*args)
        except Exception as e:  # the point: any exception of a behaviour is contained
            o = self.options[i]
            r = self.failures.record(o.behaviour.name, hook, e)
            self._held[i] = (world.t + o.hold_out, r.reason)
            return r

    def _held_out(self, i: int, world: WorldState) -> str | None:
        if not self._held:
            return None
        h = self._held.get(i)
        if h is None:
            return None
        until, why = h
        if world.t < until:
            return f"held out until t={until:.3f} s: {why}"
        del self._held[i]
        return None

    def _gain(self, i: int, world: WorldState) -> Raised | None:
        r = self._call(i, "gain_control", world, self.options[i].behaviour.gain_control, world)
        if isinstance(r, Raised):
            self._lose(i, world)
            return r
        return None

    def _lose(self, i: int, world: WorldState) -> None:
        self._call(i, "lose_control", world, self.options[i].behaviour.lose_control, world)

    def _invocable(self, i: int, world: WorldState) -> bool:
        """Guarded invocation (held-out options are not invocable)."""
        if self._held_out(i, world) is not None:
            return False
        return bool(self._call(i, "invocation", world, self.options[i].behaviour.invocation, world))

    # -- the contract ------------------------------------------------------------------------

    def invocation(self, world: WorldState) -> bool:
        for i in range(len(self.options)):
            if self._invocable(i, world):
                return True
        self.why = "no option invocable"
        return False

    def commitment(self, world: WorldState) -> bool:
        c = self.current
        if c is None:  # nothing under way to go on with (the peer's rule)
            self.why = "no option in control"
            return False
        b = self.options[c].behaviour
        if self._call(c, "commitment", world, b.commitment, world):
            return True
        for i in range(len(self.options)):
            if i != c and self._invocable(i, world):
                return True
        self.why = "no option committed or invocable"
        return False

    def gain_control(self, world: WorldState) -> None:
        self.current = None

    def lose_control(self, world: WorldState) -> None:
        if self.current is not None:
            i = self.current
            self.current = None
            self._lose(i, world)

    # -- what a kind says --------------------------------------------------------------------

    def keeps(self, option: Option) -> bool:
        """Step 1: keep ``option``, in control and committed, without looking at the others?"""
        return option.non_interruptible

    def order(self, applicable: Iterator[int], world: WorldState, tick: Tick) -> Iterable[int]:
        """Step 3: the applicable options (indices, in list order) in the order to try them.
        The default asks them all, then keeps the list order; a kind sorts them, and may note
        per option in ``tick.notes`` what it based the order on."""
        return list(applicable)

    def kept_reason(self, i: int, cur: int) -> str:
        """Why option ``i`` was passed over while option ``cur`` kept control in step 1."""
        return f"{self.options[cur].behaviour.name} is in control and committed"

    def choice_reason(self, chosen: int, tick: Tick) -> str:
        """Why ``chosen`` took (or kept) control in steps 2-3."""
        return "first applicable in order"

    def unchosen_reason(self, i: int, chosen: int, tick: Tick) -> str:
        """Why option ``i``, applicable or not asked, was passed over for ``chosen``."""
        return f"after {self.options[chosen].behaviour.name} in order"

    # -- the decision ------------------------------------------------------------------------

    def command(self, world: WorldState) -> DriveCommand:
        tick = Tick(self.current)
        picked = self._from_active(world, tick)
        if picked is None:
            applicable = self._applicable(world, tick)
            picked = self._first_passing(self.order(applicable, world, tick), world, tick)
        if picked is None:
            picked = self._fallback(world, tick)
        for i in tick.held:  # given control to be asked, not chosen: let go again
            if i != self.current and (picked is None or i != picked[0]):
                self._lose(i, world)
        return self._finish(world, tick, picked)

    def _from_active(self, world: WorldState, tick: Tick) -> tuple[int, DriveCommand, str] | None:
        """Step 1."""
        c = self.current
        if c is None:
            return None
        opt = self.options[c]
        r = self._call(c, "commitment", world, opt.behaviour.commitment, world)
        if not r:
            tick.passed[c] = (
                r.reason
                if isinstance(r, Raised)
                else f"commitment failed: {_why(opt.behaviour, 'commitment failed')}"
            )
            self._release(world)
            return None
        tick.committed = True
        if opt.fallback or not self.keeps(opt):
            return None
        cmd = self._try(c, world, tick)
        if cmd is None:
            return None
        tick.step1 = True
        return (
            c,
            cmd,
            "commitment holds" + (" (non-interruptible)" if opt.non_interruptible else ""),
        )

    def _release(self, world: WorldState) -> None:
        """The option in control loses control now (step 1 or a rejected command)."""
        c = self.current
        if c is not None:
            self.current = None
            self._lose(c, world)

    def _let_go(self, i: int, world: WorldState) -> None:
        """Option ``i``, given control to be asked and found wanting, loses it again."""
        if i == self.current:
            self._release(world)
        else:
            self._lose(i, world)

    def _applicable(self, world: WorldState, tick: Tick) -> Iterator[int]:
        """Step 2, lazily: each applicable option's index, in list order."""
        for i, o in enumerate(self.options):
            if i in tick.passed:  # the option in control whose commitment failed
                continue
            held = self._held_out(i, world)
            if held is not None:
                tick.passed[i] = held
                continue
            if i == self.current and tick.committed:
                yield i
                continue
            r = self._call(i, "invocation", world, o.behaviour.invocation, world)
            if r:
                yield i
            else:
                tick.passed[i] = (
                    r.reason if isinstance(r, Raised) else _why(o.behaviour, "not invocable")
                )

    def _first_passing(
        self, order: Iterable[int], world: WorldState, tick: Tick
    ) -> tuple[int, DriveCommand, str] | None:
        """Step 3: the first option in ``order`` whose command passes (fallbacks put off)."""
        for i in order:
            if self.options[i].fallback:
                tick.fallbacks.append(i)
                continue
            cmd = self._try(i, world, tick)
            if cmd is not None:
                return i, cmd, self.choice_reason(i, tick)
        return None

    def _fallback(self, world: WorldState, tick: Tick) -> tuple[int, DriveCommand, str] | None:
        """Step 4."""
        for i in tick.fallbacks:
            cmd = self._try(i, world, tick, fallback=True)
            if cmd is not None:
                return i, cmd, "fallback: no other option passed"
        return None

    def _try(
        self, i: int, world: WorldState, tick: Tick, fallback: bool = False
    ) -> DriveCommand | None:
        """Option ``i``'s command if it passes (the option then holds control), else None
        (the option does not hold control, and the reason is in ``tick``)."""
        if i in tick.held:  # asked while ordering: already in control, its command passed
            return tick.held[i]
        b = self.options[i].behaviour
        was_current = i == self.current
        if not was_current:
            r = self._gain(i, world)
            if r is not None:
                self._failed(i, tick, r.reason)
                return None
        cmd = self._call(i, "command", world, b.command, world)
        why: str | None
        if isinstance(cmd, Raised):
            why = cmd.reason
        elif isinstance(b, Arbitrator) and b.last_trace is not None and b.last_trace.chosen is None:
            why = f"none of its options passed ({b.last_trace.reason})"
        else:
            why = self._verify(b.name, cmd, world, tick, fallback)
        if why is None:
            return cmd
        self._failed(i, tick, why)
        self._let_go(i, world)
        return None

    def _ask(self, i: int, world: WorldState, tick: Tick) -> DriveCommand | None:
        """For a policy that orders by the commands (cost): option ``i``'s command if it
        passes, the option then held in control for the rest of the tick (:attr:`Tick.held`);
        else None, the option not in control and the reason in ``tick``."""
        cmd = self._try(i, world, tick)
        if cmd is not None:
            tick.held[i] = cmd
        return cmd

    def _verify(
        self, name: str, cmd: object, world: WorldState, tick: Tick, fallback: bool
    ) -> str | None:
        """None if ``cmd`` may be used (and the verdict noted), else why not."""
        if tick.verifier is None:
            tick.verifier = self.verifier
        try:
            v = tick.verifier(cmd, world)
        except Exception as e:  # a verifier's bug rejects the command, counted and logged
            r = self.failures.record(f"{self.name} (verifier)", "verifier", e)
            v = f"the verifier {r.reason}"
        if v is None:
            tick.verified.append(Verdict(name, True, "passed"))
            return None
        reason = str(v)
        if fallback and finite_command(cmd):
            tick.verified.append(Verdict(name, False, f"{reason}; used as the fallback"))
            return None
        tick.verified.append(Verdict(name, False, reason))
        return f"command rejected: {reason}"

    def _failed(self, i: int, tick: Tick, why: str) -> None:
        tick.passed[i] = why
        tick.tried.append(f"{self.options[i].behaviour.name}: {why}")

    def _finish(
        self, world: WorldState, tick: Tick, picked: tuple[int, DriveCommand, str] | None
    ) -> DriveCommand:
        opts = self.options
        prev = tick.prev
        pname = opts[prev].behaviour.name if prev is not None else None
        if picked is None:
            self._release(world)
            passed = [
                Passed(o.behaviour.name, tick.passed.get(i, "not asked"))
                for i, o in enumerate(opts)
            ]
            reason = "no option invocable: stop"
            if tick.tried:
                reason = f"no option passed: stop ({'; '.join(tick.tried)})"
            self.last_trace = Trace(
                self.name, world.t, None, "none", reason, pname, passed, None, tick.verified
            )
            return DriveCommand.stop()
        chosen, cmd, reason = picked
        if self.current is not None and self.current != chosen:  # the old one lets go last
            self._release(world)
        self.current = chosen
        if chosen == prev:
            event = "kept"
        else:
            event = "started" if prev is None else "switched"
        passed = []
        for i, o in enumerate(opts):
            if i == chosen:
                continue
            why = tick.passed.get(i)
            if why is None:
                if i in tick.fallbacks:
                    why = "a fallback: taken only when no other option passes"
                elif tick.step1:
                    why = self.kept_reason(i, chosen)
                else:
                    why = self.unchosen_reason(i, chosen, tick)
            passed.append(Passed(o.behaviour.name, why))
        b = opts[chosen].behaviour
        self.last_trace = Trace(
            self.name, world.t, b.name, event, reason, pname, passed,
            getattr(b, "last_trace", None), tick.verified,
        )  # fmt: skip
        return cmd
