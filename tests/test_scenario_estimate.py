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
