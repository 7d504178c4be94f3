"""Headless Chromium driven over the DevTools protocol with the ``websockets`` client (no
browser-automation package): start it on a page, evaluate JavaScript in the page, take a
screenshot. Used by the view's browser test and to make ``docs/view.png``."""

import base64
import itertools
import json
import subprocess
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
        r = self.call("Page.captureScreenshot", format="png")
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
