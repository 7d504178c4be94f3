"""The link's transport floor: a bare pyzmq DEALER/ROUTER round trip, nothing of the protocol.

``tribots bench link`` sets each of its round trips beside this floor, measured in the same
run on the same transport with the same socket options (:func:`drivers.security.configure`),
the same CurveZMQ setting and messages of the same sizes: what is left over is the link's own
cost (encoding, validation on both sides, the simulator's cycle, the loops around them).

The far end is :func:`echo`, a process of its own like ``tribots sim serve``: a ROUTER that
answers every message with ``reply_bytes`` bytes, decoding nothing.
"""

import sys
import time

import zmq

from drivers.security import (
    ClientKeys,
    apply_client_keys,
    apply_server_keys,
    configure,
    load_server_keys,
    start_authenticator,
)


def echo(endpoint: str, reply_bytes: int, curve_dir: str = "") -> None:
    """Bind a ROUTER on ``endpoint`` and answer each message with ``reply_bytes`` bytes until
    killed; prints ``serving on ENDPOINT`` on stderr once bound (what
    :class:`drivers.process.Peer` waits for). With ``curve_dir`` the bridge's CurveZMQ set-up."""
    ctx = zmq.Context()
    auth = None
    if curve_dir:
        keys = load_server_keys(curve_dir)
        auth = start_authenticator(ctx, keys)
    sock = ctx.socket(zmq.ROUTER)
    configure(sock)
    if curve_dir:
        apply_server_keys(sock, keys)
    sock.bind(endpoint)
    print(f"serving on {sock.getsockopt_string(zmq.LAST_ENDPOINT)}", file=sys.stderr, flush=True)
    reply = bytes(reply_bytes)
    try:
        while True:
            ident, _ = sock.recv_multipart()
            sock.send_multipart([ident, reply])
    finally:
        sock.close(0)
        if auth is not None:
            auth.stop()
        ctx.term()


def echo_argv(endpoint: str, reply_bytes: int, curve_dir: str = "") -> list[str]:
    """The command line of an :func:`echo` process in this interpreter."""
    code = (
        "import sys; from tribots.benchmarks.transport_floor import echo; "
        "echo(sys.argv[1], int(sys.argv[2]), sys.argv[3])"
    )
    return [sys.executable, "-c", code, endpoint, str(reply_bytes), curve_dir]


LOST_AFTER_MS = 5_000
"""How long the floor waits for an answer before it counts the round trip lost."""


class BareClient:
    """A DEALER set up as :class:`drivers.client.Driver` sets up its own, timing round trips
    of one fixed message to an :func:`echo` peer."""

    def __init__(self, endpoint: str, message: bytes, curve: ClientKeys | None = None) -> None:
        self.ctx = zmq.Context()
        self.sock = self.ctx.socket(zmq.DEALER)
        configure(self.sock)
        self.sock.setsockopt(zmq.IMMEDIATE, 1)
        if curve is not None:
            apply_client_keys(self.sock, curve)
        self.sock.connect(endpoint)
        self.message = message
        self.lost = 0
        """Round trips never answered (left out of the timings; sent again)."""
        self.sock.setsockopt(zmq.RCVTIMEO, LOST_AFTER_MS)
        try:
            self.round_trips(1)  # the connection (and a CurveZMQ handshake) outside the timing
        except BaseException:
            self.close()
            raise

    def round_trips(self, n: int, max_lost: int = 5) -> list[float]:
        """``n`` round trips in seconds: send, then block until the answer.

        A message whose answer has not come in :data:`LOST_AFTER_MS` (on a loaded machine
        ZeroMQ's heartbeat may drop the connection with it in flight) is counted in
        :attr:`lost` and sent again; more than ``max_lost`` in one call raise ``zmq.Again``."""
        out = []
        send, recv, clock = self.sock.send, self.sock.recv, time.perf_counter
        lost = 0
        while len(out) < n:
            t0 = clock()
            send(self.message)
            try:
                recv()
            except zmq.Again:
                lost += 1
                self.lost += 1
                if lost > max_lost:
                    raise
                continue
            out.append(clock() - t0)
        return out

    def close(self) -> None:
        self.sock.close(0)
        self.ctx.term()

    def __enter__(self) -> "BareClient":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
