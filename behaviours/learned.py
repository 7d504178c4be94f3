"""The learned intercept as a behaviour: a Q-learned policy file, played as it was trained.

* State: :func:`tribots.core.mdp.mdp_state`, the very function training calls (through
  ``tribots.core.mdp.row_mdp_state``), on the ball-minus-robot position, the robot velocity and
  the ball's direction and speed of the ``WorldState``. With a mirrored map the state is folded
  into y >= 0 and the action mirrored back, as in training.
* Action: the greedy one of the map, an acceleration of 4 m/s^2 in one of 8 directions of the
  ball frame, held for ``hold_cycles`` control cycles (6 = 0.24 s, as trained) in the world
  frame; a new decision when it takes control and every ``hold_cycles`` cycles after.
* Invocation (strict, paper §4.3: "only in situations where the ball rolls with a certain
  velocity and angle towards the robot"): the ball rolls towards the robot at least
  ``min_speed`` fast, within ``max_angle`` of straight at it, and the MDP state lies inside
  the map's box (the working area training used: the knots of the policy file) shrunk by
  ``margin`` of each range at the outer edges.
* Commitment (looser): the state lies inside the whole box and the ball still rolls
  (``release_speed``). Leaving the box is where training ended a trajectory as failed.

With ``gated = false`` the behaviour plays the policy wherever there is a ball (the policy
alone, as ``tribots eval`` scores it; for comparisons).

A policy trained with latency compensation (its file says ``compensate``) decides on the state
predicted, with the model (``tribots.core.latency``, as the batch scorer), through the
commands in flight to the time its command takes effect, when the behaviour is configured with
the delays (``command_delay_cycles``, ``observation_delay_cycles``; the commands in flight are
those reported through :meth:`~behaviours.base.Behaviour.sent`). With a world model that
compensates the latency itself, leave the delays at 0. Other policies ignore the delays.
"""

import math
from pathlib import Path

import numpy as np

from behaviours.base import Behaviour, describe_path, drive_acceleration, resolve_path, usable
from behaviours.handcoded import DEFAULT_V_MAX
from tribots.core.approx import features, q_values
from tribots.core.constants import ACTION_CYCLES
from tribots.core.latency import CommandsInFlight
from tribots.core.mdp import (
    N_ACTIONS,
    STATE_DIM,
    action_acceleration,
    canonical_state,
    mdp_state,
    mirror_action,
)
from tribots.core.policyfile import PolicyFile, PolicyFileError, load_policy_file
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
from tribots.core.types import DriveCommand, WorldState

__all__ = ["DEFAULT_POLICY", "LearnedIntercept", "load_policy_cached"]

DEFAULT_POLICY = "package:intercept-lattice.policy"
"""The policy shipped with the package, trained on ``lattice``."""

DIM_NAMES = ("ball x", "ball y", "robot vx", "robot vy", "ball speed")
"""The MDP state's coordinates (ball frame), for messages."""

_CACHE: dict[tuple[str, int, int], PolicyFile] = {}


def load_policy_cached(path: Path) -> PolicyFile:
    """Load a policy file once per (path, modification time, size); trees built again and
    again (one per scenario episode) share the read-only map."""
    try:
        st = path.stat()
    except OSError as e:
        hint = ""
        if describe_path(path) == DEFAULT_POLICY:
            hint = (
                " (the default policy shipped with tribots is missing; train one with "
                "`tribots train --preset lattice --out FILE` and name it in the tree)"
            )
        raise PolicyFileError(f"policy file {path}: {e.strerror or e}{hint}") from None
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    pf = _CACHE.get(key)
    if pf is None:
        pf = load_policy_file(path)
        if pf.qmap.dim != STATE_DIM or pf.qmap.n_actions != N_ACTIONS:
            raise PolicyFileError(
                f"{path}: the map is over {pf.qmap.dim} dimensions with {pf.qmap.n_actions} "
                f"actions; the intercept needs {STATE_DIM} and {N_ACTIONS}"
            )
        _CACHE.clear()  # at most one version of any file: keep the cache small
        _CACHE[key] = pf
    return pf


