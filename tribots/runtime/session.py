"""The lifetime of a run's link: the simulator as a child process, the connection, Ctrl-C, and
stopping the robot before anything else ends.

- :func:`start_simulator`: ``tribots sim serve`` on a free loopback port, in its own process
  group (a Ctrl-C in the terminal reaches only the controller, which stops the robot first)
  and, on Linux, told to end if the controller dies however it dies; the caller stops it in
  a ``finally``;
- :func:`connect`: a :class:`drivers.client.Driver` with an open session and its first frame;
- :class:`StopSignals`: the first Ctrl-C or SIGTERM asks the loop to stop, a second one
  interrupts at once;
- :func:`stop_robot`: a brake, then ``bye`` (the robot side stops its motors at once).
"""

import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from tribots.core.types import DriveCommand
from tribots.runtime.loop import LinkError

__all__ = [
    "CONNECT_TIMEOUT_S",
    "Interrupted",
    "StopSignals",
    "connect",
    "server_saw_bye",
    "start_simulator",
    "stop_robot",
]

CONNECT_TIMEOUT_S = 10.0


class Interrupted(Exception):
    """Ctrl-C (or SIGTERM) during a part of the job that is not the loop."""


# ----------------------------------------------------------------------------- signals


class StopSignals:
    """The first Ctrl-C or SIGTERM only sets :attr:`requested` (the loop then stops the robot
    and ends cleanly); a second Ctrl-C interrupts at once. Installed only in the main thread."""

    def __init__(self) -> None:
        self.requested = False
        self.signal: str | None = None
        self._old: dict[int, Any] = {}

    def __call__(self) -> bool:
        return self.requested

    def _handle(self, signum: int, _frame: object) -> None:
        self.requested = True
        self.signal = signal.Signals(signum).name
        signal.signal(signal.SIGINT, signal.default_int_handler)  # the next one interrupts

    def check(self) -> None:
        if self.requested:
            raise Interrupted(self.signal or "interrupted")

    def __enter__(self) -> "StopSignals":
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


# ----------------------------------------------------------------------------- the peer


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Linux: SIGTERM this process when the controller dies, however it dies."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except Exception:  # noqa: BLE001 - not Linux: the parent's finally still stops it
        pass


def start_simulator(
    preset: str,
    *,
    lockstep: bool = False,
    noisy: bool = False,
    seed: int = 1,
    ready_timeout: float = 60.0,
    wait: bool = True,
):
    """``tribots sim serve`` on a free loopback port, as a child that never outlives us
    (``wait=False``: started, not yet waited for; see :meth:`drivers.process.Peer.wait_ready`)."""
    from drivers.process import Peer, sim_serve_argv

    extra = ["--seed", str(seed)] + (["--noisy"] if noisy else [])
    argv = sim_serve_argv(
        "tcp://127.0.0.1:*", preset=preset, mode="lockstep" if lockstep else "realtime", extra=extra
    )
    kw: dict[str, Any] = {"process_group": 0}
    if sys.platform.startswith("linux"):
        kw["preexec_fn"] = _die_with_parent
    return Peer(argv, ready_timeout=ready_timeout, popen_kwargs=kw, wait=wait)


def server_saw_bye(peer: Any) -> bool:
    """Whether the simulator's log says it took our bye (its motors stopped)."""
    return any("said bye" in line for line in list(peer.lines))


# ----------------------------------------------------------------------------- the link


def connect(
    endpoint: str,
    *,
    curve_dir: str | None = None,
    recorder: Any = None,
    stop: Callable[[], bool] = lambda: False,
    timeout: float = CONNECT_TIMEOUT_S,
    keep_for_recorder: bool = False,
):
    """A driver with an open session, and the first frame (``(driver, frame)``);
    ``keep_for_recorder``: the driver keeps what it logs until ``attach_recorder``."""
    from drivers.client import Driver

    keys = None
    if curve_dir:
        from drivers.security import load_client_keys

        keys = load_client_keys(curve_dir)
    d = Driver(
        endpoint, curve=keys, truth=True, recorder=recorder, keep_for_recorder=keep_for_recorder
    )
    d.open()
    end = time.monotonic() + timeout
    try:
        while time.monotonic() < end:
            if stop():
                raise Interrupted("interrupted while connecting")
            f = d.poll(0.05)
            if f is not None:
                return d, f
            err = d.last_error
            if err is not None and err.code == "version":
                raise LinkError(f"{endpoint}: {err.message}")
        raise LinkError(f"no answer from a robot side at {endpoint} within {timeout:g} s")
    except BaseException:
        d.close(bye=False)
        raise


def stop_robot(driver: Any) -> dict[str, bool]:
    """A brake, then bye (motors stop at once); the link is closed."""
    brake = False
    bye = driver.connected
    if driver.connected:
        brake = driver.send(DriveCommand.stop()) is not None
    driver.close(bye=True)
    return {"brake_sent": brake, "bye_sent": bye}
