"""Hostile input files get a one-line error before they cost memory, stack or minutes
(issue 12, defect 5): sizes are capped before reading, nesting is capped with a clear message,
and loading a tree is linear in its size."""

import json
import os
import struct
from pathlib import Path

import pytest

from behaviours.base import Behaviour
from behaviours.config import MAX_DEPTH, MAX_TREE_BYTES, ConfigError, load_config, loads_config
from tribots.cli import main
from tribots.core.policyfile import MAGIC, MAX_PAYLOAD, PolicyFileError, load_policy_file

DEV_ZERO = Path("/dev/zero")
needs_dev_zero = pytest.mark.skipif(not DEV_ZERO.exists(), reason="no /dev/zero here")

TREE = '[tree]\noptions = ["stop"]\n'


def chain(levels: int) -> str:
    """A tree of ``levels`` levels: arbitrators a1 > a2 > ... each holding the next, a stop
    at the bottom (the root counts as level 1, the stop as the last)."""
    names = [f"a{i}" for i in range(2, levels)]
    first = f'"{names[0]}"' if names else '"stop"'
    out = [f"[tree]\noptions = [{first}]\n"]
    for i, n in enumerate(names):
        nxt = names[i + 1] if i + 1 < len(names) else "stop"
        out.append(f'[behaviours.{n}]\ntype = "priority"\noptions = ["{nxt}"]\n')
    return "".join(out)


def depth_of(cfg) -> int:
    def d(node) -> int:
        return 1 + max((d(o) for o in node.options), default=0)

    return d(cfg.root)


# ---------------------------------------------------------------- tree files


@needs_dev_zero
def test_a_tree_file_that_never_ends_is_refused_by_size() -> None:
    with pytest.raises(ConfigError, match=f"larger than {MAX_TREE_BYTES} bytes"):
        load_config(DEV_ZERO)


def test_a_tree_file_of_exactly_the_size_limit_loads_and_one_byte_more_does_not(
    tmp_path: Path,
) -> None:
    f = tmp_path / "t.toml"
    pad = MAX_TREE_BYTES - len(TREE) - 2
    f.write_text(TREE + "#" + "x" * pad + "\n")
    assert f.stat().st_size == MAX_TREE_BYTES
    assert load_config(f).root.options[0].type == "stop"
    f.write_text(TREE + "#" + "x" * (pad + 1) + "\n")
    with pytest.raises(ConfigError, match="larger than"):
        load_config(f)


def test_a_tree_of_the_depth_limit_loads_and_one_level_more_is_refused() -> None:
    assert depth_of(loads_config(chain(MAX_DEPTH))) == MAX_DEPTH
    with pytest.raises(ConfigError, match=f"deeper than {MAX_DEPTH} levels"):
        loads_config(chain(MAX_DEPTH + 1))


def test_three_thousand_nested_arbitrators_are_a_clear_error_not_a_recursion_error() -> None:
    with pytest.raises(ConfigError, match="deeper than") as info:
        loads_config(chain(3000))
    assert "\n" not in str(info.value)


def test_toml_nested_thousands_deep_is_a_clear_error() -> None:
    deep = "x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n"
    with pytest.raises(ConfigError, match="nested too deep"):
        loads_config(TREE + "[defaults]\n" + deep)
    arrays = "x = " + "[" * 5000 + "]" * 5000 + "\n"
    with pytest.raises(ConfigError, match="nested too deep"):
        loads_config(TREE + "[defaults]\n" + arrays)


def flat(n: int) -> str:
    names = [f"s{i}" for i in range(n)]
    opts = ", ".join(f'"{x}"' for x in names)
    return f"[tree]\noptions = [{opts}]\n" + "".join(
        f'[behaviours.{x}]\ntype = "stop"\n' for x in names
    )


