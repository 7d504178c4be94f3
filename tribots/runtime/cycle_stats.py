"""The timing of every cycle of a control loop run (per phase, wake-up lateness, period),
its counters, and their summary as percentiles in milliseconds.

Values are kept as they come (arrays of seconds), so runs of one job merge and the summary
can give any percentile; a run without cycles summarises to NaN, not an error.
"""

import math
from array import array
from typing import Any

import numpy as np

from tribots.core.constants import CYCLE_DT

PHASES = ("receive", "worldmodel", "behaviours", "send")
"""The timed phases of a cycle, in order."""


def percentiles_ms(values_s: Any, qs: tuple[float, ...] = (50, 99)) -> dict[str, float]:
    """``{"p50": ..., "p99": ..., "max": ...}`` in milliseconds of values in seconds."""
    a = np.asarray(values_s, dtype=np.float64)
    if a.size == 0:
        return {**{f"p{q:g}": math.nan for q in qs}, "max": math.nan}
    out = {f"p{q:g}": float(np.percentile(a, q)) * 1e3 for q in qs}
    out["max"] = float(a.max()) * 1e3
    return out


class CycleStats:
    """Timing of every cycle of a loop run, and counters."""

    def __init__(self, period: float = CYCLE_DT, lockstep: bool = False) -> None:
        self.period = period
        self.lockstep = lockstep
        self.phase: dict[str, array] = {p: array("d") for p in PHASES}
        self.compute = array("d")
        """Per cycle: the sum of the phases (without receive in lockstep, where receiving
        means waiting for the simulator's step)."""
        self.compute_cpu = array("d")
        """Per cycle: the thread's CPU time for the cycle (what the cycle costs, without the
        time the machine gave to others; in lockstep without the waiting)."""
        self.harness = array("d")
        """Per new episode: the sim-only harness's reset and wait for the episode's first
        frame (not the controller's work, not in ``compute``)."""
        self.lateness = array("d")
        """Real time: wake-up minus deadline."""
        self.period_error = array("d")
        """Real time: time between two wake-ups minus the deadlines' distance."""
        self.gc = array("d")
        self.cycles = 0
        self.timed = 0
        self.overruns = 0
        """Cycles that ended after the next deadline."""
        self.skipped_deadlines = 0
        self.no_frame = 0
        """Cycles without a new frame (nothing sent: the robot holds the last command)."""
        self.skipped_frames = 0
        """Frames the episode hook did not hand on (an ended episode's, between episodes)."""
        self.stale_cycles = 0
        self.brakes = 0
        self.links_lost = 0
        """Times the robot side fell silent past the silence limit (and the loop went on
        braking and waiting for it)."""
        self.wall_s = 0.0

    def add_cycle(
        self, phases: tuple[float, float, float, float], cpu: float, harness: float = 0.0
    ) -> None:
        for name, v in zip(PHASES, phases, strict=True):
            self.phase[name].append(v)
        total = sum(phases[1:]) if self.lockstep else sum(phases)
        self.compute.append(total)
        self.compute_cpu.append(cpu)
        if harness:
            self.harness.append(harness)
        self.timed += 1

    def add_wake(self, lateness: float, period_error: float | None) -> None:
        self.lateness.append(lateness)
        if period_error is not None:
            self.period_error.append(period_error)

    def merge(self, other: "CycleStats") -> None:
        """Add another run's figures to these (runs of one job)."""
        for p in PHASES:
            self.phase[p].extend(other.phase[p])
        for name in ("compute", "compute_cpu", "harness", "lateness", "period_error", "gc"):
            getattr(self, name).extend(getattr(other, name))
        for name in (
            "cycles",
            "timed",
            "overruns",
            "skipped_deadlines",
            "no_frame",
            "skipped_frames",
            "stale_cycles",
            "brakes",
            "links_lost",
            "wall_s",
        ):
            setattr(self, name, getattr(self, name) + getattr(other, name))

    def jitter_ms_p99(self) -> float:
        a = np.abs(np.asarray(self.period_error))
        return float(np.percentile(a, 99)) * 1e3 if a.size else math.nan

    def summary(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "mode": "lockstep" if self.lockstep else "realtime",
            "period_ms": self.period * 1e3,
            "cycles": self.cycles,
            "timed_cycles": self.timed,
            "overruns": self.overruns,
            "skipped_deadlines": self.skipped_deadlines,
            "cycles_without_frame": self.no_frame,
            "frames_not_acted_on": self.skipped_frames,
            "stale_cycles": self.stale_cycles,
            "links_lost": self.links_lost,
            "compute_ms": percentiles_ms(self.compute),
            "compute_cpu_ms": percentiles_ms(self.compute_cpu),
            "harness_ms": percentiles_ms(self.harness),
            "phases_ms": {p: percentiles_ms(self.phase[p]) for p in PHASES},
            "gc_ms": percentiles_ms(self.gc),
            "gc_runs": len(self.gc),
            "wall_s": self.wall_s,
        }
        d["compute_ms_p99"] = d["compute_ms"]["p99"]
        d["compute_cpu_ms_p99"] = d["compute_cpu_ms"]["p99"]
        if not self.lockstep:
            d["lateness_ms"] = percentiles_ms(self.lateness)
            d["jitter_ms"] = percentiles_ms(np.abs(np.asarray(self.period_error)))
            d["jitter_ms_p99"] = self.jitter_ms_p99()
        return d
