"""The conformance kit's controller: a bare socket that logs everything the peer sends.

Unlike :class:`drivers.client.Driver` it hides nothing: every message received is kept in
:attr:`RawLink.log` with its arrival time (bad ones in :attr:`RawLink.bad`), anything at all
can be sent (:meth:`RawLink.raw`), and pings are answered so that the peer sees a live
controller. The checks look for what they expect with :meth:`RawLink.wait` and the
predicates :func:`is_msg` and :func:`frame_where`.
"""

import time
from collections.abc import Callable
from typing import Any

import zmq

from drivers import protocol as P
from drivers.security import ClientKeys, apply_client_keys, configure
from tribots.core.types import DriveCommand


class RawLink:
    """A bare controller socket that logs everything it receives and answers pings."""

    def __init__(self, ctx: zmq.Context, endpoint: str, keys: ClientKeys | None) -> None:
        s = ctx.socket(zmq.DEALER)
        configure(s)
        s.setsockopt(zmq.SNDHWM, 1000)
        s.setsockopt(zmq.RCVHWM, 1000)
        if keys is not None:
            apply_client_keys(s, keys)
        s.connect(endpoint)
        self.sock = s
        self.version = P.PROTOCOL_VERSION
        self.log: list[tuple[float, P.Message]] = []
        self.bad: list[P.BadMessage] = []
        self.seq = 0
        self.ping_seq = 0
        self.last_frame: P.Frame | None = None
        self.cursor = 0
        self.sent_ok = True

    def close(self) -> None:
        self.sock.close(0)

    def raw(self, data: bytes | list[bytes]) -> bool:
        try:
            if isinstance(data, list):
                self.sock.send_multipart(data, flags=zmq.NOBLOCK)
            else:
                self.sock.send(data, flags=zmq.NOBLOCK)
            self.sent_ok = True
        except zmq.Again:
            self.sent_ok = False
        return self.sent_ok

    def send(self, msg: P.Message) -> bool:
        return self.raw(P.encode(msg, self.version))

    def hello(self, truth: bool = False) -> None:
        self.send(P.Hello(P.SUPPORTED_VERSIONS, "tribots-conformance", truth))

    def command(self, cmd: DriveCommand | None = None) -> int:
        self.seq += 1
        fs = self.last_frame.sensor.seq if self.last_frame else -1
        self.send(P.Command(self.seq, cmd or DriveCommand(0.0, 0.0), fs, time.monotonic()))
        return self.seq

    def ping(self) -> int:
        self.ping_seq += 1
        self.send(P.Ping(self.ping_seq, time.monotonic()))
        return self.ping_seq

    def pump(self, timeout: float) -> list[tuple[float, P.Message]]:
        """Everything that arrives within ``timeout`` (at least what is already there)."""
        out: list[tuple[float, P.Message]] = []
        end = time.monotonic() + timeout
        while True:
            left = end - time.monotonic()
            if not self.sock.poll(max(0, int(left * 1000)) if left > 0 else 0):
                if left <= 0:
                    return out
                continue
            while True:
                try:
                    parts = self.sock.recv_multipart(flags=zmq.NOBLOCK)
                except zmq.Again:
                    break
                now = time.monotonic()
                try:
                    if len(parts) != 1:
                        raise P.BadMessage("multipart", f"{len(parts)} parts")
                    msg = P.decode(parts[0], accept=P.CONTROLLER_ACCEPTS, version=self.version)
                except P.BadMessage as e:
                    self.bad.append(e)
                    continue
                if isinstance(msg, P.Welcome):
                    self.version = msg.version
                if isinstance(msg, P.Ping):
                    self.send(P.Pong(msg.seq, msg.t, len(self.bad)))
                if isinstance(msg, P.Frame):
                    self.last_frame = msg
                self.log.append((now, msg))
                out.append((now, msg))
            if time.monotonic() >= end:
                return out

    def mark(self) -> int:
        """A position in the log: ``wait(..., since=mark)`` looks only at what came after."""
        return len(self.log)

    def wait(
        self, pred: Callable[[P.Message], bool], timeout: float, since: int | None = None
    ) -> tuple[float, P.Message] | None:
        """The first message from ``since`` (default: after the last match) that satisfies
        ``pred``, receiving for at most ``timeout``."""
        i = self.cursor if since is None else since
        end = time.monotonic() + timeout
        while True:
            while i < len(self.log):
                t, m = self.log[i]
                i += 1
                if pred(m):
                    self.cursor = i
                    return t, m
            if time.monotonic() >= end:
                return None
            self.pump(min(0.01, max(0.0, end - time.monotonic())))


def is_msg(kind: type, **fields: Any) -> Callable[[P.Message], bool]:
    def pred(m: P.Message) -> bool:
        return isinstance(m, kind) and all(getattr(m, k) == v for k, v in fields.items())

    return pred


def frame_where(f: Callable[[P.Frame], bool]) -> Callable[[P.Message], bool]:
    return lambda m: isinstance(m, P.Frame) and f(m)
