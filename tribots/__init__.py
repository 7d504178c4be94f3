"""Tribots: a behaviour-based controller for a holonomic RoboCup middle-size robot.

Inside, one sub-package per job, in layers (``docs/architecture.md``): :mod:`tribots.core`
(what every package shares), :mod:`tribots.learning`, :mod:`tribots.runtime` (the 40 ms
controller), :mod:`tribots.evaluation`, :mod:`tribots.benchmarks` and :mod:`tribots.cli` on
top. The simulator is the :mod:`sim` package.
"""

__version__ = "0.2.0"
