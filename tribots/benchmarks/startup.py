"""``tribots bench startup``: how long a user waits before a command does its work, each figure
beside its floor measured in the same run (this machine's speed varies threefold by the hour).

Every figure is a fresh process, the median of a few, timed from spawn to exit:

- warm cache: a whole one-episode ``tribots run --lockstep --no-plots`` (simulator start,
  kernels loaded, the episode, the stop) against ``python -c "import numpy, zmq, msgpack,
  numba"``, the imports no such command can do without (target: within 2.5 times);
- ``tribots --help`` against ``python -c "import argparse"`` (target: within 3 times);
- empty cache (a fresh ``NUMBA_CACHE_DIR``): the first ``tribots run``'s seconds (target: 15 s on
  2 cores), then whether later commands (``run`` again, ``scenario``, ``eval`` of the shipped
  policy, ``run`` toward a robot endpoint) compile any kernel again: counted as kernel code
  files (``*.nbc``, one per compiled signature) they write again, which numba does only after
  compiling; new files (kernels the first run did not use) are counted apart.

The children get this process's environment without ``PYTHONDONTWRITEBYTECODE``, so that
Python's own bytecode cache works for the commands as for the floors (and as for a user).
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

WARM_FLOOR = "import numpy, zmq, msgpack, numba"
HELP_FLOOR = "import argparse"
RUN = ["run", "--lockstep", "--episodes", "1", "--no-plots"]
TARGETS = {"warm_run_ratio": 2.5, "help_ratio": 3.0, "cold_first_run_s": 15.0}


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(extra)
    return env


def _tribots() -> list[str]:
    """The ``tribots`` console script of this interpreter (``python -m tribots.cli`` without)."""
    script = Path(sys.executable).parent / "tribots"
    return [str(script)] if script.exists() else [sys.executable, "-m", "tribots.cli"]


def _timed(argv: list[str], env: dict[str, str], cwd: str) -> float:
    t = time.perf_counter()
    r = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True, timeout=600)
    seconds = time.perf_counter() - t
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {r.returncode}: {r.stderr[-500:]}")
    return seconds


def _pair(cmd: list[str], floor: str, env: dict[str, str], cwd: str, n: int) -> dict[str, float]:
    """Medians of ``cmd`` and of the floor, measured alternately (so load hits both alike)."""
    cmd_s, floor_s = [], []
    for _ in range(n):
        floor_s.append(_timed([sys.executable, "-c", floor], env, cwd))
        cmd_s.append(_timed(cmd, env, cwd))
    c, f = statistics.median(cmd_s), statistics.median(floor_s)
    return {"s": c, "floor_s": f, "ratio": c / f}


def _cache_files(root: Path) -> dict[str, int]:
    return {str(p): p.stat().st_mtime_ns for p in root.rglob("*.nb[ic]")}


def _compiled_again(before: dict[str, int], after: dict[str, int]) -> dict[str, int]:
    """Kernel code files (``*.nbc``, one per compiled signature) written again, and new ones
    (kernels or signatures the earlier commands never used)."""
    code = [p for p in after if p.endswith(".nbc")]
    return {
        "rewritten": sum(1 for p in code if p in before and before[p] != after[p]),
        "new": sum(1 for p in code if p not in before),
    }


def _robot_endpoint_run(tribots: list[str], env: dict[str, str], cwd: str) -> None:
    """``tribots run`` toward an endpoint: a ``tribots sim serve`` started apart, as a robot
    side would be (both processes count for the cache)."""
    from drivers.process import sim_serve_argv

    server = subprocess.Popen(
        sim_serve_argv("tcp://127.0.0.1:*"),
        env=env,
        cwd=cwd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert server.stderr is not None
        endpoint = ""
        for line in server.stderr:
            if line.startswith("serving on "):
                endpoint = line[len("serving on ") :].strip()
                break
        if not endpoint:
            raise RuntimeError("tribots sim serve did not start")
        argv = [*tribots, "run", "--backend", endpoint, "--episodes", "1", "--no-plots"]
        _timed(argv, env, cwd)
    finally:
        server.terminate()
        server.wait(timeout=30)


def bench_startup(repeats: int = 3) -> dict[str, Any]:
    """Start-up figures beside their floors (see the module notes); about 2 minutes here."""
    tribots = _tribots()
    out: dict[str, Any] = {"cores": os.cpu_count(), "load_1min": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory(prefix="tribots-bench-startup-") as tmp:
        env = _env()
        _timed([*tribots, *RUN], env, tmp)  # the user's cache, warm from now on
        warm = _pair([*tribots, *RUN], WARM_FLOOR, env, tmp, repeats)
        helps = _pair([*tribots, "--help"], HELP_FLOOR, env, tmp, 2 * repeats + 1)
        out.update({f"warm_run_{k}": v for k, v in warm.items()})
        out.update({f"help_{k}": v for k, v in helps.items()})

        cache = Path(tmp) / "numba-cache"
        cold = _env(NUMBA_CACHE_DIR=str(cache))
        out["cold_first_run_s"] = _timed([*tribots, *RUN], cold, tmp)
        files = _cache_files(cache)
        out["cold_first_run_cache_files"] = len(files)
        policy = Path(__file__).resolve().parents[1] / "data" / "intercept-lattice.policy"
        later: dict[str, list[str] | None] = {
            "run": [*tribots, *RUN],
            "scenario --cases 10": [*tribots, "scenario", "--cases", "10", "--quiet"],
            "eval --cases 100": [*tribots, "eval", "--policy", str(policy), "--cases", "100"],
            "run --backend ENDPOINT": None,
        }
        again: dict[str, dict[str, int]] = {}
        for name, argv in later.items():
            if argv is None:
                _robot_endpoint_run(tribots, cold, tmp)
            else:
                _timed(argv, cold, tmp)
            now = _cache_files(cache)
            again[name] = _compiled_again(files, now)
            files = now
        out["cold_later_kernel_files"] = again
        out["cold_later_compiled_again"] = sum(a["rewritten"] for a in again.values())
    out["repeats"] = repeats
    out["targets"] = TARGETS
    out["met"] = {
        "warm_run_ratio": out["warm_run_ratio"] <= TARGETS["warm_run_ratio"],
        "help_ratio": out["help_ratio"] <= TARGETS["help_ratio"],
        "cold_first_run_s": out["cold_first_run_s"] <= TARGETS["cold_first_run_s"],
        "cold_later_compiles_nothing_again": out["cold_later_compiled_again"] == 0,
    }
    return out
