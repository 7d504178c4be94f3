"""``tribots soak``: the whole stack in real time against the simulator for minutes, with faults
injected in turn, and what they did to the run.

Two processes, as in the field: ``tribots sim serve`` (real time, CurveZMQ with keys made for
the soak) and ``tribots run --backend ENDPOINT`` against it (recording the link), both real
processes so that the faults are real:

- ``sim_restart``: the simulator SIGKILLed and started again on the same endpoint (the run
  brakes, waits, redoes the cut episode);
- ``controller_pause``: the controller SIGSTOPped for 300 ms, then SIGCONTed. The motor-stop
  latency is the simulator's own figure: its watchdog logs how long after the arrival of the
  last command it stopped the motors (``bridge: watchdog: no valid command for N ms``);
- ``flood``: bad bytes at the simulator's endpoint (:func:`tribots.evaluation.faults.flood`);
- ``takeover``: a stranger with a key the simulator never authorised says hello
  (:func:`tribots.evaluation.faults.takeover_attempt`): CurveZMQ is what keeps it out.

A fault is *recovered from* when the run finishes two episodes after it (and, after a pause,
the simulator's motors run again on a command). Faults come one after another, with
``gap_s`` of plain running between, each once and then in rounds (``ROUND``: the pause three
times a round, for more samples of the latency), until ``seconds`` have passed. At
the end the run is stopped as by Ctrl-C, its JSON read, and the log read back: every frame the
link delivered (handed to the controller or superseded) must be in it.
"""

import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tribots.runtime.cycle_stats import percentiles_ms

__all__ = ["FAULTS", "TARGETS", "SoakOptions", "soak"]

FAULTS = ("sim_restart", "controller_pause", "flood", "takeover")
ROUND = ("sim_restart", "controller_pause", "flood", "controller_pause", "takeover",
         "controller_pause")  # fmt: skip
"""One round of faults: the pause three times, for more samples of the motor-stop latency."""
PAUSE_S = 0.3
"""How long the controller is stopped."""
RECOVER_TIMEOUT_S = 120.0
"""Longest wait for the run to get over a fault (a restarted simulator loads numba first)."""
START_TIMEOUT_S = 180.0
"""Longest wait for the first episode (the controller may compile its kernels)."""
TARGETS = {"crashes": 0, "frames_lost": 0, "motor_stop_ms_p99": 150.0}

_TIMING = ("cycles", "overruns", "cycles_without_frame", "stale_cycles", "links_lost")
"""The run's own counters the soak passes on (a watchdog stop with no fault behind it is
often a cycle or two without a new frame, or a stall of the machine)."""

_EPISODE = re.compile(r"^\s*(\d+)/\d+\s{2}")
_WATCHDOG = re.compile(r"watchdog: no valid command for (\d+) ms")


@dataclass
class SoakOptions:
    seconds: float = 60.0
    gap_s: float = 3.0
    """Plain running between two faults."""
    preset: str = "lattice"
    seed: int = 2006
    record: str | None = None
    """Folder for the keys, the log and the processes' stderr (default: a temporary one,
    removed at the end)."""


class _Lines:
    """A child's stderr as it comes: every line, and waits for a line matching a test."""

    def __init__(self) -> None:
        self.lines: list[tuple[float, str]] = []
        self._cv = threading.Condition()

    def add(self, line: str) -> None:
        with self._cv:
            self.lines.append((time.monotonic(), line))
            self._cv.notify_all()

    def since(self, t: float) -> list[str]:
        with self._cv:
            return [s for ts, s in self.lines if ts >= t]

    def wait(self, test: Callable[[str], bool], t: float, timeout: float, k: int = 1) -> bool:
        """Whether ``k`` lines since ``t`` pass ``test`` within ``timeout``."""
        end = time.monotonic() + timeout
        with self._cv:
            while sum(1 for ts, s in self.lines if ts >= t and test(s)) < k:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cv.wait(min(left, 0.5))
            return True

    def first(self, test: Callable[[str], bool], t: float, timeout: float) -> str | None:
        """The first line since ``t`` passing ``test``, waiting up to ``timeout``."""
        if not self.wait(test, t, timeout):
            return None
        return next(s for s in self.since(t) if test(s))

    def text(self) -> str:
        with self._cv:
            return "\n".join(s for _, s in self.lines)


