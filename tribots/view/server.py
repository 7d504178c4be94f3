"""The view's server: the page and a websocket on one loopback port, in a thread of its own
with its own asyncio loop (the ``websockets`` package's asyncio server).

Nothing a browser does reaches the control loop: the server reads the source at most once
per ``period`` (:class:`~tribots.view.pacing.Pacer`), encodes once, and gives each client
the newest message of each type (:class:`~tribots.view.outbox.Outbox`, older ones dropped
and counted). A client whose send does not finish within ``send_timeout`` (one that never
reads: its socket buffers, kept small, are full) is disconnected; incoming messages are
capped at :data:`MAX_INCOMING` bytes, viewers at ``max_clients``. HTTP requests whose
``Host`` is not the loopback address we serve on are refused (DNS rebinding), and so are
websockets from another page's origin.
"""

import asyncio
import contextlib
import json
import logging
import socket
import threading
import time
from collections.abc import Callable
from importlib import resources
from typing import Any

from websockets.asyncio.server import ServerConnection, serve
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

from tribots.view.outbox import Outbox
from tribots.view.pacing import Pacer

__all__ = ["PERIOD_S", "ViewServer"]

PERIOD_S = 0.05
"""Sends at most every 50 ms: 20 updates a second, at least the 10 the page needs."""
POLL_S = 0.002
"""While a send is due and nothing new has come: how often the source is looked at."""
SEND_TIMEOUT_S = 2.0
MAX_INCOMING = 1024
SEND_BUFFER = 64 * 1024
"""The kernel's send buffer per client (bytes): bounded, so a stuck client shows soon."""

PAGES = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/view.js": ("view.js", "text/javascript; charset=utf-8"),
}
LOOPBACK = ("127.0.0.1", "localhost", "::1")

_log = logging.getLogger("tribots.view")
_log.addHandler(logging.NullHandler())
_log.propagate = False


def _static(name: str) -> bytes:
    return resources.files("tribots.view").joinpath("static", name).read_bytes()


