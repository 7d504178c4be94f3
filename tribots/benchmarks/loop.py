"""Benchmark of the control loop: a real-time run of the whole controller against the
simulator server (``tribots sim serve`` as a child process, loopback), 60 s by default.

Figures: the period jitter of the loop's wake-ups (``jitter_ms_p99``: the 99th percentile of
|time between two wake-ups - 40 ms|), the compute time of a cycle (``compute_ms_p99``:
receive, world model, behaviours, send, in wall time; ``compute_cpu_ms_p99`` the same in the
thread's CPU time, which leaves out the time the machine gave to other processes), the
overruns (``bare_overruns``: bare wake-ups a whole period late, which a loop doing nothing
would have overrun), and, in the same run, the jitter of a
bare sleep-until-deadline wake-up (``bare_jitter_ms_p99``): half a period after each of the
loop's deadlines, once the cycle's work is done, the loop sleeps until that deadline too and
does nothing else, so both are measured on the same machine at the same moments (the machine
may be busy with other work; both see it). Targets: jitter within 1.5 times the bare
wake-ups', compute p99 under 2 ms, no overruns.

With ``view=True`` (``tribots bench loop --view``) the same run also serves the live view
(:mod:`tribots.view`) to a viewer in another process, and the loop publishes to it in
alternate blocks of :data:`VIEW_BLOCK` cycles: ``view_compute_ms_p99`` (cycles that
published) beside ``no_view_compute_ms_p99`` (cycles that did not), both of this run, at the
same load, and their ratio (target: within 10%). The publish call's own time is
``view_publish_us_p99`` (it comes after the command is sent, outside ``compute``).

The setup is the robot's hardest case: preset ``delay`` (the world model predicts 160 ms
ahead through the commands in flight), noisy sensors, the default tree.

:func:`bare_loop` is the floor on its own: a loop doing nothing but sleep until each deadline.
"""

import json
import os
import platform
import subprocess
import sys
import time
from array import array
from collections.abc import Callable
from typing import Any

from tribots.core.constants import CYCLE_DT
from tribots.runtime.cycle_stats import CycleStats, percentiles_ms
from tribots.runtime.deadlines import Deadlines
from tribots.runtime.loop import ControlLoop

TARGETS = {
    "jitter_ratio_max": 1.5,
    "compute_ms_p99_max": 2.0,
    "overruns_max": 0,
    "view_ratio_max": 1.10,
}

VIEW_BLOCK = 50
"""Cycles (2 s) of each block with and without the view's publishing."""


