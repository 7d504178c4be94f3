"""A learned intercept policy: a Q-function map played greedily, each action held 0.24 s."""

import numpy as np

from sim.presets import Preset
from tribots.approx import FunctionMap
from tribots.model import ACTION_CYCLES
from tribots.qlearn import greedy_actions


class LearnedPolicy:
    """Greedy policy of a Q-function over the MDP state, for the batch scorer.

    Decides every ``ACTION_CYCLES`` control cycles, as in training, and repeats the world-frame
    acceleration in between.
    """

    def __init__(self, qmap: FunctionMap, mirror: bool, name: str = "learned") -> None:
        self.qmap = qmap
        self.mirror = bool(mirror)
        self.name = name
        self._out = np.zeros((0, 2))

    def reset(self, preset: Preset, n: int) -> None:
        self._out = np.zeros((n, 2))

    def act(self, obs: np.ndarray, active: np.ndarray, cycle: int) -> np.ndarray:
        if cycle % ACTION_CYCLES == 0:
            m = self.qmap
            greedy_actions(
                m.kind, m.knots, m.counts, m.strides, m.W, int(self.mirror), obs, active, self._out
            )
        return self._out
