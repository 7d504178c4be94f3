"""The live view in a real browser: headless Chromium (Debian's ``chromium``) loads the page
of a running ``tribots run --lockstep --view`` and what the page shows -- the frame, the
behaviour in control, the robot's position -- is compared with the run's own record of that
frame (its link log: the ``decision`` record and the frame's true state). The same for
``tribots replay LOG --view`` as its slider is moved and played; and a tree and trace of kinds
and keys the page was never told of (a plug-in's arbitrator, verification results) show,
while a message it cannot draw is counted and the next one drawn.

The page shows a frame number beside each decision, so every sample names the cycle it is
of; a page that showed a stale or mixed-up cycle, or one that did not update, fails."""

import json
import queue
import time

import pytest
from browser_support import CHROMIUM, Browser, Tribots

from drivers.record import read_log
from tribots.runtime.controller import controller_step
from tribots.view.recorded import load_recorded
from tribots.view.server import ViewServer
from tribots.view.sources import ReplaySource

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


def test_the_page_shows_what_the_run_recorded(tmp_path):
    log = tmp_path / "run.log"
    samples: list[dict] = []
    with Tribots(
        "run", "--lockstep", "--episodes", "5000", "--view", "--view-port", "0", "--record",
        str(log), "--no-plots", "--out", str(tmp_path / "out"), "--json",
    ) as run:  # fmt: skip
        url = run.wait_url()
        assert url.startswith("http://127.0.0.1:")
        with Browser(url, tmp_path / "profile") as b:
            b.wait_for("document.getElementById('mode').textContent === 'live' && "
                       "document.getElementById('frame-seq').textContent !== '–'", 120)  # fmt: skip
            end = time.monotonic() + 60
            while len(samples) < 6 and time.monotonic() < end:
                s = json.loads(b.evaluate(READ))
                if not samples or s["seq"] != samples[-1]["seq"]:
                    samples.append(s)
                time.sleep(0.15)
            # the page's own count of the updates it got in the last second
            b.wait_for("Number(document.getElementById('rate').textContent) >= 10", 120)
            assert b.evaluate("document.getElementById('errors').textContent") == ""
        rc, out = run.interrupt()
    assert rc == 130, "".join(run.lines)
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


# ---------------------------------------------------------------- a replay and its slider

READ_REPLAY = """JSON.stringify({
  mode: document.getElementById('mode').textContent,
  index: document.getElementById('index').textContent,
  frames: document.getElementById('frames').textContent,
  t: document.getElementById('t').textContent,
  rt: document.getElementById('replay-t').textContent,
  leaf: document.getElementById('leaf').textContent,
  robot: document.getElementById('robot-pos').textContent,
  recorded: document.getElementById('recorded').textContent,
  play: document.getElementById('play').textContent,
  inControl: [...document.querySelectorAll('#tree .node.leaf')].map(e => e.dataset.name),
})"""


def slide(b, k):
    """Move the slider as a user does (its value, then the input event) and wait for the
    page to show cycle ``k``."""
    b.evaluate(f"(() => {{ const s = document.getElementById('slider'); s.value = {k}; "
               "s.dispatchEvent(new Event('input')); })()")  # fmt: skip
    b.wait_for(f"document.getElementById('index').textContent === '{k}'", 60)
    return json.loads(b.evaluate(READ_REPLAY))


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    """A two-episode lockstep run's link log."""
    d = tmp_path_factory.mktemp("replay")
    with Tribots(
        "run", "--lockstep", "--episodes", "2", "--record", str(d / "run.log"), "--no-plots",
        "--out", str(d / "out"),
    ) as run:  # fmt: skip
        assert run.proc.wait(300) == 0, "".join(run.lines)
    return d / "run.log"


