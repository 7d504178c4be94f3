"""A peer started by :class:`drivers.process.Peer` ends when the process that started it dies
(a killed test run must not leave a simulator serving for ever)."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from drivers import process
from drivers.process import PARENT_PID_ENV, exit_with_parent, watch_parent


def test_the_watch_calls_orphaned_once_the_parent_pid_changes():
    ppids = iter([7, 7, 7, 1])
    sleeps: list[float] = []
    calls: list[str] = []
    watch_parent(7, lambda: next(ppids), lambda: calls.append("orphaned"), 0.5, sleeps.append)
    assert calls == ["orphaned"]
    assert sleeps == [0.5, 0.5, 0.5]  # polled while the parent lived, not after


def test_the_watch_calls_orphaned_at_once_if_already_orphaned():
    calls: list[str] = []
    watch_parent(7, lambda: 1, lambda: calls.append("x"), 0.5, lambda s: pytest.fail("slept"))
    assert calls == ["x"]


@pytest.mark.parametrize("value", [None, "", "abc", "0", "1", "-5"])
def test_no_or_no_usable_parent_pid_watches_nothing(monkeypatch, value):
    if value is None:
        monkeypatch.delenv(PARENT_PID_ENV, raising=False)
    else:
        monkeypatch.setenv(PARENT_PID_ENV, value)
    assert exit_with_parent() is None
    assert PARENT_PID_ENV not in os.environ  # never handed on to our own children


def test_the_parent_pid_is_taken_out_of_the_environment(monkeypatch):
    monkeypatch.setenv(PARENT_PID_ENV, "2")  # pid 2 is not our parent: the watch fires
    fired: list[int] = []
    monkeypatch.setattr(process.os, "kill", lambda pid, sig: fired.append(sig))
    t = exit_with_parent(poll_s=0.01)
    assert t is not None
    t.join(5)
    assert fired == [signal.SIGTERM]
    assert PARENT_PID_ENV not in os.environ


def test_a_peer_whose_parent_is_killed_exits():
    # a middle process starts a simulator as a Peer, prints its pid, then is SIGKILLed
    script = textwrap.dedent(
        """
        import sys, time
        from drivers.process import Peer, sim_serve_argv
        p = Peer(sim_serve_argv("tcp://127.0.0.1:*"), ready_timeout=300)
        print(p.proc.pid, flush=True)
        time.sleep(600)
        """
    )
    mid = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        line = mid.stdout.readline()
        assert line.strip().isdigit(), "the middle process did not start its peer"
        child = int(line)
        mid.kill()
        mid.wait(10)
        end = time.monotonic() + 30  # bounded: the watch polls every 0.5 s
        while time.monotonic() < end:
            try:
                os.kill(child, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            os.kill(child, signal.SIGKILL)
            pytest.fail("the simulator outlived the process that started it")
    finally:
        if mid.poll() is None:
            mid.kill()
