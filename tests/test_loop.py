"""The control loop on a fake clock: wake-ups on absolute deadlines, overruns skipped (never
piled up), per-phase timing, the stale link, lockstep, and the bare sleep-until-deadline loop.
The deadline arithmetic alone is in ``test_deadlines.py``."""

import math
from dataclasses import dataclass

import pytest

from tribots.benchmarks.loop import bare_loop
from tribots.core.types import DriveCommand, RobotState, SensorFrame, WorldState
from tribots.runtime.cycle_stats import PHASES, CycleStats
from tribots.runtime.loop import ControlLoop, LinkError

P = 0.04


class FakeClock:
    """Time moves only when someone sleeps or works; a sleep can overshoot."""

    def __init__(self, t: float = 100.0, overshoot: float = 0.0) -> None:
        self.t = t
        self.overshoot = overshoot
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        assert dt > 0
        self.sleeps.append(dt)
        self.t += dt + self.overshoot

    def work(self, dt: float) -> None:
        self.t += dt


@dataclass
class Frame:
    sensor: SensorFrame
    episode: object = None
    truth: object = None


class FakeLink:
    """Always a new frame; receiving costs ``receive_s``, sending ``send_s``."""

    def __init__(self, clock: FakeClock, receive_s=0.0002, send_s=0.0001) -> None:
        self.clock = clock
        self.receive_s, self.send_s = receive_s, send_s
        self.stale = False
        self.seq = 0
        self.sent: list[tuple[DriveCommand, int, float]] = []
        self.polls: list[float] = []
        self.frames = True

    def poll(self, timeout: float = 0.0):
        self.polls.append(timeout)
        self.clock.work(self.receive_s)
        if not self.frames:
            return None
        self.seq += 1
        return Frame(SensorFrame(self.seq, self.seq * P, (0, 0, 0), (0, 0, 0), (1, 0)))

    def send(self, cmd: DriveCommand, frame_seq: int = -1):
        self.clock.work(self.send_s)
        self.sent.append((cmd, frame_seq, self.clock()))
        return len(self.sent)


class FakeController:
    """World model ``wm_s`` + ``issued_s``, behaviours ``beh_s``; ``slow`` maps a decision
    number to extra time."""

    leaf = "fake"

    def __init__(self, clock, wm_s=0.0003, beh_s=0.0005, issued_s=0.0001, slow=None) -> None:
        self.clock = clock
        self.wm_s, self.beh_s, self.issued_s = wm_s, beh_s, issued_s
        self.slow = slow or {}
        self.decisions = 0
        self.after = lambda n: None
        self.resets = 0
        self.prepared = 0

    def update(self, frame):
        self.clock.work(self.wm_s)
        return WorldState(frame.t, RobotState(0, 0, 0, 0, 0, 0), None)

    def decide(self, world):
        self.clock.work(self.beh_s + self.slow.get(self.decisions, 0.0))
        self.decisions += 1
        self.after(self.decisions)
        return DriveCommand(1.0, 0.0)

    def issued(self, cmd, world):
        self.clock.work(self.issued_s)

    def reset(self):
        self.resets += 1

    def prepare(self):
        self.prepared += 1


def make_loop(clock=None, **kw):
    clock = clock or FakeClock()
    link = FakeLink(clock)
    ctl = FakeController(clock, slow=kw.pop("slow", None))
    loop = ControlLoop(link, ctl, clock=clock, sleep=clock.sleep, manage_gc=False, **kw)
    return loop, link, ctl, clock


# ---------------------------------------------------------------- the loop in real time


def test_wakeups_follow_the_deadlines_without_drift():
    # every sleep overshoots by 0.3 ms and every cycle works ~1.2 ms: still no drift
    clock = FakeClock(overshoot=0.0003)
    loop, link, ctl, clock = make_loop(clock)
    st = loop.run(max_cycles=501)  # the first cycle locks the phase
    dl = loop.deadlines
    assert dl is not None and st.overruns == 0
    assert len(st.lateness) == 500
    # wake k is deadline k plus the overshoot, for every k: nothing adds up
    assert max(st.lateness) == pytest.approx(0.0003, abs=1e-9)
    assert min(st.lateness) == pytest.approx(0.0003, abs=1e-9)
    assert max(abs(e) for e in st.period_error) < 1e-9
    assert dl.k == 500
    # the first deadline lies a phase margin after the next frame's expected arrival
    t_arrival = 100.0 + link.receive_s  # the locking frame came with the first poll
    assert dl.t0 == pytest.approx(t_arrival + P + loop.phase_margin, abs=1e-12)


