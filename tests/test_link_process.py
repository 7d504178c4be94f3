"""The link between processes: ``tribots sim serve`` against the conformance kit (also from the
command line), CurveZMQ through the command line, a killed and restarted peer on either side,
recording in a controller process that is killed mid-write, and ``tribots replay``.

Every child process is stopped in teardown; every wait is bounded.
"""

import contextlib
import json
import subprocess
import sys
import threading
import time

import pytest
from link_support import step_loop

from drivers.client import Driver
from drivers.conformance.runner import run_conformance, summary
from drivers.process import Peer, bridge_argv, drive_argv, sim_serve_argv
from drivers.record import read_log
from drivers.robot.backends import DummyBackend
from drivers.robot.bridge import Bridge
from drivers.security import load_client_keys
from tribots.cli import main
from tribots.core.types import DriveCommand

T = 5.0
SERVE_T = 60.0  # a simulator process loads numba first: give it time on a loaded machine
WAIT_T = 60.0
"""A guard for waiting on a condition (never a measured window): a child process starting
on a loaded machine may take many seconds to send its first command."""


@contextlib.contextmanager
def peer(argv):
    p = Peer(argv, ready_timeout=SERVE_T)
    try:
        yield p
    finally:
        p.stop()


@contextlib.contextmanager
def bridge_thread(mode="realtime"):
    b = Bridge(DummyBackend(), "tcp://127.0.0.1:*", mode=mode)
    endpoint = b.open()
    stop = threading.Event()
    th = threading.Thread(target=b.run, kwargs={"stop": stop, "max_seconds": 60}, daemon=True)
    th.start()
    try:
        yield b, endpoint
    finally:
        stop.set()
        th.join(T)
        b.close()


@contextlib.contextmanager
def controller_process(endpoint, *extra):
    argv = drive_argv(endpoint, ["--seconds", "30", *extra])
    p = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)  # fmt: skip
    try:
        yield p
    finally:
        if p.poll() is None:
            p.kill()
        p.wait(10)
        p.stderr.close()


