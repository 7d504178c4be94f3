"""``tribots log export LOG --csv DIR``: one CSV table per record kind of a link log.

Each row is one record: ``log_t`` (the record's time, controller monotonic seconds), then the
message's fields (a message's own ``t`` is the sender's clock), nested ones dotted
(``robot_pose.0``, ``episode.outcome``). A field missing
from a row (a ball not seen: ``ball`` instead of ``ball.0 .. ball.3``) is an empty cell.
"""

import csv
import os
from collections import defaultdict
from pathlib import Path

from drivers.record import Log
from tribots.logs.kinds import csv_name, flatten

__all__ = ["export_csv", "rows_by_kind"]


def rows_by_kind(log: Log) -> dict[str, list[dict[str, object]]]:
    """The log's records as flat rows, by kind, in log order."""
    out: dict[str, list[dict[str, object]]] = defaultdict(list)
    for rec in log.records:
        m = rec.get("m")
        row: dict[str, object] = {"log_t": rec.get("t")}
        flatten(m if isinstance(m, dict) else {"value": m}, "", row)
        out[str(rec.get("k"))].append(row)
    return dict(out)


def _cell(v: object) -> object:
    if v is None:
        return ""
    if isinstance(v, bytes):
        return v.hex()
    return v


def export_csv(log: Log, folder: str | os.PathLike) -> dict[str, tuple[str, int]]:
    """Write ``<kind>.csv`` files into ``folder``; {kind: (file, rows)}."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    written: dict[str, tuple[str, int]] = {}
    for kind, rows in rows_by_kind(log).items():
        columns: dict[str, None] = {}
        for r in rows:
            columns.update(dict.fromkeys(r))
        path = d / f"{csv_name(kind)}.csv"
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(columns), restval="")
            w.writeheader()
            for r in rows:
                w.writerow({k: _cell(v) for k, v in r.items()})
        written[kind] = (str(path), len(rows))
    return written
