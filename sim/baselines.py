"""Hand-coded baselines: ``naive`` (the paper's reference strategy) and ``catch``.

``naive`` is defined exactly by the spec so that its figures compare anywhere. ``catch`` is
our own interceptor; it is the bar the learned policy is held against.
"""

import math

import numpy as np
from numba import njit

from sim.policies import register_policy
from sim.presets import Preset
from sim.state import BX, BY, RVX, RVY, RX, RY
from tribots.model import A_MAX, PHYSICS_DT


@njit(cache=True)
def naive_kernel(obs: np.ndarray, active: np.ndarray, v_max: float, out: np.ndarray) -> None:
    """Drive at ``v_max`` straight at the ball's current centre.

    Desired velocity ``v_max`` towards the ball; acceleration ``(v_des - v) / dt`` clipped to
    ``A_MAX``, held for the cycle (``dt`` is the physics step, as the spec defines it).
    """
    for i in range(obs.shape[0]):
        if not active[i]:
            out[i, 0] = 0.0
            out[i, 1] = 0.0
            continue
        dx = obs[i, BX] - obs[i, RX]
        dy = obs[i, BY] - obs[i, RY]
        d = math.sqrt(dx * dx + dy * dy)
        if d > 0.0:
            vdx = v_max * dx / d
            vdy = v_max * dy / d
        else:
            vdx = 0.0
            vdy = 0.0
        ax = (vdx - obs[i, RVX]) / PHYSICS_DT
        ay = (vdy - obs[i, RVY]) / PHYSICS_DT
        a = math.sqrt(ax * ax + ay * ay)
        if a > A_MAX:
            ax *= A_MAX / a
            ay *= A_MAX / a
        out[i, 0] = ax
        out[i, 1] = ay


class NaivePolicy:
    """The paper's reference strategy: full speed at the ball."""

    name = "naive"

    def __init__(self) -> None:
        self._v_max = 0.0
        self._out = np.zeros((0, 2))

    def reset(self, preset: Preset, n: int) -> None:
        self._v_max = preset.v_max
        self._out = np.zeros((n, 2))

    def act(self, obs: np.ndarray, active: np.ndarray, cycle: int) -> np.ndarray:
        naive_kernel(obs, active, self._v_max, self._out)
        return self._out


register_policy("naive", NaivePolicy)
