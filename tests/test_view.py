"""The live view's server side (``tribots/view``): encoding, the latest-value slot, the send
rate on a fake clock, the per-client outbox, and the server against real sockets on loopback
(the page, the Host and Origin checks, a client that never reads, a hostile one)."""

import asyncio
import json
import math
import socket
import time
import urllib.error
import urllib.request
from types import SimpleNamespace

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from behaviours.base import Behaviour, Passed, Trace
from tribots.core.types import BallState, DriveCommand, RobotState, SensorFrame, WorldState
from tribots.runtime.cycle_stats import CycleStats
from tribots.view.outbox import Outbox
from tribots.view.pacing import Pacer
from tribots.view.publisher import Publisher
from tribots.view.server import MAX_INCOMING, PERIOD_S, ViewServer
from tribots.view.snapshot import Snapshot, encode_tick, encode_tree, percentile, plain
from tribots.view.sources import LiveSource, ReplaySource, dumps


class Leaf(Behaviour):
    kind = "leafy"


class Costly(Behaviour):
    """An arbitrator kind the view has never heard of."""

    kind = "cost"

    def __init__(self, name, options):
        super().__init__(name)
        self.options = options

    def children(self):
        return tuple(self.options)


class VerifiedTrace(Trace):
    """A trace with a key added by someone else (as verification results will be)."""

    def to_dict(self):
        return {**Trace.to_dict(self), "verified": {"catch": "rejected: ax is nan"}}


def world(x=1.0, ball=True):
    b = BallState(3.0, 1.0, -1.0, float("nan")) if ball else None
    return WorldState(2.5, RobotState(x, 0.5, 0.1, 0.2, 0.0, 0.0), b)


def snap(n=0, root=None, trace=None, stats=None, x=1.0):
    truth = SimpleNamespace(t=2.5, robot=(x + 0.01, 0.49, 0.1, 0, 0, 0), ball=(3.0, 1.0, 0, 0))
    frame = SimpleNamespace(
        sensor=SensorFrame(40 + n, 2.48, (x, 0.5, 0.1), (0, 0, 0), (3.0, 1.0)), truth=truth
    )
    return Snapshot(n, frame, world(x), DriveCommand(1.0, -2.0), trace, "catch", root, stats)


def tree():
    return Costly("root", [Leaf("catch"), Costly("inner", [Leaf("a"), Leaf("b")])])


def trace():
    sub = Trace("inner", 2.5, "a", "kept", "cheapest", passed=[Passed("b", "costs more")])
    return VerifiedTrace(
        "root", 2.5, "inner", "switched", "catch rejected", "catch",
        [Passed("catch", "verification failed")], sub,
    )  # fmt: skip


# ---------------------------------------------------------------- encoding


def test_a_tick_says_where_everything_is_and_why_with_no_nan_in_the_json():
    st = CycleStats(lockstep=True)
    for i in range(300):
        st.add_cycle((0.0, 0.001 * (i % 10), 0.0005, 0.0001), 0.001)
    st.overruns = 2
    m = encode_tick(snap(trace=trace(), stats=st))
    text = dumps(m)  # raises on NaN
    back = json.loads(text)
    assert back["frame_seq"] == 40 and back["leaf"] == "catch"
    assert back["truth"]["robot"] == {"x": 1.01, "y": 0.49, "heading": 0.1}
    assert back["seen"]["ball"] == {"x": 3.0, "y": 1.0}
    assert back["estimate"]["robot"]["x"] == 1.0 and back["estimate"]["ball"]["vy"] is None
    assert back["path"] == ["root", "inner", "a"]
    # the trace as Trace.to_dict() gives it, with the key this module never heard of
    assert back["trace"]["verified"] == {"catch": "rejected: ax is nan"}
    assert back["trace"]["sub"]["passed"] == [{"name": "b", "reason": "costs more"}]
    tm = back["timing"]
    assert tm["window"] == 250 and tm["cycles"] == 300 and tm["overruns"] == 2
    assert tm["max_ms"] == pytest.approx(9.6) and len(tm["recent_ms"]) == 100
    recent = np.asarray(st.compute[-250:]) * 1e3
    assert tm["p99_ms"] == pytest.approx(np.percentile(recent, 99), rel=1e-12)
    assert tm["p50_ms"] == pytest.approx(np.percentile(recent, 50), rel=1e-12)
    assert tm["recent_ms"] == pytest.approx(list(recent[-100:]), abs=5e-4)
    assert tm["last_ms"] == pytest.approx(recent[-1])


