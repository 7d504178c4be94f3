"""``tribots behaviours``: every behaviour type a tree can name, built-in and plug-in."""

import argparse
import inspect

from tribots.cli.common import add_command, emit


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "behaviours",
        "list the behaviour types a tree can name (built-in and plug-in) and where they come from",
        run,
    )
    p.add_argument("--params", action="store_true", help="also list each type's parameters")


def _default(v: object) -> object:
    if v is inspect.Parameter.empty:
        return None
    return v if isinstance(v, bool | int | float | str) or v is None else str(v)


def run(args: argparse.Namespace) -> int:
    from behaviours.registry import ENTRY_POINT_GROUP, behaviour_types

    items = []
    for name, bt in behaviour_types().items():
        rec: dict = {
            "name": name,
            "origin": bt.origin,
            "target": bt.target,
            "distribution": bt.distribution,
            "source": bt.source,
            "summary": "",
            "arbitrator": False,
            "params": [],
            "error": None,
        }
        try:
            rec["summary"] = bt.summary
            rec["arbitrator"] = bt.composite
            rec["params"] = [
                {
                    "name": p.name,
                    "type": p.type_text,
                    "default": _default(p.default),
                    "required": p.required,
                }
                for p in bt.params()
            ]
        except ImportError as e:
            rec["error"] = str(e)
        items.append(rec)
    width = max(len(r["name"]) for r in items)
    lines = [f"behaviour types ({len(items)}; plug-ins register under '{ENTRY_POINT_GROUP}')"]
    for r in items:
        kind = " [arbitrator]" if r["arbitrator"] else ""
        lines.append(f"  {r['name']:<{width}}  {r['source']}{kind}")
        if r["error"]:
            lines.append(f"  {'':<{width}}    UNUSABLE: {r['error']}")
        elif r["summary"]:
            lines.append(f"  {'':<{width}}    {r['summary']}")
        if args.params:
            for p in r["params"]:
                d = "required" if p["required"] else f"default {p['default']!r}"
                lines.append(f"  {'':<{width}}      {p['name']}: {p['type']} ({d})")
    emit(args, {"group": ENTRY_POINT_GROUP, "behaviours": items}, "\n".join(lines))
    return 0
