"""``tribots robot show FILE``: what a robot description (``robot.toml``) means: the wheel layout,
the kinematics matrix and its inverse, the limits and what the wheels allow, the delays, the
watchdog and the motor board. ``tribots robot check --robot FILE``: the guided check of the
robot on blocks (:mod:`drivers.robot.check`; this module only wires it to the board and the
terminal)."""

import argparse
import contextlib
import json
import math
import signal
import sys
from collections.abc import Iterator
from typing import Any

from tribots.cli.common import UsageError, add_command, bounded, emit
from tribots.core.report import finite

ON_BLOCKS_FLAG = "--yes-the-robot-is-on-blocks"
CHECK_SECONDS_RANGE = (0.1, 10.0)
CHECK_SPEED_RANGE = (0.1, 1000.0)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "robot",
        help="the robot description file (robot.toml): show what it means; check the robot on "
        "blocks",
        description="the robot description file (robot.toml; a commented example is "
        "examples/robot.toml)",
    )
    rs = p.add_subparsers(dest="robot_command", required=True, metavar="ROBOT_COMMAND")
    s = add_command(
        rs,
        "show",
        "print what a robot file means: the kinematics matrix (body velocity to wheel speeds) "
        "and its inverse, the limits, the delays, the watchdog and the motor board",
        show,
    )
    s.add_argument("file", metavar="FILE", help="the robot file (robot.toml)")
    c = add_command(
        rs,
        "check",
        "the guided check of a robot on blocks: each wheel in turn, then a slow forward, "
        "sideways and turn on the spot, each wheel's measured speed and the odometry judged "
        "for sign and scale; exit 0 all ok, 1 a check failed, 2 refused or no board",
        check,
    )
    c.add_argument("--robot", required=True, metavar="FILE", help="the robot file (robot.toml)")
    c.add_argument(
        ON_BLOCKS_FLAG,
        dest="on_blocks",
        action="store_true",
        help="confirm that the robot is on blocks with its wheels free (without it the check "
        "asks on a terminal, and refuses otherwise)",
    )
    c.add_argument(
        "--speed",
        type=bounded(float, *CHECK_SPEED_RANGE),
        default=None,
        metavar="RAD_S",
        help="the fastest wheel's speed in each step (default 2 rad/s, at most the file's "
        "wheels.speed_max_rad_s)",
    )
    c.add_argument(
        "--seconds",
        type=bounded(float, *CHECK_SECONDS_RANGE),
        default=1.0,
        metavar="S",
        help="how long each step runs (default 1)",
    )
    c.add_argument(
        "--port",
        default=None,
        help="the motor board's port instead of the file's [board] port (e.g. a fake board's "
        "pty: python examples/fake_robot/board.py)",
    )


def describe(robot: Any) -> dict[str, Any]:
    """The robot file's meaning as plain values (``--json``)."""
    k = robot.kinematics
    m = k.matrix()
    reach = {  # the body speed at which the fastest wheel reaches its limit, each way alone
        axis: robot.wheel_speed_max / max(abs(row[j]) for row in m)
        for j, axis in enumerate(("vx_m_s", "vy_m_s", "omega_rad_s"))
    }
    b = robot.board
    return {
        "file": robot.source,
        "name": robot.name,
        "wheels": {
            "angles_deg": [round(math.degrees(a), 9) for a in k.wheel_angles],
            "base_radius_m": k.base_radius,
            "wheel_radius_m": k.wheel_radius,
            "signs": [int(s) for s in k.wheel_signs],
            "speed_max_rad_s": robot.wheel_speed_max,
        },
        "matrix": [list(r) for r in m],
        "inverse": [list(r) for r in k.inverse()],
        "limits": {"v_max_m_s": robot.v_max, "a_max_m_s2": robot.a_max},
        "wheel_limit_allows": reach,
        "delays": {
            "observation_delay_ms": robot.observation_delay_s * 1000,
            "command_dead_time_ms": robot.command_dead_time_s * 1000,
            "predicted_ahead_ms": (robot.observation_delay_s + robot.command_dead_time_s) * 1000,
        },
        "watchdog_ms": robot.watchdog_s * 1000,
        "board": None
        if b is None
        else {
            "port": b.port,
            "baud": b.baud,
            "reply_timeout_ms": b.reply_timeout_s * 1000,
            "stop_after_ms": b.stop_after_s * 1000,
            "hello_timeout_ms": b.hello_timeout_s * 1000,
        },
    }