def test_phases_are_timed_in_order():
    loop, link, ctl, clock = make_loop()
    st = loop.run(max_cycles=11)
    assert st.timed == 10  # the phase-locking cycle is not timed
    for name, expected in zip(
        PHASES, (0.0002, 0.0003 + 0.0001, 0.0005, 0.0001), strict=True
    ):  # receive, world model (update + issued), behaviours, send
        assert all(v == pytest.approx(expected, abs=1e-9) for v in st.phase[name]), name
    assert all(c == pytest.approx(0.0012, abs=1e-9) for c in st.compute)
    s = st.summary()
    assert s["compute_ms_p99"] == pytest.approx(1.2, abs=1e-6)
    assert set(s["phases_ms"]) == set(PHASES)
    # every frame answered with a command naming it
    assert [seq for _, seq, _ in link.sent] == list(range(1, 12))


def test_an_overrun_is_counted_and_skipped_not_made_up():
    # decision 5 takes 100 ms: deadlines k+1 and k+2 pass while it runs
    loop, link, ctl, clock = make_loop(slow={5: 0.1})
    st = loop.run(max_cycles=19)
    assert st.overruns == 1
    assert st.skipped_deadlines == 2
    dl = loop.deadlines
    sends = [t for _, _, t in link.sent[1:]]  # after the phase lock
    # no burst after the slow cycle: the next one waits for the next deadline still ahead
    gaps = [b - a for a, b in zip(sends, sends[1:], strict=False)]
    assert sorted(gaps)[:2] == [pytest.approx(P / 2, abs=1e-3), pytest.approx(P, abs=1e-3)]
    assert max(gaps) == pytest.approx(0.1 + P, abs=1e-3)  # the slow one
    # every wake-up was on a deadline of the grid
    for late in st.lateness:
        assert late == pytest.approx(0.0, abs=1e-9)
    assert dl.k == 18 + 2  # 18 timed cycles, two deadlines skipped
    # the period across the skip is not counted as jitter
    assert max(abs(e) for e in st.period_error) < 1e-9


def test_stale_link_brakes_once_a_cycle_and_skips_the_behaviours():
    loop, link, ctl, clock = make_loop()
    ctl.after = lambda n: setattr(link, "stale", n >= 5)  # the link goes stale after 5
    loop.run(max_cycles=15)
    assert ctl.decisions == 5  # the behaviours did not run since
    brakes = link.sent[5:]
    assert len(brakes) == 10 and all(c.brake and seq == -1 for c, seq, _ in brakes)
    gaps = [b[2] - a[2] for a, b in zip(brakes, brakes[1:], strict=False)]
    assert all(g == pytest.approx(P, abs=1e-3) for g in gaps)  # once a cycle
    assert loop.stats.stale_cycles == 10


def test_lockstep_never_sleeps_and_answers_one_frame_per_cycle():
    loop, link, ctl, clock = make_loop(lockstep=True)
    st = loop.run(max_cycles=50)
    assert clock.sleeps == []
    assert st.timed == 50 and len(link.sent) == 50 and ctl.decisions == 50
    assert all(t > 0 for t in link.polls)  # it waits for the frame (the peer's step)
    s = st.summary()
    assert "jitter_ms_p99" not in s and s["mode"] == "lockstep"
    # receiving is waiting in lockstep: not compute
    assert all(c == pytest.approx(0.001, abs=1e-9) for c in st.compute)


def test_a_silent_simulator_is_given_up_on():
    loop, link, ctl, clock = make_loop(lockstep=True, silence_limit=1.0)
    link.frames = False
    link.receive_s = 0.5  # each poll waits half a second for nothing
    with pytest.raises(LinkError, match="no frame"):
        loop.run(max_cycles=100)


