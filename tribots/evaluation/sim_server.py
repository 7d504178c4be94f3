"""The simulator as the robot-side peer of the link (``tribots sim serve``).

:class:`SimBackend` plugs the single-episode runner (:class:`sim.batch.Episode`, with the
preset's delays) and the sensor model (:class:`sim.sensors.SensorModel`) into the drivers'
bridge, so the controller cannot tell it from a robot: it gets frames, its commands are world
accelerations clipped to 4 m/s^2, the motor watchdog brakes the robot. What only a simulator
has is marked sim-only in the protocol: frames carry the episode (id, cycle, outcome) and, for
a controller that asks, the true state; a ``reset`` starts a new episode from a given state,
from a named test case, or from the server's own seeded sequence of cases.

After an episode ends the frames report its outcome and the world stands still until a reset
(or, with ``auto_reset``, the next case starts at once).
"""

import math
from collections import OrderedDict

import numpy as np

from drivers.protocol import EpisodeInfo, Reset, SimInfo, Truth
from drivers.robot.backends import Reading
from sim.batch import Episode
from sim.cases import make_cases
from sim.presets import Preset
from sim.sensors import SensorModel
from tribots.core.constants import A_MAX, CYCLE_DT, CYCLE_STEPS, PHYSICS_DT
from tribots.core.model import wrap_angle
from tribots.core.records import maker
from tribots.core.state import (
    BSPEED,
    BUX,
    BUY,
    BX,
    BY,
    HEADING,
    OMEGA,
    RVX,
    RVY,
    RX,
    RY,
    STATE_SIZE,
)
from tribots.core.types import DriveCommand

_episode_info, _reading, _truth = maker(EpisodeInfo), maker(Reading), maker(Truth)
"""The records :meth:`SimBackend.read` builds every cycle, built by position through their
slots (:func:`tribots.core.records.maker`): the same frozen instances at half the cost."""

OWN_CASES = 10_000
"""Size of the server's own block of seeded cases (episode k without a reset uses case k)."""


