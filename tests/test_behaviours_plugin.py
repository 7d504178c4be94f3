"""Plug-ins: the README's example package, installed for real with pip (offline, into a
temporary folder), seen by ``tribots behaviours`` and usable in a tree; broken plug-ins."""

import base64
import hashlib
import importlib.util
import json
import os
import re
import subprocess
import sys
import tomllib
import zipfile
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from behaviours import registry
from behaviours.config import ConfigError, loads_config

README = Path(__file__).resolve().parents[1] / "README.md"
SECTION = "### Writing a behaviour plug-in"


def readme_files() -> dict[str, str]:
    """The files of the README's plug-in example: code blocks whose first line is
    ``# file: PATH``."""
    text = README.read_text(encoding="utf-8")
    assert SECTION in text, f"README.md has no {SECTION!r} section"
    section = text.split(SECTION, 1)[1]
    section = re.split(r"\n#{2,3} ", section, maxsplit=1)[0]
    files = {}
    for block in re.findall(r"```[a-z]*\n(.*?)```", section, flags=re.S):
        first, _, rest = block.partition("\n")
        if first.startswith("# file: "):
            files[first[len("# file: ") :].strip()] = block
    return files


def can_build_wheels() -> bool:
    """setuptools can build a wheel offline: it has bdist_wheel (>= 70.1) or ``wheel`` is
    installed."""
    try:
        return (
            importlib.util.find_spec("setuptools.command.bdist_wheel") is not None
            or importlib.util.find_spec("wheel") is not None
        )
    except ImportError:
        return False


def pack_wheel(src: Path, out: Path) -> Path:
    """A wheel of the plug-in, packed from its pyproject.toml by hand (PEP 427: the modules
    and a dist-info with METADATA, WHEEL, entry_points.txt and RECORD), for a setuptools too
    old to build one offline. pip still installs it; the entry points come from the file."""
    project = tomllib.loads((src / "pyproject.toml").read_text())
    meta = project["project"]
    name, version = meta["name"], meta["version"]
    stem = re.sub(r"[-_.]+", "_", name)
    info = f"{stem}-{version}.dist-info"
    files = {
        f"{m}.py": (src / f"{m}.py").read_bytes()
        for m in project["tool"]["setuptools"]["py-modules"]
    }
    requires = "".join(f"Requires-Dist: {d}\n" for d in meta.get("dependencies", []))
    files[f"{info}/METADATA"] = (
        f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n{requires}"
    ).encode()
    files[f"{info}/WHEEL"] = (
        b"Wheel-Version: 1.0\nGenerator: tribots-tests\nRoot-Is-Purelib: true\nTag: py3-none-any\n"
    )
    files[f"{info}/entry_points.txt"] = "".join(
        f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) + "\n"
        for group, eps in meta["entry-points"].items()
    ).encode()
    record = []
    for path, data in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
        record.append(f"{path},sha256={digest},{len(data)}")
    record.append(f"{info}/RECORD,,")
    files[f"{info}/RECORD"] = ("\n".join(record) + "\n").encode()
    whl = out / f"{stem}-{version}-py3-none-any.whl"
    with zipfile.ZipFile(whl, "w") as z:
        for path, data in files.items():
            z.writestr(path, data)
    return whl


def run(args: list[str], cwd: Path, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=180)


