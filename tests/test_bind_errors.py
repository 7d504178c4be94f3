"""A robot side that cannot bind says so at once and exits 2; no endpoint is silently altered.

Issue 12, defects 1 and 2: `tribots sim serve` hung forever when the bind failed (the socket
was remembered only after a successful bind, so the context's `term()` waited on it), and a
port out of range wrapped round (`:99999` served on 34463).
"""

import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import zmq

from drivers.robot.backends import DummyBackend
from drivers.robot.bridge import Bridge
from drivers.security import check_bind_endpoint, check_connect_endpoint

HANG_LIMIT_S = 60.0
"""Only a guard against hanging the suite; a failing bind returns in milliseconds."""


@pytest.fixture
def busy_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)
    yield s.getsockname()[1]
    s.close()


def _close_within(bridge: Bridge, seconds: float) -> bool:
    t = threading.Thread(target=bridge.close, daemon=True)
    t.start()
    t.join(seconds)
    return not t.is_alive()


def test_a_failed_bind_raises_and_close_returns(busy_port: int) -> None:
    bridge = Bridge(DummyBackend(), f"tcp://127.0.0.1:{busy_port}")
    with pytest.raises(zmq.ZMQError):
        bridge.open()
    assert bridge.sock is None and bridge.ctx is None  # nothing left for term() to wait on
    assert _close_within(bridge, HANG_LIMIT_S)


def test_a_failed_bind_of_a_missing_ipc_folder_raises(tmp_path: Path) -> None:
    bridge = Bridge(DummyBackend(), f"ipc://{tmp_path}/missing/dir/sock")
    with pytest.raises(zmq.ZMQError):
        bridge.open()
    assert _close_within(bridge, HANG_LIMIT_S)


def _serve(endpoint: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tribots.cli", "sim", "serve", "--endpoint", endpoint,
         "--max-seconds", "30"],
        capture_output=True, text=True, timeout=HANG_LIMIT_S,
    )  # fmt: skip


def test_sim_serve_on_a_port_in_use_exits_2_with_one_line(busy_port: int) -> None:
    r = _serve(f"tcp://127.0.0.1:{busy_port}")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert lines[-1].startswith("tribots sim: error: cannot serve on")
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize(
    "endpoint",
    ["tcp://127.0.0.1:99999", "tcp://127.0.0.1:65536", "tcp://127.0.0.1:", "tcp://127.0.0.1:0x50",
     "tcp://127.0.0.1:-1", "tcp://127.0.0.1: 80", "tcp://127.0.0.1:0"],
)  # fmt: skip
def test_a_port_out_of_range_or_not_a_number_is_refused(endpoint: str) -> None:
    with pytest.raises(ValueError, match="port"):
        check_bind_endpoint(endpoint)
    with pytest.raises(ValueError, match="port"):
        check_connect_endpoint(endpoint)


@pytest.mark.parametrize("endpoint", ["tcp://127.0.0.1:1", "tcp://127.0.0.1:65535",
                                      "tcp://[::1]:5555", "tcp://localhost:5601"])  # fmt: skip
def test_ports_at_the_ends_of_the_range_are_accepted(endpoint: str) -> None:
    assert check_bind_endpoint(endpoint) == endpoint
    assert check_connect_endpoint(endpoint) == endpoint


def test_a_wildcard_port_binds_but_cannot_be_connected_to() -> None:
    assert check_bind_endpoint("tcp://127.0.0.1:*") == "tcp://127.0.0.1:*"
    with pytest.raises(ValueError, match="port"):
        check_connect_endpoint("tcp://127.0.0.1:*")


def test_sim_serve_refuses_a_wrapping_port_before_binding() -> None:
    r = _serve("tcp://127.0.0.1:99999")
    assert r.returncode == 2
    assert "port" in r.stderr.strip().splitlines()[-1]
    assert "serving on" not in r.stderr
