"""The fake robot's world: the robot moves as its wheels turn, the ball as the simulator's.

The robot's pose is integrated from the wheel speeds the fake motor board is running at (the
robot file's kinematics, forwards), so the whole chain is exercised: a command through the
bridge, the wheel set-points over the serial line, the wheels, back as a pose. The ball
follows the reference model (``tribots.core.model.ball_roll_step_dt``, the simulator's law:
constant rolling deceleration) from the simulator's seeded test cases
(``sim.cases.make_cases``), placed relative to the robot; a touch is scored by the simulator's
own test (``tribots.core.contact.touch_outcome``). When a ball is touched, has lain still for
a second, or its time is up, the next case rolls in.

:class:`TruthLocalisation` is the :class:`~drivers.robot.hardware.Localisation` that reads this
world: replace it with your vision.
"""

import math
import threading
import time
from collections import Counter
from collections.abc import Callable

from drivers.robot.hardware import ThreeWheelKinematics
from tribots.core.constants import BALL_DECEL, PHYSICS_DT

Wheels = tuple[float, float, float]


class FakeWorld:
    """A robot driven by wheel speeds and a ball rolling by the reference model."""

    def __init__(
        self,
        wheel_speeds: Callable[[], Wheels],
        kinematics: ThreeWheelKinematics,
        *,
        preset: str = "lattice",
        seed: int = 2006,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        from sim.cases import make_cases
        from sim.presets import get_preset

        self.wheel_speeds = wheel_speeds
        self.kin = kinematics
        self.preset = get_preset(preset)
        self.cases = make_cases(self.preset, 1000, seed)
        self.clock = clock
        self.t0 = clock()
        self.t = 0.0
        self.x = self.y = self.heading = 0.0
        self.vx = self.vy = 0.0
        self.counts: Counter[str] = Counter()
        """Balls rolled in, and how each ended (intercept, contact, still, timeout)."""
        self._lock = threading.Lock()
        self._case = 0
        self._new_ball()

    def _new_ball(self) -> None:
        from tribots.core.state import BSPEED, BUX, BUY, BX, BY, HEADING

        if math.hypot(self.x, self.y) > 20.0:  # stay well inside the link's ranges
            self.x = self.y = 0.0
            self.counts["recentred"] += 1
        row = self.cases[self._case % len(self.cases)]
        self._case += 1
        turn = self.heading - row[HEADING]  # the case's robot faces the ball: so does ours
        c, s = math.cos(turn), math.sin(turn)
        self.bx = self.x + c * row[BX] - s * row[BY]
        self.by = self.y + s * row[BX] + c * row[BY]
        self.bux, self.buy = c * row[BUX] - s * row[BUY], s * row[BUX] + c * row[BUY]
        self.bspeed = float(row[BSPEED])
        self.ball_t0 = self.t
        self.still_since: float | None = None
        self.counts["balls"] += 1

    def advance(self) -> float:
        """Run the world up to now in physics steps; the time now (s since the start)."""
        from tribots.core.contact import touch_outcome
        from tribots.core.model import ball_roll_step_dt
        from tribots.core.state import CONTACT, INTERCEPT

        now = self.clock() - self.t0
        with self._lock:
            w = self.wheel_speeds()  # constant over this stretch: the board holds a set-point
            vbx, vby, omega = self.kin.body_velocity(w)
            steps = 0
            while self.t + PHYSICS_DT <= now and steps < 1000:  # 10 s at most per call
                steps += 1
                c, s = math.cos(self.heading), math.sin(self.heading)
                self.vx, self.vy = c * vbx - s * vby, s * vbx + c * vby
                self.x += self.vx * PHYSICS_DT
                self.y += self.vy * PHYSICS_DT
                self.heading = math.remainder(self.heading + omega * PHYSICS_DT, 2 * math.pi)
                self.bspeed, d = ball_roll_step_dt(self.bspeed, BALL_DECEL, PHYSICS_DT)
                self.bx += self.bux * d
                self.by += self.buy * d
                self.t += PHYSICS_DT
                out = touch_outcome(self.x, self.y, self.heading, self.vx, self.vy, self.bx,
                                    self.by, self.bux, self.buy, self.bspeed)  # fmt: skip
                end = {INTERCEPT: "intercept", CONTACT: "contact"}.get(int(out))
                if self.bspeed == 0.0:
                    if self.still_since is None:
                        self.still_since = self.t
                    elif self.t - self.still_since >= 1.0:
                        end = "still"
                if end is None and self.t - self.ball_t0 >= self.preset.max_time:
                    end = "timeout"
                if end is not None:
                    self.counts[end] += 1
                    self._new_ball()
            if steps == 1000:  # a stall: skip the rest rather than catch up for ever
                self.t = now
        return now


class TruthLocalisation:
    """The robot's vision, as the fake world's truth: pose and ball, exact, now."""

    def __init__(self, world: FakeWorld) -> None:
        self.world = world

    def read(self) -> tuple[float, tuple[float, float, float] | None, tuple[float, float] | None]:
        w = self.world
        t = w.advance()
        return t, (w.x, w.y, w.heading), (w.bx, w.by)
