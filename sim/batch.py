"""Running many episodes at once, and one episode at a time, on the same kernel.

``BatchSim`` advances N episodes one control cycle per call (training and scoring);
``Episode`` is the same thing with N = 1 (the server and tests). Both apply the preset's
delays: a command takes effect ``command_delay_cycles`` later (zero acceleration until the
first one does) and ``observe`` returns the state ``observation_delay_cycles`` old.
"""

from collections import deque

import numpy as np

from sim.physics import advance_cycle
from sim.presets import Preset
from tribots.core.constants import CYCLE_STEPS, PHYSICS_DT
from tribots.core.state import OUTCOME_NAMES, RUNNING, STATE_SIZE


def _checked_states(initial_states: np.ndarray) -> np.ndarray:
    """A copy of the initial states as float64 of shape (n, STATE_SIZE); ValueError if they
    are of another shape or not all finite."""
    states = np.array(initial_states, dtype=np.float64, copy=True)
    if states.ndim != 2 or states.shape[1] != STATE_SIZE:
        raise ValueError(f"initial states must have shape (n, {STATE_SIZE}), got {states.shape}")
    if not np.all(np.isfinite(states)):
        raise ValueError("initial states contain non-finite values")
    return states


class BatchSim:
    """N independent episodes of one preset, stepped together one control cycle at a time."""

    def __init__(self, preset: Preset, initial_states: np.ndarray) -> None:
        states = _checked_states(initial_states)
        self.preset = preset
        self.states = states
        n = states.shape[0]
        self.outcome = np.zeros(n, dtype=np.int8)
        self.end_step = np.full(n, -1, dtype=np.int64)
        self.cycle = 0
        self.running = n
        self._history: deque[np.ndarray] = deque()
        self._pending: deque[np.ndarray] = deque()

    @property
    def n(self) -> int:
        return self.states.shape[0]

    @property
    def done(self) -> bool:
        """True once every episode has ended."""
        return self.running == 0

    @property
    def active(self) -> np.ndarray:
        """Boolean mask of the episodes still running."""
        return self.outcome == RUNNING

    def observe(self) -> np.ndarray:
        """What a controller sees now: the state ``observation_delay_cycles`` cycles old.

        A read-only view; copy it to keep it past the next ``step``.
        """
        obs = self._history[0] if self._history else self.states
        view = obs.view()
        view.flags.writeable = False
        return view

    def step(self, acc_world: np.ndarray) -> int:
        """Issue one command per episode (world-frame accelerations, shape (n, 2)) and run a cycle.

        Commands above the acceleration limit are scaled down to it. Returns how many episodes
        are still running.
        """
        acc = np.asarray(acc_world, dtype=np.float64)
        if acc.shape != (self.n, 2):
            raise ValueError(f"commands must have shape ({self.n}, 2), got {acc.shape}")
        if not np.all(np.isfinite(acc[self.active])):
            raise ValueError("commands for running episodes contain non-finite values")
        delay = self.preset.command_delay_cycles
        if delay:
            self._pending.append(acc.copy())
            applied = self._pending.popleft() if len(self._pending) > delay else np.zeros_like(acc)
        else:
            applied = acc
        if self.preset.observation_delay_cycles:
            self._history.append(self.states.copy())
            if len(self._history) > self.preset.observation_delay_cycles:
                self._history.popleft()
        self.running = advance_cycle(
            self.states,
            np.ascontiguousarray(applied),
            self.preset.v_max,
            self.outcome,
            self.end_step,
            self.cycle * CYCLE_STEPS,
            self.preset.max_steps,
        )
        self.cycle += 1
        return self.running

    def end_time(self) -> np.ndarray:
        """Time of each episode's outcome in seconds (NaN while running)."""
        t = (self.end_step + 1) * PHYSICS_DT
        return np.where(self.outcome == RUNNING, np.nan, t)


