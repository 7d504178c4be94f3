"""The link benchmark's floor (``tribots.benchmarks.transport_floor``): a round trip whose
answer never comes is counted lost and sent again, not a crash of ``tribots bench link``."""

import threading
import time

import pytest
import zmq

from tribots.benchmarks import transport_floor as tf


class DroppingEcho:
    """A ROUTER on loopback answering every message but the ``drop`` first ones."""

    def __init__(self, drop: int) -> None:
        self.ctx = zmq.Context()
        self.sock = self.ctx.socket(zmq.ROUTER)
        port = self.sock.bind_to_random_port("tcp://127.0.0.1")
        self.endpoint = f"tcp://127.0.0.1:{port}"
        self.drop, self.seen = drop, 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        poller = zmq.Poller()
        poller.register(self.sock, zmq.POLLIN)
        while not self.stop.is_set():
            if not poller.poll(20):
                continue
            ident, _ = self.sock.recv_multipart()
            self.seen += 1
            if self.seen > self.drop:
                self.sock.send_multipart([ident, b"ok"])

    def close(self) -> None:
        self.stop.set()
        self.thread.join(10)
        self.sock.close(0)
        self.ctx.term()


@pytest.fixture
def quick_loss(monkeypatch):
    monkeypatch.setattr(tf, "LOST_AFTER_MS", 200)


def test_answered_round_trips_lose_nothing(quick_loss):
    echo = DroppingEcho(drop=0)
    try:
        with tf.BareClient(echo.endpoint, b"x" * 10) as c:
            assert len(c.round_trips(20)) == 20
            assert c.lost == 0
    finally:
        echo.close()


def test_an_unanswered_round_trip_is_counted_and_sent_again(quick_loss):
    # the first message (the connection's, in __init__) and the next two go unanswered
    echo = DroppingEcho(drop=3)
    try:
        with tf.BareClient(echo.endpoint, b"x" * 10) as c:
            assert c.lost == 3  # the connection's round trip was sent four times
            assert len(c.round_trips(5)) == 5
            assert c.lost == 3
            assert echo.seen == 4 + 5
    finally:
        echo.close()


def test_more_losses_than_allowed_in_one_call_raise(quick_loss):
    echo = DroppingEcho(drop=10**6)
    try:
        with pytest.raises(zmq.Again):
            tf.BareClient(echo.endpoint, b"x")  # 1 + max_lost sends, then the error
        deadline = time.monotonic() + 30.0  # the echo thread may not have read the last yet
        while echo.seen < 6 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert echo.seen == 6
    finally:
        echo.close()


@pytest.mark.parametrize(("drop", "raises"), [(5, False), (6, True)])
def test_at_most_max_lost_losses_in_one_call(quick_loss, drop, raises):
    """max_lost (5) losses in the connection's call still connect; one more raises."""
    echo = DroppingEcho(drop=drop)
    try:
        if raises:
            with pytest.raises(zmq.Again):
                tf.BareClient(echo.endpoint, b"x")
        else:
            with tf.BareClient(echo.endpoint, b"x") as c:
                assert c.lost == 5
    finally:
        echo.close()
