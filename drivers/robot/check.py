"""The guided check of a robot on blocks (``tribots robot check``): each wheel in turn at a low
speed, then a slow forward, sideways and turn on the spot, each read back from the motor board
and judged.

What a reading can tell, on blocks: whether the board turns each wheel the way, and about as
fast as, it was told (its measured speed against its set-point: a reversed encoder, a wrong
gear ratio or encoder resolution in the firmware, a dead motor, two channels swapped), and
whether the body velocity the wheels imply through the robot file's inverse kinematics
(what the odometry will report; the robot itself does not move) points the commanded way at
the commanded speed. What a reading cannot tell is which way the robot would *physically*
move, since a motor mounted the other way round turns its encoder the other way too: each
wheel step is therefore commanded so that, with the file's ``wheels.signs``, the wheel pushes
the robot counter-clockwise seen from above, and the person at the robot looks.

The steps and verdicts are pure (:func:`judge_wheel`, :func:`judge_body`); :func:`run_check`
drives a :class:`~drivers.robot.hardware.MotorBoard` through them on an injectable clock and
always stops the wheels, whatever happens (an exception, Ctrl-C).
"""

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from drivers.robot.hardware import MotorBoard, ThreeWheelKinematics

Wheels = tuple[float, float, float]

SCALE_OK = (0.8, 1.25)
"""Measured / commanded within this band (both ends included) is the expected scale: wide
enough for a PID loop still settling and a board's rounding, narrow enough to catch a wrong
gear ratio, wheel radius or encoder resolution (0.7x and 1.3x fail)."""
STILL_FRACTION = 0.1
"""A wheel counts as still (a wheel that should not turn), or as dead (one that should), when
its measured speed is at most this fraction of the step's commanded wheel speed."""
OFF_AXIS_MAX = 0.15
"""In a body step, the wheel-derived body velocity off the commanded axis may be at most this
fraction of the commanded speed (turning measured as rim speed, omega times the base radius):
one wheel 15% off (inside :data:`SCALE_OK`) moves it by at most 10% on a 120-degree layout."""
DEFAULT_WHEEL_SPEED = 2.0
"""rad/s: slow enough to watch and safe on blocks (about 0.1 m/s at the rim of a 4 cm wheel)."""
DEFAULT_SECONDS = 1.0
"""How long each step runs."""
SAMPLE_S = 0.05
"""The set-point is sent again and the wheel speeds read this often during a step, or a third
of the board's own timeout where that is shorter (:func:`sample_interval`), so that the board
never stops the wheels by itself mid-step."""
MIN_FINITE_SHARE = 0.5
"""A step's reading is unknown (NaN) unless at least this share of its settled readings came
back: one late reply among ten does not fail a wheel, a board that stopped answering does."""
SETTLE_FRACTION = 0.5
"""Only the readings of a step's last half count: the wheels need time to reach the speed."""
STOP_S = 0.3
"""The wheels stand still this long between steps."""
AXES = ("vx", "vy", "omega")


def sample_interval(board_timeout_s: float | None) -> float:
    """How often a step re-sends its set-point: :data:`SAMPLE_S`, or a third of the board's
    own timeout where that is shorter."""
    if board_timeout_s is None:
        return SAMPLE_S
    return min(SAMPLE_S, board_timeout_s / 3)


@dataclass(frozen=True)
class Step:
    """One motion of the check: wheel speeds sent to the board for its duration."""

    name: str
    """``wheel 1`` .. ``wheel 3``, ``forward``, ``sideways``, ``turn``."""
    setpoints: Wheels
    wheel: int | None = None
    """The wheel a single-wheel step turns (0-based), else None."""
    body: tuple[float, float, float] | None = None
    """The body velocity a body step commands (vx, vy m/s, omega rad/s), else None."""
    axis: int | None = None
    """Which of vx, vy, omega a body step moves along."""


@dataclass
class Verdict:
    """A step's figures and what they mean."""

    step: Step
    measured: Wheels
    ok: bool
    problems: list[str] = field(default_factory=list)
    """One phrase per thing that is wrong, upper-case first word (``WRONG SIGN ...``)."""
    body_measured: tuple[float, float, float] | None = None
    ratio: float | None = None
    """Measured / commanded: of the turned wheel, or along a body step's axis."""
    off_axis: float | None = None

    def line(self) -> str:
        """The step as one line for a person."""
        s = self.step
        if s.wheel is not None:
            i = s.wheel
            m = self.measured[i]
            got = f"{m:+.2f} rad/s" if math.isfinite(m) else "unknown"
            head = f"{s.name}: commanded {s.setpoints[i]:+.2f} rad/s, measured {got}"
        else:
            assert s.body is not None and s.axis is not None
            unit = "rad/s" if s.axis == 2 else "m/s"
            b = self.body_measured
            got = "unknown" if b is None else f"{b[s.axis]:+.3f} {unit}"
            head = (
                f"{s.name}: commanded {AXES[s.axis]} {s.body[s.axis]:+.3f} {unit}, odometry {got}"
            )
            if b is not None and self.off_axis is not None:
                head += f" ({self.off_axis:.0%} off the axis)"
        return f"{head}: {'ok' if self.ok else '; '.join(self.problems)}"

    def as_dict(self) -> dict[str, Any]:
        s = self.step
        return {
            "step": s.name,
            "commanded_wheels_rad_s": list(s.setpoints),
            "measured_wheels_rad_s": list(self.measured),
            "commanded_body": None if s.body is None else dict(zip(AXES, s.body, strict=True)),
            "odometry_body": None
            if self.body_measured is None
            else dict(zip(AXES, self.body_measured, strict=True)),
            "ratio": self.ratio,
            "off_axis": self.off_axis,
            "ok": self.ok,
            "problems": self.problems,
        }


