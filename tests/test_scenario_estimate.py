"""The scenario runner on the world model's estimate: behaviours run on what the filters make
of the simulator's sensor frames, and score next to the truth."""

from behaviours.trees import catch_alone
from sim import get_preset
from tribots.evaluation.scenario import EstimateSource, TruthSource, run_scenarios


def _score(preset_name, source, cases=60):
    preset = get_preset(preset_name)
    return run_scenarios(
        lambda: catch_alone(preset),
        preset,
        cases,
        seed=11,
        source=source,
    )


def test_clean_estimate_scores_close_to_the_truth():
    truth = _score("lattice", TruthSource)
    est = _score("lattice", lambda: EstimateSource(noisy=False, seed=1))
    assert est.source == "estimate" and truth.source == "truth"
    assert truth.intercept > 0.8
    assert est.intercept >= truth.intercept - 0.1


def test_world_model_compensates_the_delay_preset():
    # catch on the world model's prediction to command time does about as well as on the
    # truth predicted through the commands in flight, and far better than on the old truth
    own = _score("delay", TruthSource)
    est = _score("delay", lambda: EstimateSource(noisy=False, seed=1))
    uncompensated = _score("delay", lambda: TruthSource(compensate=False))
    assert est.intercept >= own.intercept - 0.1
    assert est.intercept > uncompensated.intercept + 0.2


def test_noisy_estimate_is_repeatable():
    a = _score("lattice", lambda: EstimateSource(noisy=True, seed=3), cases=20)
    b = _score("lattice", lambda: EstimateSource(noisy=True, seed=3), cases=20)
    assert a.outcomes == b.outcomes


class _SeenBall(EstimateSource):
    """The estimate, remembering the ball's estimated position at each episode's 4th cycle."""

    def __init__(self, seen: list, **kw) -> None:
        super().__init__(**kw)
        self.seen = seen

    def world(self, episode):
        w = super().world(episode)
        if episode.cycle == 3:
            self.seen.append((w.ball.x, w.ball.y))
        return w


def test_each_episode_gets_its_own_sensor_noise_and_a_run_repeats_them():
    """The same start three times: the noisy estimate differs from episode to episode (the
    noise is seeded by the episode's number), and a second run sees the same three."""
    import numpy as np

    from sim import make_cases

    preset = get_preset("lattice")
    start = make_cases(preset, 1, seed=11)[0]
    runs = []
    for _ in range(2):
        seen: list = []
        run_scenarios(
            lambda: catch_alone(preset),
            preset,
            np.stack([start, start, start]),
            source=lambda seen=seen: _SeenBall(seen, noisy=True, seed=3),
        )
        runs.append(seen)
    assert len(runs[0]) == 3 and len(set(runs[0])) == 3
    assert runs[0] == runs[1]
