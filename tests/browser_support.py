"""Headless Chromium driven over the DevTools protocol with the ``websockets`` client (no
browser-automation package): start it on a page, evaluate JavaScript in the page, take a
screenshot. Used by the view's browser tests and to make ``docs/view.png``::

    python tests/browser_support.py docs/view.png
"""

import argparse
import base64
import itertools
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any

from websockets.sync.client import connect

CHROMIUM = Path("/usr/bin/chromium")

FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-default-apps",
    "--disable-extensions",
    "--hide-scrollbars",
)
"""Without the background-networking ones a closed network refuses many connections."""


class Browser:
    """Chromium showing ``url``; :meth:`evaluate` runs an expression in the page."""

    def __init__(self, url: str, profile: Path, size: tuple[int, int] = (1280, 820)) -> None:
        profile.mkdir(parents=True, exist_ok=True)
        self.proc = subprocess.Popen(
            [str(CHROMIUM), *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-port=0",
             f"--window-size={size[0]},{size[1]}", url],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )  # fmt: skip
        self._ids = itertools.count(1)
        self.ws = None
        try:
            port = self._devtools_port(profile / "DevToolsActivePort")
            self._ws_cm = connect(self._page_socket(port), max_size=64 << 20, open_timeout=30)
            self.ws = self._ws_cm.__enter__()
        except BaseException:
            self.close()
            raise

    def _devtools_port(self, path: Path, timeout: float = 90.0) -> int:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise RuntimeError(f"chromium exited ({self.proc.returncode})")
            if path.exists():
                text = path.read_text().split()
                if text:
                    return int(text[0])
            time.sleep(0.1)
        raise TimeoutError("chromium did not open its DevTools port")

    def _page_socket(self, port: int, timeout: float = 60.0) -> str:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
                pages = [t for t in json.load(r) if t.get("type") == "page"]
            if pages:
                return pages[0]["webSocketDebuggerUrl"]
            time.sleep(0.1)
        raise TimeoutError("chromium shows no page")

    def call(self, method: str, timeout: float = 30.0, **params: Any) -> dict:
        """One DevTools command; its result (events in between are skipped)."""
        i = next(self._ids)
        self.ws.send(json.dumps({"id": i, "method": method, "params": params}))
        end = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv(timeout=max(0.01, end - time.monotonic())))
            if msg.get("id") == i:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg["result"]

    def evaluate(self, expression: str) -> Any:
        r = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in r:
            raise RuntimeError(f"the page raised: {r['exceptionDetails']}")
        return r["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 60.0) -> Any:
        """The value of ``expression`` once it is truthy (the page may still be loading:
        an expression that raises counts as not yet)."""
        end = time.monotonic() + timeout
        last = None
        while time.monotonic() < end:
            try:
                v = self.evaluate(expression)
            except RuntimeError as e:
                v, last = None, e
            if v:
                return v
            time.sleep(0.05)
        raise TimeoutError(f"the page never showed {expression} (last error: {last})")

    def screenshot(self, path: Path) -> Path:
        """The whole page, also what is below the window."""
        size = self.call("Page.getLayoutMetrics")["cssContentSize"]
        clip = {"x": 0, "y": 0, "width": size["width"], "height": size["height"], "scale": 1}
        r = self.call("Page.captureScreenshot", format="png", clip=clip, captureBeyondViewport=True)
        path.write_bytes(base64.b64decode(r["data"]))
        return path

    def close(self) -> None:
        if self.ws is not None:
            self._ws_cm.__exit__(None, None, None)
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(10)

    def __enter__(self) -> "Browser":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Tribots:
    """``tribots ARGV...`` in a session of its own, its stderr read as it comes: with --json
    the live lines (``view: http://...``) go there. :meth:`interrupt` is Ctrl-C."""

    def __init__(self, *argv: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tribots.cli", *argv],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        self.lines: list[str] = []
        self.url: str | None = None
        self._seen = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.append(line)
            if line.startswith("view: http"):
                self.url = line.split()[1]
                self._seen.set()

    def wait_url(self, timeout: float = 120.0) -> str:
        if not self._seen.wait(timeout) or self.url is None:
            raise TimeoutError("no view URL: " + "".join(self.lines))
        return self.url

    def interrupt(self, timeout: float = 60.0) -> tuple[int, str]:
        """Ctrl-C; (exit code, stdout)."""
        os.killpg(self.proc.pid, signal.SIGINT)
        out, _ = self.proc.communicate(timeout=timeout)
        return self.proc.returncode, out

    def __enter__(self) -> "Tribots":
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(10)


def screenshot(path: Path, size: tuple[int, int] = (1280, 760)) -> Path:
    """``docs/view.png``: the page of a running ``tribots run --lockstep --view``, once the
    tree shows options passed over and an intercept a second into its episode."""
    with tempfile.TemporaryDirectory() as tmp, Tribots(
        "run", "--lockstep", "--episodes", "5000", "--view", "--view-port", "0",
        "--no-plots", "--out", str(Path(tmp) / "out"), "--json",
    ) as run:  # fmt: skip
        with Browser(run.wait_url(), Path(tmp) / "profile", size) as b:
            shows = ("document.querySelectorAll('#tree .node.passed').length > 0 && "
                     "document.querySelector('#tree .node.leaf') !== null && "
                     "document.getElementById('path').textContent.includes('intercept') && "
                     "parseFloat(document.getElementById('t').textContent) > 1.2 && "
                     "Number(document.getElementById('rate').textContent) >= 10")  # fmt: skip
            # once it does, the page stops drawing what comes (else the next tick may be in
            # the picture): the same check and the freeze in one evaluation
            freeze = "state.ws.onclose = null; state.ws.onmessage = null; return true;"
            b.wait_for(f"(() => {{ if (!({shows})) return false; {freeze} }})()", 120)
            b.screenshot(path)
        run.interrupt()
    return path


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=screenshot.__doc__)
    ap.add_argument("png", type=Path, help="where the screenshot goes (docs/view.png)")
    print(screenshot(ap.parse_args().png))
