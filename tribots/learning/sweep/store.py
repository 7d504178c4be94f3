"""Where a sweep keeps its runs: one record and one policy file per run, under its group.

Layout under the sweep folder::

    runs/<experiment>/<group>/group.json     the group's parameters (for people)
    runs/<experiment>/<group>/seed-<n>.json  the run's record: its existence means "done"
    runs/<experiment>/<group>/seed-<n>.policy

Every file is written to a temporary name and renamed, so a killed sweep leaves whole
records or none; the policy goes first, so a record never names a policy that is not there.
"""

import json
import os
from pathlib import Path

from tribots.learning.sweep.grid import Run


def group_dir(out: Path, run: Run) -> Path:
    return out / "runs" / run.experiment / run.group


def record_path(out: Path, run: Run) -> Path:
    return group_dir(out, run) / f"seed-{run.seed}.json"


def policy_path(out: Path, run: Run) -> Path:
    return group_dir(out, run) / f"seed-{run.seed}.policy"


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that a reader sees the old file, or the whole new one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_record(out: Path, run: Run) -> dict | None:
    """The run's record if it was finished (a record that does not parse counts as none)."""
    try:
        record = json.loads(record_path(out, run).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    return record if isinstance(record, dict) else None


def store(out: Path, run: Run, record: dict, policy: bytes) -> dict:
    """Keep a finished run: the policy file, the group's description, then the record."""
    pol = policy_path(out, run)
    write_atomic(pol, policy)
    desc = group_dir(out, run) / "group.json"
    if not desc.exists():
        group = {
            "experiment": run.experiment,
            "params": run.param_dict,
            "cases": run.cases,
            "test_seed": run.test_seed,
        }
        write_atomic(desc, json.dumps(group, indent=2).encode())
    record = {**record, "policy_file": str(pol.relative_to(out))}
    write_atomic(record_path(out, run), json.dumps(record, indent=2).encode())
    return record
