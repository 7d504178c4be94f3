"""The fake robot's backend: the real :class:`~drivers.robot.hardware.HardwareBackend` and
:class:`~drivers.robot.serialboard.SerialMotorBoard` (pyserial, the line protocol) on a fake
motor board behind a pseudo-terminal, with a localisation read from a fake world.

Served by the real bridge (from the repository's root)::

    python -m drivers.robot --robot examples/fake_robot/robot.toml \\
        --backend examples.fake_robot.robot:make_backend --endpoint tcp://127.0.0.1:5599

The pieces, each replaced in turn on a real robot (README, "On a real robot"):

====================  ==========================================  ==========================
piece                 here                                        on your robot
====================  ==========================================  ==========================
motor board           ``drivers.robot.fakeboard.PtyBoard``        the board on [board] port
serial line           ``SerialMotorBoard`` (unchanged)            the same
localisation          ``world.TruthLocalisation``                 your vision
kinematics, limits    ``robot.toml``                              your measured robot.toml
====================  ==========================================  ==========================
"""

import logging
import os
from dataclasses import replace

from drivers.robot.description import RobotDescription, hardware_backend
from drivers.robot.fakeboard import PtyBoard
from drivers.robot.hardware import HardwareBackend
from drivers.robot.serialboard import SerialMotorBoard
from examples.fake_robot.world import FakeWorld, TruthLocalisation

log = logging.getLogger("fake_robot")


class FakeRobot(HardwareBackend):
    """A HardwareBackend that also owns its fake board and world, and says how they did."""

    pty: PtyBoard
    world: FakeWorld

    def close(self) -> None:
        super().close()
        board = self.board
        assert isinstance(board, SerialMotorBoard)
        log.info("fake robot: serial line %s", board.stats())
        log.info("fake robot: fake board %s", dict(self.pty.board.counts))
        log.info("fake robot: balls %s", dict(self.world.counts))
        board.close()
        self.pty.hang_up()


def make_backend(robot: RobotDescription) -> FakeRobot:
    """The fake robot of ``robot`` (its [board] port is replaced by the fake board's pty)."""
    if robot.board is None:
        raise ValueError(f"{robot.source}: board: the fake robot needs a [board] table")
    pty = PtyBoard()
    try:
        board = SerialMotorBoard.from_connection(replace(robot.board, port=pty.port))
        seed = int(os.environ.get("TRIBOTS_FAKE_ROBOT_SEED", "2006"))
        # the world reads the wheels as they turn (the fake board's state), not as reported
        world = FakeWorld(lambda: pty.board.speeds, robot.kinematics, seed=seed)
        backend = hardware_backend(robot, board, TruthLocalisation(world), cls=FakeRobot)
    except BaseException:
        pty.hang_up()
        raise
    backend.pty, backend.world = pty, world
    log.info("fake robot: motor board on %s (%s), pose and ball from the fake world",
             pty.port, board.board_version)  # fmt: skip
    return backend
