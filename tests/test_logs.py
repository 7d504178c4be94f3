"""``tribots log info|export|timeline``: what a user reads from a link log, and bad files."""

import csv
import json

import pytest
from logs_support import write_log

from drivers.record import read_log
from tribots.cli import main
from tribots.logs.decision import switches
from tribots.logs.info import log_info
from tribots.logs.timeline import decision_times, segments


def call(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def one_line_error(rc: int, out: str, err: str, *fragments: str) -> str:
    assert rc == 2 and out == ""
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for f in fragments:
        assert f in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def written(tmp_path):
    return write_log(tmp_path / "run.log")


# ------------------------------------------------------------------ info


def test_info_counts_what_the_log_holds(written, capsys):
    rc, out, err = call(capsys, "log", "info", str(written.path), "--json")
    assert rc == 0, err
    d = json.loads(out)
    k = written.kinds
    assert d["frames"] == k["frame"] and d["commands"] == k["cmd"]
    assert d["kinds"] == k
    assert d["gaps"] == 1
    assert d["largest_gap_s"] == pytest.approx(written.gap_s)
    assert d["largest_gap_at_s"] == pytest.approx(written.gap_at_s)
    assert d["frames_missing"] == written.missing
    assert d["stale_events"] == 1 and d["reconnects"] == 1 and d["early_dropped"] == 3
    assert d["stale_brakes"] == 1
    assert d["episodes"] == written.episodes
    assert d["controller"] == "tribots.runtime.controller:controller_step"
    assert d["tree"] == "the default tree (test)"
    assert d["robot_side"]["name"] == "fake-sim"
    assert d["switches"] == len(written.switches)
    assert d["problem"] == ""
    rc, out, _ = call(capsys, "log", "info", str(written.path))
    assert rc == 0 and "largest 300 ms" in out and "1 reconnects" in out


def test_a_truncated_log_is_summarised_with_a_note(written, capsys):
    data = written.path.read_bytes()
    written.path.write_bytes(data[:-7])  # cut the last record short
    rc, out, err = call(capsys, "log", "info", str(written.path))
    assert rc == 0, err
    assert "Traceback" not in err
    assert "ends early" in out and "torn last record" in out


@pytest.mark.parametrize(
    "content, why",
    [
        (b"", "not a tribots log"),
        (b"hello world\n", "not a tribots log"),
        (b"\x81\xa1k\xa5frame", "not a tribots log"),
    ],  # fmt: skip
)
@pytest.mark.parametrize("action", [["info"], ["export", "--csv", "DIR"], ["timeline"]])
def test_a_file_that_is_not_a_log_is_one_line(tmp_path, capsys, content, why, action):
    bad = tmp_path / "notes.txt"
    bad.write_bytes(content)
    rest = [str(tmp_path / "x") if a == "DIR" else a for a in action[1:]]
    argv = ["log", action[0], str(bad), *rest]
    line = one_line_error(*call(capsys, *argv), str(bad), why)
    assert line.startswith("tribots log: error: ")


def test_a_missing_file_and_a_folder_are_one_line(tmp_path, capsys):
    one_line_error(*call(capsys, "log", "info", str(tmp_path / "nope.log")), "nope.log")
    one_line_error(*call(capsys, "log", "info", str(tmp_path)), str(tmp_path), "folder")


# ------------------------------------------------------------------ export


def test_csv_has_a_table_per_kind_with_a_row_per_record(written, tmp_path, capsys):
    out = tmp_path / "csv"
    rc, _, err = call(capsys, "log", "export", str(written.path), "--csv", str(out))
    assert rc == 0, err
    names = {"frame": "frames", "cmd": "commands", "event": "events", "decision": "decisions",
             "welcome": "welcomes", "reset": "resets"}  # fmt: skip
    log = read_log(written.path)
    tables = {}
    for kind, n in written.kinds.items():
        with open(out / f"{names[kind]}.csv", newline="") as f:
            tables[kind] = list(csv.DictReader(f))
        assert len(tables[kind]) == n, kind
    frames = [r for r in log.records if r["k"] == "frame"]
    for row, rec in zip(tables["frame"], frames, strict=True):
        assert float(row["log_t"]) == rec["t"]
        assert float(row["t"]) == rec["m"]["t"]
        assert int(row["seq"]) == rec["m"]["seq"]
        assert float(row["robot_pose.0"]) == rec["m"]["robot_pose"][0]
        assert row["episode.outcome"] == rec["m"]["episode"]["outcome"]
        ball = rec["m"]["ball"]
        assert row["ball.1"] == ("" if ball is None else str(ball[1]))
    cmds = [r for r in log.records if r["k"] == "cmd"]
    assert [float(r["ay"]) for r in tables["cmd"]] == [c["m"]["ay"] for c in cmds]
    assert [r["brake"] for r in tables["cmd"]][-1] == "True"
    assert [r["leaf"] for r in tables["decision"]][:3] == ["stop", "stop", "catch"]


def test_mcap_reads_back_with_a_channel_and_schema_per_kind(written, tmp_path, capsys):
    pytest.importorskip("mcap")
    from mcap.reader import make_reader

    path = tmp_path / "run.mcap"
    rc, _, err = call(capsys, "log", "export", str(written.path), "--mcap", str(path))
    assert rc == 0, err
    topics = {"frame": "/world", "cmd": "/command", "decision": "/behaviour",
              "event": "/link/event", "welcome": "/link/welcome",
              "reset": "/episode/reset"}  # fmt: skip
    counts: dict[str, int] = {}
    last: dict[str, int] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        chans = {c.topic: c for c in summary.channels.values()}
        assert set(chans) == set(topics.values())
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json"
            assert schema.encoding == "jsonschema"
            js = json.loads(schema.data)
            msg = json.loads(message.data)
            assert set(msg) <= set(js["properties"]), channel.topic
            assert message.log_time >= last.get(channel.topic, 0)
            last[channel.topic] = message.log_time
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts == {topics[k]: n for k, n in written.kinds.items()}
    log = read_log(written.path)
    t_wall, t0 = log.header["t_wall"], log.records[0]["t"]
    with open(path, "rb") as f:
        first = next(make_reader(f).iter_messages(topics=["/world"]))[2]
    frame0 = next(r for r in log.records if r["k"] == "frame")
    assert first.log_time == round((t_wall + frame0["t"] - t0) * 1e9)


def test_export_needs_a_target(written, capsys):
    one_line_error(*call(capsys, "log", "export", str(written.path)), "--csv", "--mcap")


# ------------------------------------------------------------------ timeline


def test_timeline_draws_the_switches_the_log_records(written, tmp_path, capsys):
    png = tmp_path / "tl.png"
    rc, out, err = call(capsys, "log", "timeline", str(written.path), "--out", str(png), "--json")
    assert rc == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    d = json.loads(out)
    got = [(s["frame_seq"], s["leaf"], s["reason"]) for s in d["switches"]]
    assert got == written.switches
    sw = switches(read_log(written.path).records)
    assert [(s.frame_seq, s.leaf, s.reason) for s in sw] == written.switches
    assert [s.previous for s in sw] == [None, "stop", None, "stop"]  # a reset starts afresh


def test_timeline_time_is_the_robots_clock_with_episodes_end_to_end(written):
    log = read_log(written.path)
    xs = decision_times(log)  # each episode's frames run 0, 0.04, ... on the robot's clock
    assert xs == pytest.approx([0.04 * k for k in range(written.kinds["decision"])])
    segs, sw, starts, _ = segments(log)
    assert [leaf for *_, leaf in segs] == [leaf for _, leaf, _ in written.switches]
    assert starts == pytest.approx([0.0, xs[12]])  # the first decision after each reset


def test_timeline_of_a_log_without_decisions_says_so(tmp_path, capsys):
    w = write_log(tmp_path / "old.log", decisions=False)
    assert log_info(w.path).decisions == 0  # an old log still reads
    one_line_error(*call(capsys, "log", "timeline", str(w.path)), "old.log", "no decision records")


def _episode_log(path, episodes):
    """A log of the given episodes: each a (id, outcome at its end, commands acted) triple; a
    command that acted refers to its frame, one that did not is a stale-link brake."""
    from drivers import protocol as P
    from drivers.record import Recorder
    from tribots.core.types import DriveCommand, SensorFrame

    seq = cmd_seq = 0
    t = 10.0
    with Recorder(path, {"controller": "x"}) as rec:
        for ep, outcome, acted in episodes:
            for i in range(3):
                t += 0.04
                info = P.EpisodeInfo(ep, i, outcome if i == 2 else "running", 0.04 * i, ep)
                sensor = SensorFrame(seq, 0.04 * i, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (2.0, 0.5))
                rec.record("frame", P.to_wire(P.Frame(sensor, cmd_seq, episode=info)), t)
                cmd_seq += 1
                c = P.Command(cmd_seq, DriveCommand.stop(), seq if acted else -1, t)
                rec.record("cmd", P.to_wire(c), t)
                seq += 1
    return path


def test_an_episode_no_one_acted_in_is_not_counted_unfinished(tmp_path):
    # the simulator's idle episode 0 before the first reset: frames answered by stale brakes
    log = _episode_log(tmp_path / "a.log", [(0, "running", False), (1, "intercept", True)])
    assert log_info(log).episodes == {"intercept": 1}


def test_an_episode_the_controller_left_running_is_unfinished(tmp_path):
    log = _episode_log(tmp_path / "b.log", [(1, "intercept", True), (2, "running", True)])
    assert log_info(log).episodes == {"intercept": 1, "unfinished": 1}


def test_a_finished_episode_counts_even_if_only_stale_brakes_answered_it(tmp_path):
    log = _episode_log(tmp_path / "c.log", [(1, "timeout", False)])
    assert log_info(log).episodes == {"timeout": 1}
