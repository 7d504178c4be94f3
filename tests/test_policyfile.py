"""Policy files: exact round trips, reproducible bytes, and a clear error for every bad file.

Every damaged file must end in :class:`PolicyFileError` (a message that names the file and
says what is wrong), never in another exception and never in a silently different policy.
"""

import hashlib
import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim import get_preset
from tribots.core.approx import GRID, LATTICE, FunctionMap
from tribots.core.policyfile import (
    MAGIC,
    PolicyFile,
    PolicyFileError,
    load_policy_file,
    read_header,
    save_policy,
)
from tribots.learning.batch_policy import LearnedPolicy
from tribots.learning.train import MapSpec, paper_map, train

FUZZ = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
META = {
    "name": "p.policy",
    "steps": 1234,
    "seed": 7,
    "mode": "trajectory",
    "sizes": [3, 2, 2, 2, 2],
    "curve": [{"steps": 1000, "intercept": 0.25, "contact": 0.5, "mean_time": None}],
}


def make_map(kind: int, seed: int = 0) -> FunctionMap:
    knots = [
        np.array([-1.8, -1.0, 0.0, 0.5]),
        np.array([0.0, 0.6, 1.2]),
        np.array([-1.0, 0.1, 1.0]),
        np.array([-1.0, 1.0]),
        np.array([0.0, 0.2, 0.5]),
    ]
    m = FunctionMap.from_knots(kind, knots, 8)
    m.W[:] = np.random.default_rng(seed).normal(scale=100.0, size=m.W.shape)
    m.W[0, 0] = -0.0  # a sign bit that only an exact copy keeps
    return m


@pytest.fixture(scope="module")
def valid(tmp_path_factory) -> bytes:
    """The bytes of a good policy file (lattice map, 216 rows)."""
    path = tmp_path_factory.mktemp("valid") / "p.policy"
    save_policy(path, PolicyFile(make_map(LATTICE), True, "lattice", dict(META)))
    return path.read_bytes()


@pytest.fixture
def saved(tmp_path: Path, valid: bytes) -> Path:
    path = tmp_path / "p.policy"
    path.write_bytes(valid)
    return path


def split(data: bytes) -> tuple[dict, bytes]:
    """Header and payload of a file's bytes, parsed by the layout in the module docstring."""
    assert data[: len(MAGIC)] == MAGIC
    (n,) = struct.unpack_from("<I", data, len(MAGIC))
    start = len(MAGIC) + 4
    return json.loads(data[start : start + n]), data[start + n :]


def assemble(header, payload: bytes, fix_checksum: bool = True) -> bytes:
    """A file of the given header (dict, or raw bytes) and payload."""
    if isinstance(header, dict):
        header = dict(header)
        if fix_checksum:
            header["payload_bytes"] = len(payload)
            header["payload_sha256"] = hashlib.sha256(payload).hexdigest()
            header["header_sha256"] = header_digest(header)
        header = json.dumps(header).encode()
    return MAGIC + struct.pack("<I", len(header)) + header + payload


def header_digest(header: dict) -> str:
    """The header's own checksum, by the rule in the module docstring: SHA-256 of the
    canonical JSON (sorted keys) of the header without that field."""
    rest = {k: v for k, v in header.items() if k != "header_sha256"}
    return hashlib.sha256(json.dumps(rest, sort_keys=True).encode()).hexdigest()


def expect_error(path: Path, *fragments: str) -> str:
    with pytest.raises(PolicyFileError) as info:
        load_policy_file(path)
    msg = str(info.value)
    assert str(path) in msg
    assert "\n" not in msg
    for f in fragments:
        assert f in msg, msg
    return msg


# ---------------------------------------------------------------- round trips


