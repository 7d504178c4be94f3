"""Trees as TOML configuration: loading, clear errors, the default tree; world-state files;
``tribots tree`` and ``tribots behaviours``."""

import json
import math

import pytest
from behaviours_support import tiny_policy, toml_str

from behaviours.arbitrator import PriorityArbitrator
from behaviours.base import package_data, resolve_path
from behaviours.catch import CatchIntercept
from behaviours.config import DEFAULT_TREE, ConfigError, load_config, load_tree, loads_config
from behaviours.display import render_tree
from behaviours.handcoded import FaceBall
from behaviours.learned import DEFAULT_POLICY, LearnedIntercept, shipped_policy
from behaviours.registry import BUILTINS
from behaviours.testing import rolling_at_robot, world
from behaviours.trees import preset_defaults
from sim.presets import get_preset
from tribots.cli import main
from tribots.core.worldjson import WorldFileError, load_worlds, world_from_dict, world_to_dict
from tribots.learning.train import working_area


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return tiny_policy(tmp_path_factory.mktemp("config") / "tiny.policy")


@pytest.fixture()
def tree_file(tmp_path, policy):
    """The default tree, with the tiny policy in place of the shipped one."""
    text = (package_data() / "default-tree.toml").read_text()
    assert DEFAULT_POLICY in text
    p = tmp_path / "tree.toml"
    p.write_text(text.replace(f'"{DEFAULT_POLICY}"', toml_str(policy)))
    return p


def test_default_tree_file_builds(tree_file):
    root = load_tree(tree_file)
    assert isinstance(root, PriorityArbitrator) and root.name == "ball"
    names = [b.name for b in root.walk()]
    assert names == [
        "ball",
        "intercept",
        "learned",
        "catch",
        "finish",
        "face",
        "chase",
        "approach",
        "stop",
    ]
    kinds = [b.kind for b in root.walk()]
    assert kinds[-1] == "stop"
    intercept = root.options[0].behaviour
    assert isinstance(intercept.options[0].behaviour, LearnedIntercept)
    assert isinstance(intercept.options[1].behaviour, CatchIntercept)
    assert intercept.options[1].behaviour.max_angle == 90.0
    learned, finish = intercept.options[0].behaviour, intercept.options[2].behaviour
    # the finisher takes, near the ball, the last few cm the learned intercept hands over
    assert isinstance(finish, CatchIntercept) and finish.max_angle == 180.0
    assert 0 < learned.hand_over_within < finish.max_distance
    face = root.options[1]
    assert isinstance(face.behaviour, FaceBall) and face.non_interruptible
    assert all(b.v_max == 2.5 for b in root.walk() if hasattr(b, "v_max"))  # [defaults]
    # each build is a fresh tree
    assert load_config(tree_file).build() is not root


@pytest.mark.parametrize("preset", [None, "grid", "lattice", "delay"])
def test_shipped_default_tree_takes_the_policy_shipped_for_its_preset(preset):
    """The default tree names its policy by the preset it runs for (lattice when none is
    given, as on a robot); each preset's policy ships and was trained on that preset."""
    root = load_tree(defaults=None if preset is None else preset_defaults(get_preset(preset)))
    learned = next(b for b in root.walk() if isinstance(b, LearnedIntercept))
    want = preset or "lattice"
    assert learned.policy_path == resolve_path(shipped_policy(want))
    assert learned.pf.preset == want
    assert learned.compensate == (want == "delay")
    p = get_preset(want)  # a ball well inside the preset's working area
    ball = rolling_at_robot(d=-working_area(p)[0] / 2, speed=0.4)  # over min_speed 0.3
    assert root.command(ball) is not None
    assert root.last_trace.path == ["ball", "intercept", "learned"]


def test_a_preset_in_a_policy_name_must_be_a_plain_name(policy):
    with pytest.raises(ValueError, match="plain name"):
        LearnedIntercept(policy="package:intercept-{preset}.policy", preset="../../etc")


def test_minimal_tree_and_defaults_from_a_runner():
    cfg = loads_config('[tree]\noptions = ["catch", "stop"]\n[defaults]\nv_max = 2.0\n')
    root = cfg.build()
    assert root.name == "root" and [b.kind for b in root.children()] == ["catch", "stop"]
    assert root.children()[0].v_max == 2.0
    assert cfg.build({"v_max": 1.0, "unused": 3}).children()[0].v_max == 1.0
    own = loads_config('[tree]\noptions = ["c"]\n[behaviours.c]\ntype = "catch"\nv_max = 3.0\n')
    assert own.build({"v_max": 1.0}).children()[0].v_max == 3.0  # its own table wins


