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

The setup is the robot's hardest case: preset ``delay`` (the world model predicts 160 ms
ahead through the commands in flight), noisy sensors, the default tree.

:func:`bare_loop` is the floor on its own: a loop doing nothing but sleep until each deadline.
"""

import os
import platform
import time
from collections.abc import Callable

from tribots.core.constants import CYCLE_DT
from tribots.runtime.cycle_stats import CycleStats
from tribots.runtime.deadlines import Deadlines
from tribots.runtime.loop import ControlLoop

TARGETS = {"jitter_ratio_max": 1.5, "compute_ms_p99_max": 2.0, "overruns_max": 0}


def bench_loop(seconds: float = 60.0, preset_name: str = "delay", seed: int = 2006) -> dict:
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
    with StopSignals() as stop:
        peer = start_simulator(preset.name, noisy=True, seed=seed)
        try:
            driver, first = connect(peer.endpoint, stop=stop)
            try:
                hook = ScenarioHook(driver, starts)
                loop = ControlLoop(driver, Controller(config), hook=hook, probe=True)
                loop.run(first_frame=first, max_seconds=seconds, stop=stop)
            finally:
                stop_robot(driver)
        finally:
            peer.stop()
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
        "preset": preset.name,
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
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
