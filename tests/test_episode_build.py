"""A new episode's tree is built without reading anything again: the controller reads its
tree file once, and the policy files stay loaded (before, every episode's tree decompressed
two policy files, ~170 ms in the loop's idle time, and the real-time loop overran once an
episode). Also the policy cache's bounds: one version per file, the last few files."""

import os
import shutil

import pytest

import behaviours.learned as learned
from behaviours.learned import load_policy_cached, resolve_path, shipped_policy
from sim.presets import get_preset
from tribots.runtime.controller import Controller, ControllerConfig


@pytest.fixture
def loads(monkeypatch):
    """The policy files read from disk, in order."""
    seen: list[str] = []
    real = learned.load_policy_file

    def counting(path):
        seen.append(os.path.basename(str(path)))
        return real(path)

    monkeypatch.setattr(learned, "load_policy_file", counting)
    monkeypatch.setattr(learned, "_CACHE", {})
    return seen


@pytest.mark.parametrize("preset", ["lattice", "delay"])
def test_the_next_episodes_trees_read_no_file(loads, preset, monkeypatch):
    import behaviours.config as config

    reads: list[object] = []
    real_load = config.load_config
    monkeypatch.setattr(
        config, "load_config", lambda *a, **k: reads.append(a) or real_load(*a, **k)
    )
    c = Controller(ControllerConfig.from_sim(get_preset(preset)))
    first = list(loads)
    assert f"intercept-{preset}.policy" in first  # the tree runs the preset's policy
    assert len(reads) == 1
    for _ in range(3):
        c.prepare()
        c.reset()
    assert loads == first and len(reads) == 1


def test_each_episode_still_gets_fresh_behaviours(loads):
    c = Controller(ControllerConfig.from_sim(get_preset("lattice")))
    before = c.tree
    c.prepare()
    c.reset()
    assert c.tree is not before
    old = {b.name: b for b in before.walk()}
    new = {b.name: b for b in c.tree.walk()}
    assert new.keys() == old.keys() and len(new) > 3
    assert all(new[k] is not old[k] for k in new)


def _copies(tmp_path, n):
    src = resolve_path(shipped_policy("lattice"))
    out = []
    for i in range(n):
        p = tmp_path / f"p{i}.policy"
        shutil.copyfile(src, p)
        out.append(p)
    return out


def test_the_cache_keeps_the_files_used_last(loads, tmp_path):
    n = learned.POLICY_CACHE_FILES
    paths = _copies(tmp_path, n + 1)
    for p in paths[:n]:
        load_policy_cached(p)
    assert len(loads) == n
    for p in paths[:n]:  # all n kept: no read
        load_policy_cached(p)
    assert len(loads) == n
    load_policy_cached(paths[n])  # one more: the least recently used (p0) goes
    assert len(loads) == n + 1
    for p in paths[1:]:
        load_policy_cached(p)
    assert len(loads) == n + 1
    load_policy_cached(paths[0])
    assert loads[-1] == "p0.policy" and len(loads) == n + 2


def test_a_file_changed_on_disk_is_read_again(loads, tmp_path):
    (p,) = _copies(tmp_path, 1)
    a = load_policy_cached(p)
    assert load_policy_cached(p) is a
    st = p.stat()
    os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    b = load_policy_cached(p)
    assert b is not a and len(loads) == 2
    assert len(learned._CACHE) == 1  # one version of a file
