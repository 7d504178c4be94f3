"""The controller of one cycle: the world model and a behaviour tree, a frame in, a command out.

:class:`Controller` is what the control loop (:mod:`tribots.runtime.loop`) drives, one phase at a
time (``update``: the frame into the world model and the estimate for the decision;
``decide``: the tree's command; ``issued``: the world model told what was sent), and also a
*controller step* ``frame -> DriveCommand`` (``__call__``) as ``tribots replay`` wants one:
:func:`controller_step` builds it from the arguments a run records in its log's header
(``controller_args``), so a replay reproduces every command.

Latency compensation is the world model's (``WorldModelConfig.for_preset``: the frames are
``observation_delay_cycles`` old, commands act ``command_delay_cycles`` after they are sent;
the estimate is predicted to the moment the command being decided takes effect); the
behaviours decide on the world they are given. With ``compensate=False`` the estimate is
the world at the last frame's time, not predicted at all.

A new episode (a simulator's reset; :meth:`Controller.reset`, also done by itself when the
frames' time goes backwards) gets a fresh world model and tree, built ahead of time by
:meth:`Controller.prepare` outside the hot phase. The first frame after a reset is the state
before any step (``docs/protocol.md`` section 6): the decision is made for its own time.
"""

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from behaviours.base import Behaviour, drive_acceleration
from behaviours.failures import FailureLog
from behaviours.ticker import FORCED_STOP, TreeTicker
from tribots.core.constants import CYCLE_DT
from tribots.core.planner import check_lookahead
from tribots.core.types import DriveCommand, SensorFrame, WorldState

__all__ = [
    "FORCED_STOP",
    "POLICIES",
    "Controller",
    "ControllerConfig",
    "controller_step",
]

POLICIES = ("learned", "catch")
"""Policies that can be played alone instead of a tree (besides a policy file)."""

STEP_FACTORY = "tribots.runtime.controller:controller_step"
"""What a run's log names as its controller (``tribots replay``)."""


@dataclass(frozen=True)
class _Delays:
    """The duck-typed preset ``WorldModelConfig.for_preset`` reads."""

    command_delay_cycles: int
    observation_delay_cycles: int
    v_max: float
    max_time: float
    name: str


@dataclass(frozen=True)
class ControllerConfig:
    """Everything that makes a controller: the robot's delays and limits, the behaviours."""

    command_delay_cycles: int = 0
    observation_delay_cycles: int = 0
    v_max: float = 2.5
    horizon: float = 3.0
    preset: str = "lattice"
    """The preset the robot side runs as (a simulator states it): names the shipped policy."""
    """Latest meeting time the planning behaviours consider (s)."""
    compensate: bool = True
    """The world model predicts to command time; False: the estimate at the frame's time."""
    tree: str | None = None
    """Tree file (None: the shipped tree)."""
    policy: str | None = None
    """Play this alone instead of a tree: ``learned`` (the shipped policy), ``catch``, or a
    policy file."""
    lookahead: int | None = None
    """Actions the learned intercept plans ahead on the model (0: greedy). None: a learned
    policy alone is greedy and a tree keeps its own setting; given, it is the tree's default
    (a behaviour's own table wins)."""
    observation_age_s: float | None = None
    """A robot file's observation delay (s), instead of ``observation_delay_cycles``."""
    command_dead_time_s: float | None = None
    """A robot file's command dead time (s), instead of ``command_delay_cycles``."""
    a_max: float | None = None
    """A robot file's acceleration limit (m/s^2): what the world model predicts the drive
    with (None: the reference model's 4 m/s^2)."""

    def __post_init__(self) -> None:
        for n in ("command_delay_cycles", "observation_delay_cycles"):
            v = getattr(self, n)
            if not (isinstance(v, int) and 0 <= v <= 50):
                raise ValueError(f"{n} must be an integer between 0 and 50, got {v!r}")
        for n in ("observation_age_s", "command_dead_time_s"):
            v = getattr(self, n)
            if v is not None and not (isinstance(v, float | int) and 0.0 <= v <= 2.0):
                raise ValueError(f"{n} must be from 0 to 2 s or None, got {v!r}")
        if not (math.isfinite(self.v_max) and self.v_max > 0):
            raise ValueError(f"v_max must be positive, got {self.v_max}")
        if self.a_max is not None and not (math.isfinite(self.a_max) and self.a_max > 0):
            raise ValueError(f"a_max must be positive or None, got {self.a_max}")
        if self.lookahead is not None:
            check_lookahead(self.lookahead)
            if self.lookahead and self.policy == "catch":
                raise ValueError("lookahead is for learned policies; catch does not plan")

    @classmethod
    def from_sim(cls, sim: Any, **kw: Any) -> "ControllerConfig":
        """The settings for a simulator that stated its delays (``welcome.sim``, a preset)."""
        return cls(
            command_delay_cycles=int(sim.command_delay_cycles),
            observation_delay_cycles=int(sim.observation_delay_cycles),
            v_max=float(sim.v_max),
            horizon=float(sim.max_time),
            # a welcome's sim info names its preset ``preset``; a Preset itself, ``name``
            preset=str(getattr(sim, "preset", None) or sim.name),
            **kw,
        )

    def as_args(self) -> dict[str, Any]:
        """Keyword arguments of :func:`controller_step` (plain values, for a log header)."""
        return asdict(self)

    def describe(self) -> str:
        if self.policy is None:
            what = f"tree {self.tree}" if self.tree else "the default tree"
        elif self.policy in POLICIES:
            what = f"{self.policy} alone"
        else:
            what = f"learned alone ({self.policy})"
        if self.lookahead and self.policy != "catch":
            what += f", lookahead {self.lookahead}"
        d = self._observation_age() + self._dead_time()
        comp = (
            f"predicted {d * 1e3:.0f} ms ahead"
            if self.compensate and d
            else "no prediction"
            if d
            else "no delays"
        )
        return f"{what} on the world model ({comp})"

    def world_model_config(self) -> Any:
        from worldmodel import WorldModelConfig

        d = self._delays()
        limits = {} if self.a_max is None else {"a_max": float(self.a_max)}
        if self.compensate:
            return WorldModelConfig.for_preset(
                d,
                observation_age=self._observation_age(),
                command_dead_time=self._dead_time(),
                **limits,
            )
        return WorldModelConfig.for_preset(d, observation_age=0.0, command_dead_time=0.0, **limits)

    def _observation_age(self) -> float:
        if self.observation_age_s is not None:
            return self.observation_age_s
        return self.observation_delay_cycles * CYCLE_DT

    def _dead_time(self) -> float:
        if self.command_dead_time_s is not None:
            return self.command_dead_time_s
        return self.command_delay_cycles * CYCLE_DT

    def _delays(self) -> _Delays:
        return _Delays(
            self.command_delay_cycles,
            self.observation_delay_cycles,
            self.v_max,
            self.horizon,
            self.preset,
        )

    def load_tree(self) -> Any:
        """The tree file read and checked (a ``behaviours.config.TreeConfig``; None for a
        ``policy`` tree): reading builds a trial tree, so a controller reads it once and builds
        each episode's tree from it (:meth:`build_tree`)."""
        if self.policy is not None:
            return None
        from behaviours.config import load_config

        return load_config(self.tree)

    def build_tree(self, loaded: Any = None) -> Behaviour:
        """The behaviours; they decide on the world they are given (the world model predicts
        it to command time, offline the world source does). ``loaded``: the tree file as
        :meth:`load_tree` read it (read here if not given)."""
        from behaviours.trees import catch_alone, learned_alone, preset_defaults

        d: Any = self._delays()
        if self.policy is None:
            defaults = preset_defaults(d)
            if self.lookahead is not None:
                defaults["lookahead"] = self.lookahead
            return (loaded if loaded is not None else self.load_tree()).build(defaults)
        if self.policy == "catch":
            return catch_alone(d)
        k = self.lookahead or 0
        if self.policy == "learned":
            from behaviours.learned import shipped_policy

            return learned_alone(shipped_policy(self.preset), lookahead=k, v_max=self.v_max)
        return learned_alone(Path(self.policy), lookahead=k, v_max=self.v_max)


