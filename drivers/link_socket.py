"""The link's ZeroMQ socket and poller: pyzmq's, with the calls of every cycle made straight
to its compiled backend.

pyzmq's ``send_multipart`` and ``recv_multipart`` are written in Python over its compiled
``send``, ``recv`` and ``get``: each part costs an ``IntFlag`` operation (``SNDMORE | flags``
builds an enum member) or a ``getsockopt`` of RCVMORE through the option lookup (3-4 µs
here, more than the receive itself), about a quarter of a round trip's socket calls on this
machine. :class:`LinkSocket` does the same calls on the backend with plain integer flags, and
reads whether more parts follow off each received frame, for what the link sends and
receives (``bytes`` parts, copied, untracked), and hands anything else to pyzmq's own
methods: the same parts, the same errors (``zmq.Again``, ``ZMQError``), the same flags.
"""

from typing import Any

import zmq
from zmq.backend import Socket as _Backend
from zmq.backend import zmq_poll

_SNDMORE = int(zmq.SNDMORE)
_send, _recv = _Backend.send, _Backend.recv


class LinkSocket(zmq.Socket):
    """A ``zmq.Socket`` whose multipart calls and ``send`` of bytes skip pyzmq's Python layer."""

    _receive_timeout_ms: int = -1
    """``ZMQ_RCVTIMEO`` as :meth:`recv_within` last set it (-1, ZeroMQ's default: for ever)."""

    def recv_within(self, timeout_ms: int, routed: bool = False) -> list[bytes] | None:
        """A message, waited for at most ``timeout_ms`` (0: only one already there), or None
        if none came; ``routed``: a ROUTER's, as :meth:`recv_routed` gives it. The socket's
        own blocking receive: a poll and then a receive cost a quarter more of a round trip
        here (``tribots bench link``). The timeout is set only when it changes (a setsockopt
        costs about what the receive does); ``ZMQError`` but ``Again`` is raised."""
        if timeout_ms != self._receive_timeout_ms:
            self.setsockopt(zmq.RCVTIMEO, timeout_ms)
            self._receive_timeout_ms = timeout_ms
        try:
            return self.recv_routed() if routed else self.recv_multipart()
        except zmq.Again:
            return None

    def send(
        self,
        data: Any,
        flags: int = 0,
        copy: bool = True,
        track: bool = False,
        routing_id: int | None = None,
        group: str | None = None,
    ) -> Any:
        if type(data) is bytes and copy is True and not track and routing_id is None:
            if group is None:
                return _send(self, data, int(flags))
        return super().send(data, flags, copy, track, routing_id, group)

    def send_multipart(
        self, msg_parts: Any, flags: int = 0, copy: bool = True, track: bool = False, **kw: Any
    ) -> Any:
        if copy is True and not track and not kw and type(msg_parts) is list and msg_parts:
            for p in msg_parts:  # a loop, not all() of a generator: a third of the cost
                if type(p) is not bytes:
                    break
            else:
                f = int(flags)
                more = f | _SNDMORE
                for p in msg_parts[:-1]:
                    _send(self, p, more)
                return _send(self, msg_parts[-1], f)
        return super().send_multipart(msg_parts, flags, copy, track, **kw)

    def recv_multipart(self, flags: int = 0, copy: bool = True, track: bool = False) -> list[Any]:
        if copy is not True or track:
            return super().recv_multipart(flags, copy, track)
        f = int(flags)
        frame = _recv(self, f, False)  # a frame says whether more follow: asking the socket
        parts = [frame.bytes]  # (getsockopt RCVMORE) costs twice as much here
        while frame.more:
            frame = _recv(self, f, False)
            parts.append(frame.bytes)
        return parts

    def recv_routed(self, flags: int = 0) -> list[bytes]:
        """A ROUTER's message as ``[identity, part, ...]``, as :meth:`recv_multipart` gives
        it: ZeroMQ delivers a message whole and puts the identity before at least one part,
        so only the parts after it are asked whether more follow."""
        f = int(flags)
        parts = [_recv(self, f)]
        frame = _recv(self, f, False)
        parts.append(frame.bytes)
        while frame.more:
            frame = _recv(self, f, False)
            parts.append(frame.bytes)
        return parts


class LinkPoller(zmq.Poller):
    """A ``zmq.Poller`` whose ``poll`` of a timeout in whole milliseconds goes straight to
    ``zmq_poll`` (``Poller.poll`` converts the timeout in Python first)."""

    def poll(self, timeout: int | None = None) -> list[tuple[Any, int]]:
        if type(timeout) is int and timeout >= 0:
            return zmq_poll(self.sockets, timeout)
        return super().poll(timeout)


def link_socket(ctx: zmq.Context, kind: int) -> LinkSocket:
    """A socket of ``kind`` (``zmq.DEALER``, ``zmq.ROUTER``) on ``ctx`` as a :class:`LinkSocket`."""
    return ctx.socket(kind, socket_class=LinkSocket)


__all__ = ["LinkPoller", "LinkSocket", "link_socket"]