def test_a_replay_shows_the_logged_frame_the_slider_is_at(tmp_path, run_log):
    log = run_log
    recs = read_log(log).records
    frames = [r["m"] for r in recs if r["k"] == "frame"]
    leaf = {r["m"]["frame_seq"]: r["m"]["leaf"] for r in recs if r["k"] == "decision"}
    n = len(frames)
    with Tribots("replay", str(log), "--view", "--view-port", "0", "--json") as rv:
        with Browser(rv.wait_url(), tmp_path / "profile") as b:
            b.wait_for("document.getElementById('mode').textContent === 'replay' && "
                       "document.getElementById('index').textContent === '0'", 120)  # fmt: skip
            assert json.loads(b.evaluate(READ_REPLAY))["frames"] == str(n)
            assert b.evaluate("document.getElementById('slider').max") == str(n - 1)
            shown = []
            for k in (5, n // 2, n - 2, 1):
                s = slide(b, k)
                m = frames[k]
                x, y = (float(v) for v in s["robot"].split(","))
                assert (x, y) == pytest.approx(m["truth"]["robot"][:2], abs=0.0005 + 1e-9), s
                assert s["t"] == f"{m['t']:.3f} s" and s["rt"].startswith(f"t {m['t']:.2f} of ")
                assert s["inControl"] == [s["leaf"]]  # the tree of that cycle's episode
                if m["seq"] in leaf:  # the log's decision, and the re-run's the same
                    assert s["leaf"] == leaf[m["seq"]]
                    assert s["recorded"] == f"log: {leaf[m['seq']]}", s
                shown.append(s)
            assert sum(m["seq"] in leaf for m in (frames[5], frames[n // 2])) == 2
            # play runs the slider on; pause stops it
            b.evaluate("document.getElementById('play').click()")
            b.wait_for("Number(document.getElementById('index').textContent) >= 10", 60)
            b.evaluate("document.getElementById('play').click()")
            assert json.loads(b.evaluate(READ_REPLAY))["play"] == "play"
            i = stable_index(b)
            assert i >= 10
            assert b.evaluate("document.getElementById('errors').textContent") == ""
        rc, out = rv.interrupt()
    assert rc == 0, "".join(rv.lines)
    v = json.loads(out)["view"]
    assert v["seeks"] >= 4 + 9 and v["seeks_clamped"] == 0 and v["bad_messages"] == 0


def stable_index(b, timeout=30.0):
    """The slider's cycle once it no longer moves (a seek may still be on its way)."""
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        i = int(b.evaluate("document.getElementById('index').textContent"))
        if i == last:
            return i
        last = i
        time.sleep(0.5)
    raise TimeoutError("the slider kept moving after pause")


def test_a_decision_the_log_made_otherwise_is_marked(tmp_path, run_log):
    """The re-run beside a log that says otherwise at one cycle (as a changed tree would)."""
    rec = load_recorded(str(run_log), controller_step(**read_log(run_log).header["meta"]
                                                      ["controller_args"]))  # fmt: skip
    k = 20
    assert rec.recorded[k] is not None and rec.recorded[k + 1] is not None
    rec.recorded[k] = {**rec.recorded[k], "leaf": "keeper"}
    src = ReplaySource(rec.snapshots, {"what": "test"}, rec.recorded)
    with ViewServer(src, port=0) as server, Browser(server.url, tmp_path / "p") as b:
        b.wait_for("document.getElementById('mode').textContent === 'replay'", 60)
        s = slide(b, k)
        assert s["recorded"] == "log: keeper (differs!)" and s["leaf"] != "keeper"
        assert b.evaluate("document.getElementById('recorded').className") == "mono warn"
        s = slide(b, k + 1)
        assert s["recorded"] == f"log: {s['leaf']}"
        assert b.evaluate("document.getElementById('recorded').className") == "mono"


# ---------------------------------------------------------------- what the page was never told of


class Script:
    """A source the test feeds message by message (the server sends each to the page)."""

    replay = False

    def __init__(self, tree):
        self.tree = tree
        self.queue = queue.SimpleQueue()

    def poll(self, extra):
        out = []
        while not self.queue.empty():
            out.append(self.queue.get())
        return out

    def hello(self, session=None):
        return [("tree", json.dumps(self.tree))]

    def request(self, msg, session=None):
        return []

    def counts(self):
        return {}


def node(name, kind, *children):
    return {"name": name, "kind": kind, "params": "", "children": list(children)}


TREE = {
    "type": "tree",
    "info": {"what": "a plug-in's tree"},
    "root": node(
        "team", "random",
        node("cheap", "cost", node("a<b>x</b>", "plugin.Thing"), node("nan_cmd", "leafy")),
        node("fallback", "leafy"),
    ),
}  # fmt: skip

TICK = {
    "type": "tick", "n": 1, "frame_seq": 7, "t": 1.0, "leaf": "a<b>x</b>",
    "path": ["team", "cheap", "a<b>x</b>"],
    "truth": None, "seen": {"robot": None, "ball": None}, "estimate": None, "cmd": None,
    "timing": None, "a_new_top_key": {"x": 1},
    "trace": {
        "node": "team", "t": 1.0, "chosen": "cheap", "event": "kept", "reason": "drawn",
        "previous": "cheap", "weights": {"cheap": 2, "fallback": 1},
        "passed": [{"name": "fallback", "reason": "not drawn", "weight": 1}],
        "verified": [{"name": "cheap", "ok": True, "reason": "passed"}],
        "sub": {
            "node": "cheap", "t": 1.0, "chosen": "a<b>x</b>", "event": "switched",
            "reason": "cheapest", "previous": "nan_cmd",
            "passed": [{"name": "nan_cmd", "reason": "raised ValueError: boom"}],
            "verified": [{"name": "nan_cmd", "ok": False, "reason": "ax is nan"},
                         {"name": "a<b>x</b>", "ok": True, "reason": "passed"}],
            "costs": [{"name": "a<b>x</b>", "cost": 1.5}, {"name": "nan_cmd", "cost": 0.5}],
            "future": {"deep": [1, 2, {"x": None}]}, "sub": None,
        },
    },
}  # fmt: skip

READ_NODES = """JSON.stringify(Object.fromEntries([...document.querySelectorAll('#tree .node')]
  .map(e => [e.dataset.name, {cls: e.className, text: e.textContent}])))"""


def test_unknown_kinds_and_keys_show_and_a_broken_message_does_not_stop_the_page(tmp_path):
    src = Script(TREE)
    with ViewServer(src, port=0, period=0.02) as server, Browser(server.url, tmp_path / "p") as b:
        b.wait_for("document.querySelectorAll('#tree .node').length === 5", 60)
        src.queue.put(("tick", json.dumps(TICK)))
        b.wait_for("document.getElementById('frame-seq').textContent === '7'", 60)
        nodes = json.loads(b.evaluate(READ_NODES))
        assert b.evaluate("document.querySelectorAll('#tree b').length") == 0  # text, not HTML
        assert b.evaluate("document.getElementById('leaf').textContent") == "a<b>x</b>"
        team, cheap, leaf = nodes["team"], nodes["cheap"], nodes["a<b>x</b>"]
        nan_cmd, fallback = nodes["nan_cmd"], nodes["fallback"]
        assert "[random]" in team["text"] and "kept: drawn" in team["text"]
        assert 'weights: {"cheap":2,"fallback":1}' in team["text"]
        assert "active" in cheap["cls"] and "[cost]" in cheap["text"]
        assert "verified: passed, ok true" in cheap["text"]
        assert "leaf" in leaf["cls"] and "[plugin.Thing]" in leaf["text"]
        assert "switched: cheapest" in leaf["text"] and "costs: cost 1.5" in leaf["text"]
        assert "passed" in nan_cmd["cls"] and "rejected" in nan_cmd["cls"]
        assert "passed over: raised ValueError: boom" in nan_cmd["text"]
        assert "verified: ax is nan, ok false" in nan_cmd["text"]
        assert "costs: cost 0.5" in nan_cmd["text"]
        assert "rejected" not in leaf["cls"] and "rejected" not in fallback["cls"]
        assert "passed over: not drawn" in fallback["text"] and "weight: 1" in fallback["text"]
        assert b.evaluate("document.getElementById('errors').textContent") == ""
        # a tick it cannot draw, then text that is not JSON: counted, said, and the next drawn
        src.queue.put(("tick", json.dumps({**TICK, "frame_seq": 8, "path": 5, "trace": "x"})))
        b.wait_for("document.getElementById('errors').textContent.startsWith('page errors: 1')")
        src.queue.put(("tick", "}{"))
        b.wait_for("document.getElementById('errors').textContent.startsWith('page errors: 2')")
        src.queue.put(("tick", json.dumps({**TICK, "frame_seq": 9, "leaf": "nan_cmd"})))
        b.wait_for("document.getElementById('frame-seq').textContent === '9' && "
                   "document.getElementById('leaf').textContent === 'nan_cmd'")  # fmt: skip
