"""The scenario runner: a behaviour tree against the single-episode simulator.

Each control cycle: the *world source* turns the episode into the ``WorldState`` the tree
sees, the tree decides (:class:`behaviours.ticker.TreeTicker`, as on the robot), and the
command's acceleration (:func:`behaviours.base.drive_acceleration`) drives the episode for one
cycle. No network, no filters: for tests, and to compare trees on the same test cases.

The world source is pluggable (:class:`WorldSource`); every source hands the tree the world
at the moment its command takes effect, as the world model does on the robot, so behaviours
decide on the world they are given. :class:`TruthSource` gives the truth
(``sim.truth.world_state_from_row``) of what a controller may see, ``Episode.observe()`` (as
old as the preset's observation delay), predicted with the model through the commands in
flight (:mod:`tribots.core.latency`, as the batch scorer predicts for its policies); so a tree
of ``catch`` alone scores what ``tribots eval --policy catch`` does. :class:`EstimateSource`
gives the world model's estimate instead, fed by the simulator's sensor frames (noisy or
not). :class:`CommandTimeTruthSource` gives the exact truth at command time.

A tree is built afresh for each episode (``make_tree``), so that no state carries over.
"""

import math
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from behaviours.base import Behaviour, drive_acceleration
from behaviours.ticker import TreeTicker
from sim.batch import Episode
from sim.cases import DEFAULT_TEST_SEED, make_cases
from sim.presets import Preset
from sim.scoring import OutcomeFigures, outcome_figures
from sim.truth import world_state_from_row
from tribots.core.constants import CYCLE_DT
from tribots.core.latency import CommandsInFlight
from tribots.core.progress import progress_text
from tribots.core.state import STATE_SIZE
from tribots.core.types import DriveCommand, WorldState

__all__ = [
    "CommandTimeTruthSource",
    "EpisodeResult",
    "EstimateSource",
    "ScenarioResult",
    "TruthSource",
    "WorldSource",
    "run_episode",
    "run_scenarios",
]


class WorldSource(Protocol):
    """Turns the simulated episode into what the behaviours see, one cycle at a time."""

    name: str

    def reset(self, episode: Episode) -> None:
        """A new episode starts."""

    def world(self, episode: Episode) -> WorldState:
        """The world state for the decision at the start of the current cycle."""

    def sent(self, command: DriveCommand, acceleration: tuple[float, float]) -> None:
        """The command sent this cycle, and the acceleration it was turned into."""


class EstimateSource:
    """The world model's estimate from the simulator's sensor frames, as on the robot.

    Each episode gets a fresh :class:`worldmodel.WorldModel` set up with the preset's delays
    and a sensor model seeded from ``seed`` and the episode's number, so a run is repeatable.
    """

    name = "estimate"

    def __init__(self, noisy: bool = True, seed: int = 0) -> None:
        self.noisy = noisy
        self.seed = seed
        self._episodes = 0
        self._t_now = 0.0

    def reset(self, episode: Episode) -> None:
        from sim.sensors import SensorModel
        from worldmodel import WorldModel, WorldModelConfig

        self.model = WorldModel(WorldModelConfig.for_preset(episode.preset))
        self.sensors = SensorModel(self.noisy, seed=self.seed * 1_000_003 + self._episodes)
        self._episodes += 1

    def world(self, episode: Episode) -> WorldState:
        from sim.sensors import sense

        frame = sense(episode, self.sensors)
        if frame is not None:
            self.model.observe(frame)
        self._t_now = episode.cycle * CYCLE_DT
        return self.model.estimate(self._t_now)

    def sent(self, command: DriveCommand, acceleration: tuple[float, float]) -> None:
        # the model predicts through what the drive will really do, not the request
        self.model.command_issued(DriveCommand(*acceleration), self._t_now)


class CommandTimeTruthSource:
    """The true state at the moment the command being decided takes effect: perfect sensing
    and perfect latency compensation (the episode is copied and run on through the commands
    in flight), against which the model's prediction (:class:`TruthSource`, the world
    model's estimate) is measured; the gap is what the prediction and estimation cost."""

    name = "truth at command time"

    def reset(self, episode: Episode) -> None:
        pass

    def world(self, episode: Episode) -> WorldState:
        import copy

        ahead = copy.deepcopy(episode)
        for _ in range(episode.preset.command_delay_cycles):
            if ahead.done:
                break
            ahead.step(0.0, 0.0)  # queued behind the commands in flight; acts later
        t = (episode.cycle + episode.preset.command_delay_cycles) * CYCLE_DT
        return world_state_from_row(ahead.state, t)

    def sent(self, command: DriveCommand, acceleration: tuple[float, float]) -> None:
        pass


class TruthSource:
    """The exact state a controller may see (``Episode.observe()``), predicted with the model
    through the accelerations sent to the moment the command decided now takes effect, as a
    ``WorldState`` stamped with that time.

    Args:
        compensate: False: the observation as it is, stamped with the time it refers to (what
            a controller that ignores its latency decides on)
    """

    name = "truth"
    compensate = True

    def __init__(self, compensate: bool = True) -> None:
        self.compensate = compensate

    def reset(self, episode: Episode) -> None:
        p = episode.preset
        delays = (p.command_delay_cycles, p.observation_delay_cycles)
        self._in_flight = CommandsInFlight(1, *delays) if self.compensate else None
        self._active = np.ones(1, dtype=np.bool_)
        self._predicted = np.zeros((1, STATE_SIZE))

    def world(self, episode: Episode) -> WorldState:
        p = episode.preset
        obs = episode.observe()
        f = self._in_flight
        if f is None or not f.depth:
            age = min(episode.cycle, p.observation_delay_cycles)
            return world_state_from_row(obs, (episode.cycle - age) * CYCLE_DT)
        f.predict(obs[None, :], self._active, p.v_max, self._predicted)
        t = (episode.cycle + p.command_delay_cycles) * CYCLE_DT
        return world_state_from_row(self._predicted[0], t)

    def sent(self, command: DriveCommand, acceleration: tuple[float, float]) -> None:
        if self._in_flight is not None:
            self._in_flight.issued(np.asarray(acceleration))