@pytest.mark.parametrize("kind", [GRID, LATTICE])
@pytest.mark.parametrize("mirror", [True, False])
def test_round_trip_is_exact(tmp_path, kind, mirror):
    m = make_map(kind, seed=kind)
    path = tmp_path / "x.policy"
    save_policy(path, PolicyFile(m, mirror, "delay", dict(META)))
    pf = load_policy_file(path)
    assert pf.qmap.kind == kind
    assert pf.qmap.W.tobytes() == m.W.tobytes()
    assert pf.qmap.W.dtype == np.float64 and pf.qmap.W.flags.c_contiguous
    for a, b in zip(pf.qmap.knots_list(), m.knots_list(), strict=True):
        assert a.tobytes() == b.tobytes()
    assert pf.qmap.n_actions == 8
    assert pf.mirror is mirror
    assert pf.preset == "delay"
    assert pf.meta == META
    # the loaded map acts like the saved one
    X = np.random.default_rng(1).uniform(-1.5, 1.5, size=(50, 5))
    np.testing.assert_array_equal(pf.qmap.values_batch(X), m.values_batch(X))
    assert LearnedPolicy.from_file(pf).name == META["name"]


def test_header_describes_the_file(saved):
    h = read_header(saved)
    assert h["format"] == "tribots-policy"
    assert h["format_version"] == 1
    assert h["kind"] == "lattice"
    assert h["shape"] == [4 * 3 * 3 * 2 * 3, 8]
    assert h["knots"][1] == [0.0, 0.6, 1.2]
    assert h["mirror"] is True and h["preset"] == "lattice"


def test_nan_in_meta_is_stored_as_null(tmp_path):
    path = tmp_path / "n.policy"
    save_policy(path, PolicyFile(make_map(GRID), True, "grid", {"mean_time": float("nan")}))
    assert load_policy_file(path).meta == {"mean_time": None}


def test_meta_cannot_override_the_format_fields(tmp_path):
    path = tmp_path / "o.policy"
    meta = {"kind": "lattice", "shape": [1, 1], "format_version": 9, "note": "kept"}
    save_policy(path, PolicyFile(make_map(GRID), False, "grid", meta))
    pf = load_policy_file(path)
    assert pf.qmap.kind == GRID
    assert pf.meta == {"note": "kept"}


def test_saving_replaces_the_old_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "r.policy"
    save_policy(path, PolicyFile(make_map(GRID, 1), True, "grid", {}))
    save_policy(path, PolicyFile(make_map(GRID, 2), True, "grid", {}))
    assert load_policy_file(path).qmap.W.tobytes() == make_map(GRID, 2).W.tobytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.policy"]


def test_same_training_seed_gives_the_same_bytes(tmp_path):
    preset = get_preset("grid")
    base = paper_map(preset, "grid")
    spec = MapSpec("grid", base.lo, base.hi, (3, 3, 2, 2, 2), True)

    def write(seed: int, name: str) -> bytes:
        r = train(preset, spec, 3_000, seed, eval_every=1_500, eval_cases=50)
        meta = {"name": "p.policy", "steps": r.steps, "seed": seed, "curve": r.curve}
        path = tmp_path / name
        save_policy(path, PolicyFile(r.qmap, spec.mirror, preset.name, meta))
        return path.read_bytes()

    a = write(3, "a.policy")
    b = write(3, "b.policy")
    c = write(4, "c.policy")
    assert a == b
    assert a != c


# ---------------------------------------------------------------- not a policy file


def test_missing_file(tmp_path):
    expect_error(tmp_path / "nope.policy", "cannot read")


def test_a_directory(tmp_path):
    expect_error(tmp_path, "cannot read")


@pytest.mark.parametrize(
    "data",
    [b"", b"hello, this is a text file\n", bytes(range(256)) * 3, b"TRIBOTS-POLICY"],
    ids=["empty", "text", "binary", "magic-without-newline"],
)
def test_not_a_policy_file(tmp_path, data):
    path = tmp_path / "f"
    path.write_bytes(data)
    expect_error(path, "not a Tribots policy file")


# ---------------------------------------------------------------- truncated and damaged


