"""World model: Kalman filters that turn sensor frames into a latency-compensated WorldState.

Use::

    wm = WorldModel(WorldModelConfig.for_preset(preset))   # or WorldModelConfig(...)
    wm.observe(frame)                 # each SensorFrame, in order
    ws = wm.estimate(t_now)           # the world when a command decided now takes effect
    wm.command_issued(cmd, t_now)     # each DriveCommand sent
"""

from worldmodel.ball import BallFilter, roll
from worldmodel.command_log import CommandLog
from worldmodel.config import WorldModelConfig
from worldmodel.model import WorldModel
from worldmodel.robot import RobotFilter

__all__ = ["BallFilter", "CommandLog", "RobotFilter", "WorldModel", "WorldModelConfig", "roll"]
