"""The policy file: a learned Q-function map with everything needed to use and trust it.

Layout (all integers little-endian)::

    magic    15 bytes   b"TRIBOTS-POLICY\\n"
    length    4 bytes   uint32, length of the header
    header   JSON, UTF-8: format version, preset, map kind, knots, mirror, actions, training
             steps, seed, mode, code version, payload size and SHA-256, learning curve, and
             the SHA-256 of the header itself (canonical JSON without that field)
    payload  zlib-compressed float64 weight table W[rows, actions], C order

The header says what the file is without the code that wrote it; the checksum and sizes turn
a truncated or altered file into a clear error instead of a silently different policy. Nothing
in it depends on the time of writing, so the same training run writes the same bytes.
"""

import hashlib
import json
import struct
import sys
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np

from tribots import __version__
from tribots.core.approx import GRID, LATTICE, FunctionMap
from tribots.core.report import finite

MAGIC = b"TRIBOTS-POLICY\n"
FORMAT_VERSION = 1
MAX_HEADER = 16 * 1024 * 1024
MAX_PAYLOAD = 1 << 30
"""The largest compressed weight table a file may declare (the shipped one is 6.8 MB)."""
KIND_NAMES = {GRID: "grid", LATTICE: "lattice"}


class PolicyFileError(ValueError):
    """A policy file that cannot be used; the message says what is wrong with it."""


@dataclass
class PolicyFile:
    """A learned policy as stored: the map, its mirror flag and the training metadata."""

    qmap: FunctionMap
    mirror: bool
    preset: str
    meta: dict = field(default_factory=dict)
    compensate: bool = False
    """The policy decides on the state predicted to when its command takes effect."""


def save_policy(path: str | Path, pf: PolicyFile) -> None:
    """Write ``pf`` to ``path`` atomically (a crash leaves the old file or none, never half)."""
    W = np.ascontiguousarray(pf.qmap.W, dtype="<f8")
    payload = zlib.compress(W.tobytes(), 6)
    header = {
        "format": "tribots-policy",
        "format_version": FORMAT_VERSION,
        "code_version": __version__,
        "preset": pf.preset,
        "kind": KIND_NAMES[pf.qmap.kind],
        "mirror": bool(pf.mirror),
        "compensate": bool(pf.compensate),
        "knots": [k.tolist() for k in pf.qmap.knots_list()],
        "n_actions": pf.qmap.n_actions,
        "shape": list(W.shape),
        "dtype": "float64",
        "payload_bytes": len(payload),
        "payload_sha256": hashlib.sha256(payload).hexdigest(),
        **{k: finite(v) for k, v in pf.meta.items() if k not in _RESERVED},
    }
    header["header_sha256"] = _header_digest(header)
    blob = json.dumps(header, sort_keys=True, allow_nan=False).encode()
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(MAGIC)
        f.write(struct.pack("<I", len(blob)))
        f.write(blob)
        f.write(payload)
    tmp.replace(path)


def _header_digest(header: dict) -> str:
    """SHA-256 of the header without its own digest, in the canonical form it is saved in."""
    rest = {k: v for k, v in header.items() if k != "header_sha256"}
    return hashlib.sha256(json.dumps(rest, sort_keys=True, allow_nan=False).encode()).hexdigest()


_RESERVED = {
    "header_sha256",
    "compensate",
    "format",
    "format_version",
    "code_version",
    "preset",
    "kind",
    "mirror",
    "knots",
    "n_actions",
    "shape",
    "dtype",
    "payload_bytes",
    "payload_sha256",
}


def read_header(path: str | Path) -> dict:
    """The header of a policy file, checked for form; the payload is not read."""
    header = _read(path, with_payload=False)[0]
    _check_header_digest(path, header)
    return header


