"""The bottom layer: what every other package shares.

Message types (:mod:`~tribots.core.types`), the state-row layout (:mod:`~tribots.core.state`),
the reference model's constants and motion law (:mod:`~tribots.core.model`), the MDP
(:mod:`~tribots.core.mdp`), function maps and policy files (:mod:`~tribots.core.approx`,
:mod:`~tribots.core.policyfile`: what a behaviour needs to play a learned policy), the
hand-coded steering kernels (:mod:`~tribots.core.steering`) and the prediction through the
commands in flight (:mod:`~tribots.core.latency`). It imports nothing of the project above it.
"""