def show_text(d: dict[str, Any]) -> str:
    w = d["wheels"]
    angles = ", ".join(f"{a:g}°" for a in w["angles_deg"])
    signs = " ".join(f"{s:+d}" for s in w["signs"])
    lines = [
        f"robot {d['name']!r} ({d['file']})",
        f"wheels: at {angles} from the robot's x axis (x forward, counter-clockwise), "
        f"L = {w['base_radius_m']:g} m from the centre, r = {w['wheel_radius_m']:g} m, "
        f"signs {signs}",
        "kinematics, body velocity -> wheel speeds (rad/s): w = M (vx, vy, omega)",
        f"  {'':8}{'vx m/s':>10}{'vy m/s':>10}{'omega':>10}",
    ]
    for i, row in enumerate(d["matrix"]):
        lines.append(f"  {'wheel ' + str(i + 1):8}" + "".join(_num(x, 3) for x in row))
    lines.append("inverse, wheel speeds (rad/s) -> body velocity: (vx, vy, omega) = M⁻¹ w")
    lines.append(f"  {'':8}" + "".join(f"{'wheel ' + str(i + 1):>10}" for i in range(3)))
    for name, row in zip(("vx", "vy", "omega"), d["inverse"], strict=True):
        lines.append(f"  {name:8}" + "".join(_num(x, 4) for x in row))
    lim, r = d["limits"], d["wheel_limit_allows"]
    lines.append(
        f"limits: speed {lim['v_max_m_s']:g} m/s, acceleration {lim['a_max_m_s2']:g} m/s², "
        f"wheels {w['speed_max_rad_s']:g} rad/s (the wheels alone allow {r['vx_m_s']:.2f} m/s "
        f"forward, {r['vy_m_s']:.2f} m/s sideways, {r['omega_rad_s']:.2f} rad/s on the spot)"
    )
    if min(r["vx_m_s"], r["vy_m_s"]) < lim["v_max_m_s"]:
        lines.append(
            "  note: the speed limit is above what the wheels allow in some direction; "
            "faster commands are scaled down to the wheels' limit"
        )
    dl = d["delays"]
    lines.append(
        f"delays: frames {dl['observation_delay_ms']:g} ms old, commands act "
        f"{dl['command_dead_time_ms']:g} ms after they are sent (the world model predicts "
        f"{dl['predicted_ahead_ms']:g} ms ahead)"
    )
    b = d["board"]
    lines.append(f"watchdog: motors stop {d['watchdog_ms']:g} ms after the last valid command")
    if b is None:
        lines.append("board: none given (a backend of your own talks to the motors)")
    else:
        lines.append(
            f"board: {b['port']} at {b['baud']} baud, replies within {b['reply_timeout_ms']:g} "
            f"ms; it stops the wheels by itself {b['stop_after_ms']:g} ms after the last "
            "set-point"
        )
    return "\n".join(lines)


def _num(x: float, decimals: int) -> str:
    """Right-aligned in 10, and no ``-0.000`` for a rounding error of zero."""
    if abs(x) < 0.5 * 10.0**-decimals:
        x = 0.0
    return f"{x:>10.{decimals}f}"


def show(args: argparse.Namespace) -> int:
    from drivers.robot.description import RobotFileError, load_robot

    try:
        robot = load_robot(args.file)
    except RobotFileError as e:
        raise UsageError(str(e)) from None
    d = describe(robot)
    emit(args, d, show_text(d))
    return 0


