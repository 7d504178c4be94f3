"""The evaluation harness between the link and the controller (sim-only), and its scores.

:class:`ScenarioHook` runs a list of :class:`Start` one after the other: it starts each
episode with a ``reset`` (a named test case or a given initial state) inside the cycle that
saw the last one end, hands the controller only frames of the current episode, reads the
outcome from the frames (``episode``), counts which behaviour was in control, and keeps the
true paths for the pictures. :class:`FreeRunHook` is for a robot (no episodes). The
controller never sees what only a simulator knows: it gets ``frame.sensor``.

An episode cut short by the link is run again, not scored: the loop abandons it when the link
is lost, and a simulator that comes back without it (restarted: a new welcome, frames of no
reset of ours) has it started anew; a reset that goes unanswered because the link went quiet
is sent again when it is back. ``abandoned`` counts the episodes run again.
"""

import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from behaviours.ticker import LeafUsage
from tribots.core.types import DriveCommand, WorldState
from tribots.runtime.loop import LinkError

__all__ = [
    "FreeRunHook",
    "ScenarioHook",
    "Start",
    "make_starts",
    "score",
    "usage_summary",
]

RESET_TIMEOUT_S = 1.0


@dataclass
class Start:
    """One episode to run: how to reset the simulator to it, and what to call it."""

    label: str
    state: Any = None
    case: Any = None
    info: dict = field(default_factory=dict)


class _Episode:
    """One episode as the hooks see it: the leaf in control tick by tick (counted as the tree
    ticker counts it, :class:`behaviours.ticker.LeafUsage`) and the path for the pictures."""

    def __init__(self, index: int, start: Start, reset_seq: int, session: int = 0) -> None:
        self.index = index
        self.start = start
        self.reset_seq = reset_seq
        self.session = session
        """The driver's welcome count when it began (a later welcome: a new session)."""
        self.leaves = LeafUsage()
        self.track: list[tuple[float, float, float, float, int]] = []
        self.names: list[str] = []

    @property
    def usage(self) -> Counter[str]:
        return self.leaves.ticks

    @property
    def switches(self) -> int:
        return self.leaves.switches

    @property
    def ticks(self) -> int:
        return self.leaves.total

    def tick(self, leaf: str, robot: tuple[float, float], ball: tuple[float, float]) -> None:
        self.leaves.count(leaf)
        if leaf not in self.names:
            self.names.append(leaf)
        self.track.append((robot[0], robot[1], ball[0], ball[1], self.names.index(leaf)))


def _positions(frame: Any, world: WorldState) -> tuple[tuple[float, float], tuple[float, float]]:
    """Robot and ball for the pictures: the truth when the simulator sends it."""
    tr = frame.truth
    if tr is not None:
        return (tr.robot[0], tr.robot[1]), (tr.ball[0], tr.ball[1])
    b = world.ball
    ball = (b.x, b.y) if b is not None else (math.nan, math.nan)
    return (world.robot.x, world.robot.y), ball


class ScenarioHook:
    """Runs ``starts`` one after the other on a simulator (module docstring)."""

    def __init__(
        self,
        driver: Any,
        starts: list[Start],
        *,
        max_cycles: int = 100,
        on_episode: Callable[[dict], None] | None = None,
    ) -> None:
        self.driver = driver
        self.starts = starts
        self.max_cycles = max_cycles
        self.on_episode = on_episode
        self.results: list[dict] = []
        self.tracks: list[np.ndarray] = []
        self.done = not starts
        self.current: _Episode | None = None
        self._next = 0
        self._pending_lines: list[dict] = []
        self.abandoned = 0
        self.truth_seen = False
        """The paths are the simulator's true positions (else the world model's)."""

    def abandon(self) -> None:
        """The link was lost mid-episode: run that start again on the next frame."""
        if self.current is not None:
            self._next = self.current.index
            self.abandoned += 1
        self.current = None

    def _session(self) -> int:
        return int(getattr(self.driver, "counts", {}).get("welcome", 0))

    def on_frame(self, frame: Any) -> tuple[Any, bool]:
        ep = frame.episode
        if ep is None:
            raise LinkError("the robot side sends no episodes: not a simulator")
        cur = self.current
        if cur is not None and ep.reset_seq != cur.reset_seq:
            if self._session() == cur.session:
                return None, False  # a frame of the episode before: wait for ours
            self.abandon()  # a new session without our episode: the simulator restarted
            cur = None
        if cur is not None and ep.outcome == "running" and cur.ticks < self.max_cycles:
            return frame, False
        if cur is not None:
            self._finish(cur, ep.outcome if ep.outcome != "running" else "aborted", ep)
        if self._next >= len(self.starts):
            self.done = True
            return None, False
        f = self._begin(self._next)
        return f, f is not None

    def _begin(self, i: int) -> Any:
        """Start episode ``i``: its first frame, or None if the link went quiet first (the
        next frame after it is back starts it again)."""
        s = self.starts[i]
        d = self.driver
        self._next = i
        seq = d.reset(state=s.state, case=s.case)
        if seq is None:
            if d.stale:
                return None
            raise LinkError("could not send a reset to the simulator")
        session = self._session()
        end = time.monotonic() + RESET_TIMEOUT_S
        while True:
            left = end - time.monotonic()
            if left <= 0:
                if d.stale or self._session() != session:
                    return None
                raise LinkError(f"the simulator did not start episode {i + 1} within 1 s")
            f = d.poll(min(left, 0.05))
            err = d.last_error
            if err is not None and err.ref_seq == seq and err.code in ("bad_reset", "unsupported"):
                raise LinkError(f"the simulator refused episode {i + 1}: {err.message}")
            if f is not None and f.episode is not None and f.episode.reset_seq == seq:
                break
        self.current = _Episode(i, s, seq, self._session())
        self._next = i + 1
        return f

    def _finish(self, cur: _Episode, outcome: str, ep: Any) -> None:
        r = {
            "index": cur.index,
            "label": cur.start.label,
            **cur.start.info,
            "outcome": outcome,
            "time": float(ep.time),
            "sim_cycles": int(ep.cycle),
            "ticks": cur.ticks,
            "switches": cur.switches,
            "usage": dict(cur.usage.most_common()),
            "_names": list(cur.names),
        }
        self.results.append(r)
        self.tracks.append(np.asarray(cur.track, dtype=float).reshape(-1, 5))
        self._pending_lines.append(r)
        self.current = None

    def after_cycle(self, frame: Any, world: WorldState, cmd: DriveCommand, leaf: str) -> None:
        if self.current is not None:
            robot, ball = _positions(frame, world)
            self.current.tick(leaf, robot, ball)
            self.truth_seen = frame.truth is not None

    def idle(self) -> None:
        if self._pending_lines:
            lines, self._pending_lines = self._pending_lines, []
            if self.on_episode is not None:
                for r in lines:
                    self.on_episode(r)


