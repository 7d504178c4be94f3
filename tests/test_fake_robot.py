"""The fake-robot starter (``examples/fake_robot``) end to end in one process: the real bridge
serving the real HardwareBackend, whose SerialMotorBoard talks over a pty to the fake board,
driven by a controller step through the control loop; and the bridge's command line refusing
a bad robot file or a missing board with one line."""

import math
import threading
from dataclasses import replace
from pathlib import Path

import pytest

pytest.importorskip("serial")

ROOT = Path(__file__).resolve().parents[1]
FAKE_ROBOT = ROOT / "examples" / "fake_robot" / "robot.toml"


@pytest.fixture
def fake_robot(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))
    from drivers.robot.description import load_robot
    from examples.fake_robot.robot import make_backend

    robot = load_robot(FAKE_ROBOT)
    # the fake board, the bridge and the controller share this process (and its GIL) on a
    # loaded host: a generous reply timeout, so that no reply is ever late here (a lockstep
    # bridge sends no frame for a cycle whose wheel speeds are unknown)
    robot = replace(robot, board=replace(robot.board, reply_timeout_s=0.5))
    backend = make_backend(robot)
    yield backend
    backend.close()


def test_the_fake_robot_drives_through_the_bridge_and_the_serial_line(fake_robot, tmp_path):
    from drivers.robot.bridge import Bridge
    from drivers.steps import DriveAtBall
    from tribots.runtime.drive import drive

    board, world = fake_robot.pty.board, fake_robot.world
    assert board.timeout_s == pytest.approx(0.15)  # robot.toml's stop_after_ms reached it
    start = (world.x, world.y)
    bridge = Bridge(fake_robot, f"ipc://{tmp_path}/bridge", mode="lockstep", watchdog_s=0.1)
    stop = threading.Event()
    ready = threading.Event()
    t = threading.Thread(
        target=bridge.run, kwargs={"stop": stop, "on_ready": lambda _: ready.set()}
    )
    t.start()
    try:
        assert ready.wait(30)
        rep = drive(bridge.bound, DriveAtBall(), seconds=60, max_commands=25)
    finally:
        stop.set()
        t.join(30)
        bridge.close()
    assert rep.commands == 25
    assert board.counts["setpoints"] >= 20  # each command carried out went over the line
    assert board.counts["stops"] >= 1  # the brake and bye at the end, the watchdog: X sent
    assert fake_robot.board.stats()["garbage"] == fake_robot.board.stats()["timeouts"] == 0
    assert math.dist(start, (world.x, world.y)) > 0.0  # the wheels moved the robot
    assert bridge.counts["frame"] >= 25


def test_wheel_two_is_driven_with_its_sign(fake_robot):
    from drivers.robot.hardware import ThreeWheelKinematics
    from tribots.core.types import DriveCommand

    fake_robot.step(DriveCommand(4.0, 0.0))  # 4 m/s^2 forward for a cycle: 0.16 m/s
    plain = ThreeWheelKinematics().wheel_speeds(*_body(fake_robot))
    got = fake_robot.pty.board.speeds
    assert got == pytest.approx((plain[0], -plain[1], plain[2]), abs=1e-3)
    assert fake_robot.read().odometry[:2] == pytest.approx(fake_robot.v_set, abs=1e-3)


def _body(hw):
    c, s = math.cos(-hw.heading), math.sin(-hw.heading)
    vx, vy = hw.v_set
    return c * vx - s * vy, s * vx + c * vy, hw.omega_set


def test_the_bridge_refuses_a_bad_robot_file_with_one_line(tmp_path, capsys):
    from drivers.robot.__main__ import main

    bad = tmp_path / "robot.toml"
    bad.write_text(FAKE_ROBOT.read_text().replace("stop_after_ms = 150.0", "stop_after_ms = 90"))
    assert main(["--robot", str(bad), "--endpoint", f"ipc://{tmp_path}/b"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"bridge: error: {bad}: board.stop_after_ms: must be longer than")
    assert "\n" not in err


def test_the_bridge_refuses_a_motor_board_that_is_not_there_with_one_line(tmp_path, capsys):
    from drivers.robot.__main__ import main

    port = tmp_path / "ttyUSB9"
    text = FAKE_ROBOT.read_text().replace('"/dev/ttyUSB0"', f'"{port}"')
    (tmp_path / "robot.toml").write_text(text)
    argv = ["--robot", str(tmp_path / "robot.toml"), "--endpoint", f"ipc://{tmp_path}/b",
            "--backend", f"{__name__}:serial_only"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"bridge: error: cannot open the motor board's port {port}: [Errno 2] could not open "
        f"port {port}: [Errno 2] No such file or directory: '{port}'"
    )


def serial_only(robot):
    """A backend factory as a team writes one: the serial board on the file's port."""
    from drivers.robot.description import hardware_backend
    from drivers.robot.hardware import FixedLocalisation
    from drivers.robot.serialboard import SerialMotorBoard

    board = SerialMotorBoard.from_connection(robot.board)
    return hardware_backend(robot, board, FixedLocalisation())