def test_stop_and_time_limits_end_the_loop():
    loop, link, ctl, clock = make_loop()
    calls = []

    def stop():
        calls.append(1)
        return len(calls) > 7

    loop.run(stop=stop)
    assert ctl.decisions <= 8
    loop2, *_ = make_loop()
    st = loop2.run(max_seconds=1.0)
    assert 20 <= st.cycles <= 27  # 1 s of 40 ms cycles


def test_idle_work_only_with_time_left():
    loop, link, ctl, clock = make_loop(slow={4: 0.035})  # leaves < 10 ms before the deadline
    loop.run(max_cycles=10)
    assert ctl.prepared == 10 - 1 - 1  # not after the phase lock, not after the slow one


def test_probe_measures_a_bare_wakeup_between_cycles():
    clock = FakeClock(overshoot=0.0001)
    loop, link, ctl, clock = make_loop(clock, probe=True)
    loop.run(max_cycles=21)
    pr = loop.probe_stats
    assert pr.cycles == 20
    assert all(x == pytest.approx(0.0001, abs=1e-9) for x in pr.lateness)
    assert all(abs(e) < 1e-9 for e in pr.period_error)


def test_bare_loop_on_a_fake_clock():
    clock = FakeClock(overshoot=0.0002)
    st = bare_loop(2.0, clock=clock, sleep=clock.sleep)
    assert st.cycles == 50 and st.overruns == 0
    assert max(st.lateness) == pytest.approx(0.0002, abs=1e-9)
    assert st.summary()["jitter_ms_p99"] == pytest.approx(0.0, abs=1e-6)


def test_summary_of_no_cycles_is_nan_not_an_error():
    s = CycleStats().summary()
    assert math.isnan(s["compute_ms_p99"]) and math.isnan(s["jitter_ms_p99"])


# ---------------------------------------------------------------- a lost link, waited for


class SpyHook:
    """Hands every frame on; counts the episodes the loop abandons."""

    done = False

    def __init__(self) -> None:
        self.abandoned = 0

    def on_frame(self, frame):
        return frame, False

    def after_cycle(self, frame, world, cmd, leaf) -> None:
        pass

    def idle(self) -> None:
        pass

    def abandon(self) -> None:
        self.abandoned += 1


class SilentLink(FakeLink):
    """A fake link that is silent (stale, no frames) in the given spans of fake time."""

    def __init__(self, clock: FakeClock, spans: list[tuple[float, float]]) -> None:
        super().__init__(clock, receive_s=0.0, send_s=0.0)
        self.spans = spans

    def _silent(self) -> bool:
        return any(a <= self.clock() < b for a, b in self.spans)

    def __getattribute__(self, name: str):
        if name == "stale":  # the loop reads it after each poll
            return object.__getattribute__(self, "_silent")()
        return object.__getattribute__(self, name)

    def poll(self, timeout: float = 0.0):
        self.frames = not self._silent()
        return super().poll(timeout)


def lost_loop(spans, **kw):
    clock = FakeClock()
    link = SilentLink(clock, spans)
    ctl = FakeController(clock)
    hook, said = SpyHook(), []
    loop = ControlLoop(link, ctl, hook=hook, clock=clock, sleep=clock.sleep, manage_gc=False,
                       on_lost=lambda s, left: said.append((s, left)), **kw)  # fmt: skip
    return loop, link, hook, said, clock


EPS = 1e-6


