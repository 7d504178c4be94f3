"""The ``--lookahead K`` option shared by the commands that choose a learned policy."""

import argparse

from tribots.cli.common import UsageError
from tribots.core.constants import MAX_LOOKAHEAD


def add_lookahead(p: argparse.ArgumentParser | argparse._ArgumentGroup, what: str) -> None:
    """Add ``--lookahead K`` to a parser; ``what`` says which learned policy plans."""
    p.add_argument(
        "--lookahead",
        type=int,
        metavar="K",
        help=f"{what} plans K actions ahead on the model, the learned Q at the leaves "
        f"(0..{MAX_LOOKAHEAD}; 0: greedy, the default)",
    )


def lookahead_arg(args: argparse.Namespace) -> int | None:
    """The ``--lookahead`` given (None if not), or a usage error outside 0..MAX_LOOKAHEAD."""
    k = args.lookahead
    if k is not None and not 0 <= k <= MAX_LOOKAHEAD:
        raise UsageError(f"--lookahead must be between 0 and {MAX_LOOKAHEAD}, got {k}")
    return k