@dataclass
class EpisodeResult:
    outcome: str
    """``intercept``, ``contact`` or ``timeout``."""
    time: float
    ticks: int
    switches: int
    """Ticks on which the behaviour in control changed."""
    usage: dict[str, int]
    """Ticks per behaviour in control (the leaf of the active path)."""
    tick_ns: list[int] = field(default_factory=list)
    """Wall time of each tick's decision, when timed."""


def run_episode(
    root: Behaviour,
    episode: Episode,
    source: WorldSource | None = None,
    timed: bool = False,
    on_tick: Callable[[WorldState, DriveCommand, Behaviour], None] | None = None,
) -> EpisodeResult:
    """Tick ``root`` against ``episode`` until it ends."""
    source = source if source is not None else TruthSource()
    source.reset(episode)
    ticker = TreeTicker(root)
    tick_ns: list[int] = []
    perf = time.perf_counter_ns
    while not episode.done:
        world = source.world(episode)
        t0 = perf()
        cmd = ticker.tick(world)
        if timed:
            tick_ns.append(perf() - t0)
        acc = drive_acceleration(cmd, world.robot.vx, world.robot.vy)
        source.sent(cmd, acc)
        if on_tick is not None:
            on_tick(world, cmd, root)
        episode.step(*acc)
    ticker.stop()  # the root loses control at the end
    u = ticker.usage
    return EpisodeResult(episode.outcome, episode.time, u.total, u.switches, dict(u.ticks), tick_ns)


@dataclass
class ScenarioResult(OutcomeFigures):
    """A tree scored on test cases: the figures of ``sim.scoring`` (the batch scorer's
    record holds the same), and which behaviour was in control."""

    tree: str
    preset: str
    source: str
    cases: int
    seed: int
    usage: dict[str, float]
    """Share of all ticks each behaviour was in control."""
    switches_per_episode: float
    seconds: float
    outcomes: list[str] = field(default_factory=list, repr=False)

    def to_dict(self, outcomes: bool = False) -> dict:
        after = ("usage", "switches_per_episode", "seconds") + (("outcomes",) if outcomes else ())
        return self.ordered_dict(("tree", "preset", "source", "cases", "seed"), after)


def run_scenarios(
    make_tree: Callable[[], Behaviour],
    preset: Preset,
    cases: int | np.ndarray = 1000,
    seed: int = DEFAULT_TEST_SEED,
    source: Callable[[], WorldSource] = TruthSource,
    name: str = "tree",
    progress: Callable[[str], None] | None = None,
    timed: bool = False,
    tick_ns: list[int] | None = None,
) -> ScenarioResult:
    """Score a tree (a fresh one per episode from ``make_tree``) on test cases of ``preset``:
    ``make_cases(preset, cases, seed)``, or the given initial states."""
    starts = make_cases(preset, cases, seed) if isinstance(cases, int) else np.asarray(cases)
    n = len(starts)
    if n == 0:
        raise ValueError("no test cases")
    t0 = time.perf_counter()
    outcomes: list[str] = []
    times: list[float] = []
    usage: Counter[str] = Counter()
    switches = 0
    # one source for the run, reset per episode: an estimate's sensor noise is seeded from the
    # episode's number, so each episode gets its own (a source per episode repeated one)
    src = source()
    for i, start in enumerate(starts):
        timed_now = timed or tick_ns is not None
        r = run_episode(make_tree(), Episode(preset, start), src, timed=timed_now)
        outcomes.append(r.outcome)
        if r.outcome == "intercept":
            times.append(r.time)
        usage.update(r.usage)
        switches += r.switches
        if tick_ns is not None:
            tick_ns.extend(r.tick_ns)
        if progress is not None and ((i + 1) % 100 == 0 or i + 1 == n):
            k = outcomes.count("intercept")
            done = progress_text(i + 1, n, time.perf_counter() - t0, "episodes")
            progress(f"{name}: {done}, intercept {100 * k / (i + 1):.1f}%")
    figures = outcome_figures(
        n,
        outcomes.count("intercept"),
        outcomes.count("contact"),
        outcomes.count("timeout"),
        np.asarray(times),
    )
    ticks = sum(usage.values())
    return ScenarioResult(
        tree=name,
        preset=preset.name,
        source=src.name,
        cases=n,
        seed=seed,
        **figures,
        usage={k: v / ticks for k, v in usage.most_common()},
        switches_per_episode=switches / n,
        seconds=time.perf_counter() - t0,
        outcomes=outcomes,
    )


def percentile_us(ns: Sequence[int], q: float) -> float:
    """The ``q``-th percentile of tick times in microseconds."""
    if not ns:
        return math.nan
    return float(np.percentile(np.asarray(ns, dtype=np.float64), q)) / 1e3
