"""Tribots: a behaviour-based controller for a holonomic RoboCup middle-size robot.

The reference model of robot, ball and contact lives in :mod:`tribots.core.model`; the simulator
that implements it is the :mod:`sim` package; the command line is :mod:`tribots.cli`.
"""

__version__ = "0.1.0"
