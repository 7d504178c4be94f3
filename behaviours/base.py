"""The behaviour contract (after the Tribots BDI arbitrator, paper §4.3).

A behaviour is a small skill with logical constraints attached:

* :meth:`Behaviour.invocation` -- may it *start* now? (the strict test)
* :meth:`Behaviour.commitment` -- may it *go on* now it runs? (the looser test: hysteresis)
* :meth:`Behaviour.command` -- the drive command of this cycle, asked only of the behaviour in
  control, once per control cycle
* :meth:`Behaviour.gain_control` / :meth:`Behaviour.lose_control` -- called exactly once when an
  arbitrator hands control to the behaviour or takes it away

A behaviour decides on the world it is given: predicting to the moment its command takes
effect is the world model's job (``worldmodel``; offline, the world source's). The tree is
ticked by :class:`behaviours.ticker.TreeTicker`.

Arbitrators (:mod:`behaviours.arbitrator`) are behaviours too, so hierarchies nest. A behaviour
never raises on bad input: a ``WorldState`` with NaN, without a ball or marked stale is simply
not one it is invocable in (:func:`usable`), and its command is then a stop.

When invocation or commitment answers False, a behaviour may leave a short reason in
:attr:`Behaviour.why`; arbitrators copy it into the decision trace.
"""

import inspect
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from tribots.core.constants import A_MAX, CYCLE_DT
from tribots.core.types import BallState, DriveCommand, WorldState

__all__ = [
    "Behaviour",
    "Passed",
    "Trace",
    "Verdict",
    "ball_usable",
    "PACKAGE_PREFIX",
    "describe_path",
    "drive_acceleration",
    "command_problem",
    "finite_command",
    "package_data",
    "resolve_path",
    "usable",
]

PACKAGE_PREFIX = "package:"
"""A path ``package:NAME`` names the file NAME shipped with tribots (``tribots/data``)."""


def package_data() -> Path:
    """The folder of the data files shipped with the package (trees, policies)."""
    return Path(str(resources.files("tribots").joinpath("data")))


def resolve_path(spec: "str | Path", base: "Path | None" = None) -> Path:
    """The file ``spec`` names: ``package:NAME`` -> the shipped data file NAME; a relative
    path -> relative to ``base`` (the folder of the file that names it) if given; else as is."""
    s = str(spec)
    if s.startswith(PACKAGE_PREFIX):
        name = s[len(PACKAGE_PREFIX) :]
        if not name or Path(name).is_absolute() or ".." in Path(name).parts:
            raise ValueError(
                f"{s!r}: a package path names a file in tribots/data, like "
                f"'package:default-tree.toml'"
            )
        return package_data() / name
    p = Path(s).expanduser()
    if base is not None and not p.is_absolute():
        return base / p
    return p


def describe_path(path: "str | Path") -> str:
    """``package:NAME`` for a shipped data file, else the path as given."""
    p = Path(path)
    try:
        return PACKAGE_PREFIX + p.resolve().relative_to(package_data().resolve()).as_posix()
    except (ValueError, OSError):
        return str(p)


class Behaviour:
    """The parent class of every behaviour; override what the behaviour needs.

    The defaults: always invocable, committed while invocable, commanding a stop, hooks that do
    nothing. Subclasses call ``super().__init__(name)``.

    Args:
        name: the name the tree knows this behaviour by (default: the class's ``kind`` or name)
    """

    kind: str = ""
    """Registry name of the behaviour type (``catch``, ``priority``, a plug-in's name ...)."""

    _parent: "Behaviour | None" = None
    """The arbitrator this behaviour is an option of (set by its ``add``; None: a root)."""

    def __init__(self, name: str | None = None) -> None:
        self.name: str = name or self.kind or type(self).__name__
        self.why: str = ""
        """Why the last invocation/commitment answer was False (empty: no reason given)."""

    # -- the contract ------------------------------------------------------------------------

    def invocation(self, world: WorldState) -> bool:
        """May the behaviour take control in ``world``? The strict test."""
        return True

    def commitment(self, world: WorldState) -> bool:
        """May the behaviour keep control in ``world``? Looser than invocation, by default the
        same test."""
        return self.invocation(world)

    def command(self, world: WorldState) -> DriveCommand:
        """The drive command of this control cycle; asked only of the behaviour in control."""
        return DriveCommand.stop()

    def gain_control(self, world: WorldState) -> None:
        """Called once when an arbitrator hands control to this behaviour."""

    def lose_control(self, world: WorldState) -> None:
        """Called once when an arbitrator takes control away (or the tree is shut down)."""

    # -- introspection (printing the tree, listing parameters) -------------------------------

    def children(self) -> tuple["Behaviour", ...]:
        """The options below this behaviour (an arbitrator's); a leaf has none."""
        return ()

    def parameters(self) -> Mapping[str, object]:
        """The parameters this instance was configured with, for printing.

        By default: each keyword of the class's ``__init__`` (but ``name``) that the instance
        keeps as an attribute of the same name, as the built-in behaviours do.
        """
        out: dict[str, object] = {}
        for p in inspect.signature(type(self).__init__).parameters.values():
            if p.name in ("self", "name") or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            if hasattr(self, p.name):
                out[p.name] = getattr(self, p.name)
        return out

    def walk(self) -> Iterator["Behaviour"]:
        """This behaviour and everything below it, depth first in priority order."""
        yield self
        for c in self.children():
            yield from c.walk()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


@dataclass(frozen=True, slots=True)
class Passed:
    """An option an arbitrator did not choose this tick, and why."""

    name: str
    reason: str


