"""``tribots run``: the main job. For now: a policy against the in-process simulator."""

import argparse
import math

import numpy as np

from tribots.commands.common import (
    UsageError,
    add_command,
    emit,
    policy_arg,
    preset_arg,
    preset_names,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub, "run", "run the controller against the simulator and report each episode", run
    )
    p.add_argument("--policy", default="catch", help="policy name or file (default: catch)")
    p.add_argument(
        "--preset", help=f"one of {preset_names()} (default: the policy's, else lattice)"
    )
    p.add_argument("--episodes", type=int, default=5, help="number of episodes (default: 5)")
    p.add_argument("--seed", type=int, default=1, help="seed of the episodes (default: 1)")


def run(args: argparse.Namespace) -> int:
    from sim import Episode, make_cases
    from tribots.state import BSPEED, BUX, BUY, BX, BY, RVX, RVY

    policy, trained_on = policy_arg(args.policy)
    preset = preset_arg(args.preset or trained_on or "lattice")
    if args.episodes <= 0:
        raise UsageError(f"--episodes must be positive, got {args.episodes}")
    cases = make_cases(preset, args.episodes, args.seed)
    episodes = []
    lines = [f"policy {policy.name} against the simulator, preset {preset.name}"]
    active = np.ones(1, dtype=bool)
    for i, start in enumerate(cases):
        ep = Episode(preset, start)
        policy.reset(preset, 1)
        while not ep.done:
            acc = policy.act(ep.observe()[None, :], active, ep.cycle)
            ep.step(float(acc[0, 0]), float(acc[0, 1]))
        end = ep.state
        rel = math.hypot(end[BSPEED] * end[BUX] - end[RVX], end[BSPEED] * end[BUY] - end[RVY])
        rec = {
            "episode": i,
            "ball_distance": float(math.hypot(start[BX], start[BY])),
            "ball_speed": float(start[BSPEED]),
            "robot_speed": float(math.hypot(start[RVX], start[RVY])),
            "outcome": ep.outcome,
            "time": ep.time,
            "relative_speed_at_end": rel,
        }
        episodes.append(rec)
        lines.append(
            f"  episode {i}: ball {rec['ball_distance']:.2f} m away at {rec['ball_speed']:.2f} m/s,"
            f" robot moving {rec['robot_speed']:.2f} m/s -> {rec['outcome']} after"
            f" {rec['time']:.2f} s (relative speed {rel:.2f} m/s)"
        )
    n_int = sum(e["outcome"] == "intercept" for e in episodes)
    n_con = sum(e["outcome"] in ("intercept", "contact") for e in episodes)
    lines.append(f"{n_int}/{len(episodes)} intercepted, {n_con}/{len(episodes)} touched the ball")
    data = {
        "policy": policy.name,
        "preset": preset.name,
        "seed": args.seed,
        "episodes": episodes,
        "intercepts": n_int,
        "contacts": n_con,
    }
    emit(args, data, "\n".join(lines))
    return 0
