"""A behaviour tree as Graphviz text (``tribots tree --dot | dot -Tpng -o tree.png``).

Nodes are behaviours (arbitrators as boxes, leaves as rounded boxes), labelled with name, type
and parameters; edges go from an arbitrator to its options, labelled 1..n in priority order
(1 = highest) and drawn left to right in that order (a cost or random arbitrator's list is no
priority: its edges carry no rank), with the option's flags (``fallback``, ``cost=...``,
``weight=...``). A non-interruptible option's edge is bold and says so. Each node also
summarises when it may take control (invocation) and keep it (commitment): the parameters
its docstring names for each, or the arbitrator's rule.
"""

import inspect
import re

from behaviours.base import Behaviour
from behaviours.display import _fmt, option_flags

__all__ = ["tree_dot"]

UNORDERED = ("cost", "random")
"""Arbitrator kinds whose list order is not a priority: their edges carry no rank."""

ARBITRATOR_RULE = (
    "invocable: when an option is",
    "committed: while its option is, or another option is invocable",
)


def _quote(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _arg_docs(cls: type) -> list[tuple[str, str]]:
    """(parameter, its description) from the ``Args:`` section of a class docstring."""
    doc = inspect.getdoc(cls) or ""
    if "Args:" not in doc:
        return []
    out: list[tuple[str, str]] = []
    for line in doc.split("Args:", 1)[1].splitlines():
        m = re.match(r"^    (\w+):\s*(.*)$", line)
        if m:
            out.append((m.group(1), m.group(2).strip()))
        elif line.startswith("        ") and out:
            out[-1] = (out[-1][0], out[-1][1] + " " + line.strip())
        elif line.strip() and not line.startswith(" "):
            break
    return out


def _part(desc: str) -> str | None:
    d = desc.lower()
    if "(commitment)" in d or "commit" in d or "keep" in d or "release" in d.split(" ")[0]:
        return "commitment"
    if "(invocation)" in d or "invocable" in d:
        return "invocation"
    return None


def _tagged_params(b: Behaviour) -> dict[str, list[str]]:
    """Parameters the class docstring says belong to the invocation or the commitment test
    (said so, or continuing the sentence of one that does: ``...``)."""
    docs = _arg_docs(type(b))
    parts = [_part(d) for _, d in docs]
    for i, (_, d) in enumerate(docs):  # "... and ..." continues the sentence before
        if parts[i] is None and d.startswith("...") and i > 0:
            parts[i] = parts[i - 1]
    for i in range(len(docs) - 2, -1, -1):  # "... " at the end continues into the next
        if parts[i] is None and docs[i][1].endswith("...") and docs[i + 1][1].startswith("..."):
            parts[i] = parts[i + 1]
    out: dict[str, list[str]] = {"invocation": [], "commitment": []}
    params = b.parameters()
    for (name, _), part in zip(docs, parts, strict=True):
        if part is not None and name in params:
            out[part].append(f"{name}={_fmt(params[name])}")
    return out


def _contract(b: Behaviour) -> list[str]:
    if b.children():
        return list(ARBITRATOR_RULE)
    tagged = _tagged_params(b)
    lines = []
    for part, word in (("invocation", "invocable"), ("commitment", "committed")):
        if tagged[part]:
            lines.append(f"{word}: {', '.join(tagged[part])}")
    if not lines:
        summary = (inspect.getdoc(type(b)) or "").split("\n", 1)[0].strip().replace("``", "")
        if summary:
            lines.append(summary)
    return lines


def tree_dot(root: Behaviour, params: bool = True, name: str = "tree") -> str:
    """Graphviz ``digraph`` text of the tree under ``root`` (module docstring)."""
    ids: dict[int, str] = {}
    nodes: list[str] = []
    edges: list[str] = []

    def node_id(b: Behaviour) -> str:
        if id(b) not in ids:
            ids[id(b)] = f"n{len(ids)}"
        return ids[id(b)]

    def walk(b: Behaviour) -> None:
        nid = node_id(b)
        kids = b.children()
        lines = [b.name, f"[{b.kind or type(b).__name__}]"]
        if params:
            lines += [f"{k}={_fmt(v)}" for k, v in b.parameters().items()]
        lines += _contract(b)
        shape = "box" if kids else "box, style=rounded"
        nodes.append(f"  {nid} [label={_quote(chr(10).join(lines))}, shape={shape}];")
        ordered = getattr(b, "kind", "") not in UNORDERED
        for i, c in enumerate(kids, 1):
            cid = node_id(c)
            words = option_flags(b, c)
            ni = "non-interruptible" in words
            label = " ".join([str(i)] * ordered + words)
            style = ", style=bold" if ni else ""
            edges.append(f"  {nid} -> {cid} [label={_quote(label)}{style}];")
            walk(c)

    walk(root)
    head = [
        f"digraph {_quote(name)} {{",
        "  rankdir=TB;",
        "  ordering=out;",  # options left to right in priority order
        '  node [fontname="Helvetica", fontsize=10];',
        '  edge [fontname="Helvetica", fontsize=9];',
    ]
    return "\n".join([*head, *nodes, *edges, "}"]) + "\n"