def wait_until(cond, timeout=WAIT_T, step=0.005):
    """Poll ``cond`` until it holds; False only if it never did within ``timeout``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(step)
    return cond()


def test_sim_serve_passes_conformance_from_the_command_line():
    with peer(sim_serve_argv("tcp://127.0.0.1:*", mode="realtime", extra=["--noisy"])) as p:
        r = subprocess.run(
            [sys.executable, "-m", "tribots.cli", "conformance", p.endpoint, "--json"],
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert r.returncode == 0, r.stdout + r.stderr
    data = json.loads(r.stdout)
    assert data["passed"] and data["n_fail"] == 0 and data["n_pass"] >= 18
    names = {c["name"] for c in data["checks"]}
    assert {"handshake", "watchdog", "bad_input_counted", "frame_rate", "reset"} <= names


def test_sim_serve_lockstep_with_curve_passes_and_refuses_a_peer_without_keys(tmp_path):
    keys = tmp_path / "keys"
    assert main(["keys", "generate", str(keys)]) == 0
    argv = sim_serve_argv("tcp://127.0.0.1:*", mode="lockstep", extra=["--curve", str(keys)])
    with peer(argv) as p:
        s = summary(run_conformance(p.endpoint, load_client_keys(keys)))
        assert s["passed"], s["failed"]
        assert {c["name"] for c in s["checks"]} >= {"lockstep", "watchdog", "takeover"}
        plain = Driver(p.endpoint).open()  # no keys: nothing gets through either way
        try:
            assert plain.wait_frame(1.0) is None and not plain.connected
            assert plain.counts["welcome"] == 0 and plain.drops.total == 0
        finally:
            plain.close()


def test_killed_and_restarted_robot_side():
    with peer(bridge_argv("tcp://127.0.0.1:*")) as p:
        endpoint = p.endpoint
        d = Driver(endpoint).open()
        try:
            assert d.wait_frame(WAIT_T) is not None
            p.kill()  # SIGKILL: no bye, no close
            assert wait_until(lambda: d.poll(0.002) is None and d.stale)
            link, loop = step_loop(d, lambda f: None)
            assert not loop.cycle()  # behaviours stop (the step is not called); no crash
            assert [(c, fs) for c, fs, _ in link.sent] == [(DriveCommand.stop(), -1)]
            assert loop.stats.stale_cycles == 1
            with peer(bridge_argv(endpoint)):
                f = d.wait_frame(WAIT_T)
                # a new session: welcomed again, and its frames (numbered anew) not refused
                assert f is not None and d.counts["welcome"] >= 2
                assert d.drops.by_reason.get("order", 0) == 0
        finally:
            d.close()


def test_killed_and_restarted_controller_side():
    with bridge_thread() as (bridge, endpoint):
        with controller_process(endpoint) as c:
            assert wait_until(lambda: bridge.counts["cmd"] > 5 and not bridge.watchdog.stopped)
            trips = bridge.watchdog.trips
            c.kill()
            assert wait_until(lambda: bridge.watchdog.trips > trips and bridge.watchdog.stopped)
        wd = bridge.watchdog
        assert wd.tripped_at - wd.last_feed >= wd.timeout  # never early; the limit: fake clock
        assert bridge.backend.stops >= 1 and wd.stopped
        cmds = bridge.counts["cmd"]
        with controller_process(endpoint):  # a new controller: new identity, says hello
            assert wait_until(lambda: bridge.counts["cmd"] > cmds + 5 and not wd.stopped)
            assert bridge.counts["hello"] >= 2
        assert wait_until(lambda: wd.stopped)


def test_recording_survives_a_killed_controller_and_replays(tmp_path, capsys):
    log = tmp_path / "run.log"
    with bridge_thread() as (bridge, endpoint):
        with controller_process(endpoint, "--record", str(log)):
            assert wait_until(lambda: bridge.counts["cmd"] > 10)
        # killed while recording (the with block kills it)
    rec = read_log(log)
    assert rec.header["meta"]["controller"] == "drivers.steps:DriveAtBall"
    assert sum(r["k"] == "cmd" for r in rec.records) > 10
    assert main(["replay", str(log), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["differ"] == 0 and out["compared"] > 5
    assert main(["replay", str(log), "--controller", "drivers.steps:Hold"]) == 1
    text = capsys.readouterr().out
    assert "differ" in text and "recorded a = (" in text


def test_drive_runs_a_step_through_the_control_loop(capsys):
    from sim.presets import get_preset
    from tribots.evaluation.sim_server import SimBackend

    with bridge_thread(mode="lockstep") as (bridge, endpoint):
        assert main(["drive", endpoint, "--cycles", "5", "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["commands"] == 5 and out["loop"]["mode"] == "lockstep"
        assert out["brake_sent"] and out["bye_sent"] and out["controller"].endswith("DriveAtBall")
        assert wait_until(lambda: bridge.counts["bye"] == 1)
    b = Bridge(SimBackend(get_preset("lattice")), "tcp://127.0.0.1:*", mode="lockstep")
    endpoint = b.open()
    stop = threading.Event()
    th = threading.Thread(target=b.run, kwargs={"stop": stop, "max_seconds": 60}, daemon=True)
    th.start()
    try:  # an episode lasts at most 75 cycles: 200 commands see it end and a reset
        assert main(["drive", endpoint, "--cycles", "200", "--reset-on-end", "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["commands"] == 200
        assert b.counts["reset"] >= 1
    finally:
        stop.set()
        th.join(T)
        b.close()


@pytest.mark.parametrize(
    "argv,message",
    [
        (["sim", "serve", "--endpoint", "tcp://0.0.0.0:5599"], "not a loopback address"),
        (["sim", "serve", "--endpoint", "tcp://*:5599"], "--allow-remote"),
        (["sim", "serve", "--preset", "nowhere"], "unknown preset"),
        (["sim", "serve", "--endpoint", "tcp://127.0.0.1:*", "--curve", "/nonexistent"], "key"),
        (["conformance", "127.0.0.1:5555"], "must be tcp://"),
        (["replay", "/nonexistent.log"], "No such file"),
        (["replay", "/nonexistent.log", "--tol", "-1"], "--tol"),
        (["drive", "127.0.0.1:5555"], "must be tcp://"),
        (["drive", "tcp://127.0.0.1:5555", "--controller", "nowhere"], "MODULE:FACTORY"),
        (["drive", "tcp://127.0.0.1:5555", "--controller", "drivers.steps:Nope"], "cannot load"),
    ],
)
def test_usage_errors(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_keys_refuse_to_overwrite(tmp_path, capsys):
    assert main(["keys", "generate", str(tmp_path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["server_public"].endswith("server.key")
    assert main(["keys", "generate", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err


def test_the_flood_bench_runs_and_the_bridge_counts_the_strangers_messages():
    """``tribots bench link``'s flood part, short: three processes, and what the bridge dropped
    is the stranger's (nothing here is a timing: the bench's figures are for reading)."""
    from tribots.benchmarks.link import bench_flood

    r = bench_flood(seconds=1.0, rate=2000.0)
    assert r["stranger_offered_per_s"] > 0 and 0 < r["bridge_dropped"]
    assert r["bridge_dropped_share"] <= 1.0  # the bridge dropped only what the stranger sent
    assert r["frames"] > 1 and r["quiet_frames"] > 2
    assert set(r["targets_met"]) == {"interval_p99", "watchdog"}


def test_the_link_bench_reports_its_bare_floor_and_the_ratios():
    """``tribots bench link``, short and on tcp only: every round trip is set beside a bare
    DEALER/ROUTER round trip of the same messages measured in the same run, and the ratios
    and CPU figures are there (nothing here is a timing: the figures are for reading)."""
    from tribots.benchmarks.link import LINK_TARGETS, bench_link

    r = bench_link(samples=60, warmup=10, flood_seconds=None, transports=("tcp",), curves=(False,))
    assert r["headline"] == "tcp"
    for key in ("rtt_us_p50", "rtt_us_p99", "bare_rtt_us_p50", "bare_rtt_us_p99",
                "tcp_bare_rtt_us_max", "cpu_us_per_rtt", "bare_cpu_us_per_rtt"):  # fmt: skip
        assert r[key] > 0, key
    assert r["rtt_p99_over_bare"] == r["rtt_us_p99"] / r["bare_rtt_us_p99"]
    assert r["rtt_p50_over_bare"] == r["tcp_rtt_p50_over_bare"]
    assert r["cpu_over_bare"] == r["tcp_cpu_over_bare"] > 0
    assert r["targets_met"] == {
        "rtt_p99_over_bare": r["rtt_p99_over_bare"] <= LINK_TARGETS["rtt_p99_over_bare_max"]
    }
    assert r["tcp_unanswered"] <= 5 and not any(k.startswith("flood_") for k in r)


def test_a_peer_waited_for_lets_the_caller_keep_reading_its_link():
    """``Peer.wait_ready(meanwhile)`` calls ``meanwhile`` while the child starts: ``bench
    link`` keeps its driver reading while the floor's echo starts (left unread a second, the
    driver's queue filled, ZeroMQ's heartbeat dropped the connection and the next command was
    answered ``hello_required``)."""
    code = "import sys, time; time.sleep(0.3); print('serving on tcp://x:1', file=sys.stderr)"
    calls = []
    with Peer([sys.executable, "-c", code], wait=False) as peer:
        assert peer.wait_ready(lambda: calls.append(time.monotonic())) == "tcp://x:1"
    assert len(calls) >= 5
