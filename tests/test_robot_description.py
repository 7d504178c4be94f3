"""The robot description file (``robot.toml``): the example, every error class at its boundary,
the kinematics against the closed form, ``tribots robot show``, and where the values go."""

import math
from pathlib import Path

import pytest

from drivers.robot.description import RobotFileError, load_robot, loads_robot
from drivers.robot.hardware import ThreeWheelKinematics
from tribots.cli import main

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "robot.toml"

WHEELS = "[wheels]\nangles_deg = [60, 180, 300]\nbase_radius_m = 0.2\nwheel_radius_m = 0.04\n"


def robot(extra: str = "", wheels: str = WHEELS):
    return loads_robot(wheels + extra, source="robot.toml")


def refused(text: str) -> str:
    with pytest.raises(RobotFileError) as e:
        loads_robot(text, source="robot.toml")
    msg = str(e.value)
    assert "\n" not in msg
    return msg


def test_the_example_loads_with_what_it_says():
    r = load_robot(EXAMPLE)
    assert r.name == "example-robot"
    k = r.kinematics
    assert [math.degrees(a) for a in k.wheel_angles] == pytest.approx([60, 180, 300])
    assert (k.base_radius, k.wheel_radius, k.wheel_signs) == (0.2, 0.04, (1.0, 1.0, 1.0))
    assert (r.v_max, r.a_max, r.wheel_speed_max) == (2.5, 4.0, 80.0)
    assert r.observation_delay_s == pytest.approx(0.04)
    assert r.command_dead_time_s == pytest.approx(0.08)
    assert r.watchdog_s == pytest.approx(0.1)
    assert r.board is not None
    assert (r.board.port, r.board.baud) == ("/dev/ttyUSB0", 115200)
    assert r.board.reply_timeout_s == pytest.approx(0.02)
    assert r.board.stop_after_s == pytest.approx(0.15)
    assert r.board.hello_timeout_s == pytest.approx(0.5)


def test_only_the_wheels_are_required():
    r = robot()
    assert r.board is None and r.watchdog_s == pytest.approx(0.1)
    assert (r.v_max, r.observation_delay_s, r.command_dead_time_s) == (2.5, 0.0, 0.0)


def test_matrix_and_inverse_of_the_standard_layout_match_the_closed_form():
    r_, big_l = 0.04, 0.2
    k = robot().kinematics
    s = math.sqrt(3) / 2
    closed = [(-s, 0.5, big_l), (0.0, -1.0, big_l), (s, 0.5, big_l)]  # 60, 180, 300 degrees
    for row, want in zip(k.matrix(), closed, strict=True):
        assert row == pytest.approx([x / r_ for x in want], abs=1e-12)
    # equally spaced wheels: M^-1 = r * [(-2/3 sin), (2/3 cos), 1 / (3 L)] column by wheel
    inv = k.inverse()
    for i, a in enumerate(math.radians(x) for x in (60, 180, 300)):
        assert inv[0][i] == pytest.approx(-2 / 3 * math.sin(a) * r_, abs=1e-12)
        assert inv[1][i] == pytest.approx(2 / 3 * math.cos(a) * r_, abs=1e-12)
        assert inv[2][i] == pytest.approx(r_ / (3 * big_l))


@pytest.mark.parametrize("v", [(1.0, 0.0, 0.0), (0.3, -1.2, 0.7), (-2.0, 0.5, -3.0)])
def test_a_wheel_sign_negates_that_wheel_only_and_odometry_still_inverts(v):
    plain = ThreeWheelKinematics()
    flipped = robot("", WHEELS + "signs = [1, -1, 1]\n").kinematics
    a, b = plain.wheel_speeds(*v), flipped.wheel_speeds(*v)
    assert b == pytest.approx((a[0], -a[1], a[2]))
    assert flipped.body_velocity(b) == pytest.approx(v)


