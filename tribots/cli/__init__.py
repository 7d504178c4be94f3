"""The ``tribots`` command line: one argparse subcommand per job, each with ``--json``.

Subcommands print a short readable summary by default and one JSON object with ``--json``.
Errors a user can fix (an unknown preset, a bad file) end with exit code 2 and one line on
stderr, never a traceback.

One module per subcommand lives in this package; each has ``register(sub)`` and a
``run(args)``. A new subcommand is a new module here and one entry in ``COMMANDS``.
Benchmarks register in :mod:`tribots.cli.bench`.
"""

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from tribots.cli.common import UsageError

__all__ = ["COMMANDS", "UsageError", "build_parser", "main"]

COMMANDS = (
    "run",
    "eval",
    "train",
    "experiment",
    "bench",
    "presets",
    "sim",
    "keys",
    "conformance",
    "drive",
    "replay",
    "log",
    "tree",
    "behaviours",
    "scenario",
    "sweep",
    "soak",
    "robot",
)
"""The subcommands, in the order ``tribots --help`` lists them (a module of this package each)."""

NO_KERNELS = frozenset({"keys", "conformance"})
"""Subcommands that load no numba kernels: not watched for compilation (which loads numba)."""
OWN_NOTE = frozenset({"run"})
"""Subcommands that watch their own compilation: ``run`` starts the simulator first, before
it loads numba (:mod:`tribots.evaluation.run_job`)."""


class _ParseError(Exception):
    """A command line argparse cannot parse; reported like a :class:`UsageError`."""


class _Parser(argparse.ArgumentParser):
    """argparse, with a bad argument reported as one line (``tribots CMD: error: ...``, exit
    2) like every other usage error, instead of the usage text and an exit from deep inside;
    subcommand parsers are of this class too (argparse makes them of the parent's)."""

    def error(self, message: str) -> NoReturn:
        raise _ParseError(f"{self.prog}: error: {message}")

    def format_help(self) -> str:
        # help text that needs heavy imports is filled in when help is shown, not at
        # registration (``tribots --help`` and every command parse all registrations)
        fill = getattr(self, "fill_help", None)
        if fill is not None:
            fill(self)
        return super().format_help()


def build_parser() -> argparse.ArgumentParser:
    from tribots import __version__

    parser = _Parser(
        prog="tribots",
        description="Tribots: behaviour-based controller for a holonomic RoboCup robot, "
        "with a ball intercept learned by Q-learning in simulation.",
    )
    parser.add_argument("--version", action="version", version=f"tribots {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"tribots.cli.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (``argv``; None: the process's own, and it ends after this)."""
    code = _main(argv)
    if argv is None:
        _before_exit()
    return code


def _before_exit() -> None:
    """Let the interpreter end quickly: its last garbage collection walks every object numba
    made (its typing tables), about 0.6 s here, once the kernels are loaded. Frozen objects
    are left to the process's end instead. Only when the process ends next (not for tests,
    which call :func:`main` with arguments, many times in one process)."""
    import gc

    gc.freeze()


def _main(argv: Sequence[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except _ParseError as e:
        print(e, file=sys.stderr)
        return 2
    try:
        return _run(args)
    except UsageError as e:
        print(f"tribots {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"tribots {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. piped into head); nothing left to say
        sys.stderr.close()
        return 0


def _run(args: argparse.Namespace) -> int:
    """The command, with a line when it compiles kernels (a first run on an empty cache)."""
    if args.command in NO_KERNELS | OWN_NOTE or getattr(args, "quiet", False):
        return args.fn(args)
    from tribots.core.compile_watch import compile_note

    with compile_note():
        return args.fn(args)


if __name__ == "__main__":
    sys.exit(main())
