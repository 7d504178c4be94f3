"""``tribots run``: the full stack (driver, world model, behaviours, driver) over a real link to
``tribots sim serve`` in a child process; recording and replay; the lab protocol; the
simulator never outliving the run (normal end, an exception, Ctrl-C); the robot stopped on
Ctrl-C before the controller exits.

Every child process is stopped in teardown; every wait is bounded.
"""

import contextlib
import csv
import io
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from drivers.process import Peer, sim_serve_argv
from drivers.record import read_log
from drivers.robot.backends import DummyBackend
from drivers.robot.bridge import Bridge
from tribots.cli import main
from tribots.evaluation.lab import CONFIGURATIONS, LAB_RUNS, SPEEDS, lab_runs, state_rows
from tribots.evaluation.run_job import RunOptions, run_job
from tribots.runtime.controller import Controller

CASES = 12
PNG = b"\x89PNG\r\n\x1a\n"


def gone(proc: subprocess.Popen | int, timeout: float = 5.0) -> bool:
    """The process has ended (and, for a child of ours, been reaped)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if isinstance(proc, int):
            try:
                os.kill(proc, 0)
            except ProcessLookupError:
                return True
        elif proc.returncode is not None:
            return True
        time.sleep(0.02)
    return False


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory):
    """One lockstep run through the command line: its JSON, the log it recorded, its pictures."""
    tmp = tmp_path_factory.mktemp("run")
    log = tmp / "run.log"
    argv = ["run", "--lockstep", "--episodes", str(CASES), "--preset", "delay", "--json",
            "--record", str(log), "--out", str(tmp / "pics")]  # fmt: skip
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    assert rc == 0, err.getvalue()
    return json.loads(out.getvalue()), log, tmp / "pics", err.getvalue()


def test_lockstep_full_stack_gives_sensible_outcomes(lockstep_run):
    d, _, _, lines = lockstep_run
    assert d["episodes"] == CASES and len(d["episode_results"]) == CASES
    outcomes = [e["outcome"] for e in d["episode_results"]]
    assert set(outcomes) <= {"intercept", "contact", "timeout"}
    assert d["intercepts"] == outcomes.count("intercept")
    assert d["contacts"] == d["intercepts"] + outcomes.count("contact")
    assert d["intercept"] >= 0.4  # the tree on the compensating world model (~70% here)
    for e in d["episode_results"]:
        assert 0.0 < e["time"] <= 3.0 and e["ticks"] >= 1
        assert sum(e["usage"].values()) == e["ticks"]
    use = d["usage"]["share_of_ticks"]
    assert "learned" in use and math.isclose(sum(use.values()), 1.0)
    assert d["controller_args"]["command_delay_cycles"] == 3  # the delay preset, from welcome
    assert "predicted 160 ms ahead" in d["controller"]
    assert lines.count(f"/{CASES}  ") == CASES  # a live line per episode, on stderr with --json


def test_full_stack_agrees_with_the_in_process_estimate_runner(lockstep_run):
    # same cases, clean sensors: the link changes nothing about the decisions
    from behaviours.config import load_config
    from behaviours.trees import preset_defaults
    from sim import get_preset, make_cases
    from tribots.evaluation.scenario import EstimateSource, run_scenarios

    d = lockstep_run[0]
    p = get_preset("delay")
    r = run_scenarios(
        lambda: load_config(None).build(preset_defaults(p)),
        p,
        make_cases(p, CASES, d["seed"]),
        source=lambda: EstimateSource(noisy=False),
    )
    assert [e["outcome"] for e in d["episode_results"]] == r.outcomes


def test_run_json_keys(lockstep_run):
    d = lockstep_run[0]
    for key in ("backend", "scenario", "preset", "noisy", "seed", "compensation", "endpoint",
                "controller", "controller_args", "episodes", "intercepts", "contacts",
                "timeouts", "intercept", "intercept_ci95", "contact", "contact_ci95",
                "mean_time", "usage", "episode_results", "timing", "robot_stopped", "link",
                "seconds", "pictures", "record", "interrupted", "server_pid"):  # fmt: skip
        assert key in d, key
    t = d["timing"]
    for key in ("mode", "cycles", "overruns", "compute_ms", "compute_ms_p99", "phases_ms"):
        assert key in t, key
    assert set(t["phases_ms"]) == {"receive", "worldmodel", "behaviours", "send"}
    assert t["mode"] == "lockstep" and t["overruns"] == 0 and t["timed_cycles"] > 100
    assert set(d["usage"]) >= {"share_of_ticks", "ticks", "episodes"}
    assert d["interrupted"] is False and d["backend"] == "sim"


def test_normal_end_stops_the_robot_and_the_simulator(lockstep_run):
    d = lockstep_run[0]
    assert d["robot_stopped"] == {
        "brake_sent": True,
        "bye_sent": True,
        "server_saw_bye": True,
        "server_exit_code": 0,
    }
    assert gone(d["server_pid"])


def test_pictures_are_written(lockstep_run):
    d, _, pics, _ = lockstep_run
    assert set(d["pictures"]) == {"trajectories", "timing", "episodes"}
    for name in ("trajectories.png", "timing.png"):
        data = (pics / name).read_bytes()
        assert data[:8] == PNG and len(data) > 5000


def test_episodes_csv_has_a_row_per_episode_beside_the_pictures(lockstep_run):
    d, _, pics, _ = lockstep_run
    with open(pics / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    res = d["episode_results"]
    assert [int(r["episode"]) for r in rows] == list(range(1, len(res) + 1))
    assert [r["outcome"] for r in rows] == [e["outcome"] for e in res]
    assert [float(r["time"]) for r in rows] == pytest.approx([e["time"] for e in res])
    assert [int(r["switches"]) for r in rows] == [e["switches"] for e in res]
    assert {r["case_seed"] for r in rows} == {str(d["seed"])}
    assert [int(r["case_index"]) for r in rows] == [e["index"] for e in res]
    for r, e in zip(rows, res, strict=True):
        top = max(e["usage"], key=e["usage"].get)
        assert r["in_control_most"] == top
        assert float(r[f"share.{top}"]) == pytest.approx(e["usage"][top] / e["ticks"])


def test_the_log_records_the_behaviour_in_control_each_cycle(lockstep_run):
    _, log, _, _ = lockstep_run
    records = read_log(log).records
    cmds = [r["m"] for r in records if r["k"] == "cmd"]
    answered = [m["frame_seq"] for m in cmds if m["frame_seq"] >= 0]
    decisions = [r["m"] for r in records if r["k"] == "decision"]
    assert [m["frame_seq"] for m in decisions] == answered
    assert {m["leaf"] for m in decisions} >= {"learned"}
    started = [m for m in decisions if m["event"] != "kept"]
    assert started and all(m["reason"] and m["path"][-1] == m["leaf"] for m in started)


def test_recorded_run_replays_without_differences(lockstep_run, capsys):
    d, log, _, _ = lockstep_run
    rec = read_log(log)
    meta = rec.header["meta"]
    assert meta["controller"] == "tribots.runtime.controller:controller_step"
    assert meta["controller_args"] == d["controller_args"]
    kinds = [r["k"] for r in rec.records]
    assert kinds.count("reset") == CASES and kinds.count("cmd") > 100
    assert main(["replay", str(log), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["differ"] == 0 and rep["compared"] >= kinds.count("cmd") - 2
    # a controller that is not the recorded one is caught
    assert main(["replay", str(log), "--controller", "drivers.steps:Hold"]) == 1
    capsys.readouterr()


def test_the_simulator_is_gone_after_an_exception(monkeypatch):
    procs = []
    calls = {"n": 0}
    real = Controller.decide

    def failing(self, world):
        calls["n"] += bool(procs)  # counting from when the simulator runs
        if calls["n"] == 30:
            raise RuntimeError("a behaviour bug")
        return real(self, world)

    monkeypatch.setattr(Controller, "decide", failing)
    opts = RunOptions(lockstep=True, episodes=3, out=None)
    with pytest.raises(RuntimeError, match="a behaviour bug"):
        run_job(opts, say=lambda s: None, on_server=procs.append)
    assert len(procs) == 1 and gone(procs[0]) and procs[0].returncode == 0


# ---------------------------------------------------------------- the lab protocol


def test_lab_protocol_definition():
    runs = lab_runs()
    assert len(runs) == LAB_RUNS == 30
    assert SPEEDS == (0.0, 1.0, 2.0) and len(CONFIGURATIONS) == 3
    assert {r.speed for r in runs} == set(SPEEDS)
    for c in CONFIGURATIONS:
        mine = [r for r in runs if r.configuration == c.name]
        assert len(mine) == 10
        assert sorted({r.speed for r in mine}) == list(SPEEDS)
    # the first nine runs are the 3 x 3 grid
    assert {(r.configuration, r.speed) for r in runs[:9]} == {
        (c.name, v) for c in CONFIGURATIONS for v in SPEEDS
    }
    for r in runs:
        x, y, vx, vy = r.ball
        assert r.robot[:2] == (0.0, 0.0) and r.robot[3:] == (0.0, 0.0, 0.0)
        assert math.isclose(r.robot[2], math.atan2(y, x))  # facing the ball
        assert abs(math.hypot(vx, vy) - r.speed) <= 0.05 * r.speed + 1e-12  # the ramp's spread
        c = next(c for c in CONFIGURATIONS if c.name == r.configuration)
        assert math.hypot(x - c.ball[0], y - c.ball[1]) <= 0.05 * math.sqrt(2) + 1e-12
        if r.speed:  # a rolling ball comes towards the robot, inside the working area
            assert vx * -x + vy * -y > 0
            assert 1.0 <= math.hypot(x, y) <= 3.0
    assert lab_runs() == runs and lab_runs(seed=1) != runs  # seeded
    assert state_rows(runs).shape == (30, state_rows(runs[:1]).shape[1])


def test_lab_scenario_through_the_stack_and_on_the_truth(capsys, tmp_path):
    rc = main(["run", "--scenario", "lab", "--lockstep", "--episodes", "9", "--json",
               "--no-plots"])  # fmt: skip
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["scenario"] == "lab" and d["preset"] == "delay" and d["noisy"] is True
    assert "learned alone" in d["controller"]
    res = d["episode_results"]
    assert [(e["configuration"], e["speed"]) for e in res] == [
        (r.configuration, r.speed) for r in lab_runs(9)
    ]
    tr = d["truth_runs"]
    assert set(tr) == {"truth", "truth_at_command_time"}
    for r in tr.values():
        assert len(r["outcomes"]) == 9 and 0 <= r["intercepts"] <= r["contacts"] <= 9


# ---------------------------------------------------------------- Ctrl-C, a real SIGINT


def _start_run(*argv: str) -> subprocess.Popen:
    """``tribots run ...`` as a child in its own process group (as a shell runs it)."""
    return subprocess.Popen(
        [sys.executable, "-m", "tribots.cli", "run", *argv],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


def _ctrl_c_after_first_episode(p: subprocess.Popen, timeout: float = 60.0) -> tuple[str, str]:
    """Wait for the first episode's line, then Ctrl-C (SIGINT to the process group, as a
    terminal does); the run's (stdout, stderr)."""
    lines: list[str] = []
    seen = threading.Event()

    def read() -> None:
        for line in p.stderr:
            lines.append(line)
            if "/50  " in line:
                seen.set()

    th = threading.Thread(target=read, daemon=True)
    th.start()
    try:
        assert seen.wait(timeout), "".join(lines)
        os.killpg(p.pid, signal.SIGINT)
        out, _ = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(10)
    th.join(5)
    return out, "".join(lines)


