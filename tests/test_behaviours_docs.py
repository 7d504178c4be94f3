"""docs/behaviours.md: its code blocks marked ``# doc test`` run as written, and the files and
names it points to exist."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "behaviours.md"


def doc_tests() -> list[str]:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    return [b for b in blocks if b.startswith("# doc test")]


def test_the_doc_has_its_examples():
    assert len(doc_tests()) == 3


@pytest.mark.parametrize("code", doc_tests(), ids=lambda c: c.splitlines()[1][:40])
def test_doc_example_runs(code, capsys):
    exec(compile(code, str(DOC), "exec"), {"__name__": "doc_example"})


def test_the_files_it_names_exist():
    text = DOC.read_text(encoding="utf-8")
    for path in re.findall(r"`((?:behaviours|tests|examples)/[\w/.]+\.(?:py|toml))`", text):
        assert (ROOT / path).is_file(), path
