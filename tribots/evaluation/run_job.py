"""``tribots run``: the whole controller (driver, world model, behaviours, driver) at 40 ms over
the link, against a simulator it starts itself or against a robot side at an endpoint.

:func:`run_job` does all of it for :class:`RunOptions`: the simulator
(:mod:`tribots.runtime.session`), the scenario's episodes (:mod:`tribots.evaluation.hooks`),
the loop (:mod:`tribots.runtime.loop`) on the controller (:mod:`tribots.runtime.controller`),
optionally the same controller in-process on the true state (``truth_runs``), the robot
stopped before anything ends, the summary, and the pictures (:mod:`tribots.evaluation.plots`).

The simulator is started first, before this process loads the controller (numba, the world
model, the tree): the two start side by side, and the run waits for the slower.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tribots.core.progress import clock
from tribots.runtime.link_limits import RECONNECT_S, SILENCE_LIMIT_S
from tribots.runtime.session import (
    Interrupted,
    StopSignals,
    connect,
    server_saw_bye,
    start_simulator,
    stop_robot,
)

if TYPE_CHECKING:
    import numpy as np

    from tribots.runtime.controller import ControllerConfig
    from tribots.runtime.cycle_stats import CycleStats

__all__ = ["DEFAULT_EPISODES", "DEFAULT_OUT", "PAPER", "RunOptions", "run_job", "truth_runs"]

DEFAULT_EPISODES = 20
"""Episodes of a default run: about a minute in real time (an episode lasts at most 3 s)."""
DEFAULT_OUT = "tribots-run"
FREE_RUN_S = 3600.0
"""Longest free run against a robot unless told otherwise (stop it with Ctrl-C)."""

PAPER = {
    "lab_intercepts": 10,
    "lab_runs": 30,
    "delay_intercept": 0.18,
    "delay_contact": 0.66,
    "delay_naive_contact": 0.31,
}
"""The paper's figures (§4.3): the real robot in the lab, and the lattice map with delays."""


@dataclass
class RunOptions:
    backend: str = "sim"
    """``sim`` (start ``tribots sim serve``) or the endpoint of a running robot side."""
    scenario: str = "random"
    """``random`` (the preset's seeded test cases) or ``lab`` (:mod:`tribots.evaluation.lab`)."""
    episodes: int | None = None
    lockstep: bool = False
    noisy: bool | None = None
    record: str | None = None
    preset: str | None = None
    seed: int | None = None
    tree: str | None = None
    policy: str | None = None
    """``learned``, ``catch``, a policy file, ``tree``; None: the scenario's default."""
    compensate: bool = True
    out: str | None = DEFAULT_OUT
    """Folder of the pictures; None: no pictures."""
    curve: str | None = None
    seconds: float | None = None
    """Free run (a robot): stop after this long."""
    truth: bool | None = None
    """Also run the same controller in-process on the true state (default: lab only)."""
    lookahead: int | None = None
    """Actions the learned policy plans ahead (None: a policy alone is greedy, a tree's own)."""
    reconnect_s: float = RECONNECT_S
    """A simulator silent past the silence limit is waited for this long more (braking)."""
    robot: str | None = None
    """A robot file (``robot.toml``): its speed limit and delays, instead of the preset's."""

    def resolved(self) -> RunOptions:
        from sim.cases import DEFAULT_TEST_SEED
        from tribots.evaluation.lab import LAB_PRESET, LAB_RUNS

        lab = self.scenario == "lab"
        o = RunOptions(**self.__dict__)
        o.preset = o.preset or (LAB_PRESET if lab else "lattice")
        o.noisy = lab if o.noisy is None else o.noisy
        o.episodes = o.episodes or (LAB_RUNS if lab else DEFAULT_EPISODES)
        o.policy = o.policy or ("learned" if lab else "tree")
        o.truth = lab if o.truth is None else o.truth
        o.seed = DEFAULT_TEST_SEED if o.seed is None else o.seed
        return o


def controller_config(o: RunOptions, sim_info: Any, preset: Any) -> ControllerConfig:
    from tribots.runtime.controller import ControllerConfig

    policy = None if o.policy == "tree" else o.policy
    if policy not in (None, "learned", "catch"):
        policy = str(Path(policy).expanduser().resolve())
    tree = str(Path(o.tree).expanduser().resolve()) if o.tree else None
    src = sim_info if sim_info is not None else preset
    config = ControllerConfig.from_sim(
        src, compensate=o.compensate, tree=tree, policy=policy, lookahead=o.lookahead
    )
    if o.robot is not None:
        from drivers.robot.description import load_robot

        config = robot_settings(config, load_robot(o.robot))
    return config


