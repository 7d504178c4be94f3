"""``tribots presets``: the simulator presets and their working areas and delays."""

import argparse
import math
from dataclasses import asdict

from tribots.cli.common import add_command, emit
from tribots.core.constants import CYCLE_DT


def register(sub: argparse._SubParsersAction) -> None:
    add_command(sub, "presets", "list the simulator presets of the reference model", run)


def run(args: argparse.Namespace) -> int:
    from sim import PRESETS

    ms = 1000 * CYCLE_DT
    lines = ["preset    r_max  wedge   ball<=   robot<=  cmd delay  obs delay"]
    for p in PRESETS.values():
        lines.append(
            f"{p.name:<9} {p.r_max:4.1f} m  ±{math.degrees(p.half_angle):2.0f}°  "
            f"{p.vb_max:3.1f} m/s  {p.v_max:3.1f} m/s  "
            f"{ms * p.command_delay_cycles:4.0f} ms   {ms * p.observation_delay_cycles:4.0f} ms"
        )
    emit(args, {"presets": [asdict(p) for p in PRESETS.values()]}, "\n".join(lines))
    return 0
