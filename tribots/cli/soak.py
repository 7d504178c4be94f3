"""``tribots soak --minutes M``: the full stack in real time against the simulator while faults
are injected (:mod:`tribots.evaluation.soak`): a killed simulator, a stopped controller, a
flood of bad bytes, a stranger's takeover attempt; and what they did to the run."""

import argparse
import sys

from tribots.cli.common import (
    SEED_MAX,
    UsageError,
    add_command,
    bounded,
    emit,
    preset_arg,
    preset_names,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "soak",
        "run the whole stack in real time against the simulator while faults are injected in "
        "turn, and report crashes, lost frames, motor-stop latency and reconnects",
        run,
    )
    p.epilog = (
        "Faults, one after another until M minutes have passed and each came once: the "
        "simulator SIGKILLed and restarted, the controller SIGSTOPped for 300 ms, bad bytes "
        "at the simulator's endpoint, a stranger with an unauthorised CurveZMQ key saying "
        "hello. Exit 0 when the targets are met (0 crashes, 0 frames lost, every fault "
        "recovered from, motor stop p99 at most 150 ms), else 1."
    )
    p.add_argument(
        "--minutes",
        type=bounded(float, 0.0, 10080.0),
        default=2.0,
        metavar="M",
        help="inject faults for at least this long (default 2; 0: each fault once)",
    )
    p.add_argument(
        "--gap",
        type=bounded(float, 0.0, 3600.0),
        default=3.0,
        metavar="S",
        help="seconds of plain running before each fault (default 3)",
    )
    p.add_argument("--preset", default="lattice", metavar="P", help=f"one of {preset_names()}")
    p.add_argument("--seed", type=bounded(int, 0, SEED_MAX), default=2006, metavar="S")
    p.add_argument(
        "--record",
        metavar="DIR",
        help="keep the keys, the link log (soak.log) and the processes' stderr in DIR "
        "(default: a temporary folder)",
    )


def run(args: argparse.Namespace) -> int:
    from tribots.evaluation.soak import SoakOptions, soak

    preset_arg(args.preset)
    out = sys.stderr if args.json else sys.stdout

    def say(line: str) -> None:
        print(line, file=out, flush=True)

    o = SoakOptions(args.minutes * 60.0, args.gap, args.preset, args.seed, args.record)
    try:
        data = soak(o, say=say)
    except RuntimeError as e:  # the stack did not come up (no first episode, a peer failed)
        raise UsageError(str(e)) from None
    emit(args, data, summary_text(data))
    if data["interrupted"]:
        return 130
    return 0 if data["passed"] else 1


def summary_text(d: dict) -> str:
    f = d["faults"]
    faults = ", ".join(f"{k} {v['recovered']}/{v['injected']}" for k, v in f.items())
    ms = d["motor_stop_ms"]
    lines = [
        f"soak of {d['seconds']:.0f} s ({d['preset']}): {d['episodes']} episodes "
        f"({d['episodes_redone']} cut by a lost link, redone); faults recovered from: {faults}",
        f"motor stop after a stopped controller ({ms['n']}): p50 {ms['p50']:.0f} ms, "
        f"p99 {ms['p99']:.0f} ms, max {ms['max']:.0f} ms (target p99 <= "
        f"{d['targets']['motor_stop_ms_p99']:.0f} ms)",
        f"frames delivered {d['frames_delivered']}, in the log {d['frames_logged']} "
        f"({d['frames_lost']} lost); {d['reconnects']} sessions opened again "
        f"({d['restarted_sims_rejoined']} to a restarted simulator), {d['links_lost']} links "
        f"lost, {d['watchdog_stops']} watchdog stops ({d['watchdog_stops'] - ms['n']} with no "
        f"stopped controller behind them)",
        f"crashes: {d['crashes']}" + "".join(f"\n  {c}" for c in d["crash_notes"]),
        "interrupted (Ctrl-C): the run was stopped cleanly"
        if d["interrupted"]
        else ("PASSED" if d["passed"] else "FAILED: a target was missed"),
    ]
    if d.get("folder"):
        lines.append(f"keys, the link log and the processes' stderr in {d['folder']}")
    return "\n".join(lines)
