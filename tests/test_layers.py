"""The layer rule of ``docs/architecture.md``: imports point down only, and no package cycles.

Two checks, because each misses what the other sees: the static one reads every import
statement, including those inside functions (which a fresh interpreter would not run); the
dynamic one imports each package in a fresh interpreter and looks at what it really loaded
(which catches imports done through ``importlib`` or a package's ``__init__``).
"""

import ast
import functools
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

MIDDLE = ("worldmodel", "behaviours", "drivers", "sim")
UPPER = (
    "tribots.learning",
    "tribots.envs",
    "tribots.runtime",
    "tribots.evaluation",
    "tribots.logs",
    "tribots.view",
    "tribots.benchmarks",
)
PACKAGES = ("tribots.core", *MIDDLE, *UPPER, "tribots.cli")

ALLOWED: dict[str, set[str]] = {
    "tribots.core": {"tribots.core"},
    **{m: {m, "tribots.core"} for m in MIDDLE},
    "tribots.learning": {"tribots.learning", "tribots.core", *MIDDLE},
    "tribots.envs": {"tribots.envs", "tribots.core", *MIDDLE, "tribots.learning"},
    "tribots.runtime": {"tribots.runtime", "tribots.core", "worldmodel", "behaviours", "drivers"},
    "tribots.evaluation": {
        "tribots.evaluation",
        "tribots.core",
        *MIDDLE,
        "tribots.learning",
        "tribots.runtime",
    },
    "tribots.logs": {
        "tribots.logs",
        "tribots.core",
        *MIDDLE,
        "tribots.learning",
        "tribots.runtime",
        "tribots.evaluation",
    },
    "tribots.view": {
        "tribots.view",
        "tribots.core",
        "behaviours",
        "drivers",
        "tribots.runtime",
        "tribots.logs",
    },
    "tribots.benchmarks": set(PACKAGES) - {"tribots.cli"},
    "tribots.cli": set(PACKAGES),
}
"""What each package may import (besides the top-level ``tribots``, which holds only the
version, and outside libraries)."""


def package_of(module: str) -> str | None:
    """The package of the layer table that ``module`` belongs to (None: not ours, or the
    bare top-level ``tribots``)."""
    parts = module.split(".")
    if parts[0] in MIDDLE:
        return parts[0]
    if parts[0] == "tribots" and len(parts) > 1:
        sub = f"tribots.{parts[1]}"
        if sub in PACKAGES:
            return sub
        raise AssertionError(f"tribots.{parts[1]} is in no layer of the table")
    return None


def source_files(package: str) -> list[Path]:
    return sorted((ROOT / Path(*package.split("."))).rglob("*.py"))


def imported_modules(path: Path) -> list[tuple[int, str]]:
    """Every module an import statement in ``path`` names (absolute imports; relative ones
    stay inside their package)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
            out += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
    return out


@functools.cache
def static_edges() -> dict[str, dict[str, str]]:
    """package -> {imported package: where (file:line)} over all import statements."""
    edges: dict[str, dict[str, str]] = {p: {} for p in PACKAGES}
    for pkg in PACKAGES:
        for f in source_files(pkg):
            for line, mod in imported_modules(f):
                try:
                    dst = package_of(mod)
                except AssertionError:
                    dst = None  # "from tribots.core import model": the module is the next name
                if dst is not None and dst != pkg:
                    edges[pkg].setdefault(dst, f"{f.relative_to(ROOT)}:{line}")
    return edges


def test_every_source_file_is_in_a_layer() -> None:
    listed = {f for p in PACKAGES for f in source_files(p)}
    everything = {f for f in (ROOT / "tribots").rglob("*.py")} | {
        f for m in MIDDLE for f in (ROOT / m).rglob("*.py")
    }
    stray = sorted(str(f.relative_to(ROOT)) for f in everything - listed)
    assert stray == ["tribots/__init__.py"], stray


@pytest.mark.parametrize("package", PACKAGES)
def test_imports_point_down_only(package: str) -> None:
    bad = {
        dst: where for dst, where in static_edges()[package].items() if dst not in ALLOWED[package]
    }
    assert not bad, f"{package} imports above or beside itself: {bad}"


def test_no_package_cycles() -> None:
    edges = {p: set(d) for p, d in static_edges().items()}
    seen: dict[str, int] = {}  # 1: on the path, 2: done

    def visit(p: str, path: list[str]) -> None:
        seen[p] = 1
        for q in sorted(edges[p]):
            if seen.get(q) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*path, p, q]))
            if q not in seen:
                visit(q, [*path, p])
        seen[p] = 2

    for p in PACKAGES:
        if p not in seen:
            visit(p, [])


def test_the_checker_sees_a_violation(tmp_path: Path) -> None:
    """The checker is not blind: a middle package importing its neighbour is reported."""
    f = tmp_path / "x.py"
    f.write_text(
        "import os\nfrom sim.batch import Episode\ndef f():\n    import drivers.protocol\n"
    )
    mods = [m for _, m in imported_modules(f)]
    assert "sim.batch" in mods and "drivers.protocol" in mods
    assert package_of("sim.batch") == "sim" not in ALLOWED["behaviours"]
    assert package_of("tribots.runtime.loop") == "tribots.runtime"
    assert package_of("tribots") is None and package_of("numpy") is None


LOADED = """
import importlib, json, pkgutil, sys
pkg = importlib.import_module(sys.argv[1])
if sys.argv[2] == "all" and hasattr(pkg, "__path__"):
    for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        if m.name.endswith("__main__"):
            continue
        importlib.import_module(m.name)
print(json.dumps(sorted(sys.modules)))
"""


def loaded_by(package: str, everything: bool = True) -> set[str]:
    """Modules a fresh interpreter holds after importing ``package`` (and, with
    ``everything``, all its modules)."""
    out = subprocess.run(
        [sys.executable, "-c", LOADED, package, "all" if everything else "top"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return set(json.loads(out.stdout))


@pytest.mark.parametrize("package", ["tribots.core", *MIDDLE, "tribots.runtime", "tribots.view"])
def test_a_fresh_interpreter_loads_only_what_the_rule_allows(package: str) -> None:
    loaded = loaded_by(package)
    bad = sorted(
        m for m in loaded if (p := package_of(m)) is not None and p not in ALLOWED[package]
    )
    assert not bad, f"importing {package} loaded {bad[:8]}"


@pytest.mark.parametrize("package", ["behaviours", "worldmodel", "tribots.runtime", "tribots.view"])
def test_the_robot_side_of_the_house_loads_no_simulator(package: str) -> None:
    assert not {m for m in loaded_by(package) if m == "sim" or m.startswith("sim.")}


def test_the_simulator_loads_no_link() -> None:
    loaded = loaded_by("sim")
    assert not {m for m in loaded if m.split(".")[0] in ("zmq", "drivers", "msgpack")}