@pytest.mark.parametrize("n", [1, 2, 3, 7, 100, 250])
def test_the_timing_percentiles_are_numpys(n):
    rng = np.random.default_rng(n)
    xs = rng.exponential(1.0, n)
    for q in (0, 1, 50, 99, 100):
        assert percentile(sorted(xs), q) == pytest.approx(np.percentile(xs, q), rel=1e-12)


def test_a_tick_without_truth_ball_trace_or_timing():
    s = snap()._replace(frame=SensorFrame(7, 1.0, None, (0, 0, 0), None), world=world(ball=False))
    m = json.loads(dumps(encode_tick(s)))
    assert m["truth"] is None and m["seen"] == {"robot": None, "ball": None}
    assert m["estimate"]["ball"] is None and m["trace"] is None and m["timing"] is None
    assert m["path"] == ["catch"]


def test_plain_makes_anything_json_able():
    out = plain({"a": (1, float("inf")), 3: np.float32(0.5), "o": object, "n": np.array([1.0])})
    assert out["a"] == [1, None] and out["3"] == 0.5 and out["n"] == [1.0]
    assert isinstance(out["o"], str)
    json.dumps(out, allow_nan=False)


def test_the_tree_is_any_kind_from_children_kind_and_name():
    t = encode_tree(tree())["root"]
    assert (t["name"], t["kind"]) == ("root", "cost")
    assert [c["name"] for c in t["children"]] == ["catch", "inner"]
    assert [c["kind"] for c in t["children"][1]["children"]] == ["leafy", "leafy"]
    assert encode_tree(None)["root"] is None


# ---------------------------------------------------------------- the loop's side


def fake_loop(root=None):
    ticker = SimpleNamespace(trace=trace())
    ctl = SimpleNamespace(ticker=ticker, leaf="a", tree=root)
    return SimpleNamespace(controller=ctl, stats=CycleStats())


def test_the_slot_keeps_the_newest_and_counts_the_superseded():
    pub, loop = Publisher(), fake_loop()
    assert pub.take() is None
    for x in range(5):
        pub(snap(x=x).frame, world(x), DriveCommand.stop(), loop)
    s = pub.take()
    assert s.n == 4 and s.world.robot.x == 4 and s.leaf == "a"
    assert s.trace is loop.controller.ticker.trace
    assert pub.take() is None  # nothing new
    assert pub.counts() == {"published": 5, "taken": 1, "superseded": 4}
    pub(snap().frame, world(), DriveCommand.stop(), loop)
    assert pub.take().n == 5 and pub.superseded == 4
    pub.enabled = False
    pub(snap().frame, world(), DriveCommand.stop(), loop)
    assert pub.take() is None and pub.published == 6


def test_a_due_send_goes_soon_after_the_next_publish_not_a_period_later():
    """The server encodes just after the loop's cycle (while the loop sleeps), not at a
    moment of its own: with a period of an hour on a clock that stands still, only its
    looking again while due can make it send."""
    pub = Publisher()
    clock = Clock()
    server = ViewServer(LiveSource(pub), port=0, period=3600.0, clock=clock)
    loop = fake_loop(tree())
    with server, connect(f"ws://127.0.0.1:{server.port}/ws", open_timeout=10) as c:
        assert json.loads(c.recv(timeout=30))["type"] == "tree"
        assert wait_until(lambda: server.stats()["connected"] == 1)
        pub(snap(x=3.0).frame, world(3.0), DriveCommand.stop(), loop)
        msgs = [json.loads(c.recv(timeout=30)) for _ in range(2)]
        assert [m["type"] for m in msgs] == ["tree", "tick"]
        assert msgs[1]["estimate"]["robot"]["x"] == 3.0
        assert server.stats()["broadcasts"] == 1


def test_the_live_source_sends_the_tree_only_when_it_changes():
    pub = Publisher()
    src = LiveSource(pub, {"what": "test"})
    assert [k for k, _ in src.hello()] == ["tree"] and src.poll({}) == []
    loop = fake_loop(tree())
    pub(snap().frame, world(), DriveCommand.stop(), loop)
    assert [k for k, _ in src.poll({})] == ["tree", "tick"]
    loop.controller.tree = tree()  # a new episode's tree: the same structure
    pub(snap().frame, world(), DriveCommand.stop(), loop)
    assert [k for k, _ in src.poll({})] == ["tick"]
    loop.controller.tree = Costly("root", [Leaf("other")])
    pub(snap().frame, world(), DriveCommand.stop(), loop)
    assert [k for k, _ in src.poll({})] == ["tree", "tick"]
    assert [k for k, _ in src.hello()] == ["tree", "tick"]


