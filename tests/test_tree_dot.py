"""``tribots tree --dot``: the tree as Graphviz text, one node per behaviour, one edge per
option, labelled with its priority."""

import re
import shutil
import subprocess

import pytest

from behaviours.arbitrator import PriorityArbitrator
from behaviours.config import load_config
from behaviours.dot import tree_dot
from behaviours.handcoded import ApproachStillBall, Stop
from tribots.cli import main

NODE = re.compile(r'^\s*(n\d+) \[label="((?:[^"\\]|\\.)*)"')
EDGE = re.compile(r'^\s*(n\d+) -> (n\d+) \[label="(\d+)( non-interruptible)?"')


def parse(text: str) -> tuple[dict[str, str], list[tuple[str, str, int, bool]]]:
    assert text.startswith("digraph ") and text.rstrip().endswith("}")
    nodes, edges = {}, []
    for line in text.splitlines():
        if m := EDGE.match(line):
            edges.append((m.group(1), m.group(2), int(m.group(3)), bool(m.group(4))))
        elif m := NODE.match(line):
            nodes[m.group(1)] = m.group(2).replace("\\n", "\n")
    return nodes, edges


def test_the_default_tree_as_dot_has_its_behaviours_and_priorities(capsys):
    assert main(["tree", "--dot"]) == 0
    nodes, edges = parse(capsys.readouterr().out)
    root = load_config(None).build()
    behaviours = list(root.walk())
    assert len(nodes) == len(behaviours)
    assert len(edges) == len(behaviours) - 1
    name = {nid: label.split("\n", 1)[0] for nid, label in nodes.items()}
    assert sorted(name.values()) == sorted(b.name for b in behaviours)
    for b in behaviours:  # each arbitrator's options in priority order, 1..n
        out = [(name[c], p, ni) for a, c, p, ni in edges if name[a] == b.name]
        flags = [o.non_interruptible for o in getattr(b, "options", ())]
        assert out == [
            (c.name, i, f) for i, (c, f) in enumerate(zip(b.children(), flags, strict=True), 1)
        ]
    assert any(ni for *_, ni in edges)  # the shipped tree has a non-interruptible option
    chase = next(v for v in nodes.values() if v.startswith("chase\n"))
    assert "max_angle=60" in chase and "invocable: min_speed=0.1, max_angle=60" in chase
    assert "committed: release_angle=80" in chase


def test_parameters_can_be_left_out_and_labels_are_quoted():
    tree = PriorityArbitrator('a "b"', [ApproachStillBall("still"), Stop()])
    nodes, edges = parse(tree_dot(tree, params=False))
    assert len(nodes) == 3 and [e[2] for e in edges] == [1, 2]
    assert nodes["n0"].startswith('a \\"b\\"\n[priority]')
    assert "closing_speed" not in nodes["n1"]
    assert "invocable: still_speed=0.1" in nodes["n1"]


def test_graphviz_reads_it_when_it_is_installed(tmp_path):
    dot = shutil.which("dot")
    if dot is None:
        pytest.skip("Graphviz (dot) is not installed")
    text = tree_dot(load_config(None).build())
    out = subprocess.run([dot, "-Tsvg"], input=text, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count('class="node"') == len(list(load_config(None).build().walk()))
