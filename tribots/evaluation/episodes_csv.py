"""``episodes.csv`` beside the pictures of ``tribots run``: one row per episode, for a
spreadsheet or pandas (the same results as ``--json``'s ``episode_results``, flat).

Columns: ``episode`` (1-based, in the order run), ``index`` (the episode's place in the
scenario), ``case_seed`` and ``case_index`` (the seeded test case, random scenario; empty for
the lab runs), ``label``, ``outcome``, ``time`` (s), ``sim_cycles``, ``ticks`` (control cycles
of the tree), ``switches``, ``in_control_most`` and its ``in_control_share``, the scenario's
own fields (``ball_distance`` ..., ``configuration`` ...), then ``share.<behaviour>`` for every
behaviour that had control in any episode.
"""

import csv
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["episode_rows", "write_episodes_csv"]

FIXED = ("episode", "index", "case_seed", "case_index", "label", "outcome", "time",
         "sim_cycles", "ticks", "switches", "in_control_most", "in_control_share")  # fmt: skip


def episode_rows(results: Sequence[dict[str, Any]], starts: Sequence[Any] = ()) -> list[dict]:
    """The rows of :func:`write_episodes_csv`; ``starts`` (the scenario's, by index) give the
    test case of each episode."""
    rows = []
    for n, r in enumerate(results, 1):
        i = r.get("index", n - 1)
        case = getattr(starts[i], "case", None) if 0 <= i < len(starts) else None
        usage: dict[str, int] = dict(r.get("usage") or {})
        total = sum(usage.values())
        top = max(usage, key=lambda k: usage[k]) if usage else ""
        row: dict[str, Any] = {
            "episode": n,
            "index": i,
            "case_seed": getattr(case, "seed", ""),
            "case_index": getattr(case, "index", ""),
            "label": r.get("label", ""),
            "outcome": r.get("outcome", ""),
            "time": r.get("time", math.nan),
            "sim_cycles": r.get("sim_cycles", ""),
            "ticks": r.get("ticks", ""),
            "switches": r.get("switches", ""),
            "in_control_most": top,
            "in_control_share": usage[top] / total if total else "",
        }
        for k, v in r.items():
            if k not in row and k not in ("usage",) and not k.startswith("_"):
                row[k] = v
        for k, v in usage.items():
            row[f"share.{k}"] = v / total if total else 0.0
        rows.append(row)
    return rows


def write_episodes_csv(
    results: Sequence[dict[str, Any]], path: str | os.PathLike, starts: Sequence[Any] = ()
) -> Path:
    rows = episode_rows(results, starts)
    columns: dict[str, None] = dict.fromkeys(FIXED)
    for r in rows:
        columns.update(dict.fromkeys(k for k in r if not k.startswith("share.")))
    for r in rows:
        columns.update(dict.fromkeys(k for k in r if k.startswith("share.")))
    out = Path(path)
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns), restval="")
        w.writeheader()
        w.writerows(rows)
    return out
