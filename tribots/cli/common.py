"""What every subcommand shares: the usage error, output, and argument lookups."""

import argparse
import json
import math
import sys
from collections.abc import Callable
from typing import Any

from tribots.core.report import finite


class UsageError(Exception):
    """A mistake in what the user asked for; reported as one line, exit code 2."""


def add_command(
    sub: argparse._SubParsersAction, name: str, help_: str, fn: Callable[[argparse.Namespace], int]
) -> argparse.ArgumentParser:
    """A subcommand parser with the ``--json`` flag every subcommand has."""
    p = sub.add_parser(name, help=help_, description=help_)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(fn=fn)
    return p


def emit(args: argparse.Namespace, data: dict, text: str) -> None:
    """Print ``data`` as JSON with ``--json``, else the readable ``text``."""
    if args.json:
        print(json.dumps(finite(data), indent=2, default=_json_default))
    else:
        print(text)


def _json_default(o: object) -> object:
    np = sys.modules.get("numpy")  # not imported: then there is no numpy object to convert
    if np is None:
        raise TypeError(f"not JSON serialisable: {type(o).__name__}")
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


EVAL_CASES_MAX = 1_000_000
"""Most test cases one ``tribots eval`` scores (20 times the standard set, ~1 GB of state)."""
SCENARIO_CASES_MAX = 100_000
"""Most episodes one ``tribots scenario`` ticks a tree through (about an hour here)."""
TRAIN_STEPS_MAX = 10**11
"""Most transitions one training run may ask for (over a day at 1 M/s)."""
SEED_MAX = 2**63 - 1
"""Seeds are non-negative integers below 2^63 (what NumPy's generators and the wire take)."""


def bounded(kind: type[int] | type[float], lo: float, hi: float) -> Callable[[str], Any]:
    """An argparse ``type``: a finite ``kind`` within ``[lo, hi]``, else argparse's usage
    error naming the range, before any work starts (``--cases 10**14`` must not reach
    numpy, nor ``--max-seconds nan`` a loop)."""

    def parse(text: str) -> int | float:
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{'an integer' if kind is int else 'a number'} is needed, got {text!r}"
            ) from None
        if not (math.isfinite(v) and lo <= v <= hi):
            show = (lambda x: f"{x:,}") if kind is int else (lambda x: f"{x:g}")
            raise argparse.ArgumentTypeError(f"must be from {show(lo)} to {show(hi)}, got {text}")
        return v

    parse.__name__ = kind.__name__  # argparse names the type in its messages
    return parse


def preset_arg(name: str):
    """The preset called ``name``, or a usage error that lists the known ones."""
    from sim import get_preset

    try:
        return get_preset(name)
    except ValueError as e:
        raise UsageError(str(e)) from None


def policy_arg(spec: str):
    """(policy, preset it was trained on or None) for a ``--policy`` name or file."""
    from tribots.learning.policies import PolicyFileError, PolicyNotFound, load_policy

    try:
        return load_policy(spec)
    except (PolicyNotFound, PolicyFileError) as e:
        raise UsageError(str(e)) from None


def preset_names() -> str:
    from sim.presets import PRESETS

    return ", ".join(PRESETS)