def test_paths_are_relative_to_the_tree_file(tmp_path, policy):
    sub = tmp_path / "trees"
    sub.mkdir()
    (sub / "p.policy").write_bytes(policy.read_bytes())
    (sub / "t.toml").write_text(
        '[tree]\noptions = ["l", "stop"]\n[behaviours.l]\ntype = "learned_intercept"\n'
        'policy = "p.policy"\n'
    )
    root = load_tree(sub / "t.toml")
    assert root.children()[0].policy_path == sub / "p.policy"


ERRORS = [
    ("[tree\n", "not valid TOML"),
    ("[trees]\noptions = []\n", "[trees]: unknown table"),
    ("[defaults]\nv_max = 1.0\n", "[tree]: missing"),
    ("[tree]\nname = 'r'\n", "needs 'options'"),
    ("[tree]\noptions = []\n", "is empty"),
    ("[tree]\noptions = 'stop'\n", "must be a list of behaviour names"),
    ("[tree]\noptions = ['kick']\n", "unknown behaviour type 'kick'"),
    (
        "[tree]\noptions = ['k']\n[behaviours.k]\ntype = 'kick'\n",
        "[behaviours.k]: unknown behaviour type 'kick' (known: priority, learned_intercept",
    ),
    (
        "[tree]\noptions = ['c']\n[behaviours.c]\ntype = 'catch'\nhorizn = 2.0\n",
        "[behaviours.c]: unknown parameter 'horizn' for behaviour type 'catch' (it takes: ",
    ),
    (
        "[tree]\noptions = ['c']\n[behaviours.c]\ntype = 'catch'\nhorizon = 'long'\n",
        "parameter 'horizon' of catch must be a number, got 'long' (string)",
    ),
    (
        "[tree]\noptions = ['c']\n[behaviours.c]\ntype = 'learned_intercept'\nhold_cycles = 1.5\n",
        "parameter 'hold_cycles' of learned_intercept must be an integer, got 1.5",
    ),
    (
        "[tree]\noptions = ['c']\n[behaviours.c]\ntype = 'catch'\nhorizon = -1.0\n",
        "[behaviours.c]: catch: horizon must be a positive number, got -1.0",
    ),
    (
        "[tree]\noptions = ['c']\n[behaviours.c]\ntype = 'catch'\nnon_interruptible = 1\n",
        "'non_interruptible' must be true or false",
    ),
    ("[tree]\noptions = ['stop']\n[behaviours.spare]\ntype = 'stop'\n", "spare]: defined but"),
    ("[tree]\noptions = ['stop', 'stop']\n", "'stop' is used twice"),
    (
        "[tree]\nname = 'r'\noptions = ['a']\n[behaviours.a]\ntype = 'priority'\noptions = ['r']\n",
        "contains itself",
    ),
    ("[tree]\noptions = ['a']\n[behaviours.a]\ntype = 'priority'\n", "give its 'options'"),
    ("[tree]\noptions = ['stop']\n[behaviours.stop]\noptions = ['x']\n", "not an arbitrator"),
    ("[tree]\noptions = ['stop']\n[defaults]\nvmax = 2.0\n", "'vmax' is a parameter of no"),
    (
        "[tree]\noptions = ['l']\n[behaviours.l]\ntype = 'learned_intercept'\n"
        "policy = 'no/such.policy'\n",
        "[behaviours.l]: learned_intercept: policy file",
    ),
]


@pytest.mark.parametrize(("text", "message"), ERRORS)
def test_errors_say_where_and_why(text, message):
    with pytest.raises(ConfigError) as e:
        loads_config(text, source="t.toml")
    msg = str(e.value)
    assert msg.startswith("t.toml: "), msg
    assert message in msg, msg
    assert "\n" not in msg.strip() or "not valid TOML" in msg


def test_missing_tree_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read the tree file"):
        load_config(tmp_path / "none.toml")