def _episode_done(line: str) -> bool:
    return _EPISODE.match(line) is not None


def _episodes(o: SoakOptions) -> int:
    """Enough episodes for the soak (one lasts at most 3 s, faults add a minute or so), and
    few enough that the simulator draws the set well within its watchdog's 100 ms."""
    from drivers.protocol import CASE_COUNT_MAX

    return min(CASE_COUNT_MAX, int(o.seconds / 0.5) + 200)


class _Stack:
    """The simulator and the controller processes of one soak, and their stderr."""

    def __init__(self, o: SoakOptions, folder: Path) -> None:
        from drivers.process import Peer, sim_serve_argv
        from drivers.security import generate_keys

        self.o = o
        self.keys = folder / "keys"
        generate_keys(self.keys, force=True)
        self.log = folder / "soak.log"
        if self.log.exists():
            self.log.unlink()
        self.sim_lines, self.run_lines = _Lines(), _Lines()
        self.sim_crashes = 0
        self._peer, self._argv = Peer, sim_serve_argv
        self.sim = self._start_sim("tcp://127.0.0.1:*")
        self.endpoint = self.sim.endpoint
        argv = [sys.executable, "-m", "tribots.cli", "run", "--backend", self.endpoint,
                "--curve", str(self.keys), "--preset", o.preset, "--seed", str(o.seed),
                "--episodes", str(_episodes(o)), "--json", "--no-plots",
                "--record", str(self.log),
                "--reconnect-seconds", str(RECOVER_TIMEOUT_S)]  # fmt: skip
        self.run = subprocess.Popen(
            argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, start_new_session=True, env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )  # fmt: skip
        self._out: list[str] = []
        self._readers = [
            threading.Thread(target=self._read_run, daemon=True),
            threading.Thread(target=self._read_out, daemon=True),  # a long run's JSON is big
        ]
        for th in self._readers:
            th.start()

    def _start_sim(self, endpoint: str) -> Any:
        extra = ["--curve", str(self.keys), "--seed", str(self.o.seed)]
        argv = self._argv(endpoint, preset=self.o.preset, mode="realtime", extra=extra)
        return self._peer(
            argv,
            ready_timeout=RECOVER_TIMEOUT_S,
            popen_kwargs={"process_group": 0},  # a Ctrl-C in the terminal is for the soak
            on_line=self.sim_lines.add,
        )

    def _read_run(self) -> None:
        assert self.run.stderr is not None
        for line in self.run.stderr:
            self.run_lines.add(line.rstrip("\n"))

    def _read_out(self) -> None:
        assert self.run.stdout is not None
        self._out.append(self.run.stdout.read())

    def restart_sim(self) -> None:
        if self.sim.proc.poll() is not None:
            self.sim_crashes += 1  # it died without us
        self.sim.kill()
        self.sim = self._start_sim(self.endpoint)

    def finish(self) -> tuple[int | None, str]:
        """Stop the run as Ctrl-C does, then the simulator; (run's exit code, its stdout)."""
        try:
            if self.run.poll() is None:
                self.run.send_signal(signal.SIGINT)
            self.run.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.run.kill()
            self.run.wait(timeout=10)
        finally:
            for th in self._readers:
                th.join(10)
            if self.sim.proc.poll() is not None:
                self.sim_crashes += 1
            self.sim.stop()
        return self.run.returncode, "".join(self._out)

    def kill(self) -> None:
        for p in (self.run, self.sim.proc):
            if p.poll() is None:
                p.kill()
                p.wait(10)


# ----------------------------------------------------------------------------- faults


def _recovered(st: _Stack, t: float) -> float | None:
    """Seconds from ``t`` (the end of a fault) until the run finished two episodes after it
    (the first may have been under way during the fault), or None if not in time."""
    if not st.run_lines.wait(_episode_done, t, RECOVER_TIMEOUT_S, k=2):
        return None
    return time.monotonic() - t


