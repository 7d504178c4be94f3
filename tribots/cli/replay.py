"""``tribots replay LOG``: re-run a controller over a recorded link log; report what differs
(``--view``: show the re-run in the browser with a time slider, :mod:`tribots.view`)."""

import argparse
from typing import Any

from tribots.cli.common import UsageError, add_command, bounded, emit
from tribots.cli.view_args import add_view_args, check_view_args


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "replay",
        "re-run a controller over the frames of a link log and report every command that differs",
        run,
    )
    p.add_argument("log", metavar="LOG", help="a log written with --record")
    p.add_argument(
        "--controller",
        metavar="MODULE:FACTORY",
        help="factory of the controller step (frame -> command), called with no arguments "
        "(default: the one named in the log's header, with the arguments recorded there)",
    )
    p.add_argument(
        "--tol",
        type=bounded(float, 0.0, 1e3),
        default=0.0,
        help="largest difference that counts as equal (0)",
    )
    p.add_argument(
        "--serve",
        metavar="ENDPOINT",
        help="instead: play the robot side of the log at ENDPOINT (bound, loopback unless "
        "--allow-remote) into a live controller, as ros2 bag play does (tribots/logs/serve.py)",
    )
    p.add_argument(
        "--realtime",
        action="store_true",
        help="with --serve: send each frame at its logged time (default: one per command)",
    )
    p.add_argument("--allow-remote", action="store_true", help="with --serve: bind beyond loopback")
    p.add_argument(
        "--show",
        type=bounded(int, 0, 10**6),
        default=20,
        help="differences listed in the summary (default 20)",
    )
    add_view_args(p, "the log, re-run through its controller, with a time slider")


def run(args: argparse.Namespace) -> int:
    check_view_args(args)
    if args.serve:
        if args.view:
            raise UsageError("--view and --serve are two ways to replay: pick one")
        from tribots.cli.replay_serve import run_serve

        return run_serve(args)
    if args.realtime:
        raise UsageError("--realtime goes with --serve ENDPOINT")
    from drivers.replay import replay

    spec, step = _controller(args)
    if args.view:
        from tribots.cli.view_args import replay_view

        return replay_view(args, spec, step)
    rep = replay(args.log, step, tol=args.tol)
    data = {"log": args.log, "controller": spec, "tol": args.tol, **rep.as_dict()}
    lines = [
        f"replayed {rep.frames} frames of {args.log} through {spec}: {rep.compared} commands "
        f"compared, {len(rep.differences)} differ"
        + (f", {rep.stale_commands} stale-link brakes not compared" if rep.stale_commands else "")
    ]
    if rep.problem:
        lines.append(f"  note: {rep.problem}")
    for d in rep.differences[: args.show]:
        rec = d.recorded
        r = d.replayed
        was = "nothing" if rec is None else _cmd(rec)
        lines.append(f"  frame {d.frame_seq}: recorded {was}, replayed {_cmd(r)}")
    if len(rep.differences) > args.show:
        lines.append(f"  ... and {len(rep.differences) - args.show} more (all with --json)")
    emit(args, data, "\n".join(lines))
    return 1 if rep.differences else 0


def _controller(args: argparse.Namespace) -> tuple[str, Any]:
    """The controller step the log names (or ``--controller``), made as the run made it."""
    from drivers.factories import load_factory
    from drivers.record import LogError, read_log

    try:
        header = read_log(args.log).header
    except (OSError, LogError) as e:
        raise UsageError(str(e)) from None
    meta = header.get("meta") or {}
    spec = args.controller or meta.get("controller")
    if not spec:
        raise UsageError("the log names no controller; pass --controller MODULE:FACTORY")
    # a log written by `tribots run` also records how its controller was made
    kwargs = meta.get("controller_args") if not args.controller else None
    try:
        factory = load_factory(spec, "controller")
    except ValueError as e:
        raise UsageError(str(e)) from None
    try:
        step = factory(**kwargs) if isinstance(kwargs, dict) else factory()
    except (ValueError, TypeError, OSError) as e:
        raise UsageError(f"cannot make the controller {spec}: {e}") from None
    return spec, step


def _cmd(c) -> str:
    if c.brake:
        return "brake"
    face = "" if c.face is None else f" facing ({c.face[0]:.3f}, {c.face[1]:.3f})"
    return f"a = ({c.ax:.4f}, {c.ay:.4f}){face}"