# ---------------------------------------------------------------- rate and buffers


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_sends_at_most_once_per_period_at_the_boundary():
    c = Clock()
    p = Pacer(0.1, c)
    assert p.due() and not p.due()
    c.t = 0.0999
    assert not p.due() and p.wait() == pytest.approx(0.0001)
    c.t = 0.1
    assert p.due() and not p.due()
    c.t = 0.35  # a stall: one send now, the missed ones are not made up
    assert p.due()
    c.t = 0.4499
    assert not p.due()
    c.t = 0.45
    assert p.due()
    with pytest.raises(ValueError):
        Pacer(0.0, c)


def test_a_live_run_is_sent_at_least_ten_times_a_second_and_at_most_twenty():
    """The server sends a cycle at the first publish once a send is due: at 25 cycles a
    second, the page gets 20 updates a second (the issue asks for at least 10)."""
    c = Clock()
    p = Pacer(PERIOD_S, c)
    sends = 0
    for k in range(250):  # 10 s of 40 ms cycles
        c.t = k * 0.04
        sends += p.due()
    assert 10 * 10 <= sends <= 20 * 10 + 1


def test_the_outbox_keeps_one_of_each_type_and_counts_what_it_drops():
    async def go():
        box = Outbox()
        for i in range(3):
            box.offer("tick", f"t{i}")
        box.offer("tree", "T")
        assert len(box) == 2 and box.dropped == 2
        assert [box.pop(), box.pop(), box.pop()] == ["T", "t2", None]
        box.offer("tick", "x")
        assert await box.get() == "x"
        with pytest.raises(ValueError):
            box.offer("other", "?")

    asyncio.run(go())


# ---------------------------------------------------------------- the server on loopback


class BigSource:
    """A tick of ``size`` bytes at every send."""

    replay = False

    def __init__(self, size=200_000):
        self.n = 0
        self.size = size

    def poll(self, extra):
        self.n += 1
        return [("tick", json.dumps({"type": "tick", "n": self.n, "pad": "x" * self.size}))]

    def hello(self, session):
        return [("tree", '{"type":"tree","root":null}')]

    def request(self, msg, session):
        return []


