"""``tribots replay LOG --serve``: the robot side of a log played into a live controller."""

import threading

import pytest
from logs_support import write_log

from drivers.client import Driver
from drivers.record import Recorder, read_log
from tribots.cli import main
from tribots.core.types import DriveCommand
from tribots.logs.serve import log_bridge, serve

HANG_S = 20.0
"""Guard against a hang only; every wait returns as soon as its event comes."""


def _play(path, realtime: bool):
    log = read_log(path)
    bridge = log_bridge(log, "tcp://127.0.0.1:*", realtime=realtime)
    bound = bridge.open()
    out: dict = {}
    th = threading.Thread(
        target=lambda: out.setdefault("rep", serve(bridge, log, max_seconds=HANG_S)), daemon=True
    )
    th.start()
    frames = []
    d = Driver(bound, name="test").open()
    try:
        while not bridge.backend.done.is_set() and len(frames) < 1000:
            f = d.wait_frame(HANG_S)
            if f is None:
                break
            frames.append(f)
            d.send(DriveCommand(0.1, 0.0), f.sensor.seq)
        welcome = d.welcome
    finally:
        d.close()
    th.join(HANG_S)
    assert not th.is_alive()
    return log, welcome, frames, out["rep"]


@pytest.mark.parametrize("realtime", [False, True])
def test_a_controller_gets_the_logged_frames_in_order(tmp_path, realtime):
    w = write_log(tmp_path / "run.log", frames_per_episode=6)
    log, welcome, frames, rep = _play(w.path, realtime)
    logged = [r["m"] for r in log.records if r["k"] == "frame"]
    assert welcome.name == "fake-sim" and welcome.kind == "sim"
    assert "reset" not in welcome.capabilities  # a log cannot start episodes on request
    assert [f.sensor.t for f in frames] == [m["t"] for m in logged]
    assert [f.sensor.ball for f in frames] == [
        None if m["ball"] is None else tuple(m["ball"]) for m in logged
    ]
    assert [f.episode.outcome for f in frames] == [m["episode"]["outcome"] for m in logged]
    assert rep.frames_sent == rep.frames_in_log == len(logged)
    assert rep.finished and rep.hellos == 1
    if not realtime:  # lockstep: one frame per command, each one answered
        assert rep.commands_received == len(frames)


def test_serve_a_file_that_is_not_a_log_is_one_line(tmp_path, capsys):
    bad = tmp_path / "x.log"
    bad.write_text("nope")
    assert main(["replay", str(bad), "--serve", "tcp://127.0.0.1:*"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "not a tribots log" in err
    assert main(["replay", str(bad), "--realtime"]) == 2
    assert "--serve" in capsys.readouterr().err


def test_serve_a_log_without_a_welcome_or_a_bad_endpoint_is_one_line(tmp_path, capsys):
    empty = tmp_path / "empty.log"
    Recorder(empty, {}).close()  # a header and nothing else
    assert main(["replay", str(empty), "--serve", "tcp://127.0.0.1:*"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(empty) in err and "no welcome" in err
    w = write_log(tmp_path / "run.log", frames_per_episode=3)
    assert main(["replay", str(w.path), "--serve", "tcp://0.0.0.0:5999"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--serve" in err and "loopback" in err
