"""A viewer without a browser: reads the view's websocket and counts what it gets, in a
process of its own (``python -m tribots.view.viewer URL``), so that ``tribots bench loop
--view`` measures the loop with a real client connected (its reading costs the loop's
process nothing, as a browser's would not)."""

import json
import sys

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Read until the server closes; print ``{"messages": N, "bytes": B}``."""
    url = (argv or sys.argv[1:])[0]
    ws_url = url.replace("http://", "ws://").rstrip("/") + "/ws"
    n = size = 0
    try:
        with connect(ws_url, max_size=None, open_timeout=30) as ws:
            for msg in ws:
                n += 1
                size += len(msg)
    except (ConnectionClosed, OSError):
        pass
    print(json.dumps({"messages": n, "bytes": size}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
