"""The 40 ms control loop: it owns the clock and the order of a cycle, and times both.

One cycle, in this order (``docs/protocol.md`` for the link, ``DESIGN.md`` for the packages):

1. **receive**: the newest frame from the link (``link.poll``); an episode hook (the
   evaluation harness, sim-only) may start a new episode here (its reset and wait for the
   episode's first frame are timed apart, as ``harness``: not the controller's work);
2. **worldmodel**: the frame into the world model, the estimate for the decision
   (``controller.update``);
3. **behaviours**: the root behaviour decides (``controller.decide``);
4. **send**: the command to the robot (``link.send``), then the world model is told what was
   sent (``controller.issued``, counted as world-model time); a link that records (a
   ``Driver`` with a recorder) logs the cycle's decision (``link.note``, untimed:
   ``tribots/runtime/decision_record.py``).

While the link is stale the behaviours do not run: a brake goes out once a cycle instead.
A peer silent past ``silence_limit`` is *lost*: the loop says so once (``on_lost``), tells the
episode hook (its episode is cut short: ``abandon``), and goes on braking for ``reconnect_s``
more before it gives up (:class:`LinkError`); a peer back in time has its phase locked again.

**Real time**: cycle k starts at the absolute deadline ``t_k = t0 + k * period`` (no drift:
nothing is added up from sleeps). A cycle that ends after the next deadline is an *overrun*:
it is counted and the loop goes on at the first deadline still ahead, so late cycles never
pile up. ``t0`` is locked to the robot side's frames: the loop waits for one frame, takes its
arrival as the phase, and puts every deadline ``phase_margin`` after a frame's expected
arrival, so that each cycle finds a fresh frame and its command reaches the robot before the
robot's next cycle. **Lockstep** (a simulator stepping once per command): no sleeping, one
cycle per frame, as fast as both sides go.

Garbage collection: the objects of start-up are frozen (``gc.freeze``) and automatic
collection is off while the loop runs; the young generations are collected every
``gc_every`` cycles and everything created since start-up every ten times that, after the
command has gone out and only when enough time is left before the next deadline (a full
collection of the whole heap, start-up included, was measured at ~23 ms).

The deadlines are :class:`~tribots.runtime.deadlines.Deadlines`, the timing goes into
:class:`~tribots.runtime.cycle_stats.CycleStats`.
"""

import gc
import math
import time
from collections.abc import Callable
from typing import Any, Protocol

from tribots.core.collection import collection_paused
from tribots.core.constants import CYCLE_DT
from tribots.core.types import DriveCommand, SensorFrame, WorldState
from tribots.runtime.cycle_stats import CycleStats
from tribots.runtime.deadlines import Deadlines
from tribots.runtime.decision_record import decision_message
from tribots.runtime.link_limits import RECONNECT_S, SILENCE_LIMIT_S

__all__ = ["ControlLoop", "LinkError"]


PHASE_MARGIN = 0.25
"""Deadlines lie this fraction of a period after a frame's expected arrival."""

LOCK_TIMEOUT_S = 1.0
"""Longest wait for the frame that locks the phase."""

LOCKSTEP_TIMEOUT_S = 0.5
"""Longest wait for the answer to a command in lockstep, per cycle."""

IDLE_MIN_S = 0.01
"""Idle work (collection, preparing the next episode, printing) only with this much time
left before the next deadline."""


class LinkError(RuntimeError):
    """The robot side stopped answering."""


def ctl_trace(ctl: Any) -> Any:
    """The decision trace of the controller's last tick, if it keeps one."""
    ticker = getattr(ctl, "ticker", None)
    return getattr(ticker, "trace", None)


class Link(Protocol):
    """What the loop needs of :class:`drivers.client.Driver`."""

    @property
    def stale(self) -> bool: ...

    def poll(self, timeout: float = 0.0) -> Any: ...

    def send(self, cmd: DriveCommand, frame_seq: int = -1) -> int | None: ...


class Controller(Protocol):
    """What the loop needs of :class:`tribots.runtime.controller.Controller`."""

    leaf: str

    def update(self, frame: SensorFrame) -> WorldState: ...

    def decide(self, world: WorldState) -> DriveCommand: ...

    def issued(self, cmd: DriveCommand, world: WorldState) -> None: ...

    def reset(self) -> None: ...

    def prepare(self) -> None: ...


class EpisodeHook(Protocol):
    """What runs the episodes between the link and the controller
    (``tribots.evaluation.hooks``)."""

    done: bool

    def on_frame(self, frame: Any) -> tuple[Any, bool]:
        """(the frame to act on, or None to skip it; whether it starts a new episode)."""
        ...

    def after_cycle(self, frame: Any, world: WorldState, cmd: DriveCommand, leaf: str) -> None: ...

    def idle(self) -> None:
        """Work for the time between cycles (printing)."""
        ...

    def abandon(self) -> None:
        """The link was lost: the episode under way is cut short (run it again)."""
        ...


