"""Start-up: what the first commands import and compile (issue 13, part 2).

These check behaviour, not time: the modules a fresh interpreter holds after an import (in a
subprocess, since this one has imported everything), and what numba compiled. The seconds are
``tribots bench startup``'s.
"""

import json
import os
import subprocess
import sys
import textwrap

from numba import njit

from tribots.core.compile_watch import FIRST_LINE, CompileWatch, compile_note

HEAVY = ("numpy", "numba", "scipy", "matplotlib", "filterpy", "zmq", "msgpack", "llvmlite")
KERNEL_MODULES = ("tribots.core.model", "tribots.core.planner", "sim.batch", "sim.physics")


def _modules_after(code: str) -> set[str]:
    """The modules a fresh interpreter has loaded after running ``code``."""
    script = textwrap.dedent(code) + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))\n"
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return set(json.loads(r.stdout.strip().splitlines()[-1]))


def _tops(mods: set[str]) -> set[str]:
    return {m.split(".")[0] for m in mods}


def test_the_command_line_parser_loads_nothing_heavy():
    """``tribots --help`` (and every command's parsing) builds all registrations: none may load
    numpy, numba, scipy, matplotlib, the link's libraries or a kernel module."""
    mods = _modules_after("import tribots.cli; tribots.cli.build_parser().format_help()")
    assert not _tops(mods) & set(HEAVY), sorted(_tops(mods) & set(HEAVY))
    assert not mods & set(KERNEL_MODULES)


def test_the_world_model_loads_no_statistics_or_plotting():
    """filterpy's package imports scipy.stats (its log-likelihood) and more; the world model
    takes only filterpy's KalmanFilter class and loads neither."""
    mods = _modules_after("import worldmodel")
    for m in ("scipy.stats", "scipy.linalg", "matplotlib", "filterpy", "filterpy.stats"):
        assert m not in mods, m


def test_filterpy_imported_afterwards_is_whole():
    """The class is loaded under private names: filterpy itself, imported later in the same
    process, is the whole package, and the two classes run the same code."""
    mods = _modules_after(
        """
        import pickle
        import worldmodel.kalman_filter as k
        import filterpy, filterpy.kalman, filterpy.gh, filterpy.stats
        ours, theirs = k.KalmanFilter.update.__code__, filterpy.kalman.KalmanFilter.update.__code__
        assert ours.co_filename == theirs.co_filename and ours.co_code == theirs.co_code
        f = k.KalmanFilter(dim_x=2, dim_z=1)
        assert type(pickle.loads(pickle.dumps(f))) is k.KalmanFilter
        f.predict()
        f.update(1.0)
        assert f.log_likelihood < 0.0  # the stand-in for filterpy.stats.logpdf loads the real one
        """
    )
    assert "scipy.stats" in mods  # by the log-likelihood, asked for here only


def test_the_run_path_loads_no_plotting():
    """Everything ``tribots run --no-plots`` builds before its first cycle, without matplotlib
    (it is imported for the pictures only)."""
    mods = _modules_after(
        """
        import tribots.cli, tribots.cli.run
        from tribots.evaluation.run_job import RunOptions, controller_config
        from tribots.runtime.controller import Controller
        from sim.presets import get_preset
        import drivers.client, tribots.runtime.session
        o = RunOptions(lockstep=True, episodes=1, out=None).resolved()
        Controller(controller_config(o, None, get_preset(o.preset)))
        """
    )
    assert "matplotlib" not in _tops(mods)
    assert "scipy.stats" not in mods


def test_a_warm_start_compiles_nothing():
    """A second process warming the controller up finds every kernel in the cache the first
    one left (whatever this suite's cache held before)."""
    script = """
        from tribots.core.compile_watch import CompileWatch
        from tribots.evaluation.run_job import RunOptions, controller_config, warm_up
        from sim.presets import get_preset
        import json
        o = RunOptions(lockstep=True, episodes=1, out=None).resolved()
        preset = get_preset(o.preset)
        with CompileWatch() as w:
            warm_up(controller_config(o, None, preset), preset)
        print(json.dumps(w.compiled))
    """
    runs = []
    for _ in range(2):
        r = subprocess.run(
            [sys.executable, "-c", textwrap.dedent(script)],
            capture_output=True,
            text=True,
            timeout=900,
        )
        assert r.returncode == 0, r.stderr
        runs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    assert runs[1] == []


def test_the_watch_sees_a_compilation_and_not_a_call():
    @njit  # no cache: compiled in this process
    def twice(x):
        return 2 * x

    with CompileWatch() as w:
        twice(3)
    assert len(w.compiled) == 1 and "twice(int64)" in w.compiled[0]
    assert w.cached == []  # not cache=True
    assert w.compile_seconds > 0.0
    with CompileWatch() as w:
        twice(4)  # the same signature: nothing to compile
    assert w.compiled == []


def test_the_note_speaks_only_when_something_compiles():
    @njit
    def thrice(x):
        return 3 * x

    lines: list[str] = []
    with compile_note(lines.append):
        thrice(1.0)
    assert lines[0] == FIRST_LINE
    assert lines[1].startswith("compiled kernels in ")  # none of them for the disk cache
    lines.clear()
    with compile_note(lines.append):
        thrice(2.0)
    assert lines == []


