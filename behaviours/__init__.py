"""Behaviours: the behaviour contract, arbitrators, hand-coded and learned behaviours, plug-ins.

* :mod:`behaviours.base` -- the contract (:class:`Behaviour`), decision traces, input checks
* :mod:`behaviours.arbitrator` -- :class:`PriorityArbitrator` (arbitrators nest)
* :mod:`behaviours.handcoded` -- stop, approach a still ball, chase, catch, face the ball
* :mod:`behaviours.learned` -- :class:`LearnedIntercept`, a Q-learned policy file
* :mod:`behaviours.registry` -- types by name: built-ins and ``tribots.behaviours`` plug-ins
* :mod:`behaviours.config` -- trees as TOML files (:func:`load_tree`)
* :mod:`behaviours.display` -- a tree and its decision as ASCII

Ticking a tree each control cycle::

    root = load_tree()              # the default tree, or load_tree("my-tree.toml")
    cmd = root.command(world)       # WorldState -> DriveCommand
    root.sent(cmd, world)           # tell the behaviours what was sent
    print("\\n".join(root.last_trace.lines()))
"""

from behaviours.arbitrator import Option, PriorityArbitrator
from behaviours.base import Behaviour, Passed, Trace
from behaviours.config import ConfigError, load_config, load_tree
from behaviours.handcoded import ApproachStillBall, CatchIntercept, ChaseBall, FaceBall, Stop
from behaviours.learned import LearnedIntercept

__all__ = [
    "ApproachStillBall",
    "Behaviour",
    "CatchIntercept",
    "ChaseBall",
    "ConfigError",
    "FaceBall",
    "LearnedIntercept",
    "Option",
    "Passed",
    "PriorityArbitrator",
    "Stop",
    "Trace",
    "load_config",
    "load_tree",
]
