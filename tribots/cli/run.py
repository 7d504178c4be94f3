"""``tribots run``: the main job. The whole controller at 40 ms over the link, against the
simulator it starts (``tribots sim serve``) or a robot side at an endpoint
(``tribots.evaluation.run_job``)."""

import argparse
import math
import sys
from pathlib import Path

from tribots.cli.common import (
    SEED_MAX,
    UsageError,
    add_command,
    bounded,
    emit,
    preset_arg,
    preset_names,
)
from tribots.cli.lookahead import add_lookahead, lookahead_arg
from tribots.cli.view_args import add_view_args, check_view_args, live_run
from tribots.core.report import pct
from tribots.runtime.link_limits import RECONNECT_S, SILENCE_LIMIT_S


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "run",
        "run the controller (driver, world model, behaviours) at 40 ms over the link against "
        "the simulator or a robot, and report each episode",
        run,
    )
    p.epilog = (
        "With no arguments: starts `tribots sim serve` on loopback, runs 20 seeded lattice "
        "episodes in real time (about a minute), prints a line per episode and a summary, "
        "and writes tribots-run/trajectories.png and tribots-run/timing.png. Ctrl-C stops "
        "the robot (brake, bye) and ends cleanly."
    )
    g = p.add_argument_group("where")
    g.add_argument(
        "--backend",
        default="sim",
        metavar="sim|ENDPOINT",
        help="'sim' (default): start the simulator as a child process on loopback; or the "
        "endpoint of a running robot bridge or `tribots sim serve` (tcp://HOST:PORT, ipc://PATH)",
    )
    g.add_argument("--curve", metavar="DIR", help="CurveZMQ with the controller keys in DIR")
    g.add_argument(
        "--lockstep",
        action="store_true",
        help="the simulator steps once per command, no sleeping (fast; evaluation and tests)",
    )
    g = p.add_argument_group("what")
    g.add_argument(
        "--scenario",
        choices=("random", "lab"),
        default="random",
        help="random: the preset's seeded test cases (default); lab: the paper's laboratory "
        "protocol, 30 balls from a ramp (§4.3; preset delay, noisy sensors, the learned "
        "policy alone, compared with the same policy on the true state)",
    )
    episodes = g.add_argument("--episodes", type=_episodes, metavar="N")

    def fill_help(_p: argparse.ArgumentParser) -> None:
        from drivers.protocol import CASE_COUNT_MAX

        episodes.help = (
            f"episodes (default: 20; lab: 30; at most {CASE_COUNT_MAX:,}, the standard set)"
        )

    p.fill_help = fill_help  # type: ignore[attr-defined]  (see tribots.cli._Parser.format_help)
    g.add_argument(
        "--preset", metavar="P", help=f"one of {preset_names()} (default: lattice; lab: delay)"
    )
    g.add_argument(
        "--seed",
        type=bounded(int, 0, SEED_MAX),
        metavar="S",
        help="seed of cases and sensor noise (default: 2006)",
    )
    n = g.add_mutually_exclusive_group()
    n.add_argument(
        "--noisy", dest="noisy", action="store_const", const=True, help="noisy sensors (lab)"
    )
    n.add_argument(
        "--clean", dest="noisy", action="store_const", const=False, help="exact sensors (random)"
    )
    g.add_argument("--config", metavar="TREE", help="behaviour tree file (default: shipped tree)")
    g.add_argument(
        "--robot",
        metavar="FILE",
        help="robot description (robot.toml): its speed limit and the delays the world model "
        "compensates, instead of the preset's (a robot at an endpoint only)",
    )
    g.add_argument(
        "--policy",
        metavar="tree|learned|catch|FILE",
        help="play one policy alone instead of the tree: learned (the shipped policy), catch, "
        "or a policy file (default: tree; lab: learned)",
    )
    add_lookahead(g, "the learned policy alone, or the tree's learned_intercept,")
    g.add_argument(
        "--no-compensation",
        dest="compensate",
        action="store_false",
        help="the world model does not predict to command time (latency not compensated)",
    )
    t = g.add_mutually_exclusive_group()
    t.add_argument(
        "--truth",
        dest="truth",
        action="store_const",
        const=True,
        help="also run the same controller in-process on the true state (default for lab)",
    )
    t.add_argument("--no-truth", dest="truth", action="store_const", const=False, help="do not")
    g.add_argument(
        "--seconds",
        type=bounded(float, 0.001, 1e7),
        metavar="S",
        help="against a robot (no episodes): stop after this long",
    )
    g.add_argument(
        "--reconnect-seconds",
        type=bounded(float, 0.0, 3600.0),
        default=RECONNECT_S,
        metavar="S",
        help=f"a simulator silent for {SILENCE_LIMIT_S:g} s is lost: brake and wait this long "
        f"more for it to come back, then go on (the cut episode is run again) or give up "
        f"(default: {RECONNECT_S:g}; 0: give up at once)",
    )
    g = p.add_argument_group("output")
    g.add_argument("--record", metavar="LOG", help="record the link for `tribots replay LOG`")
    g.add_argument(
        "--out",
        default="tribots-run",
        metavar="DIR",
        help="pictures and episodes.csv go here (default: tribots-run)",
    )
    g.add_argument("--no-plots", action="store_true", help="write no pictures")
    add_view_args(g, "the run")


