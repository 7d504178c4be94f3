"""The simulator backend's per-cycle path (``SimBackend.step``/``read``, ``Episode``,
``SensorModel.frame``) gives the same results bit for bit as the code before its fast paths.

The digests below were recorded from the code before those changes (commit 52259e1): every
field of every Reading (its repr, so a float's every bit and its type), the truth, the outcome
and episode info, the sensors' outlier flag and the episode's own state, over long runs of
every preset, noisy and not, with resets of every kind, braking, idle cycles and commands over
the limit. A result that moves by one bit, or changes from float to numpy float, fails here.
"""

import copy
import hashlib
import math

import numpy as np
import pytest

from drivers.protocol import CaseRef, InitialState, Reset
from sim.batch import Episode
from sim.cases import make_cases
from sim.presets import PRESETS, get_preset
from sim.sensors import SensorModel, sense
from tribots.core.types import DriveCommand
from tribots.evaluation.sim_server import SimBackend

CYCLES = 2_000


def _commands(n: int, seed: int) -> list:
    """A seeded mix of what the bridge hands the backend: ordinary commands, commands over
    the 4 m/s^2 limit, integers, a brake, None (the watchdog), a face to turn to."""
    rng = np.random.default_rng(seed)
    out: list = []
    for _ in range(n):
        u = rng.random()
        ax, ay = (float(x) for x in rng.uniform(-6.0, 6.0, 2))
        if u < 0.05:
            out.append(None)
        elif u < 0.10:
            out.append(DriveCommand(ax, ay, brake=True))
        elif u < 0.15:
            out.append(DriveCommand(int(ax), int(ay)))
        elif u < 0.20:
            out.append(DriveCommand(ax, ay, face=(1.0, 2.0)))
        elif u < 0.25:
            out.append(DriveCommand(0.0, 0.0))
        else:
            out.append(DriveCommand(ax * 0.6, ay * 0.6))
    return out


def _backend_digest(preset_name: str, noisy: bool, auto_reset: bool = False) -> str:
    b = SimBackend(get_preset(preset_name), noisy=noisy, seed=7, auto_reset=auto_reset)
    h = hashlib.sha256()
    cmds = _commands(CYCLES, 11)
    resets = 0
    for k, cmd in enumerate(cmds):
        b.step(cmd)
        truth = k % 3 != 1
        r = b.read(truth)
        h.update(repr((r.t, r.robot_pose, r.odometry, r.ball, r.episode, r.truth)).encode())
        h.update(repr((b.sensors.last_outlier, b.ep.cycle, b.ep.done, b.ep.time)).encode())
        if truth:
            h.update(repr(b.ep.state.tolist()).encode())
        if r.episode.outcome != "running" and not auto_reset and k % 7 != 0:
            resets += 1
            kind = resets % 3
            if kind == 0:
                b.reset(Reset(resets))
            elif kind == 1:
                b.reset(Reset(resets, case=CaseRef(2006, 50, resets % 50)))
            else:
                b.reset(
                    Reset(
                        resets,
                        state=InitialState(
                            (0.1, -0.2, 3.0, 0.5, -0.5, 0.0), (2.0, 1.0, -1.5, -0.25)
                        ),
                    )
                )
    return h.hexdigest()


def _episode_digest(preset_name: str) -> str:
    """Episode and SensorModel on their own (the scenario's and the benchmarks' use)."""
    preset = get_preset(preset_name)
    rows = make_cases(preset, 40, 5)
    sensors = SensorModel(True, 3)
    h = hashlib.sha256()
    rng = np.random.default_rng(2)
    for row in rows:
        ep = Episode(preset, row)
        while not ep.done:
            ax, ay = rng.uniform(-4.0, 4.0, 2)  # numpy floats, as some callers give
            out = ep.step(ax, ay)
            f = sense(ep, sensors)
            obs = ep.observe()
            h.update(repr((out, ep.cycle, ep.time, ep.outcome, f, sensors.last_outlier)).encode())
            h.update(repr((obs.tolist(), ep.state.tolist(), obs.dtype, obs.shape)).encode())
        h.update(repr(sensors.frame(list(row), 0.5)).encode())  # a list is taken too
    return h.hexdigest()


BACKEND_DIGESTS = {
    ("grid", False): "3d541862c8ad7ec0c62d73257d9e3d5a1e3d2eab7b7008a05eb8e21e89137e23",
    ("grid", True): "962e25c773b1998cb3c00f9f86c21c1dbf77fa1b3ae54180fc658b28157d3fc0",
    ("lattice", False): "19be3c9982c4ab076b4ec089bd96fe1e05cbb1a425671fde31f7b9465d171491",
    ("lattice", True): "2e3364fe627444bf0e49ff932da567641b8cd25eba1fa67021def70613050b7b",
    ("delay", False): "116b3d62da504bc60f240be17c27418aaef6f1ce60b328c89a5b3a67c052327a",
    ("delay", True): "1a94db4c1aac4e0a33a2a4890e9e35050555b5560ed6f707e9eb980439dfec58",
}
AUTO_RESET_DIGEST = "89bfddd7cd258a5e2a23c0465675683b12bdc7d8214b27daad1cde8b5abbabeb"
EPISODE_DIGESTS = {
    "grid": "1358f6f84eb3830461c5653e8afc510d6f3ea2b5b7d3d784f51123328ae56955",
    "lattice": "531246f72f00c88edef236adccb6cd61238f89fdf5adb9a694f98e0fa5a14fb2",
    "delay": "06f278deeabbdfa14de3c04e0b366c8a52c71362dc0226d283e5d2951b0518d8",
}


@pytest.mark.parametrize(("preset_name", "noisy"), sorted(BACKEND_DIGESTS))
def test_backend_run_is_bit_identical(preset_name, noisy):
    assert _backend_digest(preset_name, noisy) == BACKEND_DIGESTS[(preset_name, noisy)]