def test_ctrl_c_stops_the_robot_and_reaps_the_simulator(tmp_path):
    p = _start_run("--episodes", "50", "--json", "--out", str(tmp_path))
    out, err = _ctrl_c_after_first_episode(p)
    assert p.returncode == 130, err
    d = json.loads(out)
    assert d["interrupted"] is True
    assert d["robot_stopped"]["brake_sent"] and d["robot_stopped"]["bye_sent"]
    assert d["robot_stopped"]["server_saw_bye"]  # the simulator took the bye before it ended
    assert 1 <= d["episodes"] < 50
    assert gone(d["server_pid"])
    assert "Traceback" not in err


def test_ctrl_c_against_a_running_robot_side_sends_it_the_bye():
    with Peer(sim_serve_argv("tcp://127.0.0.1:*", mode="realtime"), ready_timeout=60) as sim:
        p = _start_run("--backend", sim.endpoint, "--episodes", "50", "--no-plots", "--json")
        out, err = _ctrl_c_after_first_episode(p)
        assert p.returncode == 130, err
        d = json.loads(out)
        assert d["interrupted"] and d["robot_stopped"] == {"brake_sent": True, "bye_sent": True}
        assert any("said bye; motors stop" in line for line in sim.lines)
        assert sim.proc.poll() is None  # not ours to stop