def test_render_marks_the_decision(tree_file):
    root = load_tree(tree_file)
    plain = render_tree(root)
    assert plain[0].startswith("ball  [priority]")
    assert any(line.startswith("|   |-- learned  [learned_intercept]") for line in plain)
    assert any("face  [face_ball, non-interruptible]" in line for line in plain)
    assert plain[-1].startswith("`-- stop  [stop]")
    w = world(ball=(1.0, 0.0, 0.0, 0.0), robot=(0.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    root.command(w)
    marked = render_tree(root, root.last_trace, w)
    face = next(line for line in marked if "face  [face_ball" in line)
    assert "=> started: first invocable" in face
    intercept = next(line for line in marked if "intercept  [priority]" in line)
    assert intercept.endswith("   - no option invocable")
    learned = next(line for line in marked if "learned  [learned_intercept" in line)
    assert learned.endswith("(invocable now: no, ball never seen rolling (no MDP frame))")
    stop = next(line for line in marked if "stop  [stop]" in line)
    assert "below face (invocable now: yes)" in stop


def test_world_json_round_trip(tmp_path):
    w = world(t=1.5, robot=(1, 2, 0.5, 0.1, 0.2, 0.3), ball=(3, 4, -1, 0))
    assert world_from_dict(world_to_dict(w)) == w
    assert world_from_dict({"t": 0, "robot": world_to_dict(w)["robot"], "ball": None}).ball is None
    p = tmp_path / "w.json"
    p.write_text(json.dumps([world_to_dict(w), world_to_dict(world(t=2.0))]))
    assert [x.t for x in load_worlds(p)] == [1.5, 2.0]
    p.write_text(
        '{"t": 0, "robot": {"x": NaN, "y": 0, "heading": 0, "vx": 0, "vy": 0, '
        '"omega": 0}, "ball": null}'
    )
    assert math.isnan(load_worlds(p)[0].robot.x)
    for bad, msg in (
        ({"t": 0, "robot": {}, "ball": None}, "world.robot lacks x"),
        ({"t": 0, "robot": world_to_dict(w)["robot"]}, "lacks 'ball'"),
        ({"t": 0, "robot": world_to_dict(w)["robot"], "ball": {"x": 1}}, "world.ball lacks"),
        ({"t": "now", "robot": world_to_dict(w)["robot"], "ball": None}, "t must be a number"),
        ({"t": 0, "robot": world_to_dict(w)["robot"], "ball": None, "bal": 1}, "'bal'"),
    ):
        with pytest.raises(WorldFileError, match=msg):
            world_from_dict(bad)


def call(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_tree(capsys, tree_file, tmp_path):
    rc, out, err = call(capsys, "tree", "--config", str(tree_file))
    assert rc == 0, err
    assert "ball  [priority]" in out and "`-- stop  [stop]" in out and "policy=" in out
    w = tmp_path / "w.json"
    w.write_text(json.dumps(world_to_dict(rolling_at_robot(d=2.0, speed=1.5))))
    rc, out, err = call(capsys, "tree", "--config", str(tree_file), "--world", str(w))
    assert rc == 0, err
    assert "decision: ball > intercept > learned" in out
    assert "=> started: first invocable" in out
    assert "passed over catch: below learned" in out
    rc, out, err = call(capsys, "tree", "--config", str(tree_file), "--world", str(w), "--json")
    data = json.loads(out)
    assert data["root"]["name"] == "ball" and data["root"]["options"][1]["non_interruptible"]
    assert data["decisions"][0]["trace"]["sub"]["chosen"] == "learned"
    # a recording: the tree is ticked through it in order
    rec = [world_to_dict(rolling_at_robot(d=2.0 - 0.06 * k, speed=1.5)) for k in range(3)]
    for k, r in enumerate(rec):
        r["t"] = 0.04 * k
    rec.append(world_to_dict(world(t=0.2, ball=None)))
    w.write_text(json.dumps(rec))
    rc, out, err = call(capsys, "tree", "--config", str(tree_file), "--world", str(w), "--json")
    events = [d["trace"]["event"] for d in json.loads(out)["decisions"]]
    assert events[:3] == ["started", "kept", "kept"] and events[3] == "switched"
    assert json.loads(out)["decisions"][3]["trace"]["chosen"] == "stop"


def test_cli_tree_errors(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[tree]\noptions = ['kick']\n")
    rc, out, err = call(capsys, "tree", "--config", str(bad))
    assert rc == 2 and out == "" and "unknown behaviour type 'kick'" in err
    assert len(err.strip().splitlines()) == 1
    w = tmp_path / "w.json"
    w.write_text("{}")
    ok = tmp_path / "ok.toml"
    ok.write_text("[tree]\noptions = ['stop']\n")
    rc, out, err = call(capsys, "tree", "--config", str(ok), "--world", str(w))
    assert rc == 2 and "lacks 't'" in err


def test_cli_behaviours_lists_the_builtins(capsys):
    rc, out, err = call(capsys, "behaviours", "--params")
    assert rc == 0, err
    for name in BUILTINS:
        assert name in out
    assert "built-in (behaviours.catch:CatchIntercept)" in out
    assert "max_angle: float (default 180.0)" in out
    rc, out, err = call(capsys, "behaviours", "--json")
    data = json.loads(out)
    by = {b["name"]: b for b in data["behaviours"]}
    assert data["group"] == "tribots.behaviours"
    assert by["priority"]["arbitrator"] and not by["stop"]["arbitrator"]
    assert {p["name"] for p in by["learned_intercept"]["params"]} >= {"policy", "hold_cycles"}
    assert by["catch"]["origin"] == "built-in"


def test_default_tree_is_package_data():
    assert resolve_path(DEFAULT_TREE) == package_data() / "default-tree.toml"
    assert resolve_path(DEFAULT_TREE).exists()