def _episodes(text: str) -> int:
    """``--episodes``: at most the test set a reset may name (the link's limit, loaded only
    when a command line gives it: the protocol's modules load numpy)."""
    from drivers.protocol import CASE_COUNT_MAX

    return bounded(int, 1, CASE_COUNT_MAX)(text)


_episodes.__name__ = "int"  # argparse names the type in its messages


def run(args: argparse.Namespace) -> int:
    from tribots.evaluation.run_job import RunOptions, run_job
    from tribots.runtime.loop import LinkError

    if args.preset:
        preset_arg(args.preset)
    check_view_args(args)
    if args.backend != "sim":
        if not args.backend.startswith(("tcp://", "ipc://", "inproc://")):
            raise UsageError(f"--backend must be sim or tcp://HOST:PORT or ipc://PATH, got "
                             f"{args.backend!r}")  # fmt: skip
        if args.lockstep:
            raise UsageError("--lockstep starts the simulator in lockstep; a robot side at an "
                             "endpoint runs in its own mode")  # fmt: skip
    if args.record and Path(args.record).exists() and Path(args.record).stat().st_size:
        raise UsageError(f"{args.record} exists; remove it or record to another file")
    if args.record and not Path(args.record).expanduser().absolute().parent.is_dir():
        raise UsageError(f"--record {args.record}: no such folder to write the log into")
    if args.policy not in (None, "tree", "learned", "catch") and not Path(args.policy).is_file():
        raise UsageError(f"--policy: no such policy file {args.policy!r} (or tree, learned, "
                         "catch)")  # fmt: skip
    lookahead = lookahead_arg(args)
    if lookahead and args.policy == "catch":
        raise UsageError("--lookahead is for learned policies; catch does not plan")
    if args.config and not Path(args.config).is_file():
        raise UsageError(f"--config: no such tree file {args.config!r}")
    if args.robot:
        from drivers.robot.description import RobotFileError, load_robot

        if args.backend == "sim":
            raise UsageError("--robot describes a robot at an endpoint (--backend ENDPOINT); the "
                             "simulator states its own delays and limits")  # fmt: skip
        try:  # a bad file: one line naming the file and the field, before anything starts
            load_robot(args.robot)
        except RobotFileError as e:
            raise UsageError(str(e)) from None
    opts = RunOptions(
        backend=args.backend,
        scenario=args.scenario,
        episodes=args.episodes,
        lockstep=args.lockstep,
        noisy=args.noisy,
        record=args.record,
        preset=args.preset,
        seed=args.seed,
        tree=args.config,
        policy=args.policy,
        lookahead=lookahead,
        compensate=args.compensate,
        out=None if args.no_plots else args.out,
        curve=args.curve,
        seconds=args.seconds,
        truth=args.truth,
        reconnect_s=args.reconnect_seconds,
        robot=args.robot,
    )
    out = sys.stderr if args.json else sys.stdout

    def say(line: str) -> None:
        print(line, file=out, flush=True)

    try:
        if args.view:
            data = live_run(args, opts, run_job, say)
        else:
            data = run_job(opts, say=say)
    except (LinkError, ValueError, OSError) as e:
        raise UsageError(str(e)) from None
    emit(args, data, summary_text(data))
    return 130 if data["interrupted"] else 0


def summary_text(d: dict) -> str:
    lines: list[str] = []
    tm = d["timing"]
    if d.get("free_run"):
        lines.append(f"free run: {tm['cycles']} cycles in {tm['wall_s']:.1f} s")
    elif "episodes" in d:
        n = d["episodes"]
        what = "lab runs" if d["scenario"] == "lab" else "episodes"
        how = (f"{d['preset']}, {'noisy' if d['noisy'] else 'clean'} sensors, "
               f"{tm['mode'].replace('realtime', 'real time')}")  # fmt: skip
        part = f" of {d['episodes_planned']}" if n < d["episodes_planned"] else ""
        lines.append(
            f"{n}{part} {what} in {d['seconds']:.1f} s ({how}): {d['intercepts']} intercepts "
            f"({_rate(d['intercept'], d['intercept_ci95'])}), {d['contacts']} contacts "
            f"({pct(d['contact'])}), {d['timeouts']} timeouts; mean time to intercept "
            f"{_s(d['mean_time'])}"
        )
    lines += _lost_lines(d)
    u = d.get("usage") or {}
    if u.get("share_of_ticks"):
        share = ", ".join(f"{k} {pct(v)}" for k, v in u["share_of_ticks"].items())
        line = f"in control (share of ticks): {share}"
        if u.get("episodes"):
            ran = ", ".join(f"{k} {v}" for k, v in u["episodes"].items())
            line += f"; ran in (episodes): {ran}; {u['switches_per_episode']:.1f} switches/episode"
        lines.append(line)
    if d.get("behaviour_failures"):
        raised = ", ".join(f"{k} {v}" for k, v in d["behaviour_failures"].items())
        lines.append(f"behaviours that raised (each a failed check, traceback logged): {raised}")
    lines += _truth_lines(d)
    lines.append(_timing_line(tm))
    st = d.get("robot_stopped") or {}
    if st:
        sent = " and ".join(k for k in ("brake", "bye") if st.get(f"{k}_sent")) or "nothing"
        line = f"robot stopped: {sent} sent"
        if "server_saw_bye" in st:
            saw = "saw the bye" if st["server_saw_bye"] else "did not log the bye"
            line += f"; the simulator {saw} and exited ({st.get('server_exit_code')})"
        lines.append(line)
    if d.get("interrupted"):
        lines.append("interrupted (Ctrl-C): the robot was stopped first")
    if d.get("record"):
        lines.append(f"recorded the link to {d['record']} (tribots replay {d['record']})")
    if d.get("pictures"):
        lines.append("pictures: " + ", ".join(d["pictures"].values()))
    return "\n".join(lines)