def plan(kin: ThreeWheelKinematics, wheel_speed: float) -> list[Step]:
    """The check's steps: each wheel alone at ``wheel_speed`` (signed so that it pushes the
    robot counter-clockwise), then forward (+x), sideways (+y, left) and a turn on the spot
    (+omega, counter-clockwise), each scaled so its fastest wheel turns at ``wheel_speed``."""
    if not (math.isfinite(wheel_speed) and wheel_speed > 0):
        raise ValueError(f"the check's wheel speed must be a positive number, got {wheel_speed!r}")
    steps = []
    for i in range(3):
        w = [0.0, 0.0, 0.0]
        w[i] = kin.wheel_signs[i] * wheel_speed
        steps.append(Step(f"wheel {i + 1}", (w[0], w[1], w[2]), wheel=i))
    for axis, name in enumerate(("forward", "sideways", "turn")):
        unit = [0.0, 0.0, 0.0]
        unit[axis] = 1.0
        w = kin.wheel_speeds(*unit)
        k = wheel_speed / max(abs(x) for x in w)
        body = (unit[0] * k, unit[1] * k, unit[2] * k)
        steps.append(Step(name, (w[0] * k, w[1] * k, w[2] * k), body=body, axis=axis))
    return steps


def judge_wheel(step: Step, measured: Wheels) -> Verdict:
    """A single-wheel step: the turned wheel's sign and scale, the others still."""
    assert step.wheel is not None
    i = step.wheel
    c = step.setpoints[i]
    if not all(math.isfinite(m) for m in measured):
        return Verdict(step, measured, False, ["NO READING (the board did not report the wheel "
                                               "speeds)"])  # fmt: skip
    still = STILL_FRACTION * abs(c)
    problems = []
    ratio = measured[i] / c
    if abs(measured[i]) <= still:
        problems.append(
            f"DID NOT TURN (check the motor's power and leads, its fuse, and that the board "
            f"drives channel {i + 1})"
        )
    elif ratio < 0:
        problems.append(
            "WRONG SIGN (the board reports the wheel turning against its set-point: swap the "
            "encoder's A and B (or the motor's leads) or set the channel's direction in the "
            "board; wheels.signs "
            "cannot fix this, it flips set-point and reading together)"
        )
    elif not SCALE_OK[0] <= ratio <= SCALE_OK[1]:
        problems.append(
            f"WRONG SCALE ({ratio:.2f}x the set-point, expected {SCALE_OK[0]:g}..{SCALE_OK[1]:g}: "
            "check the board's gear ratio, encoder counts per turn and speed units)"
        )
    for j in range(3):
        if j != i and abs(measured[j]) > still:
            problems.append(
                f"WHEEL {j + 1} TURNED TOO ({measured[j]:+.2f} rad/s; channels swapped or "
                "crossed wiring?)"
            )
    return Verdict(step, measured, not problems, problems, ratio=ratio)


def judge_body(step: Step, measured: Wheels, kin: ThreeWheelKinematics) -> Verdict:
    """A body step: the wheel-derived body velocity (the odometry) along the commanded axis
    with the right sign and scale, and little of it off that axis."""
    assert step.body is not None and step.axis is not None
    if not all(math.isfinite(m) for m in measured):
        return Verdict(step, measured, False, ["NO READING (the board did not report the wheel "
                                               "speeds)"])  # fmt: skip
    a = step.axis
    got = kin.body_velocity(measured)
    rim = (1.0, 1.0, kin.base_radius)  # turning compared as the speed it gives the wheels' ring
    commanded = step.body[a] * rim[a]
    ratio = got[a] / step.body[a]
    off = math.sqrt(sum((got[j] * rim[j]) ** 2 for j in range(3) if j != a)) / abs(commanded)
    problems = []
    if ratio <= 0:
        problems.append(f"WRONG WAY ({AXES[a]} {got[a]:+.3f})")
    elif not SCALE_OK[0] <= ratio <= SCALE_OK[1]:
        problems.append(f"WRONG SCALE ({ratio:.2f}x, expected {SCALE_OK[0]:g}..{SCALE_OK[1]:g})")
    if off > OFF_AXIS_MAX:
        problems.append(f"OFF THE AXIS ({off:.0%} of the speed, at most {OFF_AXIS_MAX:.0%})")
    if problems:
        bad = [
            str(j + 1)
            for j in range(3)
            if abs(step.setpoints[j]) > 1e-9
            and not SCALE_OK[0] <= measured[j] / step.setpoints[j] <= SCALE_OK[1]
        ]
        if bad:
            problems.append(f"from wheel {', '.join(bad)}")
    return Verdict(step, measured, not problems, problems, got, ratio, off)