@dataclass(slots=True)
class Verdict:
    """What the verifier said of one option's command in one tick (the order tried)."""

    name: str
    ok: bool
    reason: str
    """``passed``, or why it was rejected (``...; used as the fallback`` if used anyway)."""


@dataclass(slots=True)
class Trace:
    """What one arbitrator decided in one tick; ``sub`` is the chosen option's own trace when
    that option is an arbitrator, so a root's trace is the whole decision.

    ``event`` is ``kept`` (the current option goes on), ``switched`` (another option took
    over), ``started`` (an option took control where none had it) or ``none`` (no option was
    invocable: the arbitrator commands a stop).
    """

    node: str
    t: float
    chosen: str | None
    event: str
    reason: str
    previous: str | None = None
    passed: list[Passed] = field(default_factory=list)
    sub: "Trace | None" = None
    verified: list[Verdict] = field(default_factory=list)
    """The verifier's verdict on each command asked this tick, in the order asked."""

    @property
    def path(self) -> list[str]:
        """The active path from this arbitrator down to the behaviour in control."""
        out = [self.node]
        tr: Trace | None = self
        while tr is not None:
            if tr.chosen is not None:
                out.append(tr.chosen)
            tr = tr.sub
        return out

    @property
    def leaf(self) -> str | None:
        """The behaviour in control at the end of the path (None if a stop was forced)."""
        tr = self
        while tr.sub is not None:
            tr = tr.sub
        return tr.chosen

    def levels(self) -> Iterator["Trace"]:
        tr: Trace | None = self
        while tr is not None:
            yield tr
            tr = tr.sub

    def lines(self) -> list[str]:
        """The decision as readable lines, one block per level of the hierarchy."""
        out = [f"t={self.t:.3f} s  {' > '.join(self.path)}"]
        for tr in self.levels():
            head = f"  {tr.node}: {tr.event} {tr.chosen or '(stop)'}"
            if tr.previous and tr.previous != tr.chosen:
                head += f" (was {tr.previous})"
            out.append(f"{head}: {tr.reason}")
            for p in tr.passed:
                out.append(f"    passed over {p.name}: {p.reason}")
            for v in tr.verified:
                if not v.ok:
                    out.append(f"    command of {v.name} rejected: {v.reason}")
        return out

    def to_dict(self) -> dict:
        return {
            "node": self.node,
            "t": self.t,
            "chosen": self.chosen,
            "event": self.event,
            "reason": self.reason,
            "previous": self.previous,
            "passed": [{"name": p.name, "reason": p.reason} for p in self.passed],
            "sub": self.sub.to_dict() if self.sub is not None else None,
            "verified": [{"name": v.name, "ok": v.ok, "reason": v.reason} for v in self.verified],
        }


def _finite(*xs: float) -> bool:
    """All finite (a sum is NaN or infinite if any term is; absurdly large values count as
    non-finite too, which is what they are for a robot)."""
    return math.isfinite(sum(xs))


def ball_usable(ball: BallState | None) -> bool:
    """A ball estimate with finite numbers."""
    return ball is not None and _finite(ball.x, ball.y, ball.vx, ball.vy)


def usable(world: WorldState, need_ball: bool = True) -> str | None:
    """None if ``world`` is fit to act on, else why not (stale, non-finite, no ball)."""
    if world.stale:
        return "world state is stale"
    r = world.robot
    if not _finite(world.t, r.x, r.y, r.heading, r.vx, r.vy, r.omega):
        return "robot state is not finite"
    if need_ball:
        if world.ball is None:
            return "no ball"
        if not ball_usable(world.ball):
            return "ball state is not finite"
    return None


def command_problem(cmd: object) -> str | None:
    """None for a ``DriveCommand`` whose numbers are finite (a brake always), else what is
    wrong with it. Fields that are no numbers at all (a plug-in's ``DriveCommand("1", 0)``)
    are an answer too, not an exception: this is what stands between a behaviour and the
    drive."""
    if not isinstance(cmd, DriveCommand):
        return f"{cmd!r} is not a finite DriveCommand"
    if cmd.brake:
        return None
    try:
        if not (math.isfinite(cmd.ax) and math.isfinite(cmd.ay)):
            return f"{cmd!r} is not a finite DriveCommand"
        f = cmd.face
        if f is not None and not (math.isfinite(f[0]) and math.isfinite(f[1])):
            return f"{cmd!r} is not a finite DriveCommand (face)"
    except (TypeError, ValueError, IndexError):  # not numbers at all
        return f"{cmd!r} is not a finite DriveCommand"
    return None


def finite_command(cmd: object) -> bool:
    """A DriveCommand whose numbers are finite (what an arbitrator lets through)."""
    return command_problem(cmd) is None


def drive_acceleration(cmd: DriveCommand, vx: float, vy: float) -> tuple[float, float]:
    """The world-frame acceleration a drive applies for ``cmd`` at robot velocity (vx, vy).

    A brake is the acceleration that stops the robot within one control cycle, limited to
    ``A_MAX``; any command is limited to ``A_MAX``; a non-finite one becomes a brake.
    """
    if cmd.brake or not (math.isfinite(cmd.ax) and math.isfinite(cmd.ay)):
        ax, ay = -vx / CYCLE_DT, -vy / CYCLE_DT
        if not (math.isfinite(ax) and math.isfinite(ay)):
            return 0.0, 0.0
    else:
        ax, ay = cmd.ax, cmd.ay
    a = math.hypot(ax, ay)
    if a > A_MAX:
        ax *= A_MAX / a
        ay *= A_MAX / a
    return ax, ay
