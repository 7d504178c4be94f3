"""``tribots robot check``: the guided check of a robot on blocks, against the fake board on a
pseudo-terminal pair through the real serial code path (``SerialMotorBoard`` on the pty's slave,
as tests/test_serial_board.py does), the fake board playing a healthy or a miswired robot.

No test waits in real time: the check's clock is a fake one that its sleeps advance; the board's
replies have a generous reply timeout as a hang guard only."""

import json
import math
import os
import signal
import sys
from types import SimpleNamespace

import pytest

pytest.importorskip("serial")

from drivers.robot import check as chk  # noqa: E402
from drivers.robot.check import (  # noqa: E402
    OFF_AXIS_MAX,
    SCALE_OK,
    STILL_FRACTION,
    judge_body,
    judge_wheel,
    plan,
    run_check,
)
from drivers.robot.description import loads_robot  # noqa: E402
from drivers.robot.fakeboard import FakeBoard, PtyBoard  # noqa: E402
from drivers.robot.serialboard import SerialMotorBoard  # noqa: E402
from tribots.cli import main  # noqa: E402

ROBOT_TOML = """
name = "on-blocks"
[wheels]
angles_deg = [60.0, 180.0, 300.0]
base_radius_m = 0.2
wheel_radius_m = 0.04
signs = [1, -1, 1]
speed_max_rad_s = 80.0
[board]
port = "/dev/null-not-used"       # every test gives the fake board's pty with --port
reply_timeout_ms = 1000.0         # a hang guard: a reply on a loaded host is never late
stop_after_ms = 150.0
"""
ROBOT = loads_robot(ROBOT_TOML)
KIN = ROBOT.kinematics
EPS = 1e-6