class ControlLoop:
    """Runs cycles (module docstring) of ``controller`` on ``link`` until told to stop.

    ``clock`` and ``sleep`` are injectable (tests run the loop on a fake clock).
    """

    def __init__(
        self,
        link: Link,
        controller: Controller,
        *,
        hook: EpisodeHook | None = None,
        lockstep: bool = False,
        period: float = CYCLE_DT,
        phase_margin: float = PHASE_MARGIN,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        cpu_clock: Callable[[], float] = time.thread_time,
        gc_every: int = 25,
        manage_gc: bool = True,
        silence_limit: float | None = SILENCE_LIMIT_S,
        reconnect_s: float = RECONNECT_S,
        on_lost: Callable[[float, float], None] | None = None,
        probe: bool = False,
        observer: Callable[[Any, WorldState, DriveCommand, "ControlLoop"], None] | None = None,
    ) -> None:
        self.link = link
        self.controller = controller
        self.hook = hook
        self.lockstep = lockstep
        self.period = period
        self.phase_margin = phase_margin * period
        self.clock = clock
        self.sleep = sleep
        self.cpu_clock = cpu_clock
        self.gc_every = gc_every
        self.manage_gc = manage_gc
        self.silence_limit = silence_limit
        self.reconnect_s = reconnect_s
        self.on_lost = on_lost
        """Called once per lost link with (silent for, seconds it will still be waited for)."""
        self.probe = probe
        self.observer = observer
        """Called after each answered cycle, untimed, with (frame, world, command, loop): the
        live view's publisher (``tribots.view``), which must only keep references."""
        self.stats = CycleStats(period, lockstep)
        self.probe_stats = CycleStats(period)
        """With ``probe``: a bare sleep-until-deadline wake-up half a period after each
        deadline, once the cycle's work is done: the machine's own jitter, measured at the
        same moments as the loop's (``tribots bench loop``)."""
        self._prev_probe: tuple[int, float] | None = None
        self.deadlines: Deadlines | None = None
        self.last_frame_seq = -1
        self._last_brake = -math.inf
        self._prev_wake: tuple[int, float] | None = None
        self._silent_since: float | None = None
        self._lost = False
        self._relock = False

    # ------------------------------------------------------------------ one cycle

    def cycle(self, frame: Any = None, timed: bool = True) -> bool:
        """One cycle; ``frame`` if it was already received. True if a command answered a
        frame."""
        clock, link, ctl, st = self.clock, self.link, self.controller, self.stats
        st.cycles += 1
        c0 = self.cpu_clock()
        t0 = clock()
        if frame is None:
            frame = link.poll(LOCKSTEP_TIMEOUT_S if self.lockstep else 0.0)
        if link.stale:
            st.stale_cycles += 1
            now = clock()
            if now - self._last_brake >= 0.9 * self.period:
                self._last_brake = now
                link.send(DriveCommand.stop())
                st.brakes += 1
            self._check_silence(now, False)
            return False
        if frame is None:
            st.no_frame += 1
            self._check_silence(clock(), False)
            return False
        self._check_silence(clock(), True)
        new = False
        harness = 0.0
        if self.hook is not None:
            th = clock()
            frame, new = self.hook.on_frame(frame)
            if frame is None:
                st.skipped_frames += 1
                return False
            if new:  # the harness started an episode: its reset is not the controller's
                harness = clock() - th
                ctl.reset()
        t1 = clock()
        world = ctl.update(frame.sensor)
        t2 = clock()
        cmd = ctl.decide(world)
        t3 = clock()
        link.send(cmd, frame.sensor.seq)
        t4 = clock()
        ctl.issued(cmd, world)
        t5 = clock()
        c1 = self.cpu_clock()
        self.last_frame_seq = frame.sensor.seq
        note = getattr(link, "note", None)
        if note is not None:  # the decision into the log, if the link records one
            note("decision", lambda: decision_message(ctl_trace(ctl), ctl.leaf, frame.sensor.seq))
        if self.hook is not None:
            self.hook.after_cycle(frame, world, cmd, ctl.leaf)
        if self.observer is not None:
            self.observer(frame, world, cmd, self)
        if timed:
            st.add_cycle(
                (t1 - t0 - harness, (t2 - t1) + (t5 - t4), t3 - t2, t4 - t3), c1 - c0, harness
            )
        return True

    def _check_silence(self, now: float, answered: bool) -> None:
        """A peer silent past ``silence_limit`` is lost (said once, its episode abandoned); past
        ``silence_limit + reconnect_s`` it is given up on."""
        if answered or self.silence_limit is None:
            self._silent_since = None
            if answered and self._lost:  # back: find the new peer's phase again
                self._lost = False
                self._relock = not self.lockstep
            return
        if self._silent_since is None:
            self._silent_since = now
            return
        silent = now - self._silent_since
        give_up = self.silence_limit + self.reconnect_s
        if silent > give_up:
            more = f" (waited {self.reconnect_s:g} s for it to come back)" if self._lost else ""
            raise LinkError(f"no frame from the robot side for {give_up:g} s{more}")
        if silent > self.silence_limit and not self._lost:
            if getattr(self.link, "replaced", False):  # not lost: taken, and not coming back
                raise LinkError("another controller took over the robot side")
            self._lost = True
            self.stats.links_lost += 1
            if self.hook is not None:
                self.hook.abandon()
            if self.on_lost is not None:
                self.on_lost(silent, give_up - silent)

    # ------------------------------------------------------------------ the loop

    def run(
        self,
        *,
        first_frame: Any = None,
        max_cycles: int = 10**9,
        max_seconds: float = 3600.0,
        stop: Callable[[], bool] = lambda: False,
    ) -> CycleStats:
        """Run until ``stop()``, the hook is done, ``max_cycles`` or ``max_seconds``.

        ``first_frame``: a frame already received (answered at once, untimed). In real time
        the next frame locks the phase (also untimed); the deadlines follow it.
        """
        with collection_paused(self.manage_gc, collect_first=True):
            t_start = self.clock()
            try:
                self._run(first_frame, max_cycles, t_start + max_seconds, stop)
            finally:
                self.stats.wall_s += self.clock() - t_start
        return self.stats

    def _done(self, stop: Callable[[], bool]) -> bool:
        return stop() or (self.hook is not None and self.hook.done)

    def _run(self, first: Any, max_cycles: int, t_end: float, stop: Callable[[], bool]) -> None:
        clock, st = self.clock, self.stats
        n = 0
        if first is not None and not self._done(stop):
            self.cycle(first, timed=False)
            n += 1
        if not self.lockstep and not self._done(stop):
            if not self._lock_phase(t_end, stop):
                if self._done(stop):
                    return
                raise LinkError(f"no frame from the robot side within {LOCK_TIMEOUT_S:g} s")
            n += 1
        while n < max_cycles and not self._done(stop) and clock() < t_end:
            dl = self.deadlines
            if dl is not None:
                wake = self._sleep_until(dl.next)
                prev = self._prev_wake
                err = None
                if prev is not None:
                    err = (wake - prev[1]) - (dl.k - prev[0]) * self.period
                st.add_wake(wake - dl.next, err)
                self._prev_wake = (dl.k, wake)
            self.cycle()
            n += 1
            if dl is not None:
                skipped = dl.advance(clock())
                if skipped:
                    st.overruns += 1
                    st.skipped_deadlines += skipped
                    self._prev_wake = None  # the next period is not a regular one
                if dl.next - clock() >= IDLE_MIN_S:
                    self._idle(n)
                if self.probe:
                    self._probe(dl)
            else:
                self._idle(n)
            if self._relock and not self._done(stop):
                self._relock = False
                n += self._lock_phase(t_end, stop)

    def _lock_phase(self, t_end: float, stop: Callable[[], bool]) -> bool:
        """Wait for a frame, answer it (untimed) and put the deadlines after its arrival."""
        frame = self._wait_for_frame(min(t_end, self.clock() + LOCK_TIMEOUT_S), stop)
        if frame is None:
            return False
        t_arrival = self.clock()
        self.cycle(frame, timed=False)
        self.deadlines = Deadlines(self.period, t_arrival + self.period + self.phase_margin)
        self._prev_wake = None  # the new phase's first period is not a regular one
        return True

    def _probe(self, dl: Deadlines) -> None:
        t = dl.next - 0.5 * self.period
        if self.clock() >= t:  # the cycle ran past the probe's deadline: none this time
            self._prev_probe = None
            return
        wake = self._sleep_until(t)
        prev = self._prev_probe
        err = None if prev is None else (wake - prev[1]) - (dl.k - prev[0]) * self.period
        self.probe_stats.add_wake(wake - t, err)
        self.probe_stats.cycles += 1
        self._prev_probe = (dl.k, wake)

    def _sleep_until(self, deadline: float) -> float:
        now = self.clock()
        if deadline > now:
            self.sleep(deadline - now)
            now = self.clock()
        return now

    def _wait_for_frame(self, t_end: float, stop: Callable[[], bool]) -> Any:
        while not stop():
            left = t_end - self.clock()
            if left <= 0:
                return None
            frame = self.link.poll(min(left, 0.05))
            if frame is not None and not self.link.stale:
                return frame
        return None

    def _idle(self, n: int) -> None:
        """Work outside the hot phase: the next episode's controller, printing, collection."""
        self.controller.prepare()
        if self.hook is not None:
            self.hook.idle()
        if self.manage_gc and self.gc_every and n % self.gc_every == 0:
            # the young generations once a second; everything since start-up every ten
            # seconds (the objects of start-up are frozen, so this stays small)
            full = n % (10 * self.gc_every) == 0
            t = self.clock()
            gc.collect(2 if full else 1)
            self.stats.gc.append(self.clock() - t)
