"""A try for issue 11 that did not pay: fitted Q iteration on the lattice map's nodes.

Every node of the map (robot facing the ball, as ``tribots train --mode transition`` starts
its transitions) is rolled out once per action on the reference model; then value iteration
runs to a fixed point (a node's value is its own weight, so each sweep sets it exactly).
Greedy on ``lattice`` it intercepts 6.6% of 5,000 standard cases: only 0.03% of node-action
pairs intercept, so the reward reaches few weights.

    python docs/experiments/fitted_q_nodes.py paper 150 5000   # layout, sweeps, test cases
"""

import math
import sys
import time

import numpy as np
from numba import njit

from sim import get_preset, score_policy
from sim.physics import physics_step
from tribots.core.approx import features
from tribots.core.mdp import (
    FAIL_VALUE,
    GAMMA,
    INTERCEPT_REWARD,
    N_ACTIONS,
    STATE_DIM,
    STEP_REWARD,
    action_acceleration,
    canonical_state,
    row_mdp_state,
)
from tribots.core.model import clip_acceleration
from tribots.core.state import INTERCEPT, RUNNING, STATE_SIZE
from tribots.learning.batch_policy import LearnedPolicy
from tribots.learning.layouts import map_spec
from tribots.learning.qlearn import state_row_from_mdp
from tribots.learning.train import working_area


@njit(cache=True)
def transitions(
    kind, knots, counts, strides, n_rows, v_max, hold, x_lo, x_hi, y_max, mirror, sidx, sw, term
):
    m = STATE_DIM + 1
    x = np.empty(STATE_DIM)
    row = np.empty(STATE_SIZE)
    idx = np.empty(m, dtype=np.int64)
    w = np.empty(m)
    dim = counts.shape[0]
    for r in range(n_rows):
        for a in range(N_ACTIONS):
            for d in range(dim):
                i = (r // strides[d]) % (counts[d] - (1 if kind == 0 else 0))
                x[d] = 0.5 * (knots[d, i] + knots[d, i + 1]) if kind == 0 else knots[d, i]
            state_row_from_mdp(x, row)
            ax, ay = action_acceleration(a, 1.0, 0.0)
            ax, ay = clip_acceleration(ax, ay)
            o = RUNNING
            for _ in range(hold):
                o = physics_step(row, ax, ay, v_max)
                if o != RUNNING:
                    break
            if o == INTERCEPT:
                term[r, a] = STEP_REWARD + INTERCEPT_REWARD
                continue
            if o != RUNNING:
                term[r, a] = FAIL_VALUE
                continue
            row_mdp_state(row, x)
            if x[0] < x_lo or x[0] > x_hi or abs(x[1]) > y_max:
                term[r, a] = FAIL_VALUE
                continue
            if mirror == 1:
                canonical_state(x)
            k = features(kind, x, knots, counts, strides, idx, w)
            term[r, a] = np.nan
            for j in range(m):
                sidx[r, a, j] = idx[j] if j < k else 0
                sw[r, a, j] = w[j] if j < k else 0.0


@njit(cache=True)
def sweep(W, sidx, sw, term, n_iter):
    n_rows, n_a, m = sw.shape
    V = np.empty(n_rows)
    delta = 0.0
    for _ in range(n_iter):
        for r in range(n_rows):
            best = W[r, 0]
            for a in range(1, n_a):
                if W[r, a] > best:
                    best = W[r, a]
            V[r] = best
        delta = 0.0
        for r in range(n_rows):
            for a in range(n_a):
                t = term[r, a]
                if math.isnan(t):
                    v = 0.0
                    for j in range(m):
                        v += sw[r, a, j] * V[sidx[r, a, j]]
                    t = STEP_REWARD + GAMMA * v
                d = abs(t - W[r, a])
                if d > delta:
                    delta = d
                W[r, a] = t
    return delta


def main(layout, iters, cases):
    preset = get_preset("lattice")
    spec = map_spec(preset, "lattice", layout)
    qm = spec.build()
    x_lo, x_hi, y_max = working_area(preset)
    n = qm.W.shape[0]
    m = STATE_DIM + 1
    sidx = np.zeros((n, N_ACTIONS, m), dtype=np.int64)
    sw = np.zeros((n, N_ACTIONS, m))
    term = np.zeros((n, N_ACTIONS))
    t0 = time.time()
    transitions(
        qm.kind,
        qm.knots,
        qm.counts,
        qm.strides,
        n,
        preset.v_max,
        24,
        x_lo,
        x_hi,
        y_max,
        1,
        sidx,
        sw,
        term,
    )
    ends, hits = np.mean(~np.isnan(term)), np.mean(term > 100)
    print(f"transitions {time.time() - t0:.1f} s; ending {ends:.3f}; intercepting {hits:.5f}")
    qm.W[:] = 0.0
    for k in range(0, iters, 25):
        d = sweep(qm.W, sidx, sw, term, 25)
        f = score_policy(LearnedPolicy(qm, True, "fqi"), preset, cases, 2006).to_dict()
        print(f"{k + 25} sweeps: change {d:.4f}, intercept {f['intercept']}", flush=True)
    return qm


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