class LearnedIntercept(Behaviour):
    """Intercept a ball rolling towards the robot with a learned policy (module docstring).

    Args:
        policy: the policy file (``package:NAME`` for a shipped one)
        hold_cycles: control cycles each action is held (6 = 0.24 s, as trained)
        min_speed: invocable for a ball rolling at least this fast (m/s) ...
        max_angle: ... within this angle (deg) of straight at the robot ...
        margin: ... and this fraction of each range inside the working area's outer edges
        release_speed: committed while the ball rolls at least this fast (m/s) inside the area
        gated: false: invocable wherever there is a ball (the policy alone)
        v_max: robot speed limit (m/s), for the prediction of a compensating policy
        command_delay_cycles: control cycles between issuing a command and its effect ...
        observation_delay_cycles: ... and the age of the world state (compensating policies)
    """

    kind = "learned_intercept"

    def __init__(
        self,
        name: str | None = None,
        policy: str | Path = DEFAULT_POLICY,
        hold_cycles: int = ACTION_CYCLES,
        min_speed: float = 0.3,
        max_angle: float = 45.0,
        margin: float = 0.05,
        release_speed: float = 0.05,
        gated: bool = True,
        v_max: float = DEFAULT_V_MAX,
        command_delay_cycles: int = 0,
        observation_delay_cycles: int = 0,
    ) -> None:
        super().__init__(name)
        if not (isinstance(hold_cycles, int) and not isinstance(hold_cycles, bool)):
            raise ValueError(f"hold_cycles must be an integer, got {hold_cycles!r}")
        if hold_cycles < 1:
            raise ValueError(f"hold_cycles must be >= 1, got {hold_cycles}")
        for n, v, lo, hi in (
            ("min_speed", min_speed, 0.0, math.inf),
            ("max_angle", max_angle, 0.0, 90.0),
            ("margin", margin, 0.0, 0.45),
            ("release_speed", release_speed, 0.0, math.inf),
        ):
            if not (lo <= float(v) <= hi):
                raise ValueError(f"{n} must be between {lo:g} and {hi:g}, got {v!r}")
        for n, v in (
            ("command_delay_cycles", command_delay_cycles),
            ("observation_delay_cycles", observation_delay_cycles),
        ):
            if not (isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 50):
                raise ValueError(f"{n} must be an integer between 0 and 50, got {v!r}")
        if not (math.isfinite(float(v_max)) and v_max > 0):
            raise ValueError(f"v_max must be a positive number, got {v_max!r}")
        if release_speed > min_speed:
            raise ValueError(
                f"release_speed ({release_speed}) must be <= min_speed ({min_speed}): "
                "the commitment is the looser test"
            )
        self.policy_path = resolve_path(policy)
        self.pf = load_policy_cached(self.policy_path)
        self.hold_cycles = hold_cycles
        self.min_speed = float(min_speed)
        self.max_angle = float(max_angle)
        self.margin = float(margin)
        self.release_speed = float(release_speed)
        self.gated = bool(gated)
        self.v_max = float(v_max)
        self.command_delay_cycles = command_delay_cycles
        self.observation_delay_cycles = observation_delay_cycles
        self.compensate = bool(getattr(self.pf, "compensate", False))
        delays = (command_delay_cycles, observation_delay_cycles) if self.compensate else (0, 0)
        self._in_flight = CommandsInFlight(1, *delays)
        """The accelerations sent, for a compensating policy's prediction."""
        self._row = np.zeros((1, STATE_SIZE))
        self._pred = np.zeros((1, STATE_SIZE))
        self._one = np.ones(1, dtype=np.bool_)
        m = self.pf.qmap
        self._mirror = bool(self.pf.mirror)
        self.lo = m.lo
        """Lower corner of the working area (the map's box) in MDP coordinates."""
        self.hi = m.hi
        span = self.hi - self.lo
        self._lo_in = self.lo + self.margin * span
        self._hi_in = self.hi - self.margin * span
        if self._mirror:
            self._lo_in[1] = self.lo[1]  # y = 0 is the symmetry axis, not an edge
        self._lo_in[4] = self.lo[4]  # slow balls are ruled out by min_speed
        self._x = np.zeros(STATE_DIM)
        self._idx = np.zeros(STATE_DIM + 1, dtype=np.int64)
        self._w = np.zeros(STATE_DIM + 1)
        self._q = np.zeros(N_ACTIONS)
        self._u: tuple[float, float] | None = None
        """The direction the ball was last seen rolling in (the MDP frame of a ball at rest)."""
        self._k = 0
        self._acc = (0.0, 0.0)
        self.action = -1
        """The action being held (-1 before the first)."""
        self._warm_up()

    def _warm_up(self) -> None:
        """Run every kernel a decision uses once, so that the first real tick does not pay for
        loading them from numba's cache (~100 ms, more than two control cycles)."""
        m = self.pf.qmap
        mdp_state(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, self._x)
        canonical_state(self._x)
        k = features(m.kind, self._x, m.knots, m.counts, m.strides, self._idx, self._w)
        q_values(m.W, self._idx, self._w, k, self._q)
        mirror_action(0)
        action_acceleration(0, 1.0, 0.0)
        self._one[0] = False
        self._in_flight.predict(self._row, self._one, self.v_max, self._pred)
        self._one[0] = True

    def parameters(self) -> dict[str, object]:
        p = dict(super().parameters())
        p["policy"] = describe_path(self.policy_path)
        return p

    # -- the MDP state -----------------------------------------------------------------------

    def _direction(self, world: WorldState) -> tuple[float, float] | None:
        b = world.ball
        s = math.hypot(b.vx, b.vy)
        if s > 0.0:
            return b.vx / s, b.vy / s
        return self._u

    def mdp_state(self, world: WorldState) -> np.ndarray | None:
        """The 5-D MDP state of ``world`` (not mirrored), or None where it has none (no
        usable ball, or one that was never seen rolling)."""
        if usable(world) is not None:
            return None
        u = self._direction(world)
        if u is None:
            return None
        x = np.empty(STATE_DIM)
        self._fill(world, u, x)
        return x

    def _fill(self, world: WorldState, u: tuple[float, float], x: np.ndarray) -> None:
        r = world.robot
        b = world.ball
        mdp_state(b.x - r.x, b.y - r.y, r.vx, r.vy, u[0], u[1], math.hypot(b.vx, b.vy), x)

    def _canonical(self, world: WorldState, u: tuple[float, float]) -> bool:
        self._fill(world, u, self._x)
        return bool(canonical_state(self._x)) if self._mirror else False

    def _outside(self, lo: np.ndarray, hi: np.ndarray) -> str | None:
        x = self._x
        for d in range(STATE_DIM):
            if not lo[d] <= x[d] <= hi[d]:
                what = "|ball y|" if (d == 1 and self._mirror) else DIM_NAMES[d]
                return (
                    f"outside the trained working area: {what} {x[d]:.2f} not in "
                    f"[{lo[d]:.2f}, {hi[d]:.2f}]"
                )
        return None

    def _decision_state(self, world: WorldState, u: tuple[float, float]) -> tuple[float, float]:
        """Fill ``self._x`` with the state the policy decides on (predicted to when the command
        acts, for a compensating policy with delays); return the ball direction there."""
        if not self._in_flight.depth:
            self._fill(world, u, self._x)
            return u
        r = world.robot
        b = world.ball
        row = self._row[0]
        row[RX], row[RY], row[RVX], row[RVY] = r.x, r.y, r.vx, r.vy
        row[HEADING], row[OMEGA] = r.heading, r.omega
        row[BX], row[BY] = b.x, b.y
        row[BUX], row[BUY] = u
        row[BSPEED] = math.hypot(b.vx, b.vy)
        self._in_flight.predict(self._row, self._one, self.v_max, self._pred)
        p = self._pred[0]
        mdp_state(p[BX] - p[RX], p[BY] - p[RY], p[RVX], p[RVY], p[BUX], p[BUY], p[BSPEED], self._x)
        return float(p[BUX]), float(p[BUY])

    def greedy(self, world: WorldState) -> tuple[int, tuple[float, float]]:
        """The greedy action in ``world`` and the ball direction of its frame (needs a usable
        ball with a known direction)."""
        u = self._decision_state(world, self._direction(world))
        mirrored = bool(canonical_state(self._x)) if self._mirror else False
        m = self.pf.qmap
        k = features(m.kind, self._x, m.knots, m.counts, m.strides, self._idx, self._w)
        q_values(m.W, self._idx, self._w, k, self._q)
        a = int(np.argmax(self._q))  # the first of equal values, as training's greedy
        return (mirror_action(a) if mirrored else a), u

    # -- the contract ------------------------------------------------------------------------

    def _check(self, world: WorldState, strict: bool) -> bool:
        why = usable(world)
        if why is None:
            u = self._direction(world)
            s = world.ball.speed
            if u is None:
                why = "ball never seen rolling (no MDP frame)"
            elif not self.gated:
                return True
            elif s < (lim := self.min_speed if strict else self.release_speed):
                why = f"ball rolls at {s:.2f} m/s (< {lim:g})"
            else:
                self._canonical(world, u)
                x = self._x
                if strict and x[0] >= 0.0:
                    why = "ball is not rolling towards the robot"
                elif strict and math.degrees(math.atan2(abs(x[1]), -x[0])) > self.max_angle:
                    a = math.degrees(math.atan2(abs(x[1]), -x[0]))
                    why = f"ball rolls {a:.0f} deg off straight at the robot (> {self.max_angle:g})"
                else:
                    lo, hi = (self._lo_in, self._hi_in) if strict else (self.lo, self.hi)
                    why = self._outside(lo, hi)
                    if why is None:
                        return True
        self.why = why
        return False

    def invocation(self, world: WorldState) -> bool:
        return self._check(world, True)

    def commitment(self, world: WorldState) -> bool:
        return self._check(world, False)

    def gain_control(self, world: WorldState) -> None:
        self._k = 0

    def sent(self, command: DriveCommand, world: WorldState) -> None:
        r = world.robot
        self._in_flight.issued(np.asarray(drive_acceleration(command, r.vx, r.vy)))
        b = world.ball
        if b is not None:
            s = math.hypot(b.vx, b.vy)
            if s > 0.0 and math.isfinite(s):
                self._u = (b.vx / s, b.vy / s)

    def command(self, world: WorldState) -> DriveCommand:
        if usable(world) is not None:
            return DriveCommand.stop()
        u = self._direction(world)
        if u is None:
            return DriveCommand.stop()
        self._u = u
        if self._k == 0:
            self.action, ud = self.greedy(world)
            self._acc = action_acceleration(self.action, ud[0], ud[1])
        self._k = (self._k + 1) % self.hold_cycles
        b = world.ball
        return DriveCommand(self._acc[0], self._acc[1], face=(b.x, b.y))
