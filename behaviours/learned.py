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

With ``lookahead = K`` (1..4) each decision plans K actions ahead on the reference model, the
learned Q at the leaves (:mod:`tribots.core.planner`), from the world it is given; ``v_max`` is
the robot's speed limit the plan assumes. ``lookahead = 0`` (the default) is the greedy policy.

With ``gated = false`` the behaviour plays the policy wherever there is a ball (the policy
alone, as ``tribots eval`` scores it; for comparisons).

The behaviour decides on the world it is given. A policy trained with latency compensation
(its file says ``compensate``) was trained on the state predicted to the moment its command
takes effect: that is the world the world model gives (or, offline, the world source), as the
batch scorer predicts it through :mod:`tribots.core.latency`.
"""

import math
from pathlib import Path

import numpy as np

from behaviours.base import Behaviour, describe_path, resolve_path, usable
from behaviours.handcoded import DEFAULT_V_MAX
from behaviours.params import between, count, positive, require
from tribots.core.approx import features, q_values
from tribots.core.constants import ACTION_CYCLES
from tribots.core.mdp import (
    N_ACTIONS,
    STATE_DIM,
    action_acceleration,
    canonical_state,
    mdp_state,
    mirror_action,
)
from tribots.core.planner import MAX_LOOKAHEAD, Planner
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

__all__ = ["DEFAULT_POLICY", "LearnedIntercept", "load_policy_cached", "shipped_policy"]

DEFAULT_POLICY = "package:intercept-{preset}.policy"
"""The policy shipped for the preset the robot runs as: ``{preset}`` is replaced by its name
(``grid``, ``lattice`` or ``delay``; ``lattice`` on a robot that states none)."""
DEFAULT_PRESET = "lattice"


def shipped_policy(preset: str = DEFAULT_PRESET) -> str:
    """The name of the policy shipped for ``preset`` (``package:intercept-PRESET.policy``)."""
    return DEFAULT_POLICY.replace("{preset}", preset)


DIM_NAMES = ("ball x", "ball y", "robot vx", "robot vy", "ball speed")
"""The MDP state's coordinates (ball frame), for messages."""

POLICY_CACHE_FILES = 4
"""Policy files kept loaded at once (a tree file is checked with the lattice policy, then run
with the preset's: two at least, or every episode's tree decompresses both again)."""

_CACHE: dict[str, tuple[int, int, PolicyFile]] = {}
"""Resolved path -> (modification time, size, the file), least recently used first."""


def load_policy_cached(path: Path) -> PolicyFile:
    """Load a policy file once per (path, modification time, size); trees built again and
    again (one per scenario episode) share the read-only map. One version of a file is kept,
    and the :data:`POLICY_CACHE_FILES` files used last."""
    try:
        st = path.stat()
    except OSError as e:
        hint = ""
        if describe_path(path).startswith("package:intercept-"):
            hint = (
                " (a policy shipped with tribots is missing; train one with "
                "`tribots train --preset PRESET --out FILE` and name it in the tree)"
            )
        raise PolicyFileError(f"policy file {path}: {e.strerror or e}{hint}") from None
    key, version = str(path.resolve()), (st.st_mtime_ns, st.st_size)
    hit = _CACHE.pop(key, None)
    if hit is not None and hit[:2] == version:
        _CACHE[key] = hit  # now the most recently used
        return hit[2]
    pf = load_policy_file(path)
    if pf.qmap.dim != STATE_DIM or pf.qmap.n_actions != N_ACTIONS:
        raise PolicyFileError(
            f"{path}: the map is over {pf.qmap.dim} dimensions with {pf.qmap.n_actions} "
            f"actions; the intercept needs {STATE_DIM} and {N_ACTIONS}"
        )
    _CACHE[key] = (*version, pf)
    while len(_CACHE) > POLICY_CACHE_FILES:
        del _CACHE[next(iter(_CACHE))]
    return pf