class Controller:
    """World model plus behaviour tree (module docstring)."""

    def __init__(self, config: ControllerConfig | None = None) -> None:
        self.config = config or ControllerConfig()
        self._wm_config = self.config.world_model_config()
        self._spare: tuple[Any, Behaviour] | None = None
        self._tree_file = self.config.load_tree()
        self.wm, self.tree = self._build()
        self.failures = FailureLog()
        """Exceptions of the behaviours, per behaviour, over every episode's tree."""
        self.ticker = TreeTicker(self.tree, self.failures)
        """Ticks the tree: control, the decision trace, the leaf in control."""
        self.t_now = math.nan
        """The controller's "now" on the robot's clock at the last decision."""
        self.episodes = 0
        self._episode_start = False
        self._last_t = -math.inf

    def _build(self) -> tuple[Any, Behaviour]:
        from worldmodel import WorldModel

        return WorldModel(self._wm_config), self.config.build_tree(self._tree_file)

    def prepare(self) -> None:
        """Build the next episode's world model and tree now (outside the hot phase)."""
        if self._spare is None:
            self._spare = self._build()

    def reset(self) -> None:
        """A new episode: fresh world model and tree; the next frame is the state before any
        step."""
        self.ticker.stop()
        self.wm, self.tree = self._spare if self._spare is not None else self._build()
        self.ticker = TreeTicker(self.tree, self.failures)
        self._spare = None
        self._episode_start = True
        self._last_t = -math.inf
        self.episodes += 1

    # ------------------------------------------------------------------ the phases

    def update(self, frame: SensorFrame) -> WorldState:
        """The frame into the world model; the world the decision is for."""
        if frame.t < self._last_t:  # the robot side started again (a simulator's reset)
            self.reset()
        self._last_t = max(self._last_t, frame.t)
        wm = self.wm
        wm.observe(frame)
        if self._episode_start:
            t_now = wm.last_t if math.isfinite(wm.last_t) else float(frame.t)
            self._episode_start = False
        else:
            t_now = wm.now()
        self.t_now = t_now
        return wm.estimate(t_now)

    def decide(self, world: WorldState) -> DriveCommand:
        """The tree's command in ``world`` (the first decision of an episode hands the tree
        control)."""
        return self.ticker.tick(world)

    @property
    def leaf(self) -> str:
        """The behaviour in control at the last decision (:data:`FORCED_STOP` before one)."""
        return self.ticker.leaf

    def issued(self, cmd: DriveCommand, world: WorldState) -> None:
        """Tell the world model what the drive will do with the command sent."""
        acc = drive_acceleration(cmd, world.robot.vx, world.robot.vy)
        self.wm.command_issued(DriveCommand(*acc), self.t_now)

    def __call__(self, frame: SensorFrame) -> DriveCommand:
        """One whole cycle: a controller step for ``tribots replay``."""
        world = self.update(frame)
        cmd = self.decide(world)
        self.issued(cmd, world)
        return cmd


def controller_step(**args: Any) -> Controller:
    """The controller a run recorded (``ControllerConfig`` fields as keyword arguments)."""
    return Controller(ControllerConfig(**args))