class FakeTime:
    """The check's clock: ``sleep`` advances it at once; ``on_sleep`` may interrupt."""

    def __init__(self) -> None:
        self.t = 1000.0
        self.sleeps = 0
        self.on_sleep = None

    def monotonic(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.sleeps += 1
        if self.on_sleep is not None:
            self.on_sleep(self)
        self.t += dt


@pytest.fixture
def fake_time(monkeypatch):
    ft = FakeTime()
    monkeypatch.setattr(chk, "time", SimpleNamespace(monotonic=ft.monotonic, sleep=ft.sleep))
    return ft


@pytest.fixture
def robot_file(tmp_path):
    p = tmp_path / "robot.toml"
    p.write_text(ROBOT_TOML)
    return p


def on_pty(response=(1.0, 1.0, 1.0)) -> PtyBoard:
    return PtyBoard(FakeBoard(wheel_response=response))


def run_cli(robot_file, pty, *extra):
    return main(["robot", "check", "--robot", str(robot_file), "--port", pty.port,
                 "--seconds", "0.2", *extra])  # fmt: skip


def check_json(capsys, robot_file, response):
    with on_pty(response) as pty:
        code = run_cli(robot_file, pty, "--yes-the-robot-is-on-blocks", "--json")
        assert pty.board.speeds == (0.0, 0.0, 0.0) and pty.board.last_drive == "X"
    d = json.loads(capsys.readouterr().out)
    return code, {s["step"]: s for s in d["steps"]}, d


# ------------------------------------------------------------------ through the board


def test_a_correct_robot_passes_every_step_and_ends_stopped(capsys, robot_file, fake_time):
    with on_pty() as pty:
        assert run_cli(robot_file, pty, "--yes-the-robot-is-on-blocks") == 0
        board = pty.board
        assert board.speeds == (0.0, 0.0, 0.0) and board.last_drive == "X"
        assert board.timeout_s == pytest.approx(0.15)  # the file's stop_after_ms, set first
        assert board.counts["setpoints"] > 0
    out = capsys.readouterr().out.splitlines()
    verdicts = [line for line in out if ": commanded " in line]
    assert len(verdicts) == 6 and all(line.endswith(": ok") for line in verdicts)
    assert "wheel 2: commanded -2.00 rad/s, measured -2.00 rad/s: ok" in verdicts  # sign -1
    assert out[-1] == "all 6 steps ok"


def test_json_has_each_steps_figures_and_verdict(capsys, robot_file, fake_time):
    code, steps, d = check_json(capsys, robot_file, (1.0, 1.0, 1.0))
    assert code == 0 and d["ok"] and d["stopped_wheels_rad_s"] == [0.0, 0.0, 0.0]
    assert list(steps) == ["wheel 1", "wheel 2", "wheel 3", "forward", "sideways", "turn"]
    assert d["tolerances"] == {"scale": list(SCALE_OK), "still_fraction": STILL_FRACTION,
                               "off_axis_max": OFF_AXIS_MAX}  # fmt: skip
    fwd = steps["forward"]
    assert fwd["commanded_body"]["vx"] > 0 and fwd["commanded_body"]["vy"] == 0.0
    assert fwd["odometry_body"]["vx"] == pytest.approx(fwd["commanded_body"]["vx"], rel=1e-3)
    assert max(abs(w) for w in fwd["commanded_wheels_rad_s"]) == pytest.approx(2.0)
    assert steps["turn"]["odometry_body"]["omega"] > 0


def test_an_inverted_wheel_is_the_wrong_sign_and_fails_the_body_steps_that_use_it(
    capsys, robot_file, fake_time
):
    code, steps, d = check_json(capsys, robot_file, (1.0, -1.0, 1.0))
    assert code == 1 and not d["ok"]
    assert steps["wheel 2"]["problems"][0].startswith("WRONG SIGN")
    assert steps["wheel 1"]["ok"] and steps["wheel 3"]["ok"]
    # forward does not turn wheel 2 (it rolls along x at 180 degrees); the other two do
    assert steps["forward"]["ok"]
    assert not steps["sideways"]["ok"] and not steps["turn"]["ok"]
    assert "from wheel 2" in steps["turn"]["problems"]
    assert "failed: wheel 2, sideways, turn" in d["summary"]


def test_an_inverted_wheel_reads_as_one_line_naming_it(capsys, robot_file, fake_time):
    with on_pty((-1.0, 1.0, 1.0)) as pty:
        assert run_cli(robot_file, pty, "--yes-the-robot-is-on-blocks") == 1
    out = capsys.readouterr().out
    assert "wheel 1: commanded +2.00 rad/s, measured -2.00 rad/s: WRONG SIGN" in out
    assert "forward: commanded vx " in out and "WRONG WAY" in out


@pytest.mark.parametrize("gain", [0.7, 1.3])
def test_a_wheel_off_scale_by_30_percent_is_reported_as_scale(capsys, robot_file, fake_time, gain):
    code, steps, _ = check_json(capsys, robot_file, (1.0, 1.0, gain))
    assert code == 1
    assert steps["wheel 3"]["problems"] == [steps["wheel 3"]["problems"][0]]
    assert steps["wheel 3"]["problems"][0].startswith(f"WRONG SCALE ({gain:.2f}x")
    assert steps["wheel 3"]["ratio"] == pytest.approx(gain, abs=1e-3)
    assert steps["wheel 1"]["ok"] and steps["wheel 2"]["ok"]


@pytest.mark.parametrize("gain", [0.85, 1.15])
def test_a_wheel_off_scale_by_15_percent_passes(capsys, robot_file, fake_time, gain):
    code, steps, _ = check_json(capsys, robot_file, (gain, 1.0, 1.0))
    assert code == 0
    assert all(s["ok"] for s in steps.values())
    assert steps["wheel 1"]["ratio"] == pytest.approx(gain, abs=1e-3)


def test_a_dead_wheel_did_not_turn(capsys, robot_file, fake_time):
    code, steps, _ = check_json(capsys, robot_file, (1.0, 1.0, 0.0))
    assert code == 1
    assert steps["wheel 3"]["problems"][0].startswith("DID NOT TURN")
    assert steps["wheel 3"]["measured_wheels_rad_s"] == [0.0, 0.0, 0.0]
    for body in ("forward", "sideways", "turn"):  # wheel 3 takes part in every body motion
        assert not steps[body]["ok"] and "from wheel 3" in steps[body]["problems"]


# ------------------------------------------------------------------ refusing, stopping


def test_without_the_flag_and_not_on_a_terminal_it_refuses_and_sends_nothing(
    capsys, robot_file, monkeypatch
):
    monkeypatch.setattr(sys, "stdin", SimpleNamespace(isatty=lambda: False))
    with on_pty() as pty:
        assert run_cli(robot_file, pty) == 2
        assert pty.board.counts["lines"] == 0 and pty.board.counts["setpoints"] == 0
    cap = capsys.readouterr()
    assert cap.out == ""
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and "refused" in err[0] and "--yes-the-robot-is-on-blocks" in err[0]


ANSWERS = [("y\n", True), ("YES\n", True), ("\n", False), ("n\n", False), ("yep\n", False),
           ("", False)]  # fmt: skip


@pytest.mark.parametrize("answer, runs", ANSWERS)
def test_on_a_terminal_it_asks_and_only_yes_runs(
    capsys, robot_file, monkeypatch, fake_time, answer, runs
):
    monkeypatch.setattr(sys, "stdin", SimpleNamespace(isatty=lambda: True,
                                                      readline=lambda: answer))  # fmt: skip
    with on_pty() as pty:
        assert run_cli(robot_file, pty) == (0 if runs else 2)
        assert (pty.board.counts["setpoints"] > 0) == runs
    cap = capsys.readouterr()
    assert "Is the robot on blocks, wheels free? [y/N]" in cap.err


class FailingBoard:
    """The serial board, with its ``calls``-th wheel-speed read raising ``error``."""

    def __init__(self, board: SerialMotorBoard, calls: int, error: BaseException) -> None:
        self.board, self.left, self.error = board, calls, error

    def set_wheel_speeds(self, speeds):
        self.board.set_wheel_speeds(speeds)

    def wheel_speeds(self):
        self.left -= 1
        if self.left == 0:
            raise self.error
        return self.board.wheel_speeds()

    def stop(self):
        self.board.stop()


@pytest.mark.parametrize("error", [RuntimeError("injected"), KeyboardInterrupt()])
def test_the_wheels_are_stopped_when_a_step_raises(fake_time, error):
    with on_pty() as pty:
        serial = SerialMotorBoard(pty.port, reply_timeout=1.0)
        try:
            with pytest.raises(type(error)):
                run_check(FailingBoard(serial, 8, error), KIN, seconds=0.2)
            assert pty.board.speeds == (0.0, 0.0, 0.0) and pty.board.last_drive == "X"
            assert pty.board.counts["setpoints"] >= 7  # it was mid-step, wheels turning
        finally:
            serial.close()


def test_sigterm_during_the_check_stops_the_wheels(capsys, robot_file, fake_time):
    def terminate(ft):
        if ft.sleeps == 10:
            os.kill(os.getpid(), signal.SIGTERM)

    fake_time.on_sleep = terminate
    before = signal.getsignal(signal.SIGTERM)
    with on_pty() as pty:
        assert run_cli(robot_file, pty, "--yes-the-robot-is-on-blocks") == 130
        assert pty.board.speeds == (0.0, 0.0, 0.0) and pty.board.last_drive == "X"
    assert signal.getsignal(signal.SIGTERM) is before
    assert "interrupted" in capsys.readouterr().err


def test_no_board_a_bad_file_and_a_speed_above_the_limit_are_one_line(capsys, robot_file, tmp_path):
    with on_pty() as pty:
        pty.board.mode = "wrong_device"
        assert run_cli(robot_file, pty, "--yes-the-robot-is-on-blocks") == 2
    assert "not a tribots motor board" in capsys.readouterr().err
    missing = ["robot", "check", "--robot", str(robot_file), "--port", str(tmp_path / "ttyNONE"),
               "--yes-the-robot-is-on-blocks"]  # fmt: skip
    assert main(missing) == 2
    assert "cannot open the motor board's port" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(ROBOT_TOML.replace("signs", "sings"))
    assert main(["robot", "check", "--robot", str(bad), "--yes-the-robot-is-on-blocks"]) == 2
    assert "wheels.sings: unknown key" in capsys.readouterr().err
    fast = ["robot", "check", "--robot", str(robot_file), "--speed", "80.5",
            "--yes-the-robot-is-on-blocks"]  # fmt: skip
    assert main(fast) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "wheels.speed_max_rad_s" in err


# ------------------------------------------------------------------ the verdicts, at their bounds


def test_the_plan_signs_each_wheel_to_push_counter_clockwise_and_caps_the_body_steps():
    steps = plan(KIN, 2.0)
    assert [s.setpoints for s in steps[:3]] == [(2.0, 0, 0), (0, -2.0, 0), (0, 0, 2.0)]
    for s in steps[3:]:
        assert max(abs(w) for w in s.setpoints) == pytest.approx(2.0)
        assert KIN.wheel_speeds(*s.body) == pytest.approx(s.setpoints)
        assert s.body[s.axis] > 0 and sum(1 for x in s.body if x != 0) == 1
    with pytest.raises(ValueError):
        plan(KIN, math.nan)


WHEEL1 = plan(KIN, 2.0)[0]


def measured(turned: float, other: float = 0.0):
    return (turned, other, 0.0)


@pytest.mark.parametrize("ratio, ok", [
    (SCALE_OK[0] - EPS, False), (SCALE_OK[0] + EPS, True),
    (SCALE_OK[1] - EPS, True), (SCALE_OK[1] + EPS, False),
])  # fmt: skip
def test_the_scale_band_just_inside_and_just_outside(ratio, ok):
    v = judge_wheel(WHEEL1, measured(2.0 * ratio))
    assert v.ok is ok
    assert ok or v.problems[0].startswith("WRONG SCALE")


def test_a_wheel_is_dead_at_the_still_fraction_and_turning_just_above():
    still = STILL_FRACTION * 2.0
    assert judge_wheel(WHEEL1, measured(still)).problems[0].startswith("DID NOT TURN")
    assert judge_wheel(WHEEL1, measured(still + EPS)).problems[0].startswith("WRONG SCALE")
    assert judge_wheel(WHEEL1, measured(-still - EPS)).problems[0].startswith("WRONG SIGN")


def test_another_wheel_is_still_up_to_the_still_fraction():
    still = STILL_FRACTION * 2.0
    assert judge_wheel(WHEEL1, measured(2.0, -still)).ok
    v = judge_wheel(WHEEL1, measured(2.0, -still - EPS))
    assert not v.ok and v.problems == [f"WHEEL 2 TURNED TOO ({-still - EPS:+.2f} rad/s; "
                                       "channels swapped or crossed wiring?)"]  # fmt: skip


def test_no_reading_is_a_failure_not_a_verdict():
    v = judge_wheel(WHEEL1, (math.nan,) * 3)
    assert v.problems[0].startswith("NO READING") and "measured unknown: NO READING" in v.line()
    assert judge_body(plan(KIN, 2.0)[3], (math.nan,) * 3, KIN).problems[0].startswith("NO READ")


@pytest.mark.parametrize("step", [3, 4, 5])
@pytest.mark.parametrize("off, ok", [(OFF_AXIS_MAX - EPS, True), (OFF_AXIS_MAX + EPS, False)])
def test_the_odometry_off_its_axis_just_inside_and_just_outside(step, off, ok):
    s = plan(KIN, 2.0)[step]
    rim = (1.0, 1.0, KIN.base_radius)
    speed = s.body[s.axis] * rim[s.axis]
    other = (s.axis + 1) % 3  # the drift on the next axis, as speed at the rim
    body = list(s.body)
    body[other] = off * speed / rim[other]
    v = judge_body(s, KIN.wheel_speeds(*body), KIN)
    assert v.ok is ok and v.off_axis == pytest.approx(off, abs=1e-9)
    assert ok or v.problems[0].startswith("OFF THE AXIS")


@pytest.mark.parametrize("ratio, ok", [
    (SCALE_OK[0] - EPS, False), (SCALE_OK[0] + EPS, True),
    (SCALE_OK[1] - EPS, True), (SCALE_OK[1] + EPS, False), (-1.0, False),
])  # fmt: skip
def test_the_odometry_scale_just_inside_and_just_outside(ratio, ok):
    s = plan(KIN, 2.0)[5]  # the turn
    v = judge_body(s, tuple(w * ratio for w in s.setpoints), KIN)
    assert v.ok is ok and v.ratio == pytest.approx(ratio)
    if ratio < 0:
        assert v.problems[0].startswith("WRONG WAY")


def test_a_late_reply_does_not_fail_a_step_but_a_board_that_stopped_answering_does():
    good, lost = (2.0, 0.0, 0.0), (math.nan,) * 3
    assert chk.mean_reading([good, lost, good, (4.0, 0.0, 0.0)]) == pytest.approx((8 / 3, 0, 0))
    assert chk.mean_reading([good, lost]) == good  # half came back: enough
    assert all(math.isnan(x) for x in chk.mean_reading([good, lost, lost]))
    assert all(math.isnan(x) for x in chk.mean_reading([]))


def test_the_set_point_is_sent_well_inside_the_boards_own_timeout(capsys, robot_file, fake_time):
    assert chk.sample_interval(None) == chk.SAMPLE_S == chk.sample_interval(0.3)
    assert chk.sample_interval(0.03) == pytest.approx(0.01)
    robot_file.write_text(ROBOT_TOML.replace("stop_after_ms = 150.0", "stop_after_ms = 30.0")
                          .replace('name = "on-blocks"', 'name = "on-blocks"\n[watchdog]\n'
                                   'timeout_ms = 20.0'))  # fmt: skip
    code, _, d = check_json(capsys, robot_file, (1.0, 1.0, 1.0))
    assert code == 0 and d["sample_s"] == pytest.approx(0.01)


def test_the_standalone_fake_board_takes_a_wheel_response(monkeypatch):
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1]))
    import argparse

    from examples.fake_robot.board import wheel_response

    assert wheel_response("1,-1,0.7") == (1.0, -1.0, 0.7)
    for bad in ("1,2", "a,b,c", ""):
        with pytest.raises(argparse.ArgumentTypeError, match="three numbers"):
            wheel_response(bad)
