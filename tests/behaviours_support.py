"""Helpers shared by the tests of the behaviours (test_behaviours_*.py) that are not for
plug-in authors: a tiny policy trained on the spot (seconds, not the shipped 25 M steps) and
TOML quoting. The scripted behaviours and world builders ship in :mod:`behaviours.testing`."""

from pathlib import Path

from sim.presets import get_preset
from tribots.core.policyfile import PolicyFile, save_policy
from tribots.learning.train import MapSpec, paper_map, train


def tiny_policy(
    path: Path, preset_name: str = "lattice", steps: int = 40_000, compensate: bool = False
) -> Path:
    """Train a small lattice map over the paper's working area of ``preset_name`` and save it."""
    preset = get_preset(preset_name)
    paper = paper_map(preset, "lattice")
    spec = MapSpec("lattice", paper.lo, paper.hi, (5, 4, 4, 4, 3), True)
    r = train(preset, spec, steps, 1, compensate=compensate)
    save_policy(path, PolicyFile(r.qmap, True, preset.name, {"steps": steps}, compensate))
    return path


def toml_str(p: Path) -> str:
    """A path as a TOML literal string."""
    s = p.as_posix()
    assert "'" not in s
    return f"'{s}'"