def test_backend_auto_reset_run_is_bit_identical():
    assert _backend_digest("delay", True, auto_reset=True) == AUTO_RESET_DIGEST


@pytest.mark.parametrize("preset_name", sorted(PRESETS))
def test_episode_and_sensors_are_bit_identical(preset_name):
    assert _episode_digest(preset_name) == EPISODE_DIGESTS[preset_name]


# ------------------------------------------------------------------ the error paths stay


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, np.float64("nan")])
def test_episode_rejects_non_finite_commands(bad):
    ep = Episode(get_preset("lattice"), make_cases(get_preset("lattice"), 1, 1)[0])
    for ax, ay in ((bad, 0.0), (0.0, bad)):
        with pytest.raises(ValueError, match="non-finite"):
            ep.step(ax, ay)
    assert ep.cycle == 0 and ep.outcome == "running"


def test_episode_takes_what_float_takes_and_refuses_what_it_refuses():
    preset = get_preset("lattice")
    row = make_cases(preset, 1, 1)[0]
    a, b = Episode(preset, row), Episode(preset, row)
    a.step(1, True)
    b.step(1.0, 1.0)
    assert np.array_equal(a.state, b.state)
    a.step("0.5", np.float32(0.25))
    b.step(0.5, 0.25)
    assert np.array_equal(a.state, b.state)
    with pytest.raises(TypeError):
        a.step(None, 0.0)
    with pytest.raises(ValueError):
        a.step("x", 0.0)


def test_episode_after_the_end_raises_and_a_copy_steps_on_its_own():
    preset = get_preset("grid")
    ep = Episode(preset, make_cases(preset, 1, 1)[0])
    ep.step(1.0, 0.0)
    twin = copy.deepcopy(ep)
    twin.step(4.0, 0.0)
    assert ep.cycle == 1 and twin.cycle == 2
    assert not np.array_equal(ep.state, twin.state)
    while not ep.done:
        ep.step(0.0, 0.0)
    with pytest.raises(RuntimeError, match="episode has ended"):
        ep.step(0.0, 0.0)


def test_observe_and_state_are_copies():
    preset = get_preset("delay")
    ep = Episode(preset, make_cases(preset, 1, 1)[0])
    ep.step(1.0, 0.0)
    ep.step(1.0, 0.0)
    obs, st = ep.observe(), ep.state
    obs[:] = 99.0
    st[:] = 99.0
    assert not np.any(ep.observe() == 99.0) and not np.any(ep.state == 99.0)
    assert obs.flags.writeable and obs.shape == (11,)


def test_episode_calls_the_compiled_overload_and_falls_back_to_the_dispatcher(monkeypatch):
    """An Episode calls the entry point of ``advance_cycle``'s compiled overload once it is
    found; without one (``NUMBA_DISABLE_JIT``) it calls the dispatcher, as it does for a
    preset of other types (an int speed limit), with the same states."""
    import dataclasses

    import sim.batch as batch

    preset = get_preset("delay")
    row = make_cases(preset, 1, 4)[0]
    Episode(preset, row).step(0.0, 0.0)
    entry, py_kernel = batch._entry, batch.advance_cycle.py_func
    assert entry is not None  # found on the first call
    fast = Episode(preset, row)
    for _ in range(30):
        fast.step(2.0, -1.0)
    calls = []

    def pure(*args):
        calls.append(tuple(type(a) for a in args))
        return py_kernel(*args)

    monkeypatch.setattr(batch, "_entry", None)
    monkeypatch.setattr(batch, "_entry_looked", True)
    monkeypatch.setattr(batch, "advance_cycle", pure)
    slow = Episode(preset, row)
    for _ in range(30):
        slow.step(2.0, -1.0)
    assert len(calls) == 30
    assert np.array_equal(fast.state, slow.state) and fast.outcome == slow.outcome
    monkeypatch.setattr(batch, "_entry", entry)
    calls.clear()
    odd = Episode(dataclasses.replace(preset, v_max=2), row)
    odd.step(1.0, 0.0)
    assert calls and calls[0][2] is int  # not the float64 overload's entry point


def test_noisy_draws_in_one_call_match_the_draws_one_at_a_time():
    """The one-call draws (sigmas all positive floats) and the one-at-a-time draws (here
    forced by numpy-float sigmas of the same values) give the same frames bit for bit."""
    import dataclasses

    from sim.sensors import NoiseModel

    base = NoiseModel(ball_miss=0.2, outlier=0.2)  # every branch often
    numpy_sigmas = NoiseModel(
        **{
            f.name: (
                np.float64(getattr(base, f.name)) if "sigma" in f.name else getattr(base, f.name)
            )
            for f in dataclasses.fields(NoiseModel)
        }
    )
    a, b = SensorModel(True, 9, base), SensorModel(True, 9, numpy_sigmas)
    rows = make_cases(get_preset("lattice"), 500, 3)
    for k, row in enumerate(rows):
        fa, fb = a.frame(row, k * 0.04), b.frame(row, k * 0.04)
        assert repr(fa) == repr(fb) and a.last_outlier == b.last_outlier
        assert a.readings(row.tolist()) == b.readings(row.tolist())
    assert b._noise_plain is False and a._noise_plain is True


@pytest.mark.parametrize("field", ["pose_sigma", "heading_sigma", "odometry_sigma"])
def test_a_negative_sigma_is_still_refused(field):
    from sim.sensors import NoiseModel

    m = SensorModel(True, 1, NoiseModel(**{field: -0.1}))
    with pytest.raises(ValueError, match="scale < 0"):
        m.frame(make_cases(get_preset("grid"), 1, 1)[0], 0.0)