def _lost_lines(d: dict) -> list[str]:
    lost = (d.get("link") or {}).get("lost", 0)
    redone = d.get("episodes_redone", 0)
    if not lost and not redone:
        return []
    links = f"link to the robot side lost {lost} time{'s' * (lost != 1)}"
    if "episodes" not in d:
        return [links]
    return [f"{links}; {redone} episode{'s' * (redone != 1)} cut by a lost link, redone"]


def _timing_line(tm: dict) -> str:
    ph = tm["phases_ms"]
    phases = ", ".join(
        f"{name} {ph[k]['p99']:.2f}"
        for k, name in (
            ("receive", "receive"),
            ("worldmodel", "world model"),
            ("behaviours", "behaviours"),
            ("send", "send"),
        )  # fmt: skip
        if not (tm["mode"] == "lockstep" and k == "receive")
    )
    c = tm["compute_ms"]
    line = (
        f"cycle timing ({tm['timed_cycles']} cycles, {tm['mode']}): compute p50 "
        f"{_ms(c['p50'])}, p99 {_ms(c['p99'])} ({phases} ms at p99; "
        f"{_ms(tm['compute_cpu_ms_p99'])} p99 in CPU time)"
    )
    if tm["mode"] == "realtime":
        line += (
            f"; period jitter p99 {_ms(tm['jitter_ms_p99'])}; {tm['overruns']} overruns; "
            f"{tm['cycles_without_frame']} cycles without a new frame"
        )
    return line


def _truth_lines(d: dict) -> list[str]:
    from tribots.evaluation.run_job import PAPER

    tr = d.get("truth_runs")
    out: list[str] = []
    if not tr or "episodes" not in d:
        return out
    n = d["episodes"]
    rows = [
        ("through the stack", d, "link, world model, " + d.get("controller", "")),
        ("on the true state", tr["truth"],
         "as the simulator shows it to a controller, predicted to command time"),
        ("true state at command time", tr["truth_at_command_time"],
         "perfect sensing and latency compensation"),
    ]  # fmt: skip
    head = "lab protocol" if d["scenario"] == "lab" else "the same cases"
    if d["scenario"] == "lab":
        head += f" (paper §4.3: the real robot intercepted {PAPER['lab_intercepts']} of 30)"
    out.append(f"{head}:")
    for name, r, note in rows:
        out.append(
            f"  {name:<27} {r['intercepts']:>3}/{n} intercepts, {r['contacts']:>3}/{n} contacts"
            f"   ({note})"
        )
    if d["scenario"] == "lab":
        out += _lab_grid(d)
    if d["preset"] == "delay":
        out.append(
            f"  paper §4.3, lattice map with delays: {pct(PAPER['delay_intercept'])} intercept, "
            f"{pct(PAPER['delay_contact'])} contact (naive: {pct(PAPER['delay_naive_contact'])} "
            "contact)"
        )
    return out


def _lab_grid(d: dict) -> list[str]:
    from tribots.evaluation.lab import CONFIGURATIONS, SPEEDS

    res = d.get("episode_results") or []
    truth = d["truth_runs"]["truth_at_command_time"]["outcomes"]
    out = ["  intercepts by configuration and speed (stack / true state at command time):"]
    out.append("    " + " " * 12 + "".join(f"{v:g} m/s".rjust(12) for v in SPEEDS))
    for c in CONFIGURATIONS:
        cells = []
        for v in SPEEDS:
            mine = [r for r in res if r.get("configuration") == c.name and r.get("speed") == v]
            k = sum(r["outcome"] == "intercept" for r in mine)
            kt = sum(truth[r["index"]] == "intercept" for r in mine)
            cells.append(f"{k}/{kt} of {len(mine)}".rjust(12))
        out.append(f"    {c.name:<12}" + "".join(cells))
    return out


def _rate(x: float, ci) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{pct(x)} [{pct(ci[0])}, {pct(ci[1])}]"


def _ms(x: float | None) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.2f} ms"


def _s(x: float | None) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.2f} s"