def _sim_restart(st: _Stack) -> dict[str, Any]:
    t = time.monotonic()
    st.restart_sim()
    back = time.monotonic()
    rec = _recovered(st, back)
    return {"recovered": rec is not None, "recover_s": rec, "sim_back_s": back - t}


def _controller_pause(st: _Stack) -> dict[str, Any]:
    t = time.monotonic()
    os.kill(st.run.pid, signal.SIGSTOP)
    try:
        time.sleep(PAUSE_S)
    finally:
        os.kill(st.run.pid, signal.SIGCONT)
    back = time.monotonic()
    stop = st.sim_lines.first(lambda s: _WATCHDOG.search(s) is not None, t, 10.0)
    m = _WATCHDOG.search(stop) if stop else None
    ms = float(m.group(1)) if m else None
    again = st.sim_lines.wait(lambda s: "valid command again" in s, t, RECOVER_TIMEOUT_S)
    rec = _recovered(st, back)
    ok = rec is not None and again and ms is not None
    return {"recovered": ok, "recover_s": rec, "motor_stop_ms": ms}


def _flood(st: _Stack) -> dict[str, Any]:
    from tribots.evaluation.faults import flood

    did = flood(st.endpoint)
    rec = _recovered(st, time.monotonic())
    return {"recovered": rec is not None, "recover_s": rec, **did}


def _takeover(st: _Stack) -> dict[str, Any]:
    from tribots.evaluation.faults import takeover_attempt

    t = time.monotonic()
    did = takeover_attempt(st.endpoint, st.keys)
    rec = _recovered(st, time.monotonic())
    replaced = any("took over" in s or "replaces" in s for s in st.run_lines.since(t))
    replaced = replaced or any("replaces" in s for s in st.sim_lines.since(t))
    ok = rec is not None and not did["welcomed"] and not replaced
    return {"recovered": ok, "recover_s": rec, "replaced": replaced, **did}


INJECT: dict[str, Callable[[_Stack], dict[str, Any]]] = {
    "sim_restart": _sim_restart,
    "controller_pause": _controller_pause,
    "flood": _flood,
    "takeover": _takeover,
}


# ----------------------------------------------------------------------------- the soak


