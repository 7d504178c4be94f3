"""The world model: frames in, a latency-compensated ``WorldState`` out.

A frame describes the world at the time it was taken, which is already ``observation_age``
old when it arrives, and the command decided from it acts ``command_dead_time`` later still.
So the filters run at the frames' times, and :meth:`WorldModel.estimate` predicts both to the
moment the next command takes effect, moving the robot with the commands already issued but
not yet acting (the controller tells the model about each command it sends). This is what the
Tribots controller did with its drive-vector delay.

Bad input (non-finite or absurdly large values, a frame older than the last one, a repeated
sequence number, a malformed command) is dropped and counted, never raised: the counters are
in ``WorldState.info``.
"""

import math

from tribots.core.types import BallState, DriveCommand, RobotState, SensorFrame, WorldState
from worldmodel.ball import CONFIRMED, BallFilter
from worldmodel.command_log import CommandLog
from worldmodel.config import WorldModelConfig
from worldmodel.robot import RobotFilter

_COUNTERS = (
    "frames",
    "dropped_malformed",
    "dropped_nonfinite",
    "dropped_duplicate_seq",
    "dropped_old",
    "frames_lost",
    "no_pose",
    "ball_missed",
)


LIMIT = 1e6
"""Largest magnitude of any number in a frame (m, m/s, rad, s); beyond it a value is garbage
that would overflow the covariances (a squared 1e300 is infinite)."""


def _finite(v: tuple[float, ...]) -> bool:
    # a sum is finite only if every term is; the limit keeps the squares finite as well
    return math.isfinite(sum(v)) and max(map(abs, v)) < LIMIT


class WorldModel:
    """Ball and robot filters with latency compensation; one instance per robot.

    Per control cycle: :meth:`observe` the newest frame, :meth:`estimate` the world for the
    decision, then :meth:`command_issued` with the command sent.
    """

    def __init__(self, config: WorldModelConfig | None = None) -> None:
        self.cfg = config or WorldModelConfig()
        self.ball = BallFilter(self.cfg)
        self.robot = RobotFilter(self.cfg)
        self.commands = CommandLog(self.cfg)
        self.counters = dict.fromkeys(_COUNTERS, 0)
        self.last_seq: int | None = None
        self.last_t = -math.inf
        """Time of the last accepted frame."""
        self.motors_stopped = False

    def observe(self, frame: SensorFrame) -> bool:
        """Fold in one frame; False if it was dropped (and counted)."""
        c = self.counters
        try:
            seq, t = int(frame.seq), float(frame.t)
            if len(frame.odometry) != 3:
                raise ValueError("odometry needs 3 values")
            if frame.robot_pose is not None and len(frame.robot_pose) != 3:
                raise ValueError("a pose needs 3 values")
            if frame.ball is not None and len(frame.ball) != 2:
                raise ValueError("a ball needs 2 values")
            # unpacked rather than tuple(map(float, ...)), which leaves the garbage collector's
            # count one higher each time: collections would come sooner and in the update
            ox, oy, ow = frame.odometry
            odo = (float(ox), float(oy), float(ow))
            pose = z = None
            if frame.robot_pose is not None:
                px, py, ph = frame.robot_pose
                pose = (float(px), float(py), float(ph))
            if frame.ball is not None:
                bx, by = frame.ball
                z = (float(bx), float(by))
            stopped = bool(frame.motors_stopped)
        except (AttributeError, TypeError, ValueError, OverflowError):
            c["dropped_malformed"] += 1
            return False
        # one check of all the values: any bad one drops the frame
        if not abs(t) < 1e3 * LIMIT or not _finite(odo + (pose or ()) + (z or ())):
            c["dropped_nonfinite"] += 1
            return False
        if self.last_seq is not None and seq <= self.last_seq:
            c["dropped_duplicate_seq"] += 1
            return False
        if t <= self.last_t:
            c["dropped_old"] += 1
            return False
        if self.last_seq is not None:
            c["frames_lost"] += seq - self.last_seq - 1
        self.last_seq, self.last_t = seq, t
        self.motors_stopped = stopped
        c["frames"] += 1

        # robot first: the ball's measurement noise depends on the distance from it
        bf, rf = self.ball, self.robot
        pos = None
        if rf.ready:
            pos = rf.step(t, self.commands, pose, odo)
        elif pose is not None:
            rf.start(t, pose, odo)
            pos = rf.position()
        if pose is None:
            c["no_pose"] += 1
        self.commands.forget_before(t)

        bf.predict(t)
        if z is None:
            c["ball_missed"] += 1
            bf.update(None, 0.0)
        else:
            if pos is not None:
                dist = math.hypot(z[0] - pos[0], z[1] - pos[1])
            else:
                dist = self.cfg.ball_fallback_distance
            bf.update(z, self.cfg.ball_sigma + self.cfg.ball_sigma_per_m * dist)
        return True

    def command_issued(self, cmd: DriveCommand, t: float) -> bool:
        """Tell the model that ``cmd`` was sent at ``t`` (it acts ``command_dead_time`` later).

        False if the command was dropped: non-finite, or issued before the previous one.
        """
        return self.commands.add(cmd, t)

    def now(self) -> float:
        """The controller's "now" as the frames imply it: last frame time + observation age."""
        return self.last_t + self.cfg.observation_age

    def estimate(self, t_now: float | None = None) -> WorldState:
        """The world at ``t_now + command_dead_time``, when a command decided now takes effect.

        ``t_now`` defaults to :meth:`now`. Before the first pose the robot is unknown: the
        state is at the origin and stale.
        """
        cfg, bf, rf = self.cfg, self.ball, self.robot
        if t_now is None or not abs(t_now) < 1e3 * LIMIT:
            t_now = self.now()
        target = t_now + cfg.command_dead_time
        ball_state = ball_cov = None
        aim = None
        if bf.status == CONFIRMED:
            # the orientation controller aims at the ball from the frame's time on
            aim, (bx, by, bvx, bvy), ball_cov = bf.prediction(target)
            ball_state = BallState(bx, by, bvx, bvy)
        if rf.ready:
            s, robot_cov = rf.predicted_state(target, self.commands, aim)
            robot = RobotState(s[0], s[1], s[2], s[3], s[4], s[5])
        else:
            robot = RobotState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            robot_cov = None
        stale = not rf.ready or self.motors_stopped or not t_now - self.last_t <= cfg.stale_after
        info = dict(self.counters)
        info.update(
            frame_t=self.last_t,
            horizon=target - self.last_t,
            ball_track=bf.status,
            ball_track_age=(bf.t - bf.t_start) if bf.status != "none" else 0.0,
            ball_missed_in_row=bf.missed,
            ball_gated=bf.gated,
            ball_tracks_started=bf.started,
            ball_tracks_lost=bf.lost,
            commands=self.commands.accepted,
            commands_dropped=self.commands.dropped,
        )
        return WorldState(
            t=target,
            robot=robot,
            ball=ball_state,
            robot_cov=robot_cov,
            ball_cov=ball_cov,
            stale=stale,
            info=info,
        )
