"""The grid of a sweep: experiments × training seeds × parameter values, as a list of runs.

A run is the full recipe of one training run (every parameter resolved, not only those the
user set), so its identity changes whenever anything that shapes its result does: a record
made under other parameters is never taken for this one.
"""

import dataclasses
import hashlib
import inspect
import itertools
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from sim.cases import DEFAULT_TEST_SEED
from sim.presets import PRESETS, get_preset
from tribots.learning.experiments import CONTACT_EXPERIMENTS, PAPER_EXPERIMENTS, Experiment
from tribots.learning.layouts import MAPS, map_spec
from tribots.learning.train import KINDS, MODES, make_config


class SweepError(ValueError):
    """A sweep that cannot be run as asked; the message says what to change."""


@dataclass(frozen=True)
class Run:
    """One training run of a sweep: an experiment, its resolved parameters, a seed, and the
    test set its final greedy policy is scored on."""

    experiment: str
    params: tuple[tuple[str, object], ...]
    """Every parameter by name, sorted; values are JSON scalars or lists of ints."""
    seed: int
    cases: int
    test_seed: int = DEFAULT_TEST_SEED

    @property
    def param_dict(self) -> dict:
        return dict(self.params)

    @property
    def group(self) -> str:
        """Identity of (experiment × parameters × test set): the same for every seed."""
        recipe = {
            "experiment": self.experiment,
            "params": self.param_dict,
            "cases": self.cases,
            "test_seed": self.test_seed,
        }
        blob = json.dumps(recipe, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _parse_bool(text: str) -> bool:
    words = {"true": True, "yes": True, "on": True, "1": True}
    words |= {"false": False, "no": False, "off": False, "0": False}
    try:
        return words[text.lower()]
    except KeyError:
        raise ValueError("not a boolean (use true or false)") from None


def _parse_int(text: str) -> int:
    try:
        return int(text.replace("_", ""))
    except ValueError:
        x = float(text)  # 25e6
        if not x.is_integer():
            raise ValueError("not a whole number") from None
        return int(x)


def _positive_int(text: str) -> int:
    n = _parse_int(text)
    if n <= 0:
        raise ValueError("must be positive")
    return n


def _choice(options: Sequence[str]) -> Callable[[str], str]:
    def parse(text: str) -> str:
        if text not in options:
            raise ValueError(f"use one of {', '.join(options)}")
        return text

    return parse


def _sizes(text: str) -> list[int]:
    sizes = [_parse_int(s) for s in text.lower().split("x")]
    if len(sizes) != 5 or min(sizes) < 2:
        raise ValueError("five sizes of at least 2, one per state dimension, e.g. 17x11x12x12x6")
    return sizes


EXPERIMENT_PARAMETERS: dict[str, tuple[Callable[[str], object], str]] = {
    "preset": (_choice(tuple(PRESETS)), "the preset trained and scored on"),
    "map": (_choice(tuple(KINDS)), "the approximator"),
    "mode": (_choice(tuple(MODES)), "trajectories from random starts, or single transitions"),
    "steps": (_positive_int, "training transitions"),
    "mirror": (_parse_bool, "use the task's mirror symmetry"),
    "compensate": (_parse_bool, "decide on the state predicted to when the action acts"),
    "sizes": (_sizes, "points (lattice) or cells (grid) per dimension, e.g. 17x11x12x12x6"),
    "layout": (_choice(tuple(MAPS)), "where the map's knots lie (paper: evenly)"),
}
"""Parameters that shape an experiment's run, beside its trainer's settings."""

_TRAINER_ARGS_TAKEN = {"preset", "steps", "mode", "mirror", "compensate"}


def trainer_parameters() -> dict[str, object]:
    """The trainer's own settings (``make_config``'s keyword defaults, e.g. epsilon) by name:
    whatever the trainer takes can be swept, with its default as the base value."""
    out: dict[str, object] = {}
    for name, p in inspect.signature(make_config).parameters.items():
        if name not in _TRAINER_ARGS_TAKEN and p.default is not inspect.Parameter.empty:
            out[name] = p.default
    return out


def _trainer_parser(default: object) -> Callable[[str], object]:
    if isinstance(default, bool):
        return _parse_bool
    if isinstance(default, int):
        return _parse_int
    return float


def known_parameters() -> dict[str, tuple[Callable[[str], object], str]]:
    """Every parameter ``--set`` takes: name -> (parser, what it is)."""
    known = dict(EXPERIMENT_PARAMETERS)
    for name, default in trainer_parameters().items():
        known[name] = (_trainer_parser(default), f"trainer setting (default {default})")
    return known


def parse_seeds(text: str) -> list[int]:
    """Seeds from ``1-5``, ``1,3,7`` or ``1-3,10``: sorted, each once."""
    seeds: set[int] = set()
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        first, sep, last = part.partition("-")
        try:
            a = int(first)
            b = int(last) if sep else a
        except ValueError:
            raise SweepError(
                f"seeds {text!r}: {part!r} is not a seed or a range like 1-5"
            ) from None
        if a < 0:
            raise SweepError(f"seeds {text!r}: seeds are >= 0")
        if b < a:
            raise SweepError(f"seeds {text!r}: the range {part} is empty (write {b}-{a})")
        seeds.update(range(a, b + 1))
    if not seeds:
        raise SweepError(f"seeds {text!r}: no seed given (e.g. 1-5)")
    return sorted(seeds)


def parse_sets(items: Sequence[str]) -> dict[str, list[object]]:
    """``name=v1,v2`` settings to the values swept for each parameter, in the order given."""
    known = known_parameters()
    out: dict[str, list[object]] = {}
    for item in items:
        name, sep, values = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise SweepError(f"--set {item!r}: write NAME=VALUE[,VALUE...]")
        if name not in known:
            raise SweepError(f"unknown parameter {name!r}; known: {', '.join(sorted(known))}")
        if name in out:
            raise SweepError(
                f"parameter {name!r} is set twice; give its values once, comma-separated"
            )
        texts = [v.strip() for v in values.split(",")]
        if "" in texts:
            raise SweepError(f"--set {item!r}: an empty value")
        parse = known[name][0]
        parsed: list[object] = []
        for text in texts:
            try:
                value = parse(text)
            except ValueError as e:
                raise SweepError(f"--set {name}: {text!r}: {e}") from None
            if value not in parsed:
                parsed.append(value)
        out[name] = parsed
    return out


def parse_experiments(text: str) -> list[Experiment]:
    """Experiments by key (``lattice,grid``), in the order given."""
    by_key = {e.key: e for e in (*PAPER_EXPERIMENTS, *CONTACT_EXPERIMENTS)}
    keys = [k.strip() for k in text.split(",") if k.strip()]
    if not keys:
        raise SweepError(f"no experiment given; known: {', '.join(by_key)}")
    unknown = [k for k in keys if k not in by_key]
    if unknown:
        raise SweepError(f"unknown experiment {unknown[0]!r}; known: {', '.join(by_key)}")
    return [by_key[k] for k in dict.fromkeys(keys)]


def base_params(exp: Experiment) -> dict[str, object]:
    """An experiment's recipe before any ``--set``: its own fields and the trainer's defaults
    (sizes resolved later, from the map kind in force)."""
    return {
        "preset": exp.preset,
        "map": exp.map,
        "mode": exp.mode,
        "steps": exp.steps,
        "mirror": exp.mirror,
        "compensate": exp.compensate,
        "sizes": None,
        "layout": exp.layout,
        **trainer_parameters(),
        **exp.settings,
    }


def resolve(params: dict[str, object]) -> tuple[tuple[str, object], ...]:
    """Fill in what follows from the rest (the layout's sizes for the map kind) and freeze.
    Only the paper's even layout takes other sizes: a laid-out map's knots fix its own."""
    p = dict(params)
    spec = run_map(p)
    if p["sizes"] is None:
        p["sizes"] = list(spec.sizes)
    elif p["layout"] != "paper" and list(p["sizes"]) != list(spec.sizes):
        raise SweepError(
            f"the {p['layout']} layout has its own sizes; sweep sizes with layout=paper"
        )
    return tuple(sorted(p.items()))


def run_map(p: dict[str, object]):
    """The map of a run: its layout over the preset's working area (at the run's sizes, for
    the even paper layout)."""
    try:
        spec = map_spec(
            get_preset(str(p["preset"])), str(p["map"]), str(p["layout"]), bool(p["mirror"])
        )
    except ValueError as e:
        raise SweepError(str(e)) from None
    if p["layout"] == "paper" and p["sizes"] is not None:
        spec = dataclasses.replace(spec, sizes=tuple(int(x) for x in p["sizes"]))
    return spec


def expand(
    experiments: Sequence[Experiment],
    seeds: Sequence[int],
    sets: dict[str, list[object]],
    cases: int,
    test_seed: int = DEFAULT_TEST_SEED,
) -> list[Run]:
    """Every (experiment × parameter combination × seed), in that order of nesting."""
    if cases <= 0:
        raise SweepError(f"cases must be positive, got {cases}")
    if not seeds:
        raise SweepError("no seed given")
    names = list(sets)
    runs: list[Run] = []
    for exp in experiments:
        for combo in itertools.product(*(sets[n] for n in names)):
            params = resolve({**base_params(exp), **dict(zip(names, combo, strict=True))})
            runs += [Run(exp.key, params, seed, cases, test_seed) for seed in seeds]
    return runs


def overrides(run: Run, sets: dict[str, list[object]]) -> dict[str, object]:
    """The parameters of ``run`` that the sweep set (what tells its group from the others)."""
    p = run.param_dict
    return {name: p[name] for name in sets}
