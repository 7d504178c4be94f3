"""Recording the link: an append-only msgpack stream that survives a crash mid-write.

A log is a sequence of msgpack maps, one per record, with no framing of its own::

    {"k": "header", "format": "tribots-link-log", "version": 1, "protocol": 1,
     "t_wall": <unix time>, "meta": {...}}
    {"k": "frame", "t": <controller monotonic s>, "m": <the frame message's map>}
    {"k": "cmd",   "t": ..., "m": <the command message's map>}
    ...

Kinds: ``frame`` (a frame handed to the controller), ``frame_skipped`` (a frame superseded by
a newer one in the same cycle, never seen by the controller), ``cmd`` (a command sent),
``welcome``, ``status``, ``reset``, ``event`` (``{"event": "stale" | "fresh"}``, or
``{"event": "early_dropped", "n": N}``: N messages came before the recorder was attached, over
the driver's keep limit). ``m`` holds the message exactly as on the wire (``docs/protocol.md``).

Each record is written with one ``write`` to a file opened for appending, so a crash can only
cut the last record short; :func:`read_log` returns every whole record and says how many bytes
of a torn tail it skipped. Opening an existing log for appending first cuts such a tail off.
Records survive a crash of the process; ``fsync=True`` makes them survive a power cut too, at
the price of a disk flush per record.
"""

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack

from drivers.protocol import PROTOCOL_VERSION

FORMAT = "tribots-link-log"
LOG_VERSION = 1


class LogError(ValueError):
    """A file that is not a link log."""


class Recorder:
    """Appends records to a log file."""

    def __init__(
        self, path: str | os.PathLike, meta: dict[str, Any] | None = None, fsync: bool = False
    ) -> None:
        self.path = Path(path)
        self.fsync = fsync
        self.records = 0
        existing = self.path.exists() and self.path.stat().st_size > 0
        if existing:
            good = read_log(self.path)
            if good.torn_bytes:
                os.truncate(self.path, good.valid_bytes)
        self._fd: int | None = os.open(
            self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_BINARY", 0), 0o644
        )
        if not existing:
            self._write(
                {
                    "k": "header",
                    "format": FORMAT,
                    "version": LOG_VERSION,
                    "protocol": PROTOCOL_VERSION,
                    "t_wall": time.time(),
                    "meta": dict(meta or {}),
                }
            )

    def _write(self, rec: dict[str, Any]) -> None:
        if self._fd is None:
            raise ValueError("recorder is closed")
        data = msgpack.packb(rec, use_bin_type=True)
        n = os.write(self._fd, data)
        while n < len(data):  # a short write is rare on files, but finish it
            n += os.write(self._fd, data[n:])
        if self.fsync:
            os.fsync(self._fd)
        self.records += 1

    def record(self, kind: str, message: dict[str, Any], t: float | None = None) -> None:
        """Append one record of ``kind`` holding ``message`` (a wire map)."""
        self._write({"k": kind, "t": time.monotonic() if t is None else t, "m": message})

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class Log:
    """What :func:`read_log` found."""

    header: dict[str, Any]
    records: list[dict[str, Any]] = field(default_factory=list)
    valid_bytes: int = 0
    """Length of the whole records (the file could be cut here without loss)."""
    torn_bytes: int = 0
    """Bytes of an incomplete (torn) or unreadable last part, skipped."""
    problem: str = ""
    """Why the tail was skipped, if it was."""


def read_log(path: str | os.PathLike, chunk: int = 1 << 16) -> Log:
    """Every whole record of a log; a torn last record is skipped, never an error."""
    p = Path(path)
    size = p.stat().st_size
    unpacker = msgpack.Unpacker(raw=False, strict_map_key=False, max_buffer_size=64 << 20)
    records: list[dict[str, Any]] = []
    valid = 0
    problem = ""
    with open(p, "rb") as f:
        while True:
            data = f.read(chunk)
            if not data:
                break
            unpacker.feed(data)
            try:
                for obj in unpacker:
                    if not isinstance(obj, dict) or "k" not in obj:
                        problem = f"a record at byte {valid} is not a log record"
                        break
                    records.append(obj)
                    valid = unpacker.tell()
            except Exception as e:  # noqa: BLE001 - garbage in the file: stop at it
                problem = f"unreadable data at byte {valid}: {type(e).__name__}"
            if problem:
                break
    if not records:
        raise LogError(f"{p} is not a tribots link log (no header)")
    header = records[0]
    if header.get("k") != "header" or header.get("format") != FORMAT:
        raise LogError(f"{p} is not a tribots link log (its first record is not the header)")
    torn = size - valid
    if torn and not problem:
        problem = f"torn last record ({torn} bytes), skipped"
    return Log(header, records[1:], valid, torn, problem)
