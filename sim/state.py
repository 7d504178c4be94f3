"""The simulator's state rows: the layout is defined in :mod:`tribots.state` and shared with
learning and the behaviours; re-exported here for the simulator's modules."""

from tribots.state import *  # noqa: F403
from tribots.state import __all__  # noqa: F401