def soak(o: SoakOptions, say: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the soak of the module docstring; its figures as a dict (``tribots soak --json``)."""
    t_start = time.monotonic()
    tmp = None
    if o.record:
        folder = Path(o.record)
        folder.mkdir(parents=True, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix="tribots-soak-")
        folder = Path(tmp.name)
    faults: list[dict[str, Any]] = []
    st: _Stack | None = None
    interrupted = False
    try:
        st = _Stack(o, folder)
        say(f"soak: simulator on {st.endpoint} (pid {st.sim.proc.pid}), controller pid "
            f"{st.run.pid}; waiting for the first episode")  # fmt: skip
        if not st.run_lines.wait(_episode_done, 0.0, START_TIMEOUT_S):
            raise RuntimeError("the run finished no episode: " + st.run_lines.text()[-500:])
        try:
            _inject(o, st, faults, say)
        except KeyboardInterrupt:  # Ctrl-C: stop injecting, end the run cleanly, report
            interrupted = True
        rc, out = st.finish()
    except BaseException:
        if st is not None:
            st.kill()
        raise
    data = _report(o, st, faults, rc, out, time.monotonic() - t_start)
    if tmp is None:  # what the processes said, beside their log
        (folder / "sim.stderr").write_text(st.sim_lines.text() + "\n")
        (folder / "run.stderr").write_text(st.run_lines.text() + "\n")
    data["interrupted"] = interrupted
    data["passed"] = data["passed"] and not interrupted
    data["folder"] = None if tmp is not None else str(folder)
    if tmp is not None:
        tmp.cleanup()
    return data


def _inject(o: SoakOptions, st: _Stack, faults: list[dict[str, Any]],
            say: Callable[[str], None]) -> None:  # fmt: skip
    """Faults in turn (each once, then rounds) until ``o.seconds`` have passed."""
    t0 = time.monotonic()
    k = 0
    while k < len(FAULTS) or time.monotonic() - t0 < o.seconds:
        if st.run.poll() is not None:
            return
        time.sleep(o.gap_s)
        name = FAULTS[k] if k < len(FAULTS) else ROUND[(k - len(FAULTS)) % len(ROUND)]
        r = {"fault": name, "t": time.monotonic() - t0, **INJECT[name](st)}
        faults.append(r)
        say(_fault_line(r))
        k += 1


def _fault_line(r: dict[str, Any]) -> str:
    extra = f", motor stop {r['motor_stop_ms']:.0f} ms" if r.get("motor_stop_ms") else ""
    rec = f"recovered in {r['recover_s']:.1f} s" if r["recovered"] else "NOT recovered"
    return f"  {r['t']:7.1f} s  {r['fault']:<17} {rec}{extra}"


def _report(o: SoakOptions, st: _Stack, faults: list[dict], rc: int | None, out: str,
            wall: float) -> dict[str, Any]:  # fmt: skip
    import json

    from drivers.record import read_log

    crashes: list[str] = []
    if rc not in (0, 130):
        crashes.append(f"tribots run exited {rc}: " + st.run_lines.text()[-300:])
    if "Traceback" in st.run_lines.text():
        crashes.append("tribots run printed a traceback")
    if "Traceback" in st.sim_lines.text():
        crashes.append("tribots sim serve printed a traceback")
    crashes += ["tribots sim serve died by itself"] * st.sim_crashes
    try:
        run = json.loads(out)
    except ValueError:
        run = {}
        crashes.append("tribots run printed no JSON")
    link = run.get("link") or {}
    delivered = int(link.get("frames", 0)) + int(link.get("superseded", 0))
    kinds: dict[str, int] = {}
    restarts, last_seq = 0, -1
    if st.log.exists():
        for r in read_log(st.log).records:
            kinds[r["k"]] = kinds.get(r["k"], 0) + 1
            if r["k"] in ("frame", "frame_skipped"):  # seq starts again: a new robot side
                seq = r["m"].get("seq", 0)
                restarts += seq < last_seq
                last_seq = seq
    logged = kinds.get("frame", 0) + kinds.get("frame_skipped", 0)
    stops = [r["motor_stop_ms"] for r in faults if r.get("motor_stop_ms") is not None]
    stop_ms = percentiles_ms([s / 1e3 for s in stops])
    per_fault = {
        name: {
            "injected": sum(r["fault"] == name for r in faults),
            "recovered": sum(r["fault"] == name and r["recovered"] for r in faults),
        }
        for name in FAULTS
    }
    data: dict[str, Any] = {
        "seconds": wall,
        "preset": o.preset,
        "endpoint": st.endpoint,
        "episodes": run.get("episodes", 0),
        "episodes_redone": run.get("episodes_redone", 0),
        "faults": per_fault,
        "fault_log": faults,
        "motor_stop_ms": {**stop_ms, "n": len(stops)},
        "frames_delivered": delivered,
        "frames_logged": logged,
        "frames_lost": delivered - logged,
        "reconnects": max(0, kinds.get("welcome", 0) - 1),
        "restarted_sims_rejoined": restarts,
        "links_lost": link.get("lost", 0),
        "watchdog_stops": sum(bool(_WATCHDOG.search(s)) for s in st.sim_lines.since(0.0)),
        "run_timing": {k: (run.get("timing") or {}).get(k) for k in _TIMING},
        "crashes": len(crashes),
        "crash_notes": crashes,
        "run_exit_code": rc,
        "targets": TARGETS,
    }
    p99 = stop_ms["p99"]
    data["passed"] = (
        not crashes
        and data["frames_lost"] == 0
        and all(v["injected"] == v["recovered"] > 0 for v in per_fault.values())
        and bool(stops)
        and p99 <= TARGETS["motor_stop_ms_p99"]
    )
    return data
