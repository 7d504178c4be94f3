"""Behaviour types by name: the built-in ones and plug-ins from other packages.

A plug-in is any installed distribution that declares an entry point in the group
``tribots.behaviours``; the entry point's name is the type name a tree file uses, its value
``module:attr`` a :class:`~behaviours.base.Behaviour` subclass (or a callable returning one)
whose keyword arguments are the type's parameters::

    [project.entry-points."tribots.behaviours"]
    dribble = "my_team.behaviours:Dribble"

A type that takes ``options`` is an arbitrator: a tree file gives it options like ``priority``.
Built-in names win: a plug-in may not replace one (it is listed, with the clash as its error).
Nothing is imported until a type is used or described.
"""

import importlib
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import entry_points

from behaviours.base import Behaviour

__all__ = [
    "BUILTINS",
    "ENTRY_POINT_GROUP",
    "BehaviourType",
    "Param",
    "UnknownBehaviour",
    "behaviour_types",
    "get_type",
]

ENTRY_POINT_GROUP = "tribots.behaviours"

BUILTINS: dict[str, str] = {
    "priority": "behaviours.arbitrator:PriorityArbitrator",
    "learned_intercept": "behaviours.learned:LearnedIntercept",
    "external_intercept": "behaviours.external:ExternalIntercept",
    "catch": "behaviours.catch:CatchIntercept",
    "chase_ball": "behaviours.handcoded:ChaseBall",
    "approach_still_ball": "behaviours.handcoded:ApproachStillBall",
    "face_ball": "behaviours.handcoded:FaceBall",
    "stop": "behaviours.handcoded:Stop",
    "cost": "behaviours.cost_arbitrator:CostArbitrator",
    "random": "behaviours.random_arbitrator:RandomArbitrator",
}
"""Type name -> ``module:attr`` of the built-in behaviours."""


class UnknownBehaviour(KeyError):
    """No behaviour type of that name; the message lists the known ones."""

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class Param:
    """A parameter of a behaviour type: name, annotation as text, default (``REQUIRED``)."""

    name: str
    annotation: object
    default: object

    REQUIRED = inspect.Parameter.empty

    @property
    def required(self) -> bool:
        return self.default is inspect.Parameter.empty

    @property
    def type_text(self) -> str:
        a = self.annotation
        if a is inspect.Parameter.empty:
            return "any"
        return a.__name__ if isinstance(a, type) else str(a).replace("pathlib.", "")


@dataclass
class BehaviourType:
    """One behaviour type: where it comes from, and (once loaded) its factory."""

    name: str
    target: str
    """``module:attr`` of the factory."""
    origin: str
    """``built-in`` or ``plug-in``."""
    distribution: str | None = None
    """``name version`` of the distribution that registered a plug-in."""
    error: str | None = None
    """Why the type cannot be used (failed to import, clashes with a built-in name)."""
    _factory: Callable[..., Behaviour] | None = field(default=None, repr=False)
    _sig: inspect.Signature | None = field(default=None, repr=False)

    def load(self) -> Callable[..., Behaviour]:
        """Import the factory; raise ``ImportError`` saying why it cannot be used."""
        if self.error is not None:
            raise ImportError(self.error)
        if self._factory is None:
            module, _, attr = self.target.partition(":")
            try:
                obj: object = importlib.import_module(module)
                for part in attr.split("."):
                    obj = getattr(obj, part)
            except Exception as e:  # a broken plug-in must not take the others down
                self.error = f"cannot load {self.target}: {type(e).__name__}: {e}"
                raise ImportError(self.error) from None
            if not callable(obj):
                self.error = f"{self.target} is not callable"
                raise ImportError(self.error)
            self._factory = obj  # type: ignore[assignment]
        return self._factory

    @property
    def source(self) -> str:
        """Where the type comes from, for people."""
        if self.origin == "built-in":
            return f"built-in ({self.target})"
        return f"plug-in {self.distribution or '?'} ({self.target})"

    def _signature(self) -> inspect.Signature:
        # read once: a tree asks every node's type several times while it loads
        if self._sig is not None:
            return self._sig
        factory = self.load()
        try:
            self._sig = inspect.signature(factory)
            return self._sig
        except (ValueError, TypeError) as e:
            self.error = f"cannot read the parameters of {self.target}: {e}"
            raise ImportError(self.error) from None

    def params(self) -> list[Param]:
        """The type's parameters (the factory's keyword arguments but ``name``/``options``)."""
        sig = self._signature()
        out = []
        for p in sig.parameters.values():
            if p.name in ("self", "name", "options"):
                continue
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD, p.POSITIONAL_ONLY):
                continue
            out.append(Param(p.name, p.annotation, p.default))
        return out

    @property
    def composite(self) -> bool:
        """True for an arbitrator type (its factory takes ``options``)."""
        return "options" in self._signature().parameters

    @property
    def summary(self) -> str:
        """The first line of the factory's docstring."""
        try:
            doc = inspect.getdoc(self.load()) or ""
        except ImportError:
            return ""
        return doc.strip().splitlines()[0] if doc.strip() else ""


def behaviour_types(plugins: bool = True) -> dict[str, BehaviourType]:
    """All behaviour types by name: built-ins first, then plug-ins (sorted by name).

    A plug-in whose name is taken (by a built-in or an earlier plug-in) is listed under
    ``name@distribution`` with the clash as its error.
    """
    out = {n: BehaviourType(n, t, "built-in") for n, t in BUILTINS.items()}
    if not plugins:
        return out
    found = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(ep, "dist", None)
        dname = f"{dist.name} {dist.version}" if dist is not None else None
        found.append((ep.name, ep.value, dname))
    for name, value, dname in sorted(found, key=lambda f: (f[0], f[2] or "")):
        bt = BehaviourType(name, value, "plug-in", dname)
        if name in out:
            other = out[name]
            bt.error = f"name {name!r} is taken by {other.source}"
            out[f"{name}@{(dname or '?').split()[0]}"] = bt
        else:
            out[name] = bt
    return out


def get_type(name: str, types: dict[str, BehaviourType] | None = None) -> BehaviourType:
    """The behaviour type called ``name``; :class:`UnknownBehaviour` lists the known ones."""
    types = behaviour_types() if types is None else types
    try:
        return types[name]
    except KeyError:
        known = ", ".join(n for n, t in types.items() if t.error is None)
        raise UnknownBehaviour(f"unknown behaviour type {name!r} (known: {known})") from None