class SimBackend:
    """A simulated robot and ball, one episode at a time."""

    kind = "sim"
    capabilities = ("reset", "truth")
    a_max = A_MAX

    def __init__(
        self, preset: Preset, noisy: bool = False, seed: int = 1, auto_reset: bool = False
    ) -> None:
        self.preset = preset
        self.name = f"sim/{preset.name}"
        self.noisy = noisy
        self.seed = seed
        self.auto_reset = auto_reset
        self.sensors = SensorModel(noisy, seed)
        self.sim_info = SimInfo(
            preset=preset.name,
            v_max=preset.v_max,
            command_delay_cycles=preset.command_delay_cycles,
            observation_delay_cycles=preset.observation_delay_cycles,
            noisy=noisy,
            max_time=preset.max_time,
        )
        self._own = make_cases(preset, OWN_CASES, seed)
        self._cases: OrderedDict[tuple[int, int], np.ndarray] = OrderedDict()
        self.episode_id = -1
        self.reset_seq = -1
        self._next_own = 0
        self._observation_delay = preset.observation_delay_cycles
        Episode(preset, self._own[0]).step(0.0, 0.0)  # load the compiled kernel before serving
        self._start(self._take_own(), -1)

    def _take_own(self) -> np.ndarray:
        row = self._own[self._next_own % OWN_CASES]
        self._next_own += 1
        return row

    def _start(self, row: np.ndarray, reset_seq: int) -> None:
        self.ep = Episode(self.preset, row)
        self.episode_id += 1
        self.reset_seq = reset_seq

    # ------------------------------------------------------------------ backend

    def step(self, cmd: DriveCommand | None) -> None:
        ep = self.ep
        if ep._running == 0:
            if self.auto_reset:
                self._start(self._take_own(), -1)
            return
        if cmd is None or cmd.brake:
            s = ep._states.tolist()[0]
            ax, ay = -s[RVX] / CYCLE_DT, -s[RVY] / CYCLE_DT
        else:
            ax, ay = cmd.ax, cmd.ay
            if type(ax) is not float or type(ay) is not float:
                ax, ay = float(ax), float(ay)
        # clip_norm, in line
        limit = self.a_max
        n = math.hypot(ax, ay)
        if n > limit:
            ax, ay = ax * limit / n, ay * limit / n
        ep.step(ax, ay)

    def stop(self) -> None:
        pass  # the next step brakes; the simulated drive has no faster way to stop

    def read(self, truth: bool = False) -> Reading:
        ep = self.ep
        cycle = ep.cycle
        seen = cycle - self._observation_delay
        if ep._history:
            pose, odo, ball = self.sensors.readings(ep._history[0])
            row = ep._states.tolist()[0] if truth else None
        else:  # the observed row is the true one
            row = ep._states.tolist()[0]
            pose, odo, ball = self.sensors.readings(row)
        ended = ep._ended  # Episode.outcome and .time without the two calls
        if ended is None:
            info = _episode_info(
                self.episode_id, cycle, "running", cycle * CYCLE_STEPS * PHYSICS_DT, self.reset_seq
            )
        else:
            info = _episode_info(self.episode_id, cycle, ended[0], ended[1], self.reset_seq)
        tr = None
        if truth:
            rx, ry, vx, vy, h, w, bx, by, bux, buy, bsp = row  # in the order sim.sensors checks
            tr = _truth(cycle * CYCLE_DT, (rx, ry, h, vx, vy, w), (bx, by, bsp * bux, bsp * buy))
        return _reading((seen if seen > 0 else 0) * CYCLE_DT, pose, odo, ball, info, tr)

    def reset(self, msg: Reset) -> None:
        if msg.case is not None:
            row = self._case(msg.case.seed, msg.case.count)[msg.case.index]
        elif msg.state is not None:
            row = state_row(msg.state.robot, msg.state.ball)
        else:
            row = self._take_own()
        self._start(row, msg.seq)

    def _case(self, seed: int, count: int) -> np.ndarray:
        key = (seed, count)
        if key not in self._cases:
            self._cases[key] = make_cases(self.preset, count, seed)
            while len(self._cases) > 2:
                self._cases.popitem(last=False)
        return self._cases[key]

    def close(self) -> None:
        pass


def state_row(robot: tuple[float, ...], ball: tuple[float, ...]) -> np.ndarray:
    """A simulator state row from the protocol's initial state (robot x, y, heading, vx, vy,
    omega; ball x, y, vx, vy). A ball at rest keeps the direction +x."""
    s = np.zeros(STATE_SIZE)
    s[RX], s[RY], s[HEADING], s[RVX], s[RVY], s[OMEGA] = robot
    s[HEADING] = wrap_angle(float(s[HEADING]))
    bx, by, bvx, bvy = ball
    speed = math.hypot(bvx, bvy)
    s[BX], s[BY] = bx, by
    if speed > 0.0:
        s[BUX], s[BUY] = bvx / speed, bvy / speed
    else:
        s[BUX], s[BUY] = 1.0, 0.0
    s[BSPEED] = speed
    return s


def serve(
    endpoint: str,
    preset: Preset,
    *,
    mode: str = "realtime",
    noisy: bool = False,
    seed: int = 1,
    auto_reset: bool = False,
    curve_dir: str | None = None,
    allow_remote: bool = False,
    max_seconds: float | None = None,
    on_ready=None,
    stop=None,
) -> dict:
    """Serve the simulator on ``endpoint`` until interrupted (or ``max_seconds``)."""
    from drivers.robot.bridge import Bridge
    from drivers.security import load_server_keys

    keys = load_server_keys(curve_dir) if curve_dir else None
    backend = SimBackend(preset, noisy=noisy, seed=seed, auto_reset=auto_reset)
    bridge = Bridge(backend, endpoint, mode=mode, curve=keys, allow_remote=allow_remote)
    try:
        bridge.open()
        return bridge.run(stop=stop, max_seconds=max_seconds, on_ready=on_ready)
    finally:
        bridge.close()
