"""``tribots tree``: print a behaviour tree; given recorded world states, its decisions."""

import argparse

from tribots.cli.common import UsageError, add_command, emit


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "tree",
        "print a behaviour tree; with --world, the decision in a recorded world state and why",
        run,
    )
    p.add_argument("--config", help="tree file (TOML; default: the tree shipped with tribots)")
    p.add_argument(
        "--world",
        help="JSON file of a world state, or of a list of them in time order (ticked in turn; "
        "the tree is marked with the last decision); format in tribots/core/worldjson.py",
    )
    p.add_argument("--no-params", action="store_true", help="leave the parameters out")
    p.add_argument(
        "--dot",
        action="store_true",
        help="print the tree as Graphviz text instead (tribots tree --dot | dot -Tpng -o tree.png)",
    )


def node_dict(b, parent=None) -> dict:
    from behaviours.display import option_flags

    flag = any(o.behaviour is b and o.non_interruptible for o in getattr(parent, "options", ()))
    return {
        "name": b.name,
        "type": b.kind or type(b).__name__,
        "non_interruptible": flag,
        "flags": option_flags(parent, b),
        "params": {
            k: (v if isinstance(v, bool | int | float | str) else str(v))
            for k, v in b.parameters().items()
        },
        "options": [node_dict(c, b) for c in b.children()],
    }


def run(args: argparse.Namespace) -> int:
    from behaviours.config import DEFAULT_TREE, ConfigError, load_config
    from behaviours.display import render_tree
    from behaviours.ticker import TreeTicker
    from tribots.core.worldjson import WorldFileError, load_worlds

    try:
        cfg = load_config(args.config)
    except ConfigError as e:
        raise UsageError(str(e)) from None
    worlds = []
    if args.world:
        try:
            worlds = load_worlds(args.world)
        except WorldFileError as e:
            raise UsageError(str(e)) from None
    root = cfg.build()
    if args.dot:
        from behaviours.dot import tree_dot

        print(tree_dot(root, not args.no_params), end="")
        return 0
    ticker = TreeTicker(root)
    lines = [f"tree {cfg.source}" + (" (the default tree)" if args.config is None else "")]
    decisions = []
    for w in worlds:
        cmd = ticker.tick(w)
        tr = ticker.trace
        decisions.append({"t": w.t, "command": _cmd_dict(cmd), "trace": tr and tr.to_dict()})
        if len(worlds) > 1 and tr is not None:
            lines.append(f"  t={w.t:.3f} s  {' > '.join(tr.path)}  ({tr.event})")
    last = ticker.trace if worlds else None
    if worlds:
        lines.append(_world_line(worlds[-1]))
    lines += render_tree(root, last, worlds[-1] if worlds else None, not args.no_params)
    if last is not None:
        lines.append("")
        lines.append("decision: " + " > ".join(last.path))
        lines.append("command: " + _cmd_text(decisions[-1]["command"]))
        lines += last.lines()[1:]
    data = {
        "tree": cfg.source,
        "default": args.config is None,
        "default_tree": DEFAULT_TREE,
        "root": node_dict(root),
        "decisions": decisions,
    }
    emit(args, data, "\n".join(lines))
    return 0


def _cmd_dict(cmd) -> dict:
    return {
        "ax": cmd.ax,
        "ay": cmd.ay,
        "brake": cmd.brake,
        "face": list(cmd.face) if cmd.face is not None else None,
    }


def _cmd_text(c: dict) -> str:
    face = "" if c["face"] is None else f", facing ({c['face'][0]:.2f}, {c['face'][1]:.2f})"
    if c["brake"]:
        return "brake" + face
    return f"accelerate ({c['ax']:.2f}, {c['ay']:.2f}) m/s^2{face}"


def _world_line(w) -> str:
    r = w.robot
    s = (
        f"world at t={w.t:.3f} s: robot at ({r.x:.2f}, {r.y:.2f}) heading {r.heading:.2f} rad, "
        f"velocity ({r.vx:.2f}, {r.vy:.2f}) m/s"
    )
    if w.ball is None:
        s += "; no ball"
    else:
        b = w.ball
        s += f"; ball at ({b.x:.2f}, {b.y:.2f}) rolling ({b.vx:.2f}, {b.vy:.2f}) m/s"
    if w.stale:
        s += "; STALE"
    return s
