"""The record kinds of a link log (``drivers/record.py``) and what each is called outside it:
the CSV file of ``tribots log export --csv`` and the MCAP topic of ``--mcap``."""

__all__ = ["CSV_NAMES", "TOPICS", "csv_name", "flatten", "topic"]

CSV_NAMES = {
    "frame": "frames",
    "frame_skipped": "frames_skipped",
    "cmd": "commands",
    "event": "events",
    "decision": "decisions",
    "welcome": "welcomes",
    "status": "status",
    "reset": "resets",
}

TOPICS = {
    "frame": "/world",
    "frame_skipped": "/world/skipped",
    "cmd": "/command",
    "decision": "/behaviour",
    "event": "/link/event",
    "welcome": "/link/welcome",
    "status": "/robot/status",
    "reset": "/episode/reset",
}


def csv_name(kind: str) -> str:
    return CSV_NAMES.get(kind, "".join(c if c.isalnum() or c == "_" else "_" for c in kind))


def topic(kind: str) -> str:
    return TOPICS.get(kind, "/" + csv_name(kind))


def flatten(value: object, prefix: str = "", out: dict[str, object] | None = None) -> dict:
    """A nested map as flat columns: ``{"ball": [1, 2]}`` -> ``{"ball.0": 1, "ball.1": 2}``."""
    out = {} if out is None else out
    if isinstance(value, dict):
        for k, v in value.items():
            flatten(v, f"{prefix}.{k}" if prefix else str(k), out)
    elif isinstance(value, list | tuple):
        if not value:
            out[prefix] = ""
        for i, v in enumerate(value):
            flatten(v, f"{prefix}.{i}" if prefix else str(i), out)
    else:
        out[prefix] = value
    return out
