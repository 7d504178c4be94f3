"""``tribots keys generate DIR``: CurveZMQ key pairs for the link (robot side and controller)."""

import argparse

from tribots.cli.common import UsageError, add_command, emit


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "keys", "CurveZMQ keys for the link", _no_action)
    ksub = p.add_subparsers(dest="keys_command", required=True, metavar="ACTION")
    g = ksub.add_parser(
        "generate",
        help="make a robot-side and a controller key pair, and authorise the controller",
        description="Write DIR/server.key(_secret), DIR/controller.key(_secret) and "
        "DIR/authorized/controller.key. The robot side needs server.key_secret and "
        "authorized/; the controller needs controller.key_secret and server.key.",
    )
    g.add_argument("dir", metavar="DIR", help="directory for the keys (created if needed)")
    g.add_argument("--force", action="store_true", help="replace existing keys")
    g.add_argument("--json", action="store_true", help="print one JSON object")
    g.set_defaults(fn=run_generate)


def _no_action(args: argparse.Namespace) -> int:  # pragma: no cover
    raise UsageError("say what to do: tribots keys generate DIR")


def run_generate(args: argparse.Namespace) -> int:
    from drivers.security import KeyFileError, generate_keys

    try:
        paths = generate_keys(args.dir, force=args.force)
    except (KeyFileError, OSError) as e:
        raise UsageError(str(e)) from None
    text = "\n".join(
        [
            f"keys written to {args.dir}:",
            f"  robot side: {paths['server_secret']} and the allowed keys in {paths['authorized']}",
            f"  controller: {paths['controller_secret']} and {paths['server_public']}",
            "use them with --curve DIR on both sides",
        ]
    )
    emit(args, {"dir": args.dir, **paths}, text)
    return 0