def robot_settings(config: ControllerConfig, robot: Any) -> ControllerConfig:
    """``config`` with a robot file's speed and acceleration limits and delays
    (``drivers.robot.description``)."""
    from dataclasses import replace

    return replace(
        config,
        v_max=robot.v_max,
        a_max=robot.a_max,
        observation_age_s=robot.observation_delay_s,
        command_dead_time_s=robot.command_dead_time_s,
    )


def warm_up(config: ControllerConfig, preset: Any, episodes: int = 1) -> float:
    """Run a throwaway controller of ``config`` over a few in-process episodes, so that every
    compiled kernel it uses is loaded (or, on a fresh clone, compiled) before the first real
    cycle, not in it (one episode loads all of them: 20 more loaded none, measured with the
    shipped tree). Returns the seconds it took (mostly loading the kernels; what it compiled,
    if anything, :class:`tribots.core.compile_watch.CompileWatch` tells)."""
    from behaviours.base import drive_acceleration
    from sim.batch import Episode
    from sim.cases import make_cases
    from sim.sensors import SensorModel, observation_time
    from tribots.runtime.controller import Controller

    t = time.monotonic()
    c = Controller(config)
    sensors = SensorModel(False)
    for row in make_cases(preset, episodes, 7):
        c.reset()
        ep = Episode(preset, row)
        while not ep.done:
            f = sensors.frame(ep.observe(), observation_time(ep))
            world = c.update(f)
            cmd = c.decide(world)
            c.issued(cmd, world)
            ep.step(*drive_acceleration(cmd, world.robot.vx, world.robot.vy))
    return time.monotonic() - t