# ---------------------------------------------------------------- a robot: no episodes


def test_free_run_against_a_robot_bridge():
    b = Bridge(DummyBackend(), "tcp://127.0.0.1:*", mode="realtime")
    endpoint = b.open()
    stop = threading.Event()
    th = threading.Thread(target=b.run, kwargs={"stop": stop, "max_seconds": 30}, daemon=True)
    th.start()
    try:
        d = run_job(RunOptions(backend=endpoint, seconds=1.0, out=None), say=lambda s: None)
    finally:
        stop.set()
        th.join(5)
        b.close()
    assert d["free_run"] and d["robot_side"]["kind"] == "robot"
    assert 15 <= d["timing"]["cycles"] <= 30  # one second of 40 ms cycles
    assert b.counts["bye"] == 1 and b.counts["cmd"] >= 15
    assert d["robot_stopped"] == {"brake_sent": True, "bye_sent": True}


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--episodes", "0"], "--episodes"),
        (["--backend", "localhost:5555"], "--backend"),
        (["--backend", "tcp://127.0.0.1:5555", "--lockstep"], "--lockstep"),
        (["--policy", "/nonexistent.policy"], "no such policy file"),
        (["--config", "/nonexistent.toml"], "no such tree file"),
        (["--preset", "nowhere"], "unknown preset"),
    ],
)
def test_usage_errors(argv, message, capsys):
    assert main(["run", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_record_refuses_to_overwrite(tmp_path, capsys):
    log = tmp_path / "old.log"
    log.write_bytes(b"x")
    assert main(["run", "--record", str(log)]) == 2
    assert "exists" in capsys.readouterr().err
    assert Path(log).read_bytes() == b"x"


def test_truth_at_command_time_is_the_state_when_the_command_acts():
    from sim import Episode, get_preset, make_cases
    from sim.truth import world_state_from_row
    from tribots.evaluation.scenario import CommandTimeTruthSource

    src = CommandTimeTruthSource()
    for name, ahead in (("delay", 3), ("lattice", 0)):
        p = get_preset(name)
        ep = Episode(p, make_cases(p, 1, 5)[0])
        predicted, actual = [], []
        for k in range(20):
            predicted.append(src.world(ep))
            actual.append(world_state_from_row(ep.state, ep.cycle * 0.04))
            ep.step(2.0 * math.cos(k), 2.0 * math.sin(k))  # commands in flight of all kinds
            if ep.done:
                break
        assert len(actual) > ahead + 5
        # what was predicted at cycle k is what the robot and ball are at cycle k + delay
        for w, a in zip(predicted, actual[ahead:], strict=False):
            assert w.t == pytest.approx(a.t)
            assert (w.robot.x, w.robot.y, w.robot.vx, w.ball.x) == pytest.approx(
                (a.robot.x, a.robot.y, a.robot.vx, a.ball.x), abs=1e-12
            )


# ---------------------------------------------------------------- a simulator killed mid-run


def test_run_survives_a_killed_and_restarted_simulator(tmp_path, capsys):
    """SIGKILL of ``tribots sim serve`` in the second episode, restarted on the same endpoint
    once the run has said the link is lost: the run brakes, says so once, waits, redoes the
    cut episode and ends with all of them. Every wait is for an event, with a long timeout."""
    n = 4
    log = tmp_path / "run.log"
    argv = sim_serve_argv("tcp://127.0.0.1:*", mode="realtime")
    sims = [Peer(argv, ready_timeout=120)]
    try:
        endpoint = sims[0].endpoint
        p = _start_run("--backend", endpoint, "--episodes", str(n), "--json", "--no-plots",
                       "--record", str(log), "--reconnect-seconds", "120")  # fmt: skip
        lines: list[str] = []
        first, lost = threading.Event(), threading.Event()

        def read() -> None:
            for line in p.stderr:
                lines.append(line)
                if f"1/{n}  " in line:
                    first.set()
                if line.startswith("link lost"):
                    lost.set()

        th = threading.Thread(target=read, daemon=True)
        th.start()
        try:
            assert first.wait(120), "".join(lines)  # episode 2 has just begun
            sims[0].kill()
            assert lost.wait(120), "".join(lines)  # said once the silence limit passed
            sims.append(Peer(sim_serve_argv(endpoint, mode="realtime"), ready_timeout=120))
            out, _ = p.communicate(timeout=300)
        finally:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(10)
        th.join(5)
    finally:
        for s in sims:
            s.stop()
    err = "".join(lines)
    assert p.returncode == 0, err
    d = json.loads(out)
    assert d["episodes"] == n and [e["index"] for e in d["episode_results"]] == list(range(n))
    assert d["episodes_redone"] == 1 and d["link"]["lost"] == 1
    assert err.count("link lost") == 1 and "retrying for" in err and "Traceback" not in err
    assert any("said bye" in line for line in sims[1].lines)  # the new simulator saw the end
    # every frame the link delivered is in the log, and the log replays without differences
    kinds = [r["k"] for r in read_log(log).records]
    assert kinds.count("frame") + kinds.count("frame_skipped") == (
        d["link"]["frames"] + d["link"]["superseded"]
    )
    assert kinds.count("welcome") >= 2
    assert main(["replay", str(log), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["differ"] == 0 and rep["compared"] > 50


# ---------------------------------------------------------------- behaviours that raise

RAISING_TREE = """
[tree]
options = ["bad_inv", "bad_com", "bad_gain", "bad_cmd", "bad_lose", "catch", "stop"]
[behaviours.bad_inv]
type = "raising"
hook = "invocation"
[behaviours.bad_com]
type = "raising"
hook = "commitment"
[behaviours.bad_gain]
type = "raising"
hook = "gain_control"
[behaviours.bad_cmd]
type = "raising"
hook = "command"
[behaviours.bad_lose]
type = "raising"
hook = "lose_control"
com = false       # gives up after one tick: taking control away raises
[behaviours.catch]
type = "catch"
max_angle = 180.0
"""


def test_a_plugin_raising_in_each_hook_leaves_the_robot_driving_under_catch(tmp_path, monkeypatch):
    """Through the whole stack (a lockstep run against the simulator): five plug-ins above
    catch, each raising in another hook, each held out 100 s after it raised (so once per
    episode: a new episode builds a new tree, the count goes on). The controller never dies;
    the robot reaches the ball under catch; the run's summary counts each behaviour."""
    from behaviours import registry
    from tribots.cli.run import summary_text

    monkeypatch.setitem(registry.BUILTINS, "raising", "behaviours.testing:Raising")
    tree = tmp_path / "raising.toml"
    text = RAISING_TREE.replace('hook = "', 'hold_out = 100.0\nhook = "')
    tree.write_text(text)
    opts = RunOptions(lockstep=True, episodes=2, out=None, tree=str(tree), preset="lattice")
    d = run_job(opts, say=lambda s: None, warn=lambda s: None)
    assert d["behaviour_failures"] == {
        "bad_inv": 2, "bad_com": 2, "bad_gain": 2, "bad_cmd": 2, "bad_lose": 2
    }  # fmt: skip
    assert len(d["episode_results"]) == 2
    for e in d["episode_results"]:
        assert e["outcome"] in ("intercept", "contact")
        # two ticks an episode go to a plug-in before it raises (bad_com, bad_lose): the rest
        # is catch's
        assert e["usage"]["catch"] >= sum(e["usage"].values()) - 2
    text = summary_text(d)
    assert "behaviours that raised (each a failed check, traceback logged): bad_inv 2" in text


def test_a_plugin_commanding_nan_leaves_the_robot_driving_under_catch(tmp_path, monkeypatch):
    """Through the whole stack: a non-interruptible plug-in above catch whose every command
    is NaN. Before verification the robot stopped every tick while it kept control; now its
    command is rejected each tick and the episodes go as the tree without it plays them."""
    from behaviours import registry

    monkeypatch.setitem(registry.BUILTINS, "bad_command", "behaviours.testing:BadCommand")
    tail = "[behaviours.catch]\ntype = 'catch'\nmax_angle = 180.0\n"
    trees = {
        "nan": "[tree]\noptions = ['nan', 'catch', 'stop']\n"
        "[behaviours.nan]\ntype = 'bad_command'\nfault = 'nan'\nnon_interruptible = true\n",
        "plain": "[tree]\noptions = ['catch', 'stop']\n",
    }
    runs = {}
    for name, text in trees.items():
        tree = tmp_path / f"{name}.toml"
        tree.write_text(text + tail)
        opts = RunOptions(lockstep=True, episodes=2, out=None, tree=str(tree), preset="lattice")
        runs[name] = run_job(opts, say=lambda s: None, warn=lambda s: None)
    got, plain = runs["nan"]["episode_results"], runs["plain"]["episode_results"]
    assert len(got) == 2
    for e, p in zip(got, plain, strict=True):
        assert e["outcome"] in ("intercept", "contact")
        assert "nan" not in e["usage"] and e["usage"]["catch"] > 0.9 * sum(e["usage"].values())
        assert (e["outcome"], e["time"], e["usage"]) == (p["outcome"], p["time"], p["usage"])
    assert runs["nan"]["behaviour_failures"] == {}  # a rejected command is not an exception
