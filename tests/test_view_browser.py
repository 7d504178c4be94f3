"""The live view in a real browser: headless Chromium (Debian's ``chromium``) loads the page
of a running ``tribots run --lockstep --view`` and what the page shows -- the frame, the
behaviour in control, the robot's position -- is compared with the run's own record of that
frame (its link log: the ``decision`` record and the frame's true state).

The page shows a frame number beside each decision, so every sample names the cycle it is
of; a page that showed a stale or mixed-up cycle, or one that did not update, fails."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from browser_support import CHROMIUM, Browser

from drivers.record import read_log

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason=f"needs headless Chromium at {CHROMIUM} (Debian: apt-get install chromium)",
)

READ = """JSON.stringify({
  mode: document.getElementById('mode').textContent,
  seq: document.getElementById('frame-seq').textContent,
  leaf: document.getElementById('leaf').textContent,
  label: document.getElementById('robot-label').textContent,
  robot: document.getElementById('robot-pos').textContent,
  active: [...document.querySelectorAll('#tree .node.active, #tree .node.leaf')]
            .map(e => e.dataset.name),
  inControl: [...document.querySelectorAll('#tree .node.leaf')].map(e => e.dataset.name),
})"""


def start_run(*argv):
    p = subprocess.Popen(
        [sys.executable, "-m", "tribots.cli", "run", *argv],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    lines: list[str] = []
    url: list[str] = []
    seen = threading.Event()

    def read():
        for line in p.stderr:  # with --json the live lines go to stderr
            lines.append(line)
            if line.startswith("view: http"):
                url.append(line.split()[1])
                seen.set()

    threading.Thread(target=read, daemon=True).start()
    return p, lines, url, seen


def test_the_page_shows_what_the_run_recorded(tmp_path):
    log = tmp_path / "run.log"
    p, lines, url, seen = start_run(
        "--lockstep", "--episodes", "5000", "--view", "--view-port", "0", "--record", str(log),
        "--no-plots", "--json",
    )  # fmt: skip
    samples: list[dict] = []
    try:
        assert seen.wait(120), "".join(lines)
        assert url[0].startswith("http://127.0.0.1:")
        with Browser(url[0], tmp_path / "profile") as b:
            b.wait_for("document.getElementById('mode').textContent === 'live' && "
                       "document.getElementById('frame-seq').textContent !== '–'", 120)  # fmt: skip
            end = time.monotonic() + 60
            while len(samples) < 6 and time.monotonic() < end:
                s = json.loads(b.evaluate(READ))
                if not samples or s["seq"] != samples[-1]["seq"]:
                    samples.append(s)
                time.sleep(0.15)
        os.killpg(p.pid, signal.SIGINT)
        out, _ = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(10)
    assert p.returncode == 130, "".join(lines)
    assert len(samples) >= 6, samples  # the page kept updating
    d = json.loads(out)
    assert d["view"]["connected"] >= 1 and d["view"]["taken"] >= len(samples)

    recs = read_log(log).records
    decision = {r["m"]["frame_seq"]: r["m"] for r in recs if r["k"] == "decision"}
    frame = {r["m"]["seq"]: r["m"] for r in recs if r["k"] == "frame"}
    for s in samples:
        seq = int(s["seq"])
        assert s["mode"] == "live" and s["label"] == "robot (true)"
        assert decision[seq]["leaf"] == s["leaf"], (s, decision[seq])
        x, y = (float(v) for v in s["robot"].split(","))
        tx, ty = frame[seq]["truth"]["robot"][:2]
        assert abs(x - tx) <= 0.0005 + 1e-9 and abs(y - ty) <= 0.0005 + 1e-9, (s, tx, ty)
        # the tree marks the same behaviour in control, on an active path
        assert s["inControl"] == [s["leaf"]] and s["leaf"] in s["active"]
    assert len({int(s["seq"]) for s in samples}) == len(samples)