def truth_runs(
    config: ControllerConfig, preset: Any, rows: np.ndarray, check: Callable[[], None]
) -> dict[str, dict]:
    """The same controller in-process on the true state, on the same initial states: as the
    simulator shows it to a controller (40 ms old on ``delay``), predicted with the model to
    the time the command acts as the world model predicts its estimate (unless the config
    does not compensate), and the truth at that time itself (perfect sensing and
    compensation)."""
    from tribots.evaluation.hooks import score
    from tribots.evaluation.scenario import CommandTimeTruthSource, TruthSource, run_scenarios

    def progress(_line: str) -> None:
        check()

    def truth() -> TruthSource:
        return TruthSource(compensate=config.compensate)

    out = {}
    for key, source in (
        ("truth", truth),
        ("truth_at_command_time", CommandTimeTruthSource),
    ):
        r = run_scenarios(
            config.build_tree,
            preset,
            rows,
            source=source,
            name=key,
            progress=progress,
        )
        out[key] = {
            "source": r.source,
            **score(r.outcomes, [math.nan] * len(r.outcomes)),
            "mean_time": r.mean_time,
            "usage": r.usage,
            "outcomes": r.outcomes,
            "seconds": r.seconds,
        }
    return out


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def run_job(
    opts: RunOptions,
    *,
    say: Callable[[str], None] = print,
    warn: Callable[[str], None] = _stderr,
    on_server: Callable[[Any], None] | None = None,
    on_episode: Callable[[dict], None] | None = None,
    note_compiling: bool = True,
    observer: Callable[..., None] | None = None,
) -> dict[str, Any]:
    """Run the job; the result as a dict (``tribots run --json``). ``say`` gets the live
    lines, ``warn`` the line of a lost link and of kernels compiled (stderr; not the latter
    unless ``note_compiling``); ``on_server`` the simulator's process handle once it serves
    (tests); ``observer`` is the loop's (:class:`tribots.runtime.loop.ControlLoop`: the live
    view's publisher)."""
    from sim.presets import get_preset

    t_job = time.monotonic()
    o = opts.resolved()
    preset = get_preset(o.preset)
    sim_backend = o.backend == "sim"
    data: dict[str, Any] = {
        "backend": o.backend,
        "scenario": o.scenario,
        "preset": preset.name,
        "noisy": o.noisy,
        "seed": o.seed,
        "compensation": o.compensate,
        "interrupted": False,
    }
    peer = None
    driver = None
    hook: Any = None
    stats: Any = None
    stopped: dict[str, bool] = {}
    with StopSignals() as stop:
        try:
            if sim_backend:  # it starts (imports, loads its kernels) while we load ours
                t = time.monotonic()
                peer = start_simulator(
                    preset.name, lockstep=o.lockstep, noisy=bool(o.noisy), seed=o.seed, wait=False
                )
            # first, before any kernel: its cheaper loads from the cache (and numba itself)
            from tribots.core.compile_watch import compile_note
            from tribots.evaluation.hooks import FreeRunHook, ScenarioHook, make_starts
            from tribots.runtime.controller import Controller
            from tribots.runtime.cycle_stats import CycleStats
            from tribots.runtime.loop import ControlLoop

            stats = CycleStats()
            starts, rows = make_starts(o.scenario, preset, o.episodes, o.seed)
            # load (on a fresh clone: compile, and say so) every kernel before the link is open
            with compile_note(warn if note_compiling else lambda _line: None):
                warm_up(controller_config(o, None, preset), preset)
            stop.check()
            if peer is not None:
                endpoint = peer.wait_ready()
                if on_server is not None:  # once it serves
                    on_server(peer.proc)
                say(
                    f"simulator: tribots sim serve (pid {peer.proc.pid}) on {endpoint}, "
                    f"preset {preset.name}, {'noisy' if o.noisy else 'clean'} sensors, "
                    f"{'lockstep' if o.lockstep else 'real time'} "
                    f"(started in {time.monotonic() - t:.1f} s)"
                )
                data["server_pid"] = peer.proc.pid
            else:
                endpoint = o.backend
            data["endpoint"] = endpoint
            stop.check()
            driver, first = connect(
                endpoint, curve_dir=o.curve, stop=stop, keep_for_recorder=bool(o.record)
            )
            w = driver.welcome
            data["robot_side"] = {"name": w.name, "kind": w.kind, "mode": w.mode}
            if w.sim is not None and opts.preset and w.sim.preset != preset.name:
                raise ValueError(
                    f"the simulator at {endpoint} runs preset {w.sim.preset}, not {preset.name}"
                )
            if w.sim is not None:
                preset = get_preset(w.sim.preset)
                data["preset"] = preset.name
                data["noisy"] = w.sim.noisy
            config = controller_config(o, w.sim, preset)
            data["controller"] = config.describe()
            data["controller_args"] = config.as_args()
            if o.record:
                driver.attach_recorder(_recorder(o.record, driver, config, o))
            controller = Controller(config)
            lockstep = w.mode == "lockstep"
            episodes = "reset" in w.capabilities
            if episodes and o.truth:
                t = time.monotonic()
                data["truth_runs"] = truth_runs(config, preset, rows, stop.check)
                data["truth_runs_seconds"] = time.monotonic() - t
            if episodes:
                say(
                    f"controller: {config.describe()}; {len(starts)} "
                    f"{'lab runs' if o.scenario == 'lab' else 'episodes'} of {o.scenario}"
                    + (f" (seed {o.seed})" if o.scenario == "random" else "")
                )
                truth_out = (data.get("truth_runs") or {}).get("truth_at_command_time", {})
                n = len(starts)
                t_episodes = time.monotonic()
                ended = [0]

                def line(r: dict) -> None:
                    tr = truth_out.get("outcomes")
                    extra = f"  [truth: {tr[r['index']]}]" if tr else ""
                    ended[0] += 1
                    left = (time.monotonic() - t_episodes) / ended[0] * max(n - ended[0], 0)
                    say(_episode_line(r, n) + extra + f"  (about {clock(left)} left)")
                    if on_episode is not None:
                        on_episode(r)

                max_cycles = math.ceil(preset.max_time / 0.04) + 25
                hook = ScenarioHook(driver, starts, max_cycles=max_cycles, on_episode=line)
                max_s = len(starts) * (preset.max_time + 2.0) + 30.0
            else:
                say(f"controller: {config.describe()}; free run on {w.name} (Ctrl-C to stop)")
                hook = FreeRunHook()
                max_s = o.seconds or FREE_RUN_S
            sim_kind = w.kind == "sim"

            def lost(silent: float, left: float) -> None:
                warn(
                    f"link lost: no frame from {w.name} at {endpoint} for {silent:.1f} s; "
                    f"braking and retrying for {left:.0f} s"
                )

            loop = ControlLoop(
                driver,
                controller,
                hook=hook,
                lockstep=lockstep,
                silence_limit=SILENCE_LIMIT_S if sim_kind else None,
                reconnect_s=o.reconnect_s,
                on_lost=lost,
                observer=observer,
            )
            try:
                loop.run(first_frame=first, max_seconds=max_s, stop=stop)
            finally:
                stats = loop.stats
                hook.idle()
                data["behaviour_failures"] = dict(controller.failures.counts.most_common())
            data["interrupted"] = stop.requested
        except (KeyboardInterrupt, Interrupted):
            data["interrupted"] = True
        finally:
            try:
                if driver is not None:
                    stopped = stop_robot(driver)
            finally:  # even if a second Ctrl-C cuts the stop short
                if peer is not None:
                    peer.stop()
                    stopped["server_saw_bye"] = server_saw_bye(peer)
                    stopped["server_exit_code"] = peer.proc.returncode
    data["robot_stopped"] = stopped
    if stats is None:  # stopped before the loop was made
        from tribots.runtime.cycle_stats import CycleStats

        stats = CycleStats()
    if driver is not None:
        data["link"] = {
            k: v for k, v in driver.stats().items() if k in ("frames", "superseded", "commands",
                                                              "reconnects", "stale_events")
        }  # fmt: skip
    data["timing"] = stats.summary()
    if driver is not None:
        data["link"]["lost"] = stats.links_lost
    data.update(_results(hook))
    data["seconds"] = time.monotonic() - t_job
    if o.record:
        data["record"] = o.record
    if o.out and hook is not None:
        data["pictures"] = _pictures(o, data, hook, stats)
    return data


