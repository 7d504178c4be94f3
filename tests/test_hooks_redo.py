"""The episode hook when the link is lost: the episode under way is run again, never scored;
a restarted simulator (a new session, frames of no reset of ours) is noticed without the
loop's help; a reset lost with the link is sent again when it is back."""

from collections import Counter
from dataclasses import dataclass

from drivers.protocol import CaseRef
from tribots.core.types import SensorFrame
from tribots.evaluation.hooks import ScenarioHook, Start


@dataclass
class Ep:
    reset_seq: int
    outcome: str = "running"
    time: float = 0.0
    cycle: int = 0


@dataclass
class Frame:
    episode: Ep
    sensor: SensorFrame = SensorFrame(0, 0.0, (0, 0, 0), (0, 0, 0), None)
    truth: object = None


class FakeDriver:
    """Answers each reset at once with the new episode's frame, unless ``quiet``."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter(welcome=1)
        self.seq = 0
        self.quiet = False
        self.last_error = None
        self._answer: Frame | None = None

    @property
    def stale(self) -> bool:
        return self.quiet

    def reset(self, state=None, case=None):
        self.seq += 1
        self._answer = None if self.quiet else Frame(Ep(self.seq))
        return self.seq

    def poll(self, timeout: float = 0.0):
        f, self._answer = self._answer, None
        return f


def hook(n: int = 3) -> tuple[ScenarioHook, FakeDriver]:
    d = FakeDriver()
    starts = [Start(f"case {i}", case=CaseRef(1, n, i)) for i in range(n)]
    return ScenarioHook(d, starts, max_cycles=100), d


def test_a_restarted_simulator_has_the_cut_episode_run_again():
    h, d = hook()
    f, new = h.on_frame(Frame(Ep(-1)))
    assert new and h.current.index == 0
    h.on_frame(Frame(Ep(1)))  # running
    assert h.on_frame(Frame(Ep(1, "intercept", 1.2))) == (Frame(Ep(2)), True)
    assert h.current.index == 1
    # a frame of an older episode in the same session: waited through, nothing redone
    assert h.on_frame(Frame(Ep(1, "intercept"))) == (None, False) and h.abandoned == 0
    # the simulator restarted: a new welcome, frames of no reset of ours
    d.counts["welcome"] += 1
    f, new = h.on_frame(Frame(Ep(-1)))
    assert new and f.episode.reset_seq == 3 and h.current.index == 1 and h.abandoned == 1
    assert [r["index"] for r in h.results] == [0]  # the cut one is not scored


def test_the_loop_abandoning_an_episode_and_a_reset_lost_with_the_link():
    h, d = hook()
    h.on_frame(Frame(Ep(-1)))
    h.abandon()  # the loop: the link is lost
    assert h.abandoned == 1 and h.current is None
    d.quiet = True  # the reset goes out but nothing answers: no error, tried again later
    assert h.on_frame(Frame(Ep(1))) == (None, False) and h.current is None
    d.quiet = False
    f, new = h.on_frame(Frame(Ep(1)))
    assert new and h.current.index == 0 and h.abandoned == 1