@dataclass
class CheckResult:
    """Every step's verdict, in order (fewer than planned if the check was cut short)."""

    verdicts: list[Verdict]
    planned: int
    stopped: Wheels | None = None
    """The wheel speeds read after the final stop (None: not read)."""

    @property
    def ok(self) -> bool:
        return len(self.verdicts) == self.planned and all(v.ok for v in self.verdicts)

    def summary(self) -> str:
        failed = [v.step.name for v in self.verdicts if not v.ok]
        n = len(self.verdicts)
        if self.ok:
            return f"all {n} steps ok"
        cut = "" if n == self.planned else f", {self.planned - n} not run"
        return f"{n - len(failed)} of {self.planned} steps ok{cut}; failed: {', '.join(failed)}"


def run_check(
    board: MotorBoard,
    kin: ThreeWheelKinematics,
    *,
    wheel_speed: float = DEFAULT_WHEEL_SPEED,
    seconds: float = DEFAULT_SECONDS,
    sample_s: float = SAMPLE_S,
    clock: Callable[[], float] | None = None,
    sleep: Callable[[float], None] | None = None,
    on_step: Callable[[Step], None] | None = None,
    on_verdict: Callable[[Verdict], None] | None = None,
) -> CheckResult:
    """Run every step of :func:`plan` on ``board``; the wheels are stopped between steps and,
    whatever happens, at the end. ``on_step`` is told before each step starts (to say what to
    watch), ``on_verdict`` after it. ``clock`` and ``sleep`` are :mod:`time`'s unless given
    (tests: a fake clock, no waiting)."""
    clock = clock or time.monotonic
    sleep = sleep or time.sleep
    if not (math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"the check's step length must be a positive number, got {seconds!r}")
    if not (math.isfinite(sample_s) and 0 < sample_s <= seconds):
        raise ValueError(f"the sample interval must be in (0, {seconds:g}] s, got {sample_s!r}")
    steps = plan(kin, wheel_speed)
    result = CheckResult([], len(steps))
    try:
        for step in steps:
            if on_step is not None:
                on_step(step)
            measured = _drive(board, step.setpoints, seconds, sample_s, clock, sleep)
            board.stop()
            if step.wheel is not None:
                v = judge_wheel(step, measured)
            else:
                v = judge_body(step, measured, kin)
            result.verdicts.append(v)
            if on_verdict is not None:
                on_verdict(v)
            _wait(STOP_S, clock, sleep)
    finally:
        _stop(board)
    result.stopped = board.wheel_speeds()
    return result


def _stop(board: MotorBoard) -> None:
    """Stop the wheels; a second Ctrl-C during the stop sends it again before it ends the
    check."""
    try:
        board.stop()
    except KeyboardInterrupt:
        board.stop()
        raise


def _drive(
    board: MotorBoard,
    setpoints: Wheels,
    seconds: float,
    sample_s: float,
    clock: Callable[[], float],
    sleep: Callable[[float], None],
) -> Wheels:
    """Hold ``setpoints`` for ``seconds``; the mean of the readings in its settled part that
    came back (NaN if fewer than :data:`MIN_FINITE_SHARE` of them did)."""
    start = clock()
    settled = start + SETTLE_FRACTION * seconds
    readings: list[Wheels] = []
    for t in _ticks(start, seconds, sample_s, clock, sleep):
        board.set_wheel_speeds(setpoints)
        w = board.wheel_speeds()
        if t >= settled:
            readings.append(w)
    return mean_reading(readings)


def mean_reading(readings: list[Wheels]) -> Wheels:
    """The mean of the readings that came back (all three finite); NaN if fewer than
    :data:`MIN_FINITE_SHARE` of them did."""
    known = [r for r in readings if all(math.isfinite(x) for x in r)]
    if not known or len(known) < MIN_FINITE_SHARE * len(readings):
        return (math.nan, math.nan, math.nan)
    n = len(known)
    mean = [sum(r[j] for r in known) / n for j in range(3)]
    return (mean[0], mean[1], mean[2])


def _ticks(
    start: float,
    seconds: float,
    sample_s: float,
    clock: Callable[[], float],
    sleep: Callable[[float], None],
) -> Iterator[float]:
    """The times of the sampling ticks from ``start`` for ``seconds``, one each ``sample_s``,
    the last at the end (so even a short step has a settled reading)."""
    end = start + seconds
    k = 0
    while True:
        now = clock()
        yield now
        if now >= end:
            return
        k += 1
        target = min(start + k * sample_s, end)
        if target > now:
            sleep(target - now)


def _wait(seconds: float, clock: Callable[[], float], sleep: Callable[[float], None]) -> None:
    end = clock() + seconds
    while (left := end - clock()) > 0:
        sleep(left)