def _recorder(path: str, driver: Any, config: ControllerConfig, o: RunOptions) -> Any:
    """A log for ``tribots replay``: its header names the controller and how it was made."""
    from drivers.record import Recorder
    from tribots.runtime.controller import STEP_FACTORY

    meta = {
        "controller": STEP_FACTORY,
        "controller_args": config.as_args(),
        "description": config.describe(),
        "endpoint": driver.endpoint,
        "robot_side": driver.welcome.name,
        "scenario": o.scenario,
    }
    return Recorder(path, meta)  # the driver writes what came before it (attach_recorder)


def _results(hook: Any) -> dict[str, Any]:
    from tribots.evaluation.hooks import FreeRunHook, ScenarioHook, score, usage_summary

    if isinstance(hook, ScenarioHook):
        res = hook.results
        out = score([r["outcome"] for r in res], [r["time"] for r in res])
        out["episodes_planned"] = len(hook.starts)
        out["episodes_redone"] = hook.abandoned
        out["usage"] = usage_summary(res)
        out["episode_results"] = [{k: v for k, v in r.items() if k != "_names"} for r in res]
        return out
    if isinstance(hook, FreeRunHook):
        u = hook.ep.usage
        total = sum(u.values())
        return {
            "free_run": True,
            "usage": {
                "share_of_ticks": {k: v / total for k, v in u.most_common()} if total else {}
            },
        }
    return {}


def _episode_line(r: dict, n: int) -> str:
    use = r["usage"]
    total = sum(use.values()) or 1
    top = ", ".join(f"{k} {100 * v / total:.0f}%" for k, v in list(use.items())[:3])
    w = len(str(n))
    return (
        f"  {r['index'] + 1:>{w}}/{n}  {r['label']:<22} -> {r['outcome']:<9} "
        f"{r['time']:5.2f} s   {top}"
    )


def _pictures(o: RunOptions, data: dict, hook: Any, stats: CycleStats) -> dict[str, str]:
    import numpy as np

    from tribots.evaluation.hooks import ScenarioHook
    from tribots.evaluation.plots import plot_timing, plot_trajectories

    out = Path(o.out)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}
    if isinstance(hook, ScenarioHook):
        res, tracks = hook.results, hook.tracks
    else:
        e = hook.ep
        res = [{"index": 0, "label": "free run", "outcome": "", "time": math.nan,
                "usage": dict(e.usage), "_names": e.names}]  # fmt: skip
        tracks = [np.asarray(e.track, dtype=float).reshape(-1, 5)]
    if isinstance(hook, ScenarioHook) and res:
        from tribots.evaluation.episodes_csv import write_episodes_csv

        files["episodes"] = str(write_episodes_csv(res, out / "episodes.csv", hook.starts))
    if res:
        title = f"tribots run: {data.get('controller', '')}, {data['preset']}"
        source = "true positions" if hook.truth_seen else "world-model estimates"
        files["trajectories"] = str(
            plot_trajectories(res, tracks, out / "trajectories.png", title, source)
        )
    if stats.timed:
        files["timing"] = str(
            plot_timing(stats, out / "timing.png", f"tribots run: {stats.timed} timed cycles")
        )
    return files