def test_an_empty_cache_compiles_once_and_the_next_process_loads(tmp_path):
    """On a fresh cache a kernel is compiled (and counted as one of ours, kept on disk); a
    second process with the same cache compiles nothing."""
    script = textwrap.dedent(
        """
        import json
        from tribots.core.compile_watch import CompileWatch
        from tribots.core.model import wrap_angle
        with CompileWatch() as w:
            wrap_angle(1.0)
        print(json.dumps([w.compiled, w.cached]))
        """
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    seen = []
    for _ in range(2):
        r = subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=300
        )
        assert r.returncode == 0, r.stderr
        seen.append(json.loads(r.stdout.strip().splitlines()[-1]))
    (compiled, cached), (again, _) = seen
    assert any("wrap_angle(float64)" in c for c in cached) and set(cached) <= set(compiled)
    assert again == []


def test_loading_a_kernel_skips_numba_s_blas_probe_only():
    """The first kernel loaded makes numba load its implementations, whose probe for a BLAS
    would import all of scipy.linalg: refused (only that probe), so scipy.linalg is not loaded;
    a kernel that needs the BLAS (np.dot) still compiles, runs and loads it; and scipy.linalg
    imported by anyone else imports as usual."""
    mods = _modules_after(
        """
        import sys
        import tribots.core.compile_watch
        from tribots.core.model import wrap_angle
        wrap_angle(1.0)
        import numba.np.arraymath
        assert "scipy.linalg" not in sys.modules
        assert numba.np.arraymath._HAVE_BLAS is False
        import numpy as np
        from numba import njit
        @njit
        def dot(a, b):
            return np.dot(a, b)
        assert dot(np.arange(3.0), np.arange(3.0)) == 5.0
        assert "scipy.linalg.cython_blas" in sys.modules
        """
    )
    assert "scipy.linalg" in mods
    mods = _modules_after("import tribots.core.compile_watch, scipy.linalg")
    assert "scipy.linalg" in mods and "numba.np.arraymath" not in mods


def test_without_the_hook_numba_probes_the_blas():
    """The other side of the test above: the same load without the hook loads scipy.linalg
    (what the hook spares is real)."""
    mods = _modules_after(
        """
        from tribots.core.model import wrap_angle
        wrap_angle(1.0)
        """
    )
    assert "numba.np.arraymath" in mods and "scipy.linalg" in mods


def test_the_hook_is_installed_once():
    import tribots.core.compile_watch as cw

    cw._install_blas_skip()
    cw._install_blas_skip()
    assert sum(isinstance(h, cw._SkipBlasProbe) for h in sys.meta_path) == 1


def test_the_driver_says_hello_once_to_a_peer_that_is_there():
    """Opening waits for the connection before the hello: a hello sent before it would be
    dropped (``IMMEDIATE``) and the session would wait ``hello_interval`` for the next one."""
    import threading

    from drivers.client import Driver
    from drivers.robot.backends import DummyBackend
    from drivers.robot.bridge import Bridge

    b = Bridge(DummyBackend(), "tcp://127.0.0.1:*", mode="realtime")
    endpoint = b.open()
    stop = threading.Event()
    th = threading.Thread(target=b.run, kwargs={"stop": stop, "max_seconds": 60}, daemon=True)
    th.start()
    d = Driver(endpoint, hello_interval=30.0).open()  # no second hello within the test
    try:
        assert d.wait_frame(10.0) is not None and d.connected
        assert d.counts["hello"] == 1 and d.counts["send_dropped"] == 0
    finally:
        d.close()
        stop.set()
        th.join(10.0)
        b.close()


LIGHT_LOAD_KERNELS = """
import numpy as np
from numba import njit


@njit(cache=True)
def allocates(n):
    return np.arange(n) * 2.0  # the runtime's allocator (NRT)


@njit(cache=True)
def hashes(s, k):
    return hash((s, k))  # the hash secret's symbols


@njit(cache=True)
def sums(a):
    return a.sum()
"""


def _light_load(tmp_path, hook: bool) -> dict:
    """Compile the kernels above into a fresh cache in one process, then load them in a
    second one (with or without compile_watch imported first): what the loads imported, the
    results, and a kernel compiled afterwards."""
    (tmp_path / "lightmod.py").write_text(LIGHT_LOAD_KERNELS)
    script = textwrap.dedent(
        f"""
        import json, sys
        {"import tribots.core.compile_watch" if hook else ""}
        import numpy as np
        import lightmod
        out = {{
            "allocates": lightmod.allocates(4).tolist(),
            "hashes": lightmod.hashes("ab", 3) == hash(("ab", 3)),
            "sums": float(lightmod.sums(np.arange(5.0))),
            "registries_loaded": "numba.np.polynomial.polynomial_functions" in sys.modules,
        }}
        from numba import njit
        @njit
        def later(a):
            return np.cumsum(a)
        out["compiled_after"] = later(np.arange(3.0)).tolist()
        print(json.dumps(out))
        """
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(tmp_path)}
    outs = []
    for _ in range(2):  # the first compiles, the second loads
        r = subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=300
        )
        assert r.returncode == 0, r.stderr
        outs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    return outs[1]


