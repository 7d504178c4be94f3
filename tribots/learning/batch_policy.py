"""A learned intercept policy: a Q-function map played greedily, or planning ``lookahead``
actions ahead on the model (:mod:`tribots.core.planner`), each action held 0.24 s."""

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from tribots.core.approx import FunctionMap, features, q_values
from tribots.core.constants import ACTION_CYCLES
from tribots.core.latency import CommandsInFlight
from tribots.core.mdp import (
    N_ACTIONS,
    STATE_DIM,
    action_acceleration,
    canonical_state,
    greedy_action,
    mirror_action,
    row_mdp_state,
)
from tribots.core.planner import Planner, check_lookahead
from tribots.core.state import BUX, BUY

if TYPE_CHECKING:
    from sim.presets import Preset
    from tribots.core.policyfile import PolicyFile


class LearnedPolicy:
    """Greedy policy of a Q-function over the MDP state, for the batch scorer.

    Decides every ``ACTION_CYCLES`` control cycles, as in training, and repeats the world-frame
    acceleration in between. With ``compensate`` it decides on the state predicted, through the
    commands it has issued, to the time its command takes effect (the preset's delays). With
    ``lookahead`` K > 0 it plans K actions ahead on the model from that state, the map at the
    leaves; K = 0 is greedy.
    """

    def __init__(
        self,
        qmap: FunctionMap,
        mirror: bool,
        name: str = "learned",
        compensate: bool = False,
        lookahead: int = 0,
    ) -> None:
        self.qmap = qmap
        self.mirror = bool(mirror)
        self.compensate = bool(compensate)
        self.lookahead = check_lookahead(lookahead)
        self.name = name if self.lookahead == 0 else f"{name} lookahead {self.lookahead}"
        self._planner: Planner | None = None
        self._out = np.zeros((0, 2))
        self._v_max = 0.0
        self._in_flight = CommandsInFlight(0, 0, 0)
        self._pred = np.zeros((0, 0))

    @classmethod
    def from_file(
        cls, pf: "PolicyFile", name: str | None = None, lookahead: int = 0
    ) -> "LearnedPolicy":
        """The policy a policy file holds, played as it was trained (``lookahead`` 0) or
        planning on it."""
        return cls(
            pf.qmap, pf.mirror, name or pf.meta.get("name", "learned"), pf.compensate, lookahead
        )

    def reset(self, preset: "Preset", n: int) -> None:
        self._out = np.zeros((n, 2))
        self._v_max = preset.v_max
        if self.compensate:
            delays = (preset.command_delay_cycles, preset.observation_delay_cycles)
        else:
            delays = (0, 0)
        self._in_flight = CommandsInFlight(n, *delays)
        if self.lookahead:
            self._planner = Planner(self.qmap, self.mirror, preset.v_max, self.lookahead)

    def act(self, obs: np.ndarray, active: np.ndarray, cycle: int) -> np.ndarray:
        in_flight = self._in_flight
        if cycle % ACTION_CYCLES == 0:
            m = self.qmap
            state = obs
            if in_flight.depth:
                if self._pred.shape != obs.shape:
                    self._pred = np.empty_like(obs)
                in_flight.predict(obs, active, self._v_max, self._pred)
                state = self._pred
            if self._planner is not None:
                self._planner.plan_batch(state, active, self._out)
            else:
                greedy_actions(
                    m.kind,
                    m.knots,
                    m.counts,
                    m.strides,
                    m.W,
                    int(self.mirror),
                    state,
                    active,
                    self._out,
                )
        in_flight.issued(self._out)
        return self._out


@njit(cache=True)
def greedy_actions(
    kind: int,
    knots: np.ndarray,
    counts: np.ndarray,
    strides: np.ndarray,
    W: np.ndarray,
    mirror: int,
    obs: np.ndarray,
    active: np.ndarray,
    out: np.ndarray,
) -> None:
    """World-frame accelerations of the greedy action for every active observation row."""
    m = STATE_DIM + 1
    idx = np.empty(m, dtype=np.int64)
    w = np.empty(m, dtype=np.float64)
    x = np.empty(STATE_DIM)
    q = np.empty(N_ACTIONS)
    for i in range(obs.shape[0]):
        if not active[i]:
            out[i, 0] = 0.0
            out[i, 1] = 0.0
            continue
        row_mdp_state(obs[i], x)
        mirrored = canonical_state(x) if mirror == 1 else False
        k = features(kind, x, knots, counts, strides, idx, w)
        q_values(W, idx, w, k, q)
        a = greedy_action(q)
        if mirrored:
            a = mirror_action(a)
        out[i, 0], out[i, 1] = action_acceleration(a, obs[i, BUX], obs[i, BUY])