def test_truncated_at_every_part(saved):
    data = saved.read_bytes()
    (n,) = struct.unpack_from("<I", data, len(MAGIC))
    head_end = len(MAGIC) + 4 + n
    cuts = {
        "inside the magic": (5, "not a Tribots policy file"),
        "after the magic": (len(MAGIC), "truncated before the header length"),
        "inside the header length": (len(MAGIC) + 2, "truncated before the header length"),
        "at the header start": (len(MAGIC) + 4, "truncated inside the header"),
        "inside the header": (len(MAGIC) + 4 + n // 2, "truncated inside the header"),
        "one byte short of the header": (head_end - 1, "truncated inside the header"),
        "no payload": (head_end, "truncated or padded"),
        "inside the payload": (head_end + (len(data) - head_end) // 2, "truncated or padded"),
        "last byte missing": (len(data) - 1, "truncated or padded"),
    }
    for where, (cut, fragment) in cuts.items():
        saved.write_bytes(data[:cut])
        msg = expect_error(saved, fragment)
        assert msg, where
        # the header alone is checked the same way
        with pytest.raises(PolicyFileError):
            read_header(saved)


def test_padded(saved):
    saved.write_bytes(saved.read_bytes() + b"\0")
    expect_error(saved, "truncated or padded")


def test_flipped_payload_byte_fails_the_checksum(saved):
    data = bytearray(saved.read_bytes())
    header, payload = split(bytes(data))
    for pos in (len(data) - len(payload), len(data) - len(payload) // 2, len(data) - 1):
        damaged = bytearray(data)
        damaged[pos] ^= 0x01
        saved.write_bytes(bytes(damaged))
        expect_error(saved, "checksum")
    # the header does not need the payload, so it still reads
    assert read_header(saved)["kind"] == "lattice"


def test_future_format_version(saved):
    header, payload = split(saved.read_bytes())
    header["format_version"] = 2
    saved.write_bytes(assemble(header, payload))
    expect_error(saved, "format version 2", "reads version 1")


def test_shape_that_disagrees_with_the_knots(saved):
    header, payload = split(saved.read_bytes())
    header["shape"] = [header["shape"][0] + 1, 8]
    saved.write_bytes(assemble(header, payload))
    expect_error(saved, "shape")


def test_knots_that_disagree_with_the_payload(saved):
    # one knot fewer in a dimension, shape updated to match: the payload is now too big
    header, payload = split(saved.read_bytes())
    header["knots"][0] = header["knots"][0][:-1]
    header["shape"] = [3 * 3 * 3 * 2 * 3, 8]
    saved.write_bytes(assemble(header, payload))
    expect_error(saved, "bytes")


@pytest.mark.parametrize(
    "blob, fragment",
    [
        (b"{not json", "not valid JSON"),
        (b"\xff\xfe\x00", "not valid JSON"),
        (b"[1, 2, 3]", "does not describe a Tribots policy"),
        (b'{"format": "something else"}', "does not describe a Tribots policy"),
        (b"[" * 100_000 + b"]" * 100_000, "not valid JSON"),
    ],
    ids=["garbage", "not-utf8", "a-list", "other-format", "deeply-nested"],
)
def test_header_that_is_not_a_policy_header(saved, blob, fragment):
    _, payload = split(saved.read_bytes())
    saved.write_bytes(assemble(blob, payload))
    expect_error(saved, fragment)


def test_implausible_header_length(saved):
    data = saved.read_bytes()
    saved.write_bytes(MAGIC + struct.pack("<I", 0xFFFFFFFF) + data[len(MAGIC) + 4 :])
    expect_error(saved, "header length")


@pytest.mark.parametrize(
    "change, fragment",
    [
        (lambda h: h.pop("knots"), "'knots'"),
        (lambda h: h.update(mirror="yes"), "'mirror'"),
        (lambda h: h.update(n_actions="8"), "'n_actions'"),
        (lambda h: h.update(kind="hexagon"), "unknown map kind"),
        (lambda h: h.update(knots=[[0.0, 1.0], "ab"]), "not valid"),
    ],
    ids=["no-knots", "mirror-str", "actions-str", "kind", "knot-str"],
)
def test_bad_header_fields(saved, change, fragment):
    header, payload = split(saved.read_bytes())
    change(header)
    saved.write_bytes(assemble(header, payload))
    expect_error(saved, fragment)


@pytest.mark.parametrize(
    "knots, n_actions",
    [
        ([[0.0, 1.0], [2.0, 1.0]], 8),  # not increasing
        ([[0.0, 1.0], [0.0, float("inf")]], 8),
        ([[0.0, 1.0], [0.0, 10**400]], 8),  # a JSON integer no float can hold
        ([[0.0, 1.0], [[0.0], [1.0]]], 8),  # not 1-D
        ([], 8),  # no dimensions
        ([[0.0, 1.0]], 0),  # no actions
    ],
    ids=["decreasing", "infinite", "huge-int", "nested", "no-dims", "no-actions"],
)
def test_invalid_map_in_a_consistent_header(saved, knots, n_actions):
    # shape and payload agree with the knots, so only the map itself is wrong
    header, _ = split(saved.read_bytes())
    rows = 1
    for k in knots:
        rows *= len(k)
    header.update(knots=knots, n_actions=n_actions, shape=[rows, n_actions])
    payload = zlib.compress(np.zeros(rows * n_actions).tobytes())
    header["payload_bytes"] = len(payload)
    header["payload_sha256"] = hashlib.sha256(payload).hexdigest()
    blob = json.dumps(header).replace("Infinity", "1e999").encode()
    saved.write_bytes(assemble(blob, payload))
    expect_error(saved, "not valid")


def test_huge_table_in_the_header_is_refused_without_allocating_it(saved):
    # a corrupt header must not make the loader allocate terabytes (or raise MemoryError)
    header, payload = split(saved.read_bytes())
    header["n_actions"] = 2**40
    saved.write_bytes(assemble(header, payload))
    expect_error(saved)
    header["knots"] = [list(np.linspace(0.0, 1.0, 400)) for _ in range(5)]
    header["shape"] = [400**5, 2**40]
    saved.write_bytes(assemble(header, payload))
    expect_error(saved)


@pytest.mark.parametrize(
    "raw, fragment",
    [
        (b"this is not zlib data", "does not decompress"),
        (zlib.compress(b"\0" * 64), "weight table has 64 bytes"),
        (zlib.compress(np.full(216 * 8, np.nan).tobytes()), "non-finite"),
    ],
    ids=["not-zlib", "too-short", "nan"],
)
def test_payload_with_a_valid_checksum_but_bad_content(saved, raw, fragment):
    header, _ = split(saved.read_bytes())
    saved.write_bytes(assemble(header, raw))
    expect_error(saved, fragment)


# ---------------------------------------------------------------- fuzzing


def fails_cleanly(path: Path, data: bytes, expected: str | None) -> None:
    """``data`` is refused with a PolicyFileError naming the file and, where the layout
    decides it (``expected``), the step that refused it."""
    path.write_bytes(data)
    expect_error(path, *([expected] if expected else []))


def refusal_by_layout(data: bytes) -> str | None:
    """What the file layout says must refuse ``data`` first (None: only the header's content
    can tell): the reader's own order, worked out here from the bytes alone."""
    if data[: len(MAGIC)] != MAGIC:
        return "not a Tribots policy file"
    rest = data[len(MAGIC) :]
    if len(rest) < 4:
        return "truncated before the header length"
    (n,) = struct.unpack_from("<I", rest)
    if n > 16 * 1024 * 1024:
        return "is implausible"
    if len(rest) - 4 < n:
        return "truncated inside the header"
    try:
        header = json.loads(rest[4 : 4 + n].decode())
    except (UnicodeDecodeError, ValueError, RecursionError):
        return "the header is not valid JSON"
    if not isinstance(header, dict) or header.get("format") != "tribots-policy":
        return "does not describe a Tribots policy"
    return None


@FUZZ
@given(data=st.binary(max_size=400))
def test_random_bytes(tmp_path, data):
    fails_cleanly(tmp_path / "r", data, refusal_by_layout(data))


@FUZZ
@given(data=st.binary(max_size=400))
def test_random_bytes_after_the_magic(tmp_path, data):
    fails_cleanly(tmp_path / "r", MAGIC + data, refusal_by_layout(MAGIC + data))


@FUZZ
@given(blob=st.binary(max_size=200), payload=st.binary(max_size=200))
def test_random_header_bytes(tmp_path, blob, payload):
    data = assemble(blob, payload)
    fails_cleanly(tmp_path / "r", data, refusal_by_layout(data))


@FUZZ
@given(st.data())
def test_random_truncation(tmp_path, valid, data):
    cut = data.draw(st.integers(0, len(valid) - 1))
    n_header = struct.unpack_from("<I", valid, len(MAGIC))[0]
    in_payload = cut >= len(MAGIC) + 4 + n_header
    expected = "truncated or padded" if in_payload else refusal_by_layout(valid[:cut])
    fails_cleanly(tmp_path / "t", valid[:cut], expected)


@FUZZ
@given(st.data())
def test_random_payload_damage(tmp_path, valid, data):
    whole = valid
    _, payload = split(whole)
    pos = data.draw(st.integers(len(whole) - len(payload), len(whole) - 1))
    flip = data.draw(st.integers(1, 255))
    damaged = bytearray(whole)
    damaged[pos] ^= flip
    fails_cleanly(tmp_path / "d", bytes(damaged), "checksum mismatch: the weights")


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=4)
    ),
    max_leaves=12,
)


