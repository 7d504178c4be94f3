"""``tribots replay LOG --view``, the server side: a recorded run re-run through its
controller step by step beside the log's own records, served with a slider that seeks; seeks
out of range are clamped and counted, anything else is answered with nothing and counted."""

import json
import math
import os
import signal
import subprocess
import sys
import threading

import pytest
from websockets.sync.client import connect

from drivers.record import read_log
from tribots.cli import main
from tribots.runtime.controller import controller_step
from tribots.view.recorded import load_recorded
from tribots.view.server import ViewServer
from tribots.view.sources import ReplaySource, seek_index


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    """A two-episode lockstep run's link log (``tribots run --record``)."""
    d = tmp_path_factory.mktemp("replay-view")
    log = d / "run.log"
    out = subprocess.run(
        [sys.executable, "-m", "tribots.cli", "run", "--lockstep", "--episodes", "2",
         "--record", str(log), "--no-plots", "--out", str(d / "out")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    return log


def controller_of(log):
    return controller_step(**read_log(log).header["meta"]["controller_args"])


@pytest.fixture(scope="module")
def recorded(run_log):
    return load_recorded(str(run_log), controller_of(run_log))


def fed_frames(log):
    """The log's frame records the replay feeds (those after the episode's reset)."""
    return [r["m"] for r in read_log(log).records if r["k"] == "frame"]


def test_each_step_is_the_logged_frame_and_decides_as_the_run_did(run_log, recorded):
    frames = fed_frames(run_log)
    ss, rec = recorded.snapshots, recorded.recorded
    assert len(ss) == len(rec) == recorded.report.frames == len(frames) > 50
    assert recorded.report.differences == [] and recorded.truncated == 0
    for s, r, m in zip(ss, rec, frames, strict=True):
        assert s.frame.sensor.seq == m["seq"] and s.frame.sensor.t == m["t"]
        assert list(s.frame.truth.robot) == pytest.approx(m["truth"]["robot"])
        if r is not None:  # the idle frame before the first reset, an episode's last: none
            assert r["frame_seq"] == m["seq"] and r["leaf"] == s.leaf
            assert r["cmd"]["brake"] == s.cmd.brake
            if not s.cmd.brake:
                assert (r["cmd"]["ax"], r["cmd"]["ay"]) == pytest.approx((s.cmd.ax, s.cmd.ay))
        assert s.world is not None and s.trace is not None and s.root is not None
    # none for the idle frames before the first reset (one or two: the controller's first
    # command may answer the simulator's first frame before the reset is sent) and for each
    # of the two episodes' last frames
    records = read_log(run_log).records
    first_reset = next(i for i, r in enumerate(records) if r["k"] == "reset")
    idle = sum(r["k"] == "frame" for r in records[:first_reset])
    assert 1 <= idle <= 2
    assert [i for i, r in enumerate(rec) if r is None][:idle] == list(range(idle))
    assert sum(r is None for r in rec) == idle + 2
    # a new tree each episode: the idle frame's, then the run's two
    roots = [i for i, s in enumerate(ss) if i == 0 or s.root is not ss[i - 1].root]
    assert len(roots) == 3


def test_a_long_log_shows_its_first_frames(run_log):
    r = load_recorded(str(run_log), controller_of(run_log), max_frames=10)
    assert len(r.snapshots) == len(r.recorded) == 10
    assert r.truncated == r.report.frames - 10 > 0


@pytest.mark.parametrize(
    ("msg", "want"),
    [
        ({"seek": 0}, (0, False)),
        ({"seek": 9}, (9, False)),
        ({"seek": 10}, (9, True)),
        ({"seek": -1}, (0, True)),
        ({"seek": 10**400}, (9, True)),
        ({"seek": -(10**400)}, (0, True)),
        ({"seek": 1.0}, None),
        ({"seek": math.inf}, None),
        ({"seek": "3"}, None),
        ({"seek": True}, None),
        ({"seek": None}, None),
        ({"seek": [3]}, None),
        ({}, None),
        ([{"seek": 3}], None),
        ("seek", None),
        (None, None),
    ],
)
def test_a_seek_is_an_integer_clamped_to_the_frames(msg, want):
    assert seek_index(msg, 10) == want


def test_a_seek_to_another_episode_sends_its_tree_first(recorded):
    src = ReplaySource(recorded.snapshots, {}, recorded.recorded)
    ss = recorded.snapshots
    second = next(i for i in range(1, len(ss)) if ss[i].root is not ss[i - 1].root)
    session = {}
    assert [k for k, _ in src.hello(session)] == ["tree", "replay", "tick"]
    assert [k for k, _ in src.request({"seek": second - 1}, session)] == ["tick"]
    got = src.request({"seek": second}, session)
    assert [k for k, _ in got] == ["tree", "tick"]
    assert [k for k, _ in src.request({"seek": second}, session)] == ["tick"]
    assert [k for k, _ in src.request({"seek": 0}, session)] == ["tree", "tick"]
    assert src.counts() == {"seeks": 4, "seeks_clamped": 0}


def test_the_server_answers_seeks_and_counts_the_bad_and_the_clamped(recorded):
    src = ReplaySource(recorded.snapshots, {"what": "test"}, recorded.recorded)
    n = len(recorded.snapshots)
    with ViewServer(src, port=0) as server, connect(server.url.replace("http", "ws") + "ws") as c:
        kinds = [json.loads(c.recv(timeout=30))["type"] for _ in range(3)]
        assert kinds == ["tree", "replay", "tick"]

        def seek(raw):
            c.send(raw)
            while True:
                m = json.loads(c.recv(timeout=30))
                if m["type"] == "tick":
                    return m

        m = seek(json.dumps({"seek": 7}))
        assert m["index"] == 7 and m["t"] == recorded.snapshots[7].frame.sensor.t
        assert m["recorded"]["leaf"] == m["leaf"] == recorded.snapshots[7].leaf
        for bad in ("not json", '{"seek": "7"}', '{"seek": 7.5}', '{"seek": 1e999}', "[1]"):
            c.send(bad)
        assert seek(json.dumps({"seek": 10**300}))["index"] == n - 1  # after the bad ones
        assert seek(json.dumps({"seek": -5}))["index"] == 0
        st = server.stats()
    assert st["bad_messages"] == 5 and st["seeks"] == 3 and st["seeks_clamped"] == 2


def test_replay_view_options_are_checked_first(capsys, run_log):
    assert main(["replay", str(run_log), "--view", "--serve", "tcp://127.0.0.1:0"]) == 2
    assert "pick one" in capsys.readouterr().err
    assert main(["replay", str(run_log), "--view-port", "0"]) == 2
    assert "go with --view" in capsys.readouterr().err
    assert main(["replay", str(run_log), "--view", "--view-port", "65536"]) == 2
    capsys.readouterr()


def test_tribots_replay_view_serves_until_ctrl_c(run_log):
    p = subprocess.Popen(
        [sys.executable, "-m", "tribots.cli", "replay", str(run_log), "--view",
         "--view-port", "0", "--json"],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True, env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    url: list[str] = []
    seen = threading.Event()

    def read():
        for line in p.stderr:
            if line.startswith("view: http"):
                url.append(line.split()[1])
                seen.set()

    threading.Thread(target=read, daemon=True).start()
    try:
        assert seen.wait(120)
        assert url[0].startswith("http://127.0.0.1:")
        with connect(url[0].replace("http", "ws") + "ws", open_timeout=30) as c:
            meta = [json.loads(c.recv(timeout=30)) for _ in range(3)][1]
            assert meta["type"] == "replay" and meta["frames"] == len(fed_frames(run_log))
            c.send(json.dumps({"seek": 3}))
            while (m := json.loads(c.recv(timeout=30)))["type"] != "tick":
                pass
            assert m["index"] == 3
        os.killpg(p.pid, signal.SIGINT)
        out, _ = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(10)
    assert p.returncode == 0
    d = json.loads(out)
    assert d["frames"] == meta["frames"] and d["decisions_differ"] == 0
    assert d["view"]["seeks"] == 1 and d["view"]["connected"] == 1