class Episode:
    """One episode: what ``BatchSim`` does with N = 1, on the same kernel, without its per-call
    arrays.

    The simulator server steps one of these every cycle of the link, where BatchSim's shape
    check, masks, copies and array of commands cost more than the cycle's physics steps; here
    the command is two floats written into a buffer kept for the episode, the delays are
    queues of floats and of rows as lists of floats, and ``advance_cycle`` runs on the one
    state row with the arguments BatchSim gives it, called through its compiled overload's
    entry point (:func:`_find_entry`). The states are BatchSim's bit for bit
    (``tests/test_batch.py`` runs both through whole episodes on every preset). No attribute
    is a view of another: a ``copy.deepcopy`` (the scenario's look ahead) steps on its own.

    :class:`tribots.evaluation.sim_server.SimBackend` reads ``_states``, ``_history``,
    ``_running`` and ``_ended`` itself every cycle, to spare the calls of ``observe``,
    ``state``, ``outcome`` and ``time``.
    """

    def __init__(self, preset: Preset, initial_state: np.ndarray) -> None:
        self.preset = preset
        self._states = _checked_states(np.asarray(initial_state, dtype=np.float64).reshape(1, -1))
        self._outcome = np.zeros(1, dtype=np.int8)
        self._end_step = np.full(1, -1, dtype=np.int64)
        self._acc = np.zeros((1, 2), dtype=np.float64)
        self._running = 1
        self.cycle = 0
        """Control cycles run so far."""
        self._history: deque[list[float]] = deque()
        """The rows of the last cycles as lists of floats (``observe`` makes arrays of them)."""
        self._pending: deque[tuple[float, float]] = deque()
        self._ended: tuple[str, float] | None = None
        """The outcome's name and time, once the episode has ended."""
        # The preset's numbers, read once (a frozen dataclass; max_steps is a property).
        self._command_delay = preset.command_delay_cycles
        self._observation_delay = preset.observation_delay_cycles
        self._v_max = preset.v_max
        self._max_steps = preset.max_steps
        self._typed = type(self._v_max) is float and type(self._max_steps) is int
        """Whether the kernel's arguments are of the types of its one compiled overload, so
        that its entry point may be called (:func:`_kernel_entry`)."""

    @property
    def state(self) -> np.ndarray:
        """The true state now (a copy)."""
        return self._states[0].copy()

    @property
    def outcome(self) -> str:
        """``running``, ``intercept``, ``contact`` or ``timeout``."""
        return "running" if self._ended is None else self._ended[0]

    @property
    def done(self) -> bool:
        return self._running == 0

    @property
    def time(self) -> float:
        """Time of the outcome (s), or the time simulated so far while running."""
        if self._ended is None:
            return self.cycle * CYCLE_STEPS * PHYSICS_DT
        return self._ended[1]

    def observe(self) -> np.ndarray:
        """What a controller sees now (delayed on presets with an observation delay)."""
        return np.array(self._history[0]) if self._history else self._states[0].copy()

    def observed_list(self) -> list[float]:
        """What :meth:`observe` returns, as a list of floats: ``observe().tolist()`` without
        the array. The episode's own list on a preset with an observation delay: read it,
        do not change it."""
        return self._history[0] if self._history else self._states.tolist()[0]

    def step(self, ax: float, ay: float) -> str:
        """Issue one world-frame acceleration command and run one control cycle."""
        if self._running == 0:
            raise RuntimeError(f"episode has ended ({self.outcome}); start a new one")
        if type(ax) is not float or type(ay) is not float:
            ax, ay = float(ax), float(ay)
        if not (ax - ax == 0.0 and ay - ay == 0.0):  # x - x is 0.0 for a finite x, else NaN
            raise ValueError("commands for running episodes contain non-finite values")
        delay = self._command_delay
        if delay:
            pending = self._pending
            pending.append((ax, ay))
            ax, ay = pending.popleft() if len(pending) > delay else (0.0, 0.0)
        acc = self._acc
        acc[0, 0] = ax
        acc[0, 1] = ay
        if self._observation_delay:
            history = self._history
            history.append(self._states.tolist()[0])
            if len(history) > self._observation_delay:
                history.popleft()
        kernel = (_entry or _find_entry) if self._typed else advance_cycle
        self._running = running = kernel(
            self._states,
            acc,
            self._v_max,
            self._outcome,
            self._end_step,
            self.cycle * CYCLE_STEPS,
            self._max_steps,
        )
        self.cycle += 1
        if running:
            return "running"
        name = OUTCOME_NAMES[int(self._outcome[0])]
        self._ended = (name, (int(self._end_step[0]) + 1) * PHYSICS_DT)
        return name


_entry = None
"""The entry point of ``advance_cycle``'s compiled overload for :class:`Episode`'s argument
types, once found (None before, or if there is none: without numba's JIT, say)."""
_entry_looked = False


def _find_entry(*args):
    """``advance_cycle(*args)`` through numba's dispatcher, and the first time, a look for the
    overload it ran (:data:`_entry`).

    The dispatcher works out the types of the seven arguments on every call before it calls
    the compiled code; an Episode's arguments are always of the same types (its own float64,
    int8 and int64 arrays, C-contiguous and writable, a float and two ints, which
    ``Episode._typed`` checks), so it calls the overload's entry point directly: the same
    machine code, a third less time per call. Called only with such arguments."""
    global _entry, _entry_looked
    running = advance_cycle(*args)
    if not _entry_looked:
        _entry_looked = True
        try:
            sig = tuple(advance_cycle.typeof_pyval(a) for a in args)
            _entry = advance_cycle.overloads[sig].entry_point
        except Exception:  # noqa: BLE001 - no compiled overload to call: keep the dispatcher
            _entry = None
    return running
