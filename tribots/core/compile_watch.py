"""Which numba kernels a block of code actually compiled, as opposed to loaded from the cache.

numba announces a ``numba:compile`` event only on a cache miss (``Dispatcher.compile`` tries
the on-disk cache first and returns before the event), so listening to it tells a first run
that compiles from a warm run that only loads, without timing anything. The commands use it to
say "compiling kernels (first run, cached from now on)" only when they do, and the tests and
``tribots bench startup`` to check that a warm start compiles nothing.

Importing this module also makes the first kernel loaded from the cache cheap: without numba's
refresh of its compiler registries (:func:`_load_without_refresh`) and without its probe for a
BLAS (:class:`_SkipBlasProbe`). The commands import it before their first kernel.
"""

import contextlib
import sys
import time
from collections.abc import Callable, Iterator

__all__ = ["CompileWatch", "compile_note"]


class _SkipBlasProbe:
    """An import hook that answers numba's start-up probe for a BLAS, and nothing else, with
    "not installed".

    A process's first compilation (and without :func:`_load_without_refresh` its first load
    from the cache) makes numba load its implementations (``numba.np.arraymath`` and the
    rest), and ``arraymath`` probes for a BLAS at import by importing
    ``scipy.linalg.cython_blas``: all of ``scipy.linalg``, about 0.2 s. What the probe
    decides (``arraymath._HAVE_BLAS``) is used only to compile ``np.correlate`` and
    ``np.convolve``, which no kernel here uses; ``np.dot`` and ``np.linalg`` ask for the BLAS
    themselves when a kernel using them is compiled, and get it (scipy imports as usual: only
    the probe's own import, made from ``arraymath._check_blas``, is refused). Kernels loaded
    from the cache are the machine code they were, whatever the probe said."""

    def find_spec(self, name: str, path: object = None, target: object = None) -> None:
        if name == "scipy.linalg" or name.startswith("scipy.linalg."):
            f = sys._getframe(1)
            while f is not None:
                if f.f_code.co_name == "_check_blas" and (
                    f.f_globals.get("__name__") == "numba.np.arraymath"
                ):
                    raise ModuleNotFoundError(f"No module named {name!r} (skipped)", name=name)
                f = f.f_back
        return None


def _install_blas_skip() -> None:
    if not any(isinstance(h, _SkipBlasProbe) for h in sys.meta_path):
        sys.meta_path.insert(0, _SkipBlasProbe())


_install_blas_skip()

from numba.core import caching, event  # noqa: E402 - after the hook, which must precede numba's load
from numba.core.runtime import rtsys  # noqa: E402


def _load_without_refresh(self: caching.Cache, sig: object, target_context: object) -> object:
    """``numba.core.caching.Cache.load_overload`` without its ``target_context.refresh()``.

    The refresh imports and installs every implementation numba has (its typing and lowering
    registries: ``numba.np``, ``numba.typed``, ``numba.cpython`` and the rest), about 0.35 s
    at the first kernel a process loads, the largest part of a warm start; a kernel loaded
    from the cache is machine code and needs none of it, only the symbols its code links
    against: the runtime's (``rtsys.initialize``, what the refresh itself starts with) and
    the hash secret (registered when ``numba.cpython.hashing`` is imported); numba's own C
    helpers and math functions are registered when its context is made. A compilation still
    refreshes first (numba's compiler does, whatever loaded before it)."""
    rtsys.initialize(target_context)
    import numba.cpython.hashing  # noqa: F401 - registers the hash secret's symbols

    with self._guard_against_spurious_io_errors():
        return self._load_overload(sig, target_context)


def _install_light_loads() -> None:
    # numba's private parts this stands on; a numba without them keeps its own load
    if not all(
        hasattr(caching.Cache, a) for a in ("_load_overload", "_guard_against_spurious_io_errors")
    ):
        return
    if caching.Cache.load_overload is not _load_without_refresh:
        caching.Cache.load_overload = _load_without_refresh  # type: ignore[method-assign]


_install_light_loads()

FIRST_LINE = "compiling kernels (first run, cached from now on)…"


class _Listener(event.Listener):
    def __init__(self, watch: "CompileWatch") -> None:
        self.watch = watch

    def on_start(self, ev: event.Event) -> None:
        self.watch._started(ev.data)

    def on_end(self, ev: event.Event) -> None:
        self.watch._ended()


class CompileWatch:
    """A context manager: what numba compiled while it is open, in :attr:`compiled`
    (``module.function(argument types)``: nested kernels and numba's own implementations of
    numpy functions included), and of those the kernels kept in the on-disk cache (ours,
    ``cache=True``) in :attr:`cached`. ``on_first`` is called once, at the first compilation,
    before it starts (for the progress line)."""

    def __init__(self, on_first: Callable[[], None] | None = None) -> None:
        self.on_first = on_first
        self.compiled: list[str] = []
        self.cached: list[str] = []
        self.seconds = 0.0
        """Wall time the block took."""
        self.compile_seconds = 0.0
        """Wall time spent compiling (outermost compilations; kernels nest)."""
        self._listener = _Listener(self)
        self._t0 = 0.0
        self._depth = 0
        self._t_compile = 0.0

    def _started(self, data: dict) -> None:
        if not self.compiled and self.on_first is not None:
            self.on_first()
        if self._depth == 0:
            self._t_compile = time.monotonic()
        self._depth += 1
        dispatcher = data["dispatcher"]
        f = dispatcher.py_func
        args = ", ".join(str(a) for a in data["args"])
        name = f"{f.__module__}.{f.__qualname__}({args})"
        self.compiled.append(name)
        if type(getattr(dispatcher, "_cache", None)).__name__ not in ("NullCache", "NoneType"):
            self.cached.append(name)

    def _ended(self) -> None:
        self._depth -= 1
        if self._depth == 0:
            self.compile_seconds += time.monotonic() - self._t_compile

    def __enter__(self) -> "CompileWatch":
        self._t0 = time.monotonic()
        event.register("numba:compile", self._listener)
        return self

    def __exit__(self, *exc: object) -> None:
        event.unregister("numba:compile", self._listener)
        self.seconds = time.monotonic() - self._t0


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


@contextlib.contextmanager
def compile_note(write: Callable[[str], None] = _stderr) -> Iterator[CompileWatch]:
    """Around a command: a line when it starts compiling kernels (a first run on this cache),
    one when it is done saying how many and how long; nothing when all came from the cache."""
    watch = CompileWatch(on_first=lambda: write(FIRST_LINE))
    with watch:
        yield watch
    if watch.compiled:
        n = len(watch.cached)
        what = f"{n} kernel{'s' * (n != 1)}" if n else "kernels"
        write(f"compiled {what} in {watch.compile_seconds:.1f} s")
