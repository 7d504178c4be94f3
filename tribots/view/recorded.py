"""A recorded run for the view (``tribots replay LOG --view``): the log's frames re-run through
its controller as ``tribots replay`` does (:func:`drivers.replay.replay`: the same episodes,
the same frames fed), one :class:`~tribots.view.snapshot.Snapshot` per step -- the tree, its
trace, the world model's estimate, all of the re-run -- beside what the log itself recorded
for that frame (its decision record and the command sent), so the page can show where the
two differ."""

from typing import Any

from drivers import protocol as P
from drivers.record import read_log
from drivers.replay import ReplayReport, replay
from tribots.core.types import DriveCommand, SensorFrame, WorldState
from tribots.view.snapshot import Snapshot

__all__ = ["MAX_FRAMES", "Recorded", "load_recorded"]

MAX_FRAMES = 200_000
"""Steps kept for the slider (2 h at 25 Hz); a longer log shows its first ones."""


class _Step:
    """The controller step for :func:`replay` that keeps the world its last step decided in
    (a ``Controller``'s phases; another step's world is not known)."""

    def __init__(self, controller: Any) -> None:
        self.controller = controller
        self.world: WorldState | None = None

    def reset(self) -> None:
        reset = getattr(self.controller, "reset", None)
        if callable(reset):
            reset()

    def __call__(self, sensor: SensorFrame) -> DriveCommand:
        c = self.controller
        if all(callable(getattr(c, k, None)) for k in ("update", "decide", "issued")):
            world = c.update(sensor)
            cmd = c.decide(world)
            c.issued(cmd, world)
            self.world = world
            return cmd
        return c(sensor)


class Recorded:
    """The steps of a replayed log: :attr:`snapshots` and, for each, :attr:`recorded`."""

    def __init__(self) -> None:
        self.snapshots: list[Snapshot] = []
        self.recorded: list[dict[str, Any] | None] = []
        """Per snapshot: the log's decision record (``leaf``, ``event``...) and ``cmd`` sent
        for that frame, None if it has neither."""
        self.report = ReplayReport()
        self.truncated = 0
        """Steps beyond ``max_frames`` (replayed, not kept)."""


def load_recorded(path: str, controller: Any, max_frames: int = MAX_FRAMES) -> Recorded:
    """Re-run ``controller`` (a step: frame -> command) over the log at ``path``."""
    records = read_log(path).records
    out = Recorded()
    step = _Step(controller)
    where: list[int] = []

    def observe(i: int, cmd: DriveCommand) -> None:
        if len(out.snapshots) >= max_frames:
            out.truncated += 1
            return
        m = records[i]["m"]
        frame = P.from_wire(m, version=m.get("v", P.PROTOCOL_VERSION))
        ticker = getattr(controller, "ticker", None)
        out.snapshots.append(
            Snapshot(
                len(out.snapshots),
                frame,
                step.world,
                cmd,
                getattr(ticker, "trace", None),
                str(getattr(controller, "leaf", "")),
                getattr(controller, "tree", None),
                None,
            )
        )
        where.append(i)

    out.report = replay(path, step, observe=observe)
    out.recorded = [_recorded(records, i) for i in where]
    return out


def _recorded(records: list[dict[str, Any]], i: int) -> dict[str, Any] | None:
    """What the log holds in answer to the frame at ``records[i]``: the records after it up to
    the next frame, its decision and its command."""
    seq = records[i]["m"].get("seq")
    got: dict[str, Any] = {}
    for rec in records[i + 1 :]:
        kind, m = rec.get("k"), rec.get("m")
        if kind == "frame":
            break
        if not isinstance(m, dict) or m.get("frame_seq") != seq:
            continue
        if kind == "decision" and "leaf" not in got:
            got.update(m)
        elif kind == "cmd" and "cmd" not in got:
            got["cmd"] = {k: m.get(k) for k in ("ax", "ay", "brake", "face")}
    return got or None