@pytest.mark.parametrize(
    "field, inside, outside",
    [
        ("wheels.base_radius_m", "1.0", "1.0001"),
        ("wheels.base_radius_m", "0.05", "0"),
        ("wheels.wheel_radius_m", "0.001", "0"),
        ("wheels.speed_max_rad_s", "1000", "1000.01"),
        ("wheels.speed_max_rad_s", "0.01", "-0.01"),
        ("limits.v_max_m_s", "10", "10.01"),
        ("limits.v_max_m_s", "0.01", "0"),
        ("limits.a_max_m_s2", "50", "50.01"),
        ("delays.observation_delay_ms", "160", "160.01"),
        ("delays.observation_delay_ms", "0", "-0.01"),
        ("delays.command_dead_time_ms", "500", "500.01"),
        ("delays.command_dead_time_ms", "0", "-0.01"),
        ("watchdog.timeout_ms", "10", "9.99"),
        ("watchdog.timeout_ms", "100", "100.01"),
        ("board.baud", "1200", "1199"),
        ("board.baud", "4000000", "4000001"),
        ("board.reply_timeout_ms", "1", "0.99"),
        ("board.reply_timeout_ms", "1000", "1000.01"),
        ("board.stop_after_ms", "1000", "1000.01"),
        ("board.stop_after_ms", "100.01", "100"),  # must be longer than the watchdog's 100 ms
        ("board.hello_timeout_ms", "10", "9.99"),
        ("board.hello_timeout_ms", "10000", "10000.01"),
        ("wheels.angles_deg", "[60, 180, 360]", "[60, 180, 360.01]"),
        ("wheels.angles_deg", "[-360, 180, 300]", "[-360.01, 180, 300]"),
        ("wheels.signs", "[1, -1, 1]", "[1, 0, 1]"),
    ],
)
def test_each_range_just_inside_and_just_outside(field, inside, outside):
    table, key = field.split(".")

    def text(value: str) -> str:
        tables = {"wheels": {"angles_deg": "[60, 180, 300]", "base_radius_m": "0.2",
                             "wheel_radius_m": "0.04"}}  # fmt: skip
        if table == "board":
            tables["board"] = {"port": '"/dev/ttyUSB0"'}
        tables.setdefault(table, {})[key] = value
        if key == "base_radius_m" and float(value) <= 0.04:
            tables["wheels"]["wheel_radius_m"] = "0.01"
        return "".join(
            f"[{t}]\n" + "".join(f"{k} = {v}\n" for k, v in kv.items()) for t, kv in tables.items()
        )

    loads_robot(text(inside), source="robot.toml")
    assert refused(text(outside)).startswith(f"robot.toml: {field}: ")


@pytest.mark.parametrize(
    "text, field, says",
    [
        (WHEELS + "[wheel]\n", "wheel", "unknown table"),
        ("mass_kg = 30\n" + WHEELS, "mass_kg", "unknown key"),
        (WHEELS + "angle_deg = [1, 2, 3]\n", "wheels.angle_deg", "unknown key"),
        (WHEELS + "[limits]\nv_max = 2\n", "limits.v_max", "unknown key"),
        (WHEELS.replace("0.2\n", '"0.2"\n'), "wheels.base_radius_m", "must be a number"),
        (WHEELS + "[limits]\nv_max_m_s = true\n", "limits.v_max_m_s", "must be a number"),
        (WHEELS + "[board]\nport = 3\n", "board.port", "non-empty string"),
        (WHEELS + '[board]\nport = "/dev/x"\nbaud = 115200.0\n', "board.baud", "an integer"),
        (WHEELS + "[board]\nbaud = 9600\n", "board.port", "missing"),
        (WHEELS + "signs = [true, 1, 1]\n", "wheels.signs", "1 or -1"),
        (WHEELS.replace("[60, 180, 300]", "[60, 180]"), "wheels.angles_deg", "three numbers"),
        (WHEELS.replace("0.04", "0.2"), "wheels.wheel_radius_m", "smaller than base_radius_m"),
        ("[limits]\nv_max_m_s = 2\n", "wheels", "missing"),
        ("[wheels]\nangles_deg = [0, 120, 240]\n", "wheels.base_radius_m", "missing"),
        ('name = ""\n' + WHEELS, "name", "non-empty string"),
        ("limits = 3\n" + WHEELS, "limits", "must be a table"),
    ],
)
def test_each_mistake_is_one_line_naming_the_file_and_the_field(text, field, says):
    msg = refused(text)
    assert msg.startswith(f"robot.toml: {field}: ")
    assert says in msg


def test_not_toml_is_one_line():
    assert refused("[wheels\n").startswith("robot.toml: not valid TOML")


@pytest.mark.parametrize("angles", ["[0, 0, 90]", "[0, 180, 0]", "[30, 30, 30]"])
def test_a_layout_that_cannot_be_inverted_is_refused(angles):
    msg = refused(WHEELS.replace("[60, 180, 300]", angles))
    assert msg.startswith("robot.toml: wheels.angles_deg: wheel layout is singular")


def test_a_layout_just_off_singular_is_taken_and_inverts():
    k = robot(wheels=WHEELS.replace("[60, 180, 300]", "[0, 1, 90]")).kinematics
    v = (0.4, -0.3, 0.2)
    assert k.body_velocity(k.wheel_speeds(*v)) == pytest.approx(v, abs=1e-9)


def test_a_missing_or_binary_file_is_one_line(tmp_path):
    with pytest.raises(RobotFileError, match=r"nope.toml: cannot read the robot file"):
        load_robot(tmp_path / "nope.toml")
    bad = tmp_path / "robot.toml"
    bad.write_bytes(b"\xff\xfe")
    with pytest.raises(RobotFileError, match="not UTF-8"):
        load_robot(bad)


# ------------------------------------------------------------------ tribots robot show


