"""Running the conformance kit against one endpoint, and what it found.

:func:`run_conformance` connects as a controller and runs :data:`~drivers.conformance.checks.CHECKS`
in order, each timed; if the handshake fails nothing else can run. :func:`summary` is what
``tribots conformance --json`` prints.
"""

import time
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import Any

import zmq

from drivers.conformance.checks import CHECKS, Session
from drivers.conformance.client import RawLink
from drivers.security import ClientKeys


@dataclass
class Check:
    name: str
    passed: bool | None
    """None: skipped (not applicable to this peer)."""
    detail: str
    seconds: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "result": "skip" if self.passed is None else ("pass" if self.passed else "fail"),
            "detail": self.detail,
            "seconds": round(self.seconds, 3),
        }


def run_conformance(
    endpoint: str,
    keys: ClientKeys | None = None,
    *,
    timeout: float = 2.0,
    progress: Callable[[Check], None] | None = None,
    only: Collection[str] | None = None,
) -> list[Check]:
    """Run every check (or the handshake and those named in ``only``) against the robot-side
    peer at ``endpoint``; the results in order."""
    if only is not None and (unknown := set(only) - {name for name, _ in CHECKS}):
        raise ValueError(f"no such check: {', '.join(sorted(unknown))}")
    ctx = zmq.Context()
    links: list[RawLink] = []
    checks: list[Check] = []

    def new_link() -> RawLink:
        lk = RawLink(ctx, endpoint, keys)
        links.append(lk)
        return lk

    def add(check: Check) -> None:
        checks.append(check)
        if progress is not None:
            progress(check)

    def amend(name: str, passed: bool, detail: str) -> None:
        for c in checks:
            if c.name == name:
                c.passed, c.detail = passed, detail

    session = Session(new_link, timeout, amend)
    try:
        for name, check in CHECKS:
            if only is not None and name != "handshake" and name not in only:
                continue
            t0 = time.monotonic()
            result = check(session)
            if result is None:  # not for this kind of peer
                continue
            add(Check(name, *result, time.monotonic() - t0))
            if session.welcome is None:  # no session: nothing else can be checked
                seconds = time.monotonic() - t0
                add(Check("(remaining checks)", False, "not run: no session", seconds))
                break
    finally:
        for lk in links:
            lk.close()
        ctx.term()
    return checks


def summary(checks: list[Check]) -> dict[str, Any]:
    failed = [c.name for c in checks if c.passed is False]
    return {
        "passed": not failed,
        "checks": [c.as_dict() for c in checks],
        "n_pass": sum(c.passed is True for c in checks),
        "n_fail": len(failed),
        "n_skip": sum(c.passed is None for c in checks),
        "failed": failed,
    }
