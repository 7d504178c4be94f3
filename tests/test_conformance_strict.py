"""The conformance kit has no blind spots for what a robot side must refuse or do by itself:
a bridge broken in exactly one way fails exactly the check for it, and ours passes."""

import contextlib
import threading

import pytest

from drivers.conformance.runner import run_conformance
from drivers.robot.backends import DummyBackend
from drivers.robot.bridge import Bridge

STRICT = ("old_seq", "size_limit", "takeover")


class TakesOldSeqs(Bridge):
    """Carries out any command seq (forgets the last one)."""

    def _on_command(self, msg, now):
        self.cmd = None
        super()._on_command(msg, now)


class KeepsDrivingOnTakeover(Bridge):
    """Lets the motors run on when another controller takes over."""

    def _stop_motors(self, reason):
        if reason != "replaced":
            super()._stop_motors(reason)


@contextlib.contextmanager
def serving(bridge: Bridge):
    endpoint = bridge.open()
    stop = threading.Event()
    th = threading.Thread(target=bridge.run, kwargs={"stop": stop, "max_seconds": 120})
    th.daemon = True
    th.start()
    try:
        yield endpoint
    finally:
        stop.set()
        th.join(10)
        bridge.close()


def results(bridge: Bridge) -> dict[str, bool | None]:
    with serving(bridge) as endpoint:
        return {c.name: c.passed for c in run_conformance(endpoint, only=STRICT)}


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_our_bridge_passes_the_strict_checks(mode: str) -> None:
    r = results(Bridge(DummyBackend(), "tcp://127.0.0.1:*", mode=mode))
    assert r == {"handshake": True, **dict.fromkeys(STRICT, True)}


@pytest.mark.parametrize(
    "broken,fails",
    [(TakesOldSeqs, "old_seq"), (KeepsDrivingOnTakeover, "takeover")],
)
def test_a_bridge_broken_in_one_way_fails_that_check_only(broken, fails) -> None:
    r = results(broken(DummyBackend(), "tcp://127.0.0.1:*", mode="lockstep"))
    assert r[fails] is False
    assert all(passed for name, passed in r.items() if name != fails)


def test_a_bridge_without_a_size_check_of_its_own_fails_size_limit(monkeypatch) -> None:
    """The decoder's own limit, lifted in this process for the bridge under test (the kit's
    message is otherwise valid, so no other limit catches it)."""
    import sys

    decode_module = sys.modules["drivers.protocol.decode"]  # the package's `decode` is the function
    monkeypatch.setattr(decode_module, "MAX_MESSAGE_BYTES", 1 << 16)
    r = results(Bridge(DummyBackend(), "tcp://127.0.0.1:*", mode="lockstep"))
    assert r["size_limit"] is False
    assert r["old_seq"] and r["takeover"]


def test_an_unknown_check_name_is_refused() -> None:
    with pytest.raises(ValueError, match="no such check: nope"):
        run_conformance("tcp://127.0.0.1:1", only=["nope"])