class ViewServer:
    """Serves ``source`` (:mod:`tribots.view.sources`) at ``http://host:port/``.

    ``start()`` returns once the port is bound (port 0: any free one; :attr:`url` names it);
    ``stop()`` closes every connection and ends the thread.
    """

    def __init__(
        self,
        source: Any,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        period: float = PERIOD_S,
        send_timeout: float = SEND_TIMEOUT_S,
        max_clients: int = 8,
        send_buffer: int = SEND_BUFFER,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.source = source
        self.host = host
        self.port = port
        self.period = period
        self.send_timeout = send_timeout
        self.max_clients = max_clients
        self.send_buffer = send_buffer
        self.clock = clock
        self.pages = {path: (_static(name), ctype) for path, (name, ctype) in PAGES.items()}
        self.counts = {
            "connected": 0,
            "disconnected_slow": 0,
            "refused": 0,
            "sent": 0,
            "dropped": 0,
            "broadcasts": 0,
            "bad_messages": 0,
        }
        self._clients: set[Outbox] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None

    # ------------------------------------------------------------------ the caller's side

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def start(self, timeout: float = 10.0) -> str:
        self._thread = threading.Thread(target=self._run, name="tribots-view", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout):
            raise OSError("the view's server did not start")
        if self._error is not None:
            raise self._error
        return self.url

    def stop(self, timeout: float = 5.0) -> None:
        loop, ev = self._loop, self._stop
        if loop is not None and ev is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(ev.set)
        if self._thread is not None:
            self._thread.join(timeout)

    def stats(self) -> dict[str, int]:
        """The server's counts, the source's (a replay's seeks) and the viewers connected."""
        counts = getattr(self.source, "counts", None)
        own = counts() if callable(counts) else {}
        return {**self.counts, **own, "clients": len(self._clients)}

    def __enter__(self) -> "ViewServer":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ the server's thread

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as e:  # noqa: BLE001 - handed to start(), which raises it
            self._error = e
            self._ready.set()

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        async with serve(
            self._handler,
            self.host,
            self.port,
            process_request=self._http,
            compression=None,
            max_size=MAX_INCOMING,
            max_queue=4,
            write_limit=16 * 1024,
            ping_interval=5,
            ping_timeout=10,
            close_timeout=1,
            open_timeout=5,
            logger=_log,
        ) as server:
            self.port = server.sockets[0].getsockname()[1]
            self._ready.set()
            await self._send_loop(Pacer(self.period, self.clock))

    async def _send_loop(self, pacer: Pacer) -> None:
        """Once a send is due: the source's newest messages, or, if it has none yet, a look
        again every :data:`POLL_S`. A live loop's cycle is then encoded just after it was
        published, while the loop sleeps until its next deadline, not at a moment of the
        server's own that may fall in the loop's next cycle (both need the GIL); and the
        loop's publish stays a store, with no wake-up call (whose system call would hand the
        GIL to this thread for its encoding)."""
        stop = self._stop
        while not stop.is_set():
            if pacer.wait() > 0:
                await self._until(stop, pacer.wait())
            elif self._broadcast():
                pacer.due()
            else:
                await self._until(stop, POLL_S)

    async def _until(self, event: asyncio.Event, timeout: float) -> None:
        """Until ``event`` is set or ``timeout`` passes."""
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(event.wait(), max(timeout, 0.0005))

    def _broadcast(self) -> bool:
        """The source's new messages to every client; False if it had none."""
        extra = {"dropped": self.counts["dropped"], "clients": len(self._clients)}
        msgs = self.source.poll(extra)
        if not msgs:
            return False
        self.counts["broadcasts"] += 1
        for box in self._clients:
            for kind, text in msgs:
                self._offer(box, kind, text)
        return True

    def _offer(self, box: Outbox, kind: str, text: str) -> None:
        before = box.dropped
        box.offer(kind, text)
        self.counts["dropped"] += box.dropped - before

    def _http(self, conn: ServerConnection, request: Request) -> Response | None:
        """The page and its script; ``/ws`` goes on to the websocket handshake."""
        host = request.headers.get("Host", "")
        if self.host in LOOPBACK and host.rsplit(":", 1)[0].strip("[]") not in LOOPBACK:
            self.counts["refused"] += 1
            return conn.respond(403, "this view serves loopback only\n")
        path = request.path.split("?", 1)[0]
        if path == "/ws":
            origin = request.headers.get("Origin")
            if origin is not None and origin != f"http://{host}":
                self.counts["refused"] += 1
                return conn.respond(403, "another page's origin\n")
            return None
        page = self.pages.get(path)
        if page is None:
            return conn.respond(404, "not found\n")
        body, ctype = page
        headers = Headers(
            [
                ("Content-Type", ctype),
                ("Content-Length", str(len(body))),
                ("Cache-Control", "no-store"),
                ("X-Content-Type-Options", "nosniff"),
                ("Content-Security-Policy",
                 "default-src 'self'; connect-src 'self'; style-src 'self' 'unsafe-inline'"),
                ("Connection", "close"),
            ]
        )  # fmt: skip
        return Response(200, "OK", headers, body)

    async def _handler(self, ws: ServerConnection) -> None:
        if len(self._clients) >= self.max_clients:
            self.counts["refused"] += 1
            await ws.close(1013, "too many viewers")
            return
        sock = ws.transport.get_extra_info("socket")
        if sock is not None and self.send_buffer:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, self.send_buffer)
        box = Outbox()
        self._clients.add(box)
        self.counts["connected"] += 1
        session: dict[str, Any] = {}
        for kind, text in self.source.hello(session):
            box.offer(kind, text)
        reader = asyncio.create_task(self._read(ws, box, session))
        sender = asyncio.create_task(self._send(ws, box))
        try:  # until the client goes, or is sent away
            await asyncio.wait({reader, sender}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            self._clients.discard(box)
            reader.cancel()
            sender.cancel()

    async def _send(self, ws: ServerConnection, box: Outbox) -> None:
        with contextlib.suppress(Exception):
            while True:
                text = await box.get()
                try:
                    await asyncio.wait_for(ws.send(text), self.send_timeout)
                except TimeoutError:  # it does not read: its buffers are full
                    self.counts["disconnected_slow"] += 1
                    ws.transport.abort()
                    return
                self.counts["sent"] += 1

    async def _read(self, ws: ServerConnection, box: Outbox, session: dict[str, Any]) -> None:
        """A client's requests (the replay's slider); anything else is ignored and counted."""
        with contextlib.suppress(Exception):
            async for raw in ws:
                try:
                    msg = json.loads(raw)
                except (ValueError, TypeError):
                    msg = None
                answers = self.source.request(msg, session)
                if not answers:
                    self.counts["bad_messages"] += 1
                for kind, text in answers:
                    self._offer(box, kind, text)