class LearnedIntercept(Behaviour):
    """Intercept a ball rolling towards the robot with a learned policy (module docstring).

    Args:
        policy: the policy file (``package:NAME`` for a shipped one; ``{preset}`` in it is
            replaced by ``preset``)
        hold_cycles: control cycles each action is held (6 = 0.24 s, as trained)
        min_speed: invocable for a ball rolling at least this fast (m/s) ...
        max_angle: ... within this angle (deg) of straight at the robot ...
        margin: ... and this fraction of each range inside the working area's outer edges
        release_speed: committed while the ball rolls at least this fast (m/s) inside the area
        max_distance: invocable only for a ball at most this far (m) from the robot: the final
            approach, where a soft touch is won or lost (inf: anywhere in the area)
        hand_over_within: hand the ball to the next option once it is closer than this (m,
            centre to centre) ...
        hand_over_speed: ... and the robot has matched its velocity (relative speed below this,
            m/s): the paper's actions (4 m/s^2 held 240 ms) cannot close the last few cm
            softly, the next option's continuous steering can (0: never hand over)
        gated: false: invocable wherever there is a ball (the policy alone)
        lookahead: actions to plan ahead on the model at each decision (0: greedy; at most 4)
        v_max: robot speed limit (m/s) the plan assumes
        preset: the preset the robot runs as (a runner gives its own): names the policy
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
        max_distance: float = math.inf,
        hand_over_within: float = 0.0,
        hand_over_speed: float = 0.0,
        gated: bool = True,
        lookahead: int = 0,
        v_max: float = DEFAULT_V_MAX,
        preset: str = DEFAULT_PRESET,
    ) -> None:
        super().__init__(name)
        self.lookahead = count("lookahead", lookahead, 0)
        require(
            lookahead <= MAX_LOOKAHEAD,
            f"lookahead must be <= {MAX_LOOKAHEAD} (8 ** lookahead sequences), got {lookahead}",
        )
        self.v_max = positive("v_max", v_max)
        self.hold_cycles = count("hold_cycles", hold_cycles, 1)
        self.min_speed = between("min_speed", min_speed, 0.0, math.inf)
        self.max_angle = between("max_angle", max_angle, 0.0, 90.0)
        self.margin = between("margin", margin, 0.0, 0.45)
        self.release_speed = between("release_speed", release_speed, 0.0, math.inf)
        self.max_distance = between("max_distance", max_distance, 0.0, math.inf)
        self.hand_over_within = between("hand_over_within", hand_over_within, 0.0, 10.0)
        self.hand_over_speed = between("hand_over_speed", hand_over_speed, 0.0, 10.0)
        require(
            release_speed <= min_speed,
            f"release_speed ({release_speed}) must be <= min_speed ({min_speed}): "
            "the commitment is the looser test",
        )
        self.preset = str(preset)
        require(self.preset.isidentifier(), f"preset must be a plain name, got {preset!r}")
        if "{preset}" in str(policy):  # a tree file's value may come as a Path
            policy = str(policy).replace("{preset}", self.preset)
        self.policy_path = resolve_path(policy)
        self.pf = load_policy_cached(self.policy_path)
        self.gated = bool(gated)
        self.compensate = bool(getattr(self.pf, "compensate", False))
        """The policy was trained on states predicted to command time (the world it gets)."""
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
        self._planner = Planner(m, self._mirror, self.v_max, self.lookahead)
        self._row = np.zeros(STATE_SIZE)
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
        if self.lookahead:
            self._row[:] = 0.0
            self._row[BX] = 1.0
            self._row[BUX] = -1.0
            self._row[BSPEED] = 1.0
            self._planner.plan(self._row)

    def parameters(self) -> dict[str, object]:
        p = dict(super().parameters())
        p["policy"] = describe_path(self.policy_path)
        return p

    # -- the MDP state -----------------------------------------------------------------------

    def _remember(self, world: WorldState) -> None:
        """Keep the direction the ball rolls in, from every world the behaviour reads: a ball
        that comes to rest keeps the MDP frame it last rolled in."""
        b = world.ball
        if b is not None:
            s = math.hypot(b.vx, b.vy)
            if s > 0.0 and math.isfinite(s):
                self._u = (b.vx / s, b.vy / s)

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

    def greedy(self, world: WorldState) -> tuple[int, tuple[float, float]]:
        """The greedy action in ``world`` and the ball direction of its frame (needs a usable
        ball with a known direction)."""
        u = self._direction(world)
        self._fill(world, u, self._x)
        mirrored = bool(canonical_state(self._x)) if self._mirror else False
        m = self.pf.qmap
        k = features(m.kind, self._x, m.knots, m.counts, m.strides, self._idx, self._w)
        q_values(m.W, self._idx, self._w, k, self._q)
        a = int(np.argmax(self._q))  # the first of equal values, as training's greedy
        return (mirror_action(a) if mirrored else a), u

    def state_row(self, world: WorldState, u: tuple[float, float]) -> np.ndarray:
        """``world`` as a state row of the reference model (``tribots.core.state``), the ball
        rolling along ``u``; the row is the behaviour's own, overwritten by the next call."""
        r = world.robot
        b = world.ball
        s = self._row
        s[RX], s[RY], s[RVX], s[RVY] = r.x, r.y, r.vx, r.vy
        s[HEADING], s[OMEGA] = r.heading, r.omega
        s[BX], s[BY], s[BUX], s[BUY] = b.x, b.y, u[0], u[1]
        s[BSPEED] = math.hypot(b.vx, b.vy)
        return s

    def decide(self, world: WorldState) -> tuple[int, tuple[float, float]]:
        """The action to take in ``world``: greedy, or planned ``lookahead`` actions ahead."""
        if self.lookahead == 0:
            return self.greedy(world)
        u = self._direction(world)
        a, _ = self._planner.plan(self.state_row(world, u))
        return a, u

    # -- the contract ------------------------------------------------------------------------

    def _check(self, world: WorldState, strict: bool) -> bool:
        self._remember(world)
        why = usable(world)
        if why is None:
            u = self._direction(world)
            s = world.ball.speed
            if u is None:
                why = "ball never seen rolling (no MDP frame)"
            elif not self.gated:
                return True
            elif (why := self._handed_over(world)) is not None:
                pass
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
                elif strict and (d := math.hypot(x[0], x[1])) > self.max_distance:
                    why = f"ball is {d:.2f} m away (> {self.max_distance:g})"
                else:
                    lo, hi = (self._lo_in, self._hi_in) if strict else (self.lo, self.hi)
                    why = self._outside(lo, hi)
                    if why is None:
                        return True
        self.why = why
        return False

    def _handed_over(self, world: WorldState) -> str | None:
        """Why the ball is the next option's now (both tests, so it is not taken back)."""
        r, b = world.robot, world.ball
        d = math.hypot(b.x - r.x, b.y - r.y)
        if d >= self.hand_over_within:
            return None
        rel = math.hypot(b.vx - r.vx, b.vy - r.vy)
        if rel >= self.hand_over_speed:
            return None
        return (
            f"ball {d:.2f} m away (< {self.hand_over_within:g}) at {rel:.2f} m/s relative "
            f"(< {self.hand_over_speed:g}): handed over for the final touch"
        )

    def invocation(self, world: WorldState) -> bool:
        return self._check(world, True)

    def commitment(self, world: WorldState) -> bool:
        return self._check(world, False)

    def gain_control(self, world: WorldState) -> None:
        self._k = 0

    def command(self, world: WorldState) -> DriveCommand:
        self._remember(world)
        if usable(world) is not None:
            return DriveCommand.stop()
        u = self._direction(world)
        if u is None:
            return DriveCommand.stop()
        self._u = u
        if self._k == 0:
            self.action, ud = self.decide(world)
            self._acc = action_acceleration(self.action, ud[0], ud[1])
        self._k = (self._k + 1) % self.hold_cycles
        b = world.ball
        return DriveCommand(self._acc[0], self._acc[1], face=(b.x, b.y))