def test_a_kernel_loads_from_the_cache_without_numba_s_registries(tmp_path):
    """compile_watch loads cached kernels without refreshing numba's registries (the largest
    part of a warm start): the second process loads them without importing numba's
    implementations (``numba.np.polynomial``: only the refresh imports it), and they run as
    compiled (allocating through the runtime, hashing with the hash secret); a kernel compiled
    afterwards still compiles (the compiler refreshes)."""
    out = _light_load(tmp_path, hook=True)
    assert out["registries_loaded"] is False
    assert out["allocates"] == [0.0, 2.0, 4.0, 6.0]
    assert out["hashes"] is True
    assert out["sums"] == 10.0
    assert out["compiled_after"] == [0.0, 1.0, 3.0]


def test_without_compile_watch_a_cache_load_refreshes_the_registries(tmp_path):
    """The other side: numba's own load imports its implementations (what is spared is real)."""
    out = _light_load(tmp_path, hook=False)
    assert out["registries_loaded"] is True
    assert out["allocates"] == [0.0, 2.0, 4.0, 6.0]


def test_the_light_load_is_installed_once():
    from numba.core import caching

    import tribots.core.compile_watch as cw

    cw._install_light_loads()
    assert caching.Cache.load_overload is cw._load_without_refresh


def test_a_fresh_cache_compiles_one_version_of_each_helper_and_no_shape_error(tmp_path):
    """On a fresh cache the catch kernel compiles its plan once (for both values of its
    ``full`` flag: literal True and False made two versions), the features their search once
    (a literal 0 for its lower end made a second), and neither compiles numba's array-copy
    shape error (its message formats integers: about 4 s)."""
    script = textwrap.dedent(
        """
        import json
        import numpy as np
        from tribots.core.approx import features
        from tribots.core.compile_watch import CompileWatch
        from tribots.core.state import BSPEED, STATE_SIZE
        from tribots.core.steering import catch_kernel
        rows = np.zeros((2, STATE_SIZE))
        rows[:, BSPEED] = (0.0, 1.0)
        out = np.zeros((2, 2))
        knots = np.array([[0.0, 1.0, 2.0, 4.0]])
        with CompileWatch() as w:
            catch_kernel(rows, np.ones(2, dtype=np.bool_), 2.0, 3.0, out)
            idx, wt = np.zeros(2, dtype=np.int64), np.zeros(2)
            counts, strides = np.array([4]), np.array([1])
            features(1, np.array([0.5]), knots, counts, strides, idx, wt)
        print(json.dumps(w.compiled))
        """
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    r = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=600
    )
    assert r.returncode == 0, r.stderr
    compiled = json.loads(r.stdout.strip().splitlines()[-1])
    assert any(".catch_kernel(" in c for c in compiled)  # they did compile here
    assert any(".features(" in c for c in compiled)
    assert sum("._catch_plan(" in c for c in compiled) == 1
    assert sum("._search(" in c for c in compiled) == 1
    assert not [c for c in compiled if "raise_with_shape_context" in c]


def test_the_element_copies_keep_the_shape_checks():
    """The copies that replaced slice copies refuse what the slice copies refused."""
    import numpy as np
    import pytest

    from tribots.core.state import STATE_SIZE
    from tribots.core.steering import catch_directions

    obs = np.arange(2.0 * STATE_SIZE).reshape(2, STATE_SIZE)
    active = np.zeros(2, dtype=np.bool_)
    out = np.zeros((2, STATE_SIZE))
    catch_directions(obs, active, out)
    assert np.array_equal(out, obs)  # inactive rows: copied as they are
    with pytest.raises(ValueError):
        catch_directions(obs, active, np.zeros((2, STATE_SIZE - 1)))
    with pytest.raises(ValueError):
        catch_directions(obs, active, np.zeros((2, STATE_SIZE + 1)))

    from tribots.core.latency import predict_rows

    issued = np.zeros((2, 1, 2))
    out = np.zeros((2, STATE_SIZE))
    predict_rows(obs, active, issued, 0, 2.0, out)
    assert np.array_equal(out, obs)
    for m in (STATE_SIZE - 1, STATE_SIZE + 1):
        with pytest.raises(ValueError):
            predict_rows(obs, active, issued, 0, 2.0, np.zeros((2, m)))

    from behaviours.learned import load_policy_cached, resolve_path, shipped_policy
    from tribots.core.planner import Planner

    pf = load_policy_cached(resolve_path(shipped_policy("lattice")))
    planner = Planner(pf.qmap, pf.mirror, 2.0, 1)
    row = np.zeros(STATE_SIZE)
    row[0] = -1.0
    planner.plan(row)
    for n in (STATE_SIZE - 1, STATE_SIZE + 1):
        with pytest.raises(ValueError):
            planner.plan(np.zeros(n))