def test_loading_is_linear_in_the_number_of_behaviours(monkeypatch: pytest.MonkeyPatch) -> None:
    """Counted, not timed: visits of other behaviours while a tree is built grow at most
    linearly (the old check walked the whole tree on every ``add``: 1,000 options took 15 s)."""
    visits = {"n": 0}
    walk, children = Behaviour.walk, Behaviour.children

    def counting_walk(self):
        for b in walk(self):
            visits["n"] += 1
            yield b

    def counting_children(self):
        visits["n"] += 1
        return children(self)

    monkeypatch.setattr(Behaviour, "walk", counting_walk)
    monkeypatch.setattr(Behaviour, "children", counting_children)
    counts = {}
    for n in (500, 1000):
        visits["n"] = 0
        cfg = loads_config(flat(n))
        assert len(cfg.root.options) == n
        counts[n] = visits["n"]
    assert counts[1000] <= 4 * 1000 and counts[1000] <= 2.2 * max(counts[500], 1)


def test_a_tree_of_three_thousand_options_builds_with_each_in_its_place() -> None:
    root = loads_config(flat(3000)).build()
    assert [o.behaviour.name for o in root.options] == [f"s{i}" for i in range(3000)]


@needs_dev_zero
def test_the_command_line_refuses_a_tree_that_never_ends(capsys) -> None:
    assert main(["tree", "--config", str(DEV_ZERO)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "larger than" in err[0]


# ---------------------------------------------------------------- policy files


@needs_dev_zero
def test_a_policy_file_that_never_ends_is_refused_at_once() -> None:
    with pytest.raises(PolicyFileError, match="not a Tribots policy file"):
        load_policy_file(DEV_ZERO)


def shipped() -> bytes:
    return (Path(__file__).parents[1] / "tribots/data/intercept-lattice.policy").read_bytes()


def with_header(data: bytes, **changes) -> bytes:
    """``data`` with fields of its JSON header changed (the header's own checksum is not
    recomputed: the size checks come before it)."""
    pos = len(MAGIC)
    (n,) = struct.unpack_from("<I", data, pos)
    header = json.loads(data[pos + 4 : pos + 4 + n])
    header.update(changes)
    text = json.dumps(header).encode()
    return MAGIC + struct.pack("<I", len(text)) + text + data[pos + 4 + n :]


def test_a_policy_claiming_a_huge_payload_is_refused_before_reading_it(tmp_path: Path) -> None:
    f = tmp_path / "big.policy"
    f.write_bytes(with_header(shipped(), payload_bytes=MAX_PAYLOAD + 1))
    with pytest.raises(PolicyFileError, match="implausible"):
        load_policy_file(f)
    f.write_bytes(with_header(shipped(), payload_bytes=-1))
    with pytest.raises(PolicyFileError, match="implausible"):
        load_policy_file(f)


def test_a_padded_policy_file_is_refused_as_padded(tmp_path: Path) -> None:
    f = tmp_path / "padded.policy"
    f.write_bytes(shipped() + b"\0")
    with pytest.raises(PolicyFileError, match="truncated or padded: the weights take more than"):
        load_policy_file(f)


def test_a_fifo_that_never_ends_is_not_read_whole(tmp_path: Path) -> None:
    """A named pipe whose writer keeps writing: the loader stops at the header's limit."""
    if not hasattr(os, "mkfifo"):
        pytest.skip("no named pipes here")
    import threading

    fifo = tmp_path / "p.policy"
    os.mkfifo(fifo)
    stop = threading.Event()

    def writer() -> None:
        try:
            with open(fifo, "wb") as w:
                w.write(MAGIC + struct.pack("<I", 1 << 30))  # a header longer than the limit
                while not stop.is_set():
                    w.write(b" " * 65536)
        except BrokenPipeError:
            pass  # the reader gave up, as it should

    t = threading.Thread(target=writer, daemon=True)
    t.start()
    with pytest.raises(PolicyFileError, match="header length .* implausible"):
        load_policy_file(fifo)
    stop.set()
    t.join(5)