def test_robot_show_prints_the_matrix_its_inverse_the_limits_and_the_delays(capsys):
    assert main(["robot", "show", str(EXAMPLE)]) == 0
    out = capsys.readouterr().out
    assert "  wheel 1    -21.651    12.500     5.000" in out
    assert "  wheel 2      0.000   -25.000     5.000" in out
    assert "  omega       0.0667    0.0667    0.0667" in out
    assert "speed 2.5 m/s, acceleration 4 m/s², wheels 80 rad/s" in out
    assert "3.70 m/s forward, 3.20 m/s sideways, 16.00 rad/s on the spot" in out
    assert "frames 40 ms old, commands act 80 ms after" in out and "predicts 120 ms ahead" in out
    assert "watchdog: motors stop 100 ms" in out
    assert "board: /dev/ttyUSB0 at 115200 baud" in out and "by itself 150 ms" in out


def test_robot_show_json_and_a_bad_file(capsys, tmp_path):
    import json

    assert main(["robot", "show", "--json", str(EXAMPLE)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["wheels"]["angles_deg"] == [60.0, 180.0, 300.0]
    assert d["matrix"][1] == pytest.approx([0.0, -25.0, 5.0], abs=1e-12)
    bad = tmp_path / "robot.toml"
    bad.write_text(WHEELS.replace("[60, 180, 300]", "[0, 0, 90]"))
    assert main(["robot", "show", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"tribots robot: error: {bad}: wheels.angles_deg: ")
    assert "\n" not in err


# ------------------------------------------------------------------ where the values go


def test_tribots_run_takes_the_robot_files_limit_and_delays():
    from sim.presets import get_preset
    from tribots.evaluation.run_job import RunOptions, controller_config

    o = RunOptions(backend="tcp://127.0.0.1:1", robot=str(EXAMPLE)).resolved()
    c = controller_config(o, None, get_preset("lattice"))
    assert c.v_max == 2.5
    wm = c.world_model_config()
    assert wm.a_max == 4.0  # the example's limits.a_max_m_s2, which the world model predicts with
    assert wm.observation_age == pytest.approx(0.04)
    assert wm.command_dead_time == pytest.approx(0.08)
    assert "predicted 120 ms ahead" in c.describe()


def test_a_robot_files_acceleration_limit_is_what_the_world_model_predicts_with(tmp_path):
    """A gentler drive (2 m/s^2) in the file: the world model's command log clips to it."""
    from sim.presets import get_preset
    from tribots.evaluation.run_job import RunOptions, controller_config

    text = EXAMPLE.read_text()
    assert "a_max_m_s2 = 4.0" in text
    gentle = tmp_path / "robot.toml"
    gentle.write_text(text.replace("a_max_m_s2 = 4.0", "a_max_m_s2 = 2.0"))
    o = RunOptions(backend="tcp://127.0.0.1:1", robot=str(gentle)).resolved()
    c = controller_config(o, None, get_preset("lattice"))
    assert c.a_max == 2.0 and c.world_model_config().a_max == 2.0
    o = RunOptions(backend="tcp://127.0.0.1:1").resolved()
    assert controller_config(o, None, get_preset("lattice")).world_model_config().a_max == 4.0


def test_tribots_run_refuses_a_bad_robot_file_and_the_simulator_with_one_line(capsys, tmp_path):
    bad = tmp_path / "robot.toml"
    bad.write_text(WHEELS + "[limits]\nv_max_m_s = 11\n")
    assert main(["run", "--backend", "tcp://127.0.0.1:1", "--robot", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"tribots run: error: {bad}: limits.v_max_m_s: must be above 0")
    assert main(["run", "--robot", str(EXAMPLE)]) == 2
    assert "--robot describes a robot at an endpoint" in capsys.readouterr().err


def test_the_bridge_gives_the_robot_to_a_factory_that_takes_it():
    from drivers.robot.__main__ import make_backend

    r = load_robot(EXAMPLE)
    b = make_backend(f"{__name__}:_factory_with_robot", r)
    assert b == ("robot", r)
    assert make_backend(f"{__name__}:_factory_without", r) == "plain"


def _factory_with_robot(robot=None):
    return ("robot", robot)


def _factory_without():
    return "plain"


def test_hardware_backend_from_the_description_uses_its_kinematics_and_limits():
    from drivers.robot.description import hardware_backend
    from drivers.robot.hardware import FixedLocalisation, RecordingMotorBoard

    r = load_robot(EXAMPLE)
    board = RecordingMotorBoard()
    hw = hardware_backend(r, board, FixedLocalisation())
    assert hw.kin is r.kinematics and (hw.a_max, hw.v_max, hw.wheel_speed_max) == (4.0, 2.5, 80.0)
    assert board.timeout == pytest.approx(0.15)


def test_the_controllers_acceleration_limit_must_be_positive_and_finite():
    """Just above 0 is a limit the world model takes; 0, below, NaN and inf are refused."""
    from tribots.runtime.controller import ControllerConfig

    assert ControllerConfig(a_max=1e-6).world_model_config().a_max == 1e-6
    assert ControllerConfig(a_max=None).world_model_config().a_max == 4.0
    for bad in (0.0, -1e-6, -4.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="a_max"):
            ControllerConfig(a_max=bad)
