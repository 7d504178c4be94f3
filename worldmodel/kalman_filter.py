"""filterpy's own ``KalmanFilter`` class, loaded without the rest of filterpy.

``import filterpy.kalman`` (or any ``filterpy.*``) first runs ``filterpy/__init__.py``, which
imports every subpackage; ``filterpy.kalman.kalman_filter`` itself imports
``filterpy.stats`` (``scipy.stats``, for a log-likelihood the world model never asks for) and
``filterpy.common`` (``scipy.linalg``, for discretisation helpers it does not use). That was
two thirds of the time a ``tribots run`` took before its first cycle. Importing the submodule
directly does not help: Python runs the package's ``__init__`` first.

So :func:`load` executes filterpy's ``kalman/kalman_filter.py`` and ``common/helpers.py``
(numpy only) as they are, under private names, with ``filterpy.stats.logpdf`` bound to a
stand-in that imports the real one when first called. filterpy's modules in ``sys.modules``
are left as they were: a later ``import filterpy`` gets the whole package as usual. If
filterpy is already imported, its class is used. The class says it is this module's, so that
a pickled filter loads anywhere.
"""

import importlib.util
import sys
import types
from pathlib import Path
from typing import Any

__all__ = ["KalmanFilter", "load"]

_NAMES = ("filterpy", "filterpy.stats", "filterpy.common")


def _logpdf(*args: Any, **kwargs: Any) -> Any:
    """filterpy.stats.logpdf, imported (with scipy.stats) only when something calls it."""
    from filterpy.stats import logpdf

    return logpdf(*args, **kwargs)


def _exec(name: str, path: Path) -> types.ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def load() -> type:
    """filterpy's ``KalmanFilter`` class (see the module notes)."""
    if any(n in sys.modules for n in _NAMES):  # filterpy is (partly) loaded: use it as it is
        from filterpy.kalman import KalmanFilter as loaded

        return loaded
    spec = importlib.util.find_spec("filterpy")  # finds the package, does not run it
    if spec is None or spec.origin is None:
        raise ImportError("filterpy is not installed")
    root = Path(spec.origin).parent
    helpers = _exec("worldmodel._filterpy_helpers", root / "common" / "helpers.py")
    package = types.ModuleType("filterpy")
    package.__path__ = []  # nothing else can be imported from it while the class loads
    stats = types.ModuleType("filterpy.stats")
    stats.logpdf = _logpdf  # type: ignore[attr-defined]
    common = types.ModuleType("filterpy.common")
    common.pretty_str = helpers.pretty_str  # type: ignore[attr-defined]
    common.reshape_z = helpers.reshape_z  # type: ignore[attr-defined]
    sys.modules.update({"filterpy": package, "filterpy.stats": stats, "filterpy.common": common})
    try:
        module = _exec("worldmodel._filterpy_kalman_filter", root / "kalman" / "kalman_filter.py")
    finally:
        for n in _NAMES:
            sys.modules.pop(n, None)
    kf = module.KalmanFilter
    kf.__module__ = __name__  # pickle finds it here, in any process
    return kf


KalmanFilter = load()