def load_policy_file(path: str | Path) -> PolicyFile:
    """Read and check a policy file; raise :class:`PolicyFileError` saying what is wrong."""
    header, payload = _read(path, with_payload=True)
    kind = {"grid": GRID, "lattice": LATTICE}[header["kind"]]
    # the table's size from the header alone, checked against the payload before anything
    # is allocated: a damaged header must not ask for terabytes
    rows = 1
    for d, k in enumerate(header["knots"]):
        if not isinstance(k, list):
            raise PolicyFileError(
                f"{path}: the map in the header is not valid: knots of dimension {d} are not a list"
            )
        rows *= len(k) - (1 if kind == GRID else 0)
    shape = [rows, header["n_actions"]]
    if shape != header["shape"]:
        raise PolicyFileError(
            f"{path}: the header's knots make a table of shape {shape} but it "
            f"says {header['shape']}"
        )
    n_bytes = max(rows * header["n_actions"], 0) * 8
    d = zlib.decompressobj()
    try:
        raw = d.decompress(payload, min(n_bytes + 1, sys.maxsize))
    except zlib.error as e:
        raise PolicyFileError(f"{path}: the weight table does not decompress: {e}") from None
    if len(raw) <= n_bytes and not d.eof:
        raise PolicyFileError(f"{path}: the weight table does not decompress: truncated stream")
    if len(raw) != n_bytes:
        more = "more than " if len(raw) > n_bytes else ""
        raise PolicyFileError(
            f"{path}: the weight table has {more}{min(len(raw), n_bytes)} bytes, expected {n_bytes}"
        )
    try:
        qmap = FunctionMap.from_knots(
            kind, [np.asarray(k) for k in header["knots"]], header["n_actions"]
        )
    except (ValueError, TypeError, OverflowError) as e:
        raise PolicyFileError(f"{path}: the map in the header is not valid: {e}") from None
    W = np.frombuffer(raw, dtype="<f8").reshape(qmap.W.shape).astype(np.float64)
    if not np.all(np.isfinite(W)):
        raise PolicyFileError(f"{path}: the weight table contains non-finite values")
    qmap.W = np.ascontiguousarray(W)
    _check_header_digest(path, header)
    meta = {k: v for k, v in header.items() if k not in _RESERVED}
    compensate = header.get("compensate", False)
    if not isinstance(compensate, bool):
        raise PolicyFileError(f"{path}: header field 'compensate' is not a bool")
    return PolicyFile(qmap, bool(header["mirror"]), header["preset"], meta, compensate)


def _read(path: str | Path, with_payload: bool) -> tuple[dict, bytes]:
    # read part by part, each no longer than the one before it says: a file that never ends
    # (/dev/zero, a pipe) or claims terabytes is refused without reading it all
    try:
        with open(path, "rb") as f:
            return _read_parts(path, f, with_payload)
    except OSError as e:
        raise PolicyFileError(f"{path}: cannot read: {e.strerror or e}") from None


def _read_parts(path: str | Path, f: BinaryIO, with_payload: bool) -> tuple[dict, bytes]:
    if f.read(len(MAGIC)) != MAGIC:
        raise PolicyFileError(f"{path}: not a Tribots policy file (no policy header)")
    length = f.read(4)
    if len(length) < 4:
        raise PolicyFileError(f"{path}: truncated before the header length")
    (n,) = struct.unpack("<I", length)
    if n > MAX_HEADER:
        raise PolicyFileError(f"{path}: header length {n} is implausible")
    text = f.read(n)
    if len(text) < n:
        raise PolicyFileError(f"{path}: truncated inside the header")
    try:
        header = json.loads(text.decode())
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise PolicyFileError(f"{path}: the header is not valid JSON: {e}") from None
    if not isinstance(header, dict) or header.get("format") != "tribots-policy":
        raise PolicyFileError(f"{path}: the header does not describe a Tribots policy")
    version = header.get("format_version")
    if version != FORMAT_VERSION:
        raise PolicyFileError(
            f"{path}: format version {version!r}; this version of tribots reads version "
            f"{FORMAT_VERSION}"
        )
    for key, typ in (
        ("preset", str),
        ("kind", str),
        ("mirror", bool),
        ("knots", list),
        ("n_actions", int),
        ("shape", list),
        ("payload_bytes", int),
        ("payload_sha256", str),
        ("header_sha256", str),
    ):
        if not isinstance(header.get(key), typ):
            raise PolicyFileError(
                f"{path}: header field {key!r} is missing or not a {typ.__name__}"
            )
    if header["kind"] not in ("grid", "lattice"):
        raise PolicyFileError(f"{path}: unknown map kind {header['kind']!r}")
    declared = header["payload_bytes"]
    if not 0 <= declared <= MAX_PAYLOAD:
        raise PolicyFileError(f"{path}: payload size {declared} is implausible")
    payload = f.read(declared + 1)
    if len(payload) != declared:
        taken = f"{len(payload)}" if len(payload) <= declared else f"more than {declared}"
        raise PolicyFileError(
            f"{path}: truncated or padded: the weights take {taken} bytes, the header "
            f"says {declared}"
        )
    if with_payload and hashlib.sha256(payload).hexdigest() != header["payload_sha256"]:
        raise PolicyFileError(f"{path}: checksum mismatch: the weights were altered or damaged")
    return header, payload


def _check_header_digest(path: str | Path, header: dict) -> None:
    """Refuse a header changed after writing (a moved knot would silently change the policy).

    Checked after the specific checks, so that a header that is plainly invalid says how.
    """
    try:
        digest = _header_digest(header)
    except (ValueError, TypeError, RecursionError):
        digest = ""
    if digest != header["header_sha256"]:
        raise PolicyFileError(f"{path}: header checksum mismatch: the header was altered")
