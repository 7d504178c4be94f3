"""Faults a stranger can do to a robot side's endpoint, for the soak (``tribots soak``).

- :func:`flood`: bad bytes at the endpoint, below ZeroMQ (raw TCP connections writing noise
  where the ZMTP greeting belongs) and above it (a plain ZeroMQ client sending messages that
  are not msgpack);
- :func:`takeover_attempt`: a second controller saying ``hello`` as a controller would, with
  a CurveZMQ key pair of its own that the robot side has never authorised.

Each returns what it did (bytes and messages sent, whether anything answered): the soak then
checks that the run went on.
"""

import os
import socket
import time
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import zmq

from drivers import protocol as P

__all__ = ["flood", "takeover_attempt"]


def _host_port(endpoint: str) -> tuple[str, int]:
    u = urlsplit(endpoint)
    if u.scheme != "tcp" or u.hostname is None or u.port is None:
        raise ValueError(f"a flood needs a tcp://HOST:PORT endpoint, got {endpoint!r}")
    return u.hostname, u.port


def flood(endpoint: str, *, connections: int = 20, raw_bytes: int = 64 << 10,
          messages: int = 500) -> dict[str, Any]:  # fmt: skip
    """Noise at ``endpoint``: ``connections`` raw TCP connections of ``raw_bytes`` random bytes
    each, then ``messages`` random-byte ZeroMQ messages from a client without keys."""
    host, port = _host_port(endpoint)
    sent = refused = 0
    for _ in range(connections):
        try:
            with socket.create_connection((host, port), timeout=1.0) as s:
                s.sendall(os.urandom(raw_bytes))
                sent += raw_bytes
        except OSError:  # the peer hung up on the noise, as it should
            refused += 1
    ctx = zmq.Context()
    n = 0
    try:
        sock = ctx.socket(zmq.DEALER)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.SNDTIMEO, 5)
        sock.connect(endpoint)
        end = time.monotonic() + 1.0
        while n < messages and time.monotonic() < end:
            try:
                sock.send(os.urandom(64 + n % 512))
                n += 1
            except zmq.Again:  # nothing to send to (a robot side with keys refuses us)
                time.sleep(0.01)
        sock.close(0)
    finally:
        ctx.term()
    return {"raw_bytes": sent, "raw_refused": refused, "zmq_messages": n}


def takeover_attempt(endpoint: str, keys_dir: str | os.PathLike, seconds: float = 1.0,
                     name: str = "stranger") -> dict[str, Any]:  # fmt: skip
    """A second controller says hello every 100 ms for ``seconds`` with an unauthorised key
    pair (the robot side's public key from ``keys_dir``); whether anything answered it."""
    server_public, _ = zmq.auth.load_certificate(str(Path(keys_dir) / "server.key"))
    public, secret = zmq.curve_keypair()
    ctx = zmq.Context()
    hellos = answers = 0
    welcomed = False
    try:
        sock = ctx.socket(zmq.DEALER)
        sock.setsockopt(zmq.LINGER, 0)
        sock.curve_secretkey, sock.curve_publickey = secret, public
        sock.curve_serverkey = server_public
        sock.connect(endpoint)
        hello = P.encode(P.Hello(P.SUPPORTED_VERSIONS, name, False))
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                sock.send(hello, flags=zmq.NOBLOCK)
                hellos += 1
            except zmq.Again:
                pass
            if sock.poll(100):
                data = sock.recv(flags=zmq.NOBLOCK)
                answers += 1
                welcomed = welcomed or P.unpack(data).get("type") == "welcome"
        sock.close(0)
    finally:
        ctx.term()
    return {"hellos_sent": hellos, "answers": answers, "welcomed": welcomed}
