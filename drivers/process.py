"""Starting and stopping a peer process (a bridge or ``tribots sim serve``) for tests and
benchmarks: start it, wait for its ``serving on ENDPOINT`` line, always stop it; and the
command lines of the processes of the link (a bridge, the simulator, ``tribots drive``)."""

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from typing import Any

PARENT_PID_ENV = "TRIBOTS_PARENT_PID"
"""Set by :class:`Peer` for its child: the pid the child watches (:func:`exit_with_parent`)."""


class Peer:
    """A child process that serves an endpoint; its stderr is kept (the last 200 lines), and
    each line also goes to ``on_line`` if given (a soak reads every watchdog stop). With
    ``wait=False`` the constructor returns at once and :meth:`wait_ready` waits for the
    endpoint later (``tribots run`` loads its kernels meanwhile)."""

    def __init__(
        self,
        argv: Sequence[str],
        ready_timeout: float = 60.0,
        popen_kwargs: Mapping[str, Any] | None = None,
        on_line: Callable[[str], None] | None = None,
        wait: bool = True,
    ) -> None:
        self.argv = list(argv)
        self.lines: deque[str] = deque(maxlen=200)
        self.on_line = on_line
        self.proc = subprocess.Popen(
            self.argv,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1", PARENT_PID_ENV: str(os.getpid())},
            **dict(popen_kwargs or {}),
        )
        try:
            self._ready: queue.Queue[str | None] = queue.Queue()
            self._reader = threading.Thread(target=self._read, daemon=True)
            self._reader.start()
            self.endpoint: str | None = None
            self.ready_timeout = ready_timeout
            if wait:
                self.endpoint = self._wait_ready(ready_timeout)
        except BaseException:  # Ctrl-C while waiting: the peer must not outlive us
            self.stop()
            raise

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            line = line.rstrip("\n")
            self.lines.append(line)
            if self.on_line is not None:
                self.on_line(line)
            if line.startswith("serving on "):
                self._ready.put(line[len("serving on ") :].strip())
        self._ready.put(None)  # the process closed its stderr: it ended

    def wait_ready(self, meanwhile: Callable[[], None] | None = None) -> str:
        """The endpoint it serves, once it says so (within ``ready_timeout`` from now).
        ``meanwhile`` is called every 20 ms while waiting: a driver open in this process
        keeps reading its link (unread, its queue fills and ZeroMQ drops the connection)."""
        if self.endpoint is None:
            try:
                self.endpoint = self._wait_ready(self.ready_timeout, meanwhile)
            except BaseException:
                self.stop()
                raise
        return self.endpoint

    def _wait_ready(self, timeout: float, meanwhile: Callable[[], None] | None = None) -> str:
        end = time.monotonic() + timeout
        endpoint = None
        while True:
            left = end - time.monotonic()
            try:
                endpoint = self._ready.get(timeout=max(0.0, min(left, 0.02 if meanwhile else left)))
                break
            except queue.Empty:
                if left <= 0:
                    break
            if meanwhile is not None:
                meanwhile()
        if endpoint is None:
            self.stop()
            raise RuntimeError(
                f"peer {' '.join(self.argv)} did not start: " + " | ".join(list(self.lines)[-5:])
            )
        return endpoint

    def kill(self) -> None:
        """SIGKILL: the peer dies mid-whatever, as in a crash."""
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGTERM, then SIGKILL if it does not end within ``timeout``."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        return self.proc.returncode

    def __enter__(self) -> "Peer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def exit_with_parent(poll_s: float = 0.5) -> threading.Thread | None:
    """In a process a :class:`Peer` started: SIGTERM this process (its own clean shutdown)
    once that parent is gone, so that a killed test run or controller does not leave its
    simulator serving for ever. Without a parent pid in the environment it does nothing. The
    variable is taken out of the environment so that this process's own children, started
    otherwise, do not watch a grandparent."""
    value = os.environ.pop(PARENT_PID_ENV, None)
    try:
        parent = int(value) if value is not None else 0
    except ValueError:
        parent = 0
    if parent <= 1:
        return None
    t = threading.Thread(
        target=watch_parent,
        args=(parent, os.getppid, lambda: os.kill(os.getpid(), signal.SIGTERM), poll_s),
        name="exit-with-parent",
        daemon=True,
    )
    t.start()
    return t


def watch_parent(
    parent: int,
    getppid: Callable[[], int],
    orphaned: Callable[[], None],
    poll_s: float,
    sleep: Callable[[float], None] = time.sleep,
) -> None:
    """Call ``orphaned`` once, when ``getppid()`` stops being ``parent`` (the parent died and
    the process was handed to another); poll every ``poll_s`` until then."""
    while getppid() == parent:
        sleep(poll_s)
    orphaned()


def sim_serve_argv(
    endpoint: str, *, preset: str = "lattice", mode: str = "lockstep", extra: Sequence[str] = ()
) -> list[str]:
    """The command line of ``tribots sim serve`` in this interpreter."""
    return [
        sys.executable,
        "-m",
        "tribots.cli",
        "sim",
        "serve",
        "--endpoint",
        endpoint,
        "--preset",
        preset,
        f"--{mode}",
        *extra,
    ]


def bridge_argv(
    endpoint: str, *, backend: str = "drivers.robot.backends:DummyBackend",
    mode: str = "realtime", extra: Sequence[str] = (),
) -> list[str]:  # fmt: skip
    """The command line of a bridge process (``python -m drivers.robot``)."""
    return [
        sys.executable, "-m", "drivers.robot", "--endpoint", endpoint, "--backend", backend,
        f"--{mode}", *extra,
    ]  # fmt: skip


def drive_argv(endpoint: str, extra: Sequence[str] = ()) -> list[str]:
    """The command line of a controller process (``tribots drive``) in this interpreter."""
    return [sys.executable, "-m", "tribots.cli", "drive", endpoint, *extra]