def wait_until(cond, timeout=30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return False


@pytest.fixture
def live():
    pub = Publisher()
    server = ViewServer(LiveSource(pub, {"what": "test"}), port=0, period=0.01)
    server.start()
    yield server, pub
    server.stop()


def test_binds_loopback_only_by_default_and_serves_the_page(live):
    server, _ = live
    assert server.url.startswith("http://127.0.0.1:")
    with urllib.request.urlopen(server.url, timeout=10) as r:
        assert r.headers["Content-Type"].startswith("text/html")
        assert b'<script src="view.js">' in r.read()
    with urllib.request.urlopen(server.url + "view.js", timeout=10) as r:
        assert r.headers["Content-Type"].startswith("text/javascript")
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(server.url + "secret", timeout=10)
    assert e.value.code == 404
    # nothing answers on the machine's other addresses
    other = socket.gethostbyname(socket.gethostname())
    if not other.startswith("127."):
        with pytest.raises(OSError):
            socket.create_connection((other, server.port), timeout=2).close()


def test_refuses_another_host_name_and_another_pages_origin(live):
    server, _ = live
    req = urllib.request.Request(server.url, headers={"Host": "evil.example:80"})
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(req, timeout=10)
    assert e.value.code == 403
    ws = f"ws://127.0.0.1:{server.port}/ws"
    with pytest.raises(InvalidStatus):
        connect(ws, origin="http://evil.example", open_timeout=10)
    with connect(ws, origin=f"http://127.0.0.1:{server.port}", open_timeout=10) as c:
        assert json.loads(c.recv(timeout=10))["type"] == "tree"
    assert server.stats()["refused"] == 2


def test_a_viewer_gets_the_tree_then_the_newest_cycles(live):
    server, pub = live
    loop = fake_loop(tree())
    with connect(f"ws://127.0.0.1:{server.port}/ws", open_timeout=10) as c:
        first = json.loads(c.recv(timeout=10))
        assert first["type"] == "tree" and first["info"] == {"what": "test"}
        pub(snap(x=2.0).frame, world(2.0), DriveCommand.stop(), loop)
        msgs = [json.loads(c.recv(timeout=10)) for _ in range(2)]
    assert [m["type"] for m in msgs] == ["tree", "tick"]
    assert msgs[0]["root"]["kind"] == "cost"
    assert msgs[1]["estimate"]["robot"]["x"] == 2.0 and msgs[1]["view"]["published"] == 1


def handshake(port, rcvbuf=4096):
    """A websocket client on a raw socket that, after the handshake, never reads."""
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    s.connect(("127.0.0.1", port))
    s.sendall(
        (
            f"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
            "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
            "Sec-WebSocket-Version: 13\r\n\r\n"
        ).encode()
    )
    assert s.recv(12) == b"HTTP/1.1 101"
    return s


def test_a_viewer_that_never_reads_is_dropped_and_the_others_go_on():
    server = ViewServer(BigSource(), port=0, period=0.02, send_timeout=0.5, send_buffer=8192)
    with server:
        stuck = handshake(server.port)
        try:
            with connect(f"ws://127.0.0.1:{server.port}/ws", max_size=None, open_timeout=10) as c:
                assert wait_until(lambda: server.stats()["disconnected_slow"] == 1)
                n0 = json.loads(c.recv(timeout=10)).get("n", 0)
                later = [json.loads(c.recv(timeout=10)).get("n", 0) for _ in range(5)]
                assert max(later) > n0  # the reader still gets new ticks
                st = server.stats()
            assert st["dropped"] > 0 and st["connected"] == 2
            stuck.settimeout(5)
            with pytest.raises((ConnectionError, OSError)):  # the server cut it off
                while stuck.recv(1 << 16):
                    pass
                raise ConnectionResetError("closed")
        finally:
            stuck.close()


def test_a_hostile_viewer_is_cut_off_and_limited():
    server = ViewServer(BigSource(100), port=0, period=0.02, max_clients=2)
    with server:
        url = f"ws://127.0.0.1:{server.port}/ws"
        with connect(url, open_timeout=10) as c:
            c.send("not json")
            c.send(json.dumps({"seek": "x"}))
            assert wait_until(lambda: server.stats()["bad_messages"] == 2)
            c.send("x" * (MAX_INCOMING + 1))  # too big: the server closes the connection
            with pytest.raises(ConnectionClosed) as e:
                while True:
                    c.recv(timeout=10)
            assert e.value.rcvd is not None and e.value.rcvd.code == 1009
        with connect(url, open_timeout=10) as a, connect(url, open_timeout=10) as b:
            assert wait_until(lambda: server.stats()["clients"] == 2)
            with connect(url, open_timeout=10) as third:
                with pytest.raises(ConnectionClosed) as e:
                    while True:
                        third.recv(timeout=10)
                assert e.value.rcvd.code == 1013
            assert json.loads(a.recv(timeout=10))["type"] and json.loads(b.recv(timeout=10))


def test_a_port_in_use_is_an_error_at_start():
    with ViewServer(BigSource(), port=0) as first:
        with pytest.raises(OSError):
            ViewServer(BigSource(), port=first.port).start()


def test_the_replay_source_answers_a_seek_and_clamps_it():
    root = tree()
    ss = [snap(n=i, root=root, x=float(i)) for i in range(5)]
    rec = [{"leaf": "catch"}] * 5
    src = ReplaySource(ss, {"log": "x"}, rec)
    kinds = [k for k, _ in src.hello()]
    assert kinds == ["tree", "replay", "tick"]
    meta = json.loads(src.hello()[1][1])
    assert meta["frames"] == 5 and meta["episodes"] == [0]
    [(k, text)] = src.request({"seek": 3})
    m = json.loads(text)
    assert m["index"] == 3 and m["estimate"]["robot"]["x"] == 3.0 and m["recorded"] == rec[3]
    assert json.loads(src.request({"seek": 99})[0][1])["index"] == 4
    assert src.request({"seek": 1.5}) == [] and src.request("seek") == []
    with pytest.raises(ValueError):
        ReplaySource([])
    assert math.isfinite(meta["t"][0])
