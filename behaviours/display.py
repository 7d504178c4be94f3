"""A behaviour tree as readable ASCII, optionally marked with one tick's decision.

Without a decision each line shows a behaviour's name, type, flags and parameters. With the
trace of a tick (and the world it was made in) the active path is marked ``*``, the
behaviour in control ``=>``, and every other option says why it was passed over; options the
arbitrator did not need to ask are also probed (``invocable now: yes/no``), side-effect free.
"""

import math

from behaviours.base import Behaviour, Trace
from behaviours.failures import raised_reason
from tribots.core.types import WorldState

__all__ = ["format_params", "option_flags", "render_tree", "trace_by_node"]


def _fmt(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}" if math.isfinite(v) else str(v)
    if isinstance(v, str):
        return v if v and " " not in v else repr(v)
    return str(v)


def format_params(b: Behaviour) -> str:
    return " ".join(f"{k}={_fmt(v)}" for k, v in b.parameters().items())


def trace_by_node(trace: Trace | None) -> dict[str, Trace]:
    """The traces of one tick by arbitrator name (only the arbitrators on the active path
    decided this tick)."""
    out: dict[str, Trace] = {}
    for tr in trace.levels() if trace is not None else ():
        out[tr.node] = tr
    return out


def option_flags(parent: Behaviour | None, b: Behaviour) -> list[str]:
    """The flags of ``b``'s place in ``parent``'s list that differ from the defaults, as
    words (``non-interruptible``, ``fallback``, ``cost=0.5``, ``weight=2`` ...)."""
    from behaviours.arbitration import DEFAULT_HOLD_OUT

    takes = getattr(parent, "OPTION_FLAGS", {})
    for o in getattr(parent, "options", ()):
        if getattr(o, "behaviour", None) is not b:
            continue
        flags = []
        for word in ("non_interruptible", "interruptible", "fallback"):
            if getattr(o, word, False):
                flags.append(word.replace("_", "-"))
        if "cost" in takes and o.cost is not None:
            flags.append(f"cost={_fmt(o.cost) if not callable(o.cost) else _name(o.cost)}")
        if "activation_cost" in takes and o.activation_cost:
            flags.append(f"activation_cost={_fmt(o.activation_cost)}")
        if "weight" in takes:
            flags.append(f"weight={_fmt(float(o.weight))}")
        if o.hold_out != DEFAULT_HOLD_OUT:
            flags.append(f"hold_out={_fmt(o.hold_out)}")
        return flags
    return []


def _name(fn: object) -> str:
    return getattr(fn, "__qualname__", None) or type(fn).__name__


def render_tree(
    root: Behaviour,
    trace: Trace | None = None,
    world: WorldState | None = None,
    params: bool = True,
) -> list[str]:
    """Lines of the tree under ``root``, marked with ``trace`` (a tick's decision) if given."""
    by_node = trace_by_node(trace)
    lines: list[str] = []

    def label(parent: Behaviour | None, b: Behaviour) -> str:
        kind = b.kind or type(b).__name__
        flags = option_flags(parent, b)
        head = f"{b.name}  [{', '.join([kind, *flags])}]"
        if params:
            p = format_params(b)
            if p:
                head += f"  {p}"
        return head

    def mark(parent: Behaviour | None, b: Behaviour) -> str:
        if trace is None:
            return ""
        if parent is None:
            tr = by_node.get(b.name)
            if tr is not None and tr.chosen:
                return f"   * {tr.event}: {tr.reason}"
            return "   * no option invocable: stop"
        ptr = by_node.get(parent.name)
        if ptr is None:  # the parent did not decide this tick: say what the option would do
            return f"   - (invocable now: {_probe(b, world)})" if world is not None else ""
        if ptr.chosen == b.name:
            sym = "=>" if b.name == trace.leaf and not b.children() else "*"
            return f"   {sym} {ptr.event}: {ptr.reason}"
        for p in ptr.passed:
            if p.name == b.name:
                text = f"   - {p.reason}"
                if world is not None and p.reason.startswith("below "):
                    text += f" (invocable now: {_probe(b, world)})"
                return text
        return ""

    def walk(parent: Behaviour | None, b: Behaviour, prefix: str, last: bool) -> None:
        if parent is None:
            lines.append(label(None, b) + mark(None, b))
            child_prefix = ""
        else:
            lines.append(prefix + ("`-- " if last else "|-- ") + label(parent, b) + mark(parent, b))
            child_prefix = prefix + ("    " if last else "|   ")
        kids = b.children()
        for i, c in enumerate(kids):
            walk(b, c, child_prefix, i == len(kids) - 1)

    walk(None, root, "", True)
    return lines


def _probe(b: Behaviour, world: WorldState) -> str:
    b.why = ""
    try:
        if b.invocation(world):
            return "yes"
    except Exception as e:  # a plug-in's bug must not stop the printing either
        return f"no, {raised_reason(e)}"
    return f"no, {b.why}" if b.why else "no"
