"""The link's socket and poller (drivers/link_socket.py) behave as pyzmq's: the same parts in
the same messages, the same errors, the same flags; what they do not take themselves goes to
pyzmq's own methods."""

import itertools

import pytest
import zmq

from drivers.link_socket import LinkPoller, LinkSocket, link_socket

_ids = itertools.count()


@pytest.fixture
def pair():
    """A ROUTER and a DEALER of the link's class connected over inproc, the DEALER known to
    the ROUTER (its identity)."""
    ctx = zmq.Context()
    ep = f"inproc://link-socket-{next(_ids)}"
    router, dealer = link_socket(ctx, zmq.ROUTER), link_socket(ctx, zmq.DEALER)
    router.bind(ep)
    dealer.connect(ep)
    dealer.send(b"hi")
    ident, hi = router.recv_multipart()
    assert hi == b"hi"
    yield router, dealer, ident
    router.close(0)
    dealer.close(0)
    ctx.term()


def test_link_socket_is_the_socket_class():
    ctx = zmq.Context()
    s = link_socket(ctx, zmq.DEALER)
    try:
        assert isinstance(s, LinkSocket) and isinstance(s, zmq.Socket)
        assert s.type == zmq.DEALER
    finally:
        s.close(0)
        ctx.term()


@pytest.mark.parametrize("n", [1, 2, 3])
def test_multipart_messages_keep_their_parts_and_their_boundaries(pair, n):
    router, dealer, ident = pair
    parts = [bytes([k]) * k for k in range(n)]  # the first part empty
    dealer.send_multipart(parts, flags=zmq.NOBLOCK)
    dealer.send(b"next", zmq.NOBLOCK)  # a message of its own after the last part
    assert router.recv_multipart(zmq.NOBLOCK) == [ident, *parts]
    assert router.recv_multipart() == [ident, b"next"]
    router.send_multipart([ident, *parts])
    router.send_multipart([ident, b"next"], zmq.NOBLOCK)
    assert dealer.recv_multipart() == parts
    assert dealer.recv_multipart(zmq.NOBLOCK) == [b"next"]


@pytest.mark.parametrize("n", [1, 2, 3])
def test_a_routed_receive_gives_what_a_multipart_one_does(pair, n):
    router, dealer, ident = pair
    parts = [bytes([k]) * k for k in range(n)]  # the first part empty
    for _ in range(2):
        dealer.send_multipart(parts, flags=zmq.NOBLOCK)
    dealer.send(b"next", zmq.NOBLOCK)
    assert router.recv_routed(zmq.NOBLOCK) == [ident, *parts]
    assert router.recv_multipart() == [ident, *parts]  # the same, the boundaries kept
    assert router.recv_routed() == [ident, b"next"]
    with pytest.raises(zmq.Again):
        router.recv_routed(zmq.NOBLOCK)


def test_a_timed_receive_gives_the_message_or_none_and_sets_its_timeout_when_it_changes(pair):
    router, dealer, ident = pair
    assert router.recv_within(0, routed=True) is None  # nothing there: None, not Again
    assert router.getsockopt(zmq.RCVTIMEO) == 0
    dealer.send_multipart([b"a", b"b"])
    assert router.recv_within(5, routed=True) == [ident, b"a", b"b"]
    assert router.getsockopt(zmq.RCVTIMEO) == 5
    router.setsockopt(zmq.RCVTIMEO, 7)  # behind its back: the same 5 again is not set again
    assert router.recv_within(5, routed=True) is None
    assert router.getsockopt(zmq.RCVTIMEO) == 7
    router.send_multipart([ident, b"c"])
    assert dealer.recv_within(1000) == [b"c"]  # a DEALER's, as recv_multipart gives it
    assert dealer.getsockopt(zmq.RCVTIMEO) == 1000


def test_nothing_waiting_raises_again_with_noblock(pair):
    router, dealer, _ = pair
    with pytest.raises(zmq.Again):
        router.recv_routed(zmq.NOBLOCK)
    with pytest.raises(zmq.Again):
        router.recv_multipart(zmq.NOBLOCK)
    with pytest.raises(zmq.Again):
        dealer.recv_multipart(flags=zmq.NOBLOCK)


def test_a_full_queue_raises_again_with_noblock():
    ctx = zmq.Context()
    s = link_socket(ctx, zmq.DEALER)
    s.setsockopt(zmq.IMMEDIATE, 1)  # no peer: nothing can be queued
    s.connect("tcp://127.0.0.1:1")
    try:
        with pytest.raises(zmq.Again):
            s.send(b"x", flags=zmq.NOBLOCK)
        with pytest.raises(zmq.Again):
            s.send_multipart([b"a", b"b"], zmq.NOBLOCK)
    finally:
        s.close(0)
        ctx.term()


def test_what_it_does_not_take_goes_to_pyzmq(pair):
    router, dealer, ident = pair
    dealer.send_multipart([memoryview(b"view"), bytearray(b"array")])
    assert router.recv_multipart() == [ident, b"view", b"array"]
    dealer.send(zmq.Frame(b"frame"))
    frames = router.recv_multipart(copy=False)
    assert [f.bytes for f in frames] == [ident, b"frame"]
    with pytest.raises(TypeError):
        dealer.send_multipart(["text"])
    with pytest.raises(TypeError):
        dealer.send("text")


def test_link_poller_says_whether_a_message_waits(pair):
    router, dealer, ident = pair
    poller = LinkPoller()
    poller.register(router, zmq.POLLIN)
    assert poller.poll(0) == [] and poller.poll(1) == []
    dealer.send(b"x")
    assert poller.poll(1000) == [(router, zmq.POLLIN)]
    assert poller.poll(0.0) == [(router, zmq.POLLIN)]  # a float: pyzmq's own poll
    assert router.recv_multipart() == [ident, b"x"]
    assert poller.poll(0) == []