@FUZZ
@given(st.data())
def test_random_header_field_values(tmp_path, valid, data):
    """Any value in any header field: the file loads (the field was not needed) or fails with
    PolicyFileError; nothing else, and never a huge allocation."""
    saved = tmp_path / "h"
    header, payload = split(valid)
    key = data.draw(st.sampled_from(sorted(header)))
    header[key] = data.draw(json_values)
    saved.write_bytes(
        assemble(header, payload, fix_checksum=key not in ("payload_bytes", "payload_sha256"))
    )
    value = header[key]  # (a new header_sha256 is overwritten: assemble fixes the checksum)
    typed = {
        "preset": str,
        "kind": str,
        "mirror": bool,
        "knots": list,
        "n_actions": int,
        "shape": list,
        "payload_bytes": int,
        "payload_sha256": str,
        "header_sha256": str,
    }
    if key == "format" and value != "tribots-policy":
        expected = "does not describe a Tribots policy"
    elif key == "format_version" and value != 1:
        expected = "format version"
    elif key in typed and key != "header_sha256" and not isinstance(value, typed[key]):
        expected = f"header field {key!r} is missing or not a"
    else:
        expected = None
    try:
        pf = load_policy_file(saved)
    except PolicyFileError as e:
        assert str(saved) in str(e)
        assert expected is None or expected in str(e), (key, value, str(e))
        return
    assert expected is None, (key, value)
    # what loads is the table that was saved, whatever else the field changed
    assert np.array_equal(pf.qmap.W.ravel(), np.frombuffer(zlib.decompress(payload), "<f8"))


def test_an_altered_header_is_refused(saved):
    """Changing the map in the header (a knot moved) would silently change the policy."""
    header, payload = split(saved.read_bytes())
    header["knots"][0][1] += 0.01
    saved.write_bytes(assemble(header, payload, fix_checksum=False))
    expect_error(saved, "header checksum mismatch")


def test_header_digest_follows_the_documented_rule(saved):
    header, _ = split(saved.read_bytes())
    assert header["header_sha256"] == header_digest(header)