def _confirmed(args: argparse.Namespace) -> bool:
    """The flag, or on a terminal a yes to the question (asked on stderr, so ``--json`` stays
    one object)."""
    if args.on_blocks:
        return True
    if not sys.stdin.isatty():
        return False
    sys.stderr.write("Is the robot on blocks, wheels free? [y/N] ")
    sys.stderr.flush()
    answer = sys.stdin.readline()
    return answer.strip().lower() in ("y", "yes")


@contextlib.contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt here, as Ctrl-C does, so the check's ``finally`` stops
    the wheels before the process ends (main thread only; elsewhere nothing changes)."""

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    try:
        old = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


WATCH = {
    "wheel": "seen from above, the top of the wheel should move counter-clockwise around the "
    "robot (on the floor it would turn the robot counter-clockwise); if it moves clockwise, "
    "flip wheels.signs[{i}] in the robot file",
    "forward": "on the floor the robot would drive forward (+x)",
    "sideways": "on the floor the robot would drive to its left (+y)",
    "turn": "on the floor the robot would turn counter-clockwise on the spot (+omega)",
}
"""What the person at the robot should see while a step runs: the one thing the board's
readings cannot tell (a motor mounted the other way round turns its encoder the other way
too)."""


def check(args: argparse.Namespace) -> int:
    """``tribots robot check``: load the file, confirm, open the board, run
    :func:`drivers.robot.check.run_check` and print its verdicts."""
    from dataclasses import replace

    from drivers.robot import check as chk
    from drivers.robot.description import BoardConnection, RobotFileError, load_robot
    from drivers.robot.serialboard import MotorBoardError, SerialMotorBoard

    try:
        robot = load_robot(args.robot)
    except RobotFileError as e:
        raise UsageError(str(e)) from None
    conn = robot.board
    if args.port is not None:
        conn = BoardConnection(args.port) if conn is None else replace(conn, port=args.port)
    if conn is None:
        raise UsageError(f"{robot.source}: board: the check needs a [board] table (or --port)")
    speed = (
        min(chk.DEFAULT_WHEEL_SPEED, robot.wheel_speed_max) if args.speed is None else args.speed
    )
    if speed > robot.wheel_speed_max:
        raise UsageError(
            f"--speed {speed:g} rad/s is above the robot file's wheels.speed_max_rad_s "
            f"({robot.wheel_speed_max:g})"
        )
    if not _confirmed(args):
        raise UsageError(
            f"refused: the robot must be on blocks with its wheels free; say so with "
            f"{ON_BLOCKS_FLAG} (nothing was sent to the board)"
        )
    try:
        board = SerialMotorBoard.from_connection(conn)
    except MotorBoardError as e:
        raise UsageError(str(e)) from None
    text = not args.json

    def on_step(step: Any) -> None:
        if text:
            key = "wheel" if step.wheel is not None else step.name
            print(f"{step.name} running: {WATCH[key].format(i=step.wheel)}", flush=True)

    def on_verdict(v: Any) -> None:
        if text:
            print(v.line(), flush=True)

    try:
        with _sigterm_interrupts():
            board.set_timeout(conn.stop_after_s)
            result = chk.run_check(
                board,
                robot.kinematics,
                wheel_speed=speed,
                seconds=args.seconds,
                sample_s=chk.sample_interval(conn.stop_after_s),
                on_step=on_step,
                on_verdict=on_verdict,
            )
    finally:
        board.close()
    data = {
        "robot": robot.source,
        "port": conn.port,
        "wheel_speed_rad_s": speed,
        "seconds": args.seconds,
        "sample_s": chk.sample_interval(conn.stop_after_s),
        "tolerances": {
            "scale": list(chk.SCALE_OK),
            "still_fraction": chk.STILL_FRACTION,
            "off_axis_max": chk.OFF_AXIS_MAX,
        },
        "steps": [v.as_dict() for v in result.verdicts],
        "stopped_wheels_rad_s": None if result.stopped is None else list(result.stopped),
        "ok": result.ok,
        "summary": result.summary(),
    }
    if args.json:
        print(json.dumps(finite(data), indent=2))
    else:
        print(result.summary())
    return 0 if result.ok else 1
