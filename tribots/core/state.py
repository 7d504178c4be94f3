"""Column layout of a state row of the reference model (robot, ball), and episode outcomes.

One episode's state is a row of ``STATE_SIZE`` float64 values in the world frame. The ball's
direction of motion is kept as a unit vector beside its speed so that a stopped ball still
has the direction it rolled in (the MDP frame is aligned with it).
"""

RX, RY = 0, 1
"""Robot centre position (m)."""
RVX, RVY = 2, 3
"""Robot velocity (m/s)."""
HEADING, OMEGA = 4, 5
"""Robot heading (rad, in [-pi, pi)) and heading rate (rad/s)."""
BX, BY = 6, 7
"""Ball centre position (m)."""
BUX, BUY = 8, 9
"""Unit vector of the ball's direction of motion."""
BSPEED = 10
"""Ball speed (m/s, >= 0)."""
STATE_SIZE = 11

COLUMNS = ("rx", "ry", "rvx", "rvy", "heading", "omega", "bx", "by", "bux", "buy", "bspeed")

# Outcome codes of an episode.
RUNNING = 0
INTERCEPT = 1
"""A front-face touch with a relative speed of at most 0.6 m/s."""
CONTACT = 2
"""Any other touch (bumped with the face too hard, or touched with the side or back)."""
TIMEOUT = 3
"""No touch within the episode's time limit."""
OUTCOME_NAMES = ("running", "intercept", "contact", "timeout")

__all__ = [
    "RX",
    "RY",
    "RVX",
    "RVY",
    "HEADING",
    "OMEGA",
    "BX",
    "BY",
    "BUX",
    "BUY",
    "BSPEED",
    "STATE_SIZE",
    "COLUMNS",
    "RUNNING",
    "INTERCEPT",
    "CONTACT",
    "TIMEOUT",
    "OUTCOME_NAMES",
]
