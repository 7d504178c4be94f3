"""Behaviours: the behaviour contract, arbitrators, hand-coded and learned behaviours, plug-ins.

* :mod:`behaviours.base` -- the contract (:class:`Behaviour`), decision traces, input checks
* :mod:`behaviours.arbitration` -- the :class:`Arbitrator` base: the decision steps every kind
  shares (commitment, verification, fallbacks, failure isolation)
* :mod:`behaviours.arbitrator` -- :class:`PriorityArbitrator` (arbitrators nest)
* :mod:`behaviours.cost_arbitrator` -- :class:`CostArbitrator`, the cheapest applicable option
* :mod:`behaviours.random_arbitrator` -- :class:`RandomArbitrator`, a seeded weighted draw
* :mod:`behaviours.failures` -- a behaviour that raises is a failed check, counted and logged
* :mod:`behaviours.verification` -- the command verifiers (default: finite, within limits)
* :mod:`behaviours.ticker` -- :class:`TreeTicker`, what ticks a root each control cycle
* :mod:`behaviours.handcoded` -- stop, approach a still ball, chase, face the ball
* :mod:`behaviours.catch` -- :class:`CatchIntercept`, the ``catch`` planner as a behaviour
* :mod:`behaviours.learned` -- :class:`LearnedIntercept`, a Q-learned policy file
* :mod:`behaviours.registry` -- types by name: built-ins and ``tribots.behaviours`` plug-ins
* :mod:`behaviours.config` -- trees as TOML files (:func:`load_tree`)
* :mod:`behaviours.display` -- a tree and its decision as ASCII
* :mod:`behaviours.testing` -- test doubles for plug-in authors (``Scripted``)

Ticking a tree each control cycle::

    ticker = TreeTicker(load_tree())  # the default tree, or load_tree("my-tree.toml")
    cmd = ticker.tick(world)          # WorldState -> DriveCommand
    print("\\n".join(ticker.trace.lines()))
"""

from behaviours.arbitration import Arbitrator
from behaviours.arbitrator import Option, PriorityArbitrator
from behaviours.base import Behaviour, Passed, Trace
from behaviours.catch import CatchIntercept
from behaviours.config import ConfigError, load_config, load_tree
from behaviours.cost_arbitrator import CostArbitrator
from behaviours.handcoded import ApproachStillBall, ChaseBall, FaceBall, Stop
from behaviours.learned import LearnedIntercept
from behaviours.random_arbitrator import RandomArbitrator
from behaviours.ticker import FORCED_STOP, TreeTicker

__all__ = [
    "ApproachStillBall",
    "Arbitrator",
    "Behaviour",
    "CatchIntercept",
    "ChaseBall",
    "ConfigError",
    "CostArbitrator",
    "FORCED_STOP",
    "FaceBall",
    "LearnedIntercept",
    "Option",
    "Passed",
    "PriorityArbitrator",
    "RandomArbitrator",
    "Stop",
    "Trace",
    "TreeTicker",
    "load_config",
    "load_tree",
]