def test_the_silence_limit_and_the_reconnect_deadline_at_their_boundaries():
    loop, link, hook, said, clock = lost_loop([(0.0, 1e9)], silence_limit=5.0, reconnect_s=30.0)
    t0 = clock.t
    assert not loop.cycle()  # the silence starts
    clock.t = t0 + 5.0  # just inside the silence limit: not lost yet
    loop.cycle()
    assert said == [] and hook.abandoned == 0 and loop.stats.links_lost == 0
    clock.t = t0 + 5.0 + EPS  # just outside: lost, said once, its episode abandoned
    loop.cycle()
    assert said == [(pytest.approx(5.0 + EPS), pytest.approx(30.0 - EPS))]
    assert hook.abandoned == 1 and loop.stats.links_lost == 1
    for k in range(1, 100):  # waited for, braking, said no more
        clock.t = t0 + 5.0 + 0.3 * k
        loop.cycle()
    clock.t = t0 + 35.0  # just inside the reconnect deadline: still waited for
    loop.cycle()
    assert len(said) == 1 and hook.abandoned == 1
    clock.t = t0 + 35.0 + EPS  # just outside: given up on
    with pytest.raises(LinkError, match=r"for 35 s \(waited 30 s for it to come back\)"):
        loop.cycle()
    # every command sent while the link was silent was a brake answering no frame
    assert len(link.sent) == loop.stats.brakes >= 100  # once a cycle (not twice in 1 µs)
    assert all(c == DriveCommand.stop() and c.brake and seq == -1 for c, seq, _ in link.sent)
    assert loop.controller.decisions == 0  # the behaviours never ran


def test_a_peer_back_before_the_deadline_is_carried_on_and_locked_again():
    # silent from 100.2 s (the first cycle after it starts the count); back inside 1 + 2 s
    back = 100.2 + 3.0 - EPS
    loop, link, hook, said, clock = lost_loop([(100.2, back)], silence_limit=1.0, reconnect_s=2.0)
    loop.run(max_seconds=6.0)
    assert loop.stats.links_lost == 1 and hook.abandoned == 1 and len(said) == 1
    silent = [(c, seq) for c, seq, t in link.sent if 100.2 <= t < back]
    assert silent and all(c.brake and seq == -1 for c, seq in silent)
    after = [seq for _, seq, t in link.sent if t >= back]
    assert len(after) > 50 and all(seq > 0 for seq in after)  # deciding again, on frames
    dl = loop.deadlines
    assert dl is not None and back < dl.t0 < back + 2 * P  # the phase of the peer that came back


def test_a_peer_back_after_the_deadline_is_given_up_on_at_the_deadline():
    loop, link, hook, said, clock = lost_loop(
        [(100.2, 100.2 + 3.0 + 3 * P)], silence_limit=1.0, reconnect_s=2.0
    )
    with pytest.raises(LinkError, match="for 3 s"):
        loop.run(max_seconds=6.0)
    first_brake = next(t for c, seq, t in link.sent if seq == -1)
    assert 3.0 < clock.t - first_brake <= 3.0 + P + EPS and len(said) == 1  # a cycle past it


def test_no_reconnect_time_gives_up_at_the_silence_limit_as_before():
    loop, link, hook, said, clock = lost_loop([(0.0, 1e9)], silence_limit=5.0, reconnect_s=0.0)
    loop.cycle()
    clock.t += 5.0
    loop.cycle()
    clock.t += EPS
    with pytest.raises(LinkError, match="for 5 s$"):
        loop.cycle()
    assert said == []


def test_a_controller_replaced_by_another_is_not_kept_waiting():
    loop, link, hook, said, clock = lost_loop([(0.0, 1e9)], silence_limit=2.0)
    link.replaced = True  # the robot side said another controller took over
    loop.cycle()
    clock.t += 2.0 + EPS
    with pytest.raises(LinkError, match="took over"):
        loop.cycle()
    assert said == [] and hook.abandoned == 0


def test_the_observer_sees_each_answered_cycle_after_its_command_untimed():
    """The live view's hook: once per answered frame, after the send, with the loop; its own
    time is not the cycle's compute (the publisher only keeps references)."""
    seen = []
    clock = FakeClock()

    def observer(frame, world, cmd, loop):
        seen.append((frame.sensor.seq, cmd, len(link.sent), loop))
        clock.work(0.01)

    loop, link, ctl, clock = make_loop(clock, lockstep=True, observer=observer)
    st = loop.run(max_cycles=20)
    assert [s[0] for s in seen] == [seq for _, seq, _ in link.sent] == list(range(1, 21))
    assert all(n == i + 1 for i, (_, _, n, _) in enumerate(seen))  # the command went first
    assert all(s[3] is loop and s[1] == DriveCommand(1.0, 0.0) for s in seen)
    assert all(c == pytest.approx(0.001, abs=1e-9) for c in st.compute)