class FreeRunHook:
    """A robot (no episodes): every frame goes to the controller; usage and path are kept."""

    done = False

    def __init__(self, keep: int = 20_000) -> None:
        self.ep = _Episode(0, Start("free run"), -1)
        self.keep = keep
        self.truth_seen = False

    def abandon(self) -> None:
        pass

    def on_frame(self, frame: Any) -> tuple[Any, bool]:
        return frame, False

    def after_cycle(self, frame: Any, world: WorldState, cmd: DriveCommand, leaf: str) -> None:
        robot, ball = _positions(frame, world)
        self.truth_seen = frame.truth is not None
        if self.ep.ticks < self.keep:
            self.ep.tick(leaf, robot, ball)
        else:
            self.ep.leaves.count(leaf)  # counted, not drawn

    def idle(self) -> None:
        pass


def make_starts(scenario: str, preset: Any, n: int, seed: int) -> tuple[list[Start], np.ndarray]:
    """The episodes of a scenario and their initial states (simulator rows)."""
    from drivers.protocol import CaseRef, InitialState

    if scenario == "lab":
        from tribots.evaluation.lab import lab_runs, state_rows

        runs = lab_runs(n, seed)
        starts = [
            Start(
                r.label,
                state=InitialState(r.robot, r.ball),
                info={"configuration": r.configuration, "speed": r.speed},
            )
            for r in runs
        ]
        return starts, state_rows(runs)
    if scenario != "random":
        raise ValueError(f"unknown scenario {scenario!r}; use random or lab")
    from sim.cases import make_cases
    from tribots.core.state import BSPEED, BX, BY, RVX, RVY

    rows = make_cases(preset, n, seed)
    starts = []
    for i, row in enumerate(rows):
        dist, speed = math.hypot(row[BX], row[BY]), float(row[BSPEED])
        starts.append(
            Start(
                f"ball {dist:.1f} m, {speed:.1f} m/s",
                case=CaseRef(seed, n, i),
                info={
                    "ball_distance": dist,
                    "ball_speed": speed,
                    "robot_speed": math.hypot(row[RVX], row[RVY]),
                },
            )
        )
    return starts, rows


def score(outcomes: list[str], times: list[float]) -> dict[str, Any]:
    from sim.scoring import outcome_figures

    n = len(outcomes)
    k_int = outcomes.count("intercept")
    k_con = k_int + outcomes.count("contact")
    out: dict[str, Any] = {
        "episodes": n,
        "intercepts": k_int,
        "contacts": k_con,
        "timeouts": outcomes.count("timeout"),
        "aborted": outcomes.count("aborted"),
        "intercept": math.nan,
        "intercept_ci95": (math.nan, math.nan),
        "contact": math.nan,
        "contact_ci95": (math.nan, math.nan),
        "mean_time": math.nan,
    }
    if n:
        t = [x for x, o in zip(times, outcomes, strict=True) if o == "intercept"]
        f = outcome_figures(n, k_int, k_con - k_int, out["timeouts"], np.asarray(t))
        out.update(
            {
                k: f[k]
                for k in ("intercept", "intercept_ci95", "contact", "contact_ci95", "mean_time")
            }
        )
    return out


def usage_summary(results: list[dict]) -> dict[str, Any]:
    ticks: Counter[str] = Counter()
    episodes: Counter[str] = Counter()
    for r in results:
        ticks.update(r["usage"])
        episodes.update(r["usage"].keys())
    total = sum(ticks.values())
    return {
        "share_of_ticks": {k: v / total for k, v in ticks.most_common()} if total else {},
        "ticks": dict(ticks.most_common()),
        "episodes": dict(episodes.most_common()),
        "switches_per_episode": (
            sum(r["switches"] for r in results) / len(results) if results else math.nan
        ),
    }