def test_readme_plugin_installs_and_works(tmp_path):
    files = readme_files()
    assert set(files) == {
        "tribots-guard/pyproject.toml",
        "tribots-guard/tribots_guard.py",
        "keeper.toml",
    }, files.keys()
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text, encoding="utf-8")
    site = tmp_path / "site"
    env = {k: v for k, v in os.environ.items() if not k.startswith("PIP_")}
    src = tmp_path / "tribots-guard"
    # from source where setuptools can build offline; else the same package as a wheel
    target = src if can_build_wheels() else pack_wheel(src, tmp_path)
    pip = run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
         "--no-index", "--no-cache-dir", "--disable-pip-version-check", "--quiet",
         "--target", str(site), str(target)],
        tmp_path,
        env,
    )  # fmt: skip
    assert pip.returncode == 0, pip.stderr + pip.stdout
    assert list(site.glob("tribots_guard-0.1.0.dist-info/entry_points.txt"))
    env["PYTHONPATH"] = str(site)
    tribots = [sys.executable, "-m", "tribots.cli"]

    r = run([*tribots, "behaviours", "--json"], tmp_path, env)
    assert r.returncode == 0, r.stderr
    by = {b["name"]: b for b in json.loads(r.stdout)["behaviours"]}
    guard = by["guard_point"]
    assert guard["origin"] == "plug-in" and guard["error"] is None
    assert guard["distribution"] == "tribots-guard 0.1.0"
    assert guard["target"] == "tribots_guard:GuardPoint"
    assert {p["name"] for p in guard["params"]} == {"x", "y", "radius", "gain"}
    assert by["catch"]["origin"] == "built-in"
    r = run([*tribots, "behaviours"], tmp_path, env)
    assert "plug-in tribots-guard 0.1.0 (tribots_guard:GuardPoint)" in r.stdout

    def decide(ball) -> dict:
        w = tmp_path / "w.json"
        robot = {"x": -3.0, "y": 0.5, "heading": 0.0, "vx": 0.0, "vy": 0.0, "omega": 0.0}
        w.write_text(json.dumps({"t": 0.0, "robot": robot, "ball": ball}))
        r = run([*tribots, "tree", "--config", "keeper.toml", "--world", str(w), "--json"],
                tmp_path, env)  # fmt: skip
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)

    far = decide({"x": 3.0, "y": 0.0, "vx": 0.0, "vy": 0.0})
    assert [o["type"] for o in far["root"]["options"]] == ["catch", "guard_point", "stop"]
    assert far["root"]["options"][1]["params"]["radius"] == 3.0
    tr = far["decisions"][0]["trace"]
    assert tr["chosen"] == "guard"
    cmd = far["decisions"][0]["command"]
    assert cmd["ax"] < 0 and not cmd["brake"]  # back towards the guard point at x = -4
    near = decide({"x": -3.5, "y": 0.0, "vx": 0.0, "vy": 0.0})["decisions"][0]["trace"]
    assert near["chosen"] == "stop"
    assert {p["name"]: p["reason"] for p in near["passed"]}["guard"].startswith("ball 0.5 m")
    rolling = decide({"x": 0.0, "y": 0.5, "vx": -2.0, "vy": 0.0})["decisions"][0]["trace"]
    assert rolling["chosen"] == "intercept"


def fake_entry_points(*eps: EntryPoint):
    def entry_points(group: str):
        assert group == registry.ENTRY_POINT_GROUP
        return list(eps)

    return entry_points


def test_broken_and_clashing_plugins(monkeypatch, capsys):
    monkeypatch.setattr(
        registry,
        "entry_points",
        fake_entry_points(
            EntryPoint("ghost", "no_such_module_xyz:Ghost", registry.ENTRY_POINT_GROUP),
            EntryPoint("stop", "behaviours.handcoded:FaceBall", registry.ENTRY_POINT_GROUP),
            EntryPoint("facing", "behaviours.handcoded:FaceBall", registry.ENTRY_POINT_GROUP),
        ),
    )
    types = registry.behaviour_types()
    assert types["stop"].origin == "built-in"  # a plug-in cannot take a built-in's name
    assert "taken by built-in" in types["stop@?"].error
    assert types["facing"].origin == "plug-in" and types["facing"].composite is False
    with pytest.raises(ImportError, match="no_such_module_xyz"):
        types["ghost"].load()
    with pytest.raises(ConfigError, match=r"\[behaviours.g\]: .*'ghost'.*cannot be used"):
        loads_config("[tree]\noptions = ['g']\n[behaviours.g]\ntype = 'ghost'\n")
    root = loads_config("[tree]\noptions = ['facing', 'stop']\n").build()
    assert [b.kind for b in root.children()] == ["face_ball", "stop"]

    from tribots.cli import main

    assert main(["behaviours", "--json"]) == 0
    by = {b["name"]: b for b in json.loads(capsys.readouterr().out)["behaviours"]}
    assert "no_such_module_xyz" in by["ghost"]["error"]
    assert by["facing"]["source"].startswith("plug-in")
    assert main(["behaviours"]) == 0
    assert "UNUSABLE" in capsys.readouterr().out


def test_plugin_factory_must_make_a_behaviour(monkeypatch):
    monkeypatch.setattr(
        registry,
        "entry_points",
        fake_entry_points(EntryPoint("odd", "argparse:Namespace", registry.ENTRY_POINT_GROUP)),
    )
    with pytest.raises(ConfigError, match="not a behaviours.Behaviour"):
        loads_config("[tree]\noptions = ['odd']\n")