class Alternating:
    """The loop's observer for the comparison: publishes in every other block of ``block``
    cycles and notes, by the index its timing will have, which cycles did."""

    def __init__(self, publish: Callable[..., None], block: int = VIEW_BLOCK) -> None:
        self.publish = publish
        self.block = block
        self.on: dict[int, bool] = {}
        self.publish_s = array("d")

    def __call__(self, frame: Any, world: Any, cmd: Any, loop: Any) -> None:
        i = len(loop.stats.compute)  # this cycle's index among the timed ones
        on = (i // self.block) % 2 == 1
        self.on[i] = on
        if on:
            t = time.perf_counter()
            self.publish(frame, world, cmd, loop)
            self.publish_s.append(time.perf_counter() - t)

    def split(self, values: Any) -> tuple[list[float], list[float]]:
        """(with the view, without) of per-cycle ``values``."""
        on, off = [], []
        for i, v in enumerate(values):
            (on if self.on.get(i, False) else off).append(v)
        return on, off


def bench_loop(
    seconds: float = 60.0, preset_name: str = "delay", seed: int = 2006, view: bool = False
) -> dict:
    """A ``seconds`` real-time run; the figures of the module docstring."""
    from sim.presets import get_preset
    from tribots.evaluation.hooks import ScenarioHook, make_starts
    from tribots.evaluation.run_job import warm_up
    from tribots.runtime.controller import Controller, ControllerConfig
    from tribots.runtime.session import StopSignals, connect, start_simulator, stop_robot

    preset = get_preset(preset_name)
    config = ControllerConfig.from_sim(preset)
    starts, _ = make_starts("random", preset, int(seconds / 0.5) + 10, seed)
    warm_up(config, preset)
    t0 = time.monotonic()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    viewing = ViewComparison() if view else None
    try:
        with StopSignals() as stop:
            peer = start_simulator(preset.name, noisy=True, seed=seed)
            try:
                driver, first = connect(peer.endpoint, stop=stop)
                try:
                    hook = ScenarioHook(driver, starts)
                    loop = ControlLoop(
                        driver,
                        Controller(config),
                        hook=hook,
                        probe=True,
                        observer=viewing.alternating if viewing else None,
                    )
                    loop.run(first_frame=first, max_seconds=seconds, stop=stop)
                finally:
                    stop_robot(driver)
            finally:
                peer.stop()
    finally:
        if viewing:
            viewing.stop()
    view_figures = viewing.figures(loop.stats) if viewing else {}
    st, bare = loop.stats, loop.probe_stats
    s, b = st.summary(), bare.summary()
    jitter, bare_jitter = s["jitter_ms_p99"], b["jitter_ms_p99"]
    ratio = jitter / bare_jitter if bare_jitter > 0 else float("nan")
    return {
        "jitter_ms_p99": jitter,
        "compute_ms_p99": s["compute_ms_p99"],
        "overruns": st.overruns,
        "bare_jitter_ms_p99": bare_jitter,
        "jitter_ratio": ratio,
        "lateness_ms_p99": s["lateness_ms"]["p99"],
        "bare_lateness_ms_p99": b["lateness_ms"]["p99"],
        "jitter_ms_max": s["jitter_ms"]["max"],
        "bare_jitter_ms_max": b["jitter_ms"]["max"],
        "compute_cpu_ms_p99": s["compute_cpu_ms_p99"],
        "bare_overruns": sum(x >= st.period for x in bare.lateness),
        "compute_ms_p50": s["compute_ms"]["p50"],
        "compute_ms_max": s["compute_ms"]["max"],
        "phases_ms_p99": {k: v["p99"] for k, v in s["phases_ms"].items()},
        "harness_ms_p99": s["harness_ms"]["p99"],
        "gc_ms_max": s["gc_ms"]["max"],
        "skipped_deadlines": st.skipped_deadlines,
        "cycles_without_frame": st.no_frame,
        "cycles": st.timed,
        "bare_wakeups": bare.cycles,
        "episodes": len(hook.results),
        "seconds": time.monotonic() - t0,
        "targets_met": {
            "jitter": bool(ratio <= TARGETS["jitter_ratio_max"]),
            "compute": bool(s["compute_ms_p99"] < TARGETS["compute_ms_p99_max"]),
            "overruns": st.overruns <= TARGETS["overruns_max"],
        },
        **view_figures,
        "load_1min": load,
        "preset": preset.name,
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
    }


class ViewComparison:
    """The view's server on loopback with a viewer process reading it, and the loop's
    observer publishing to it in alternate blocks (:class:`Alternating`)."""

    def __init__(self, block: int = VIEW_BLOCK) -> None:
        from tribots.view.publisher import Publisher
        from tribots.view.server import ViewServer
        from tribots.view.sources import LiveSource

        self.publisher = Publisher()
        self.alternating = Alternating(self.publisher, block)
        self.server = ViewServer(LiveSource(self.publisher, {"what": "tribots bench loop"}))
        url = self.server.start()
        self.viewer = subprocess.Popen(
            [sys.executable, "-m", "tribots.view.viewer", url],
            stdout=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            text=True,
        )
        self.counts: dict[str, int] = {}
        self.received = {"messages": -1, "bytes": -1}
        """What the viewer says it got (-1: it said nothing)."""

    def stop(self) -> None:
        """Stop serving; the viewer, its connection closed, reports and ends."""
        self.counts = {**self.publisher.counts(), **self.server.stats()}
        self.server.stop()
        try:
            out, _ = self.viewer.communicate(timeout=30)
            self.received = json.loads(out.strip().splitlines()[-1])
        except (subprocess.TimeoutExpired, ValueError, IndexError):
            self.viewer.kill()
            self.viewer.wait(10)

    def figures(self, st: CycleStats) -> dict[str, Any]:
        """:func:`view_split` of the run, and what was sent and received."""
        return {
            **view_split(self.alternating, st),
            "view_sent_to_viewer": self.counts.get("taken", 0),
            "view_superseded": self.counts.get("superseded", 0),
            "view_dropped": self.counts.get("dropped", 0),
            "viewer_messages": self.received["messages"],
            "viewer_kbytes": self.received["bytes"] / 1e3,
        }


def view_split(alt: Alternating, st: CycleStats) -> dict[str, Any]:
    """The loop's compute p99 in the cycles that published beside those that did not, their
    ratio and whether it is within :data:`TARGETS`' ``view_ratio_max``."""
    on, off = alt.split(st.compute)
    cpu_on, cpu_off = alt.split(st.compute_cpu)
    p_on, p_off = percentiles_ms(on)["p99"], percentiles_ms(off)["p99"]
    ratio = p_on / p_off if p_off > 0 else float("nan")
    return {
        "view_compute_ms_p99": p_on,
        "no_view_compute_ms_p99": p_off,
        "view_ratio": ratio,
        "view_compute_cpu_ms_p99": percentiles_ms(cpu_on)["p99"],
        "no_view_compute_cpu_ms_p99": percentiles_ms(cpu_off)["p99"],
        "view_cycles": len(on),
        "no_view_cycles": len(off),
        "view_publish_us_p99": percentiles_ms(alt.publish_s)["p99"] * 1e3,
        "view_target_met": bool(ratio <= TARGETS["view_ratio_max"]),
    }


def bare_loop(
    seconds: float,
    period: float = CYCLE_DT,
    *,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> CycleStats:
    """A loop that does nothing but sleep until each absolute deadline: the machine's own
    wake-up jitter, to set the control loop's beside (``tribots bench loop``)."""
    st = CycleStats(period)
    n = max(1, round(seconds / period))
    dl = Deadlines(period, clock() + period)
    prev: tuple[int, float] | None = None
    t_start = clock()
    for _ in range(n):
        now = clock()
        if dl.next > now:
            sleep(dl.next - now)
        wake = clock()
        err = None if prev is None else (wake - prev[1]) - (dl.k - prev[0]) * period
        st.add_wake(wake - dl.next, err)
        prev = (dl.k, wake)
        st.cycles += 1
        if dl.advance(clock()):
            st.overruns += 1
            prev = None
    st.wall_s = clock() - t_start
    return st
