"""``tribots log export LOG --mcap FILE``: a link log as an MCAP file that Foxglove opens.

One channel per record kind (``/world`` the frames, ``/command`` the commands, ``/behaviour``
the behaviour in control, ``/link/event`` ..., :data:`tribots.logs.kinds.TOPICS`), message
encoding ``json``, each with a JSON Schema made from the messages it carries. A message is the
record's wire map plus ``log_t`` (the record's own time); its ``log_time`` is that time in ns,
anchored at the log's wall-clock start (the header's ``t_wall``) so that a timeline shows the
real date. Non-finite numbers become ``null`` (JSON has none).

Needs the ``mcap`` package (``pip install tribots[logs]``), imported only here.
"""

import json
import math
import os
from collections import defaultdict
from typing import Any

from drivers.record import Log
from tribots.logs.kinds import topic

__all__ = ["export_mcap", "json_schema", "log_time_ns"]


def _clean(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    if isinstance(v, bytes):
        return v.hex()
    return v


def _type(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, int):
        return "integer"
    if isinstance(v, float):
        return "number"
    if isinstance(v, str):
        return "string"
    if isinstance(v, list):
        return "array"
    return "object"


def _merge(schema: dict[str, Any], v: Any) -> None:
    types = set(schema.get("type", []))
    t = _type(v)
    types.add(t)
    if "integer" in types and "number" in types:
        types.discard("integer")
    schema["type"] = sorted(types)
    if t == "object":
        props = schema.setdefault("properties", {})
        for k, x in v.items():
            _merge(props.setdefault(k, {}), x)
    elif t == "array":
        items = schema.setdefault("items", {})
        for x in v:
            _merge(items, x)


def json_schema(name: str, messages: list[dict[str, Any]]) -> dict[str, Any]:
    """A JSON Schema (draft 2020-12) that every one of ``messages`` satisfies."""
    s: dict[str, Any] = {}
    for m in messages:
        _merge(s, m)
    s.pop("type", None)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": name,
        "type": "object",
        **s,
    }


def log_time_ns(log: Log) -> Any:
    """Record time (s) -> MCAP ``log_time`` (ns since the Unix epoch), see the module."""
    times = (r.get("t") for r in log.records)
    t0 = next((t for t in times if isinstance(t, int | float) and math.isfinite(t)), 0.0)
    wall = log.header.get("t_wall")
    wall = float(wall) if isinstance(wall, int | float) and math.isfinite(wall) else 0.0

    def at(t: Any) -> int:
        if not isinstance(t, int | float) or not math.isfinite(t):
            t = t0
        return max(0, round((wall + (t - t0)) * 1e9))

    return at


def export_mcap(log: Log, path: str | os.PathLike) -> dict[str, int]:
    """Write the MCAP file; {topic: messages}."""
    from mcap.writer import Writer

    at = log_time_ns(log)
    by_topic: dict[str, list[tuple[int, dict[str, Any]]]] = defaultdict(list)
    for rec in log.records:
        m = rec.get("m")
        msg = _clean(m) if isinstance(m, dict) else {"value": _clean(m)}
        msg["log_t"] = _clean(rec.get("t"))
        by_topic[topic(str(rec.get("k")))].append((at(rec.get("t")), msg))
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="tribots log export")
        channels = {}
        for name, items in by_topic.items():
            schema = json_schema(name.strip("/").replace("/", "."), [m for _, m in items])
            sid = w.register_schema(
                name=schema["title"], encoding="jsonschema", data=json.dumps(schema).encode()
            )
            channels[name] = w.register_channel(topic=name, message_encoding="json", schema_id=sid)
        seqs: dict[str, int] = defaultdict(int)
        merged = sorted(
            ((t, name, m) for name, items in by_topic.items() for t, m in items),
            key=lambda x: x[0],
        )
        for t, name, m in merged:
            w.add_message(
                channel_id=channels[name],
                log_time=t,
                publish_time=t,
                sequence=seqs[name],
                data=json.dumps(m, allow_nan=False).encode(),
            )
            seqs[name] += 1
        w.finish()
    return {name: len(items) for name, items in by_topic.items()}
