"""A real headless browser for the tests: Debian's chromium, driven over the DevTools
protocol (its --remote-debugging-port) with the ``websockets`` package."""
from __future__ import annotations

import base64
import itertools
import json
import shutil
import subprocess
import time
import urllib.request
from contextlib import ExitStack
from pathlib import Path

from websockets.sync.client import connect

from c130_bringup.graph import processes

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
#: What the closed network needs: no background connections, no first-run work.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--window-size=1280,1000")


def available() -> bool:
    return Path(CHROMIUM).exists()


class Chromium:
    """One browser on ``url`` with a fresh profile under ``directory``; ``evaluate`` runs
    JavaScript in the page, ``screenshot`` saves a PNG. Use as a context manager."""

    def __init__(self, url: str, directory: Path):
        self.profile = Path(directory) / "chromium-profile"
        self.log = Path(directory) / "chromium.log"
        self.proc = processes.start(
            [CHROMIUM, *FLAGS, f"--user-data-dir={self.profile}", "--remote-debugging-port=0",
             "about:blank"], stdout=subprocess.DEVNULL, stderr=self.log.open("w"))
        self.ids = itertools.count(1)
        self.stack = ExitStack()  # websockets wants its connection used as a context
        try:
            self.socket = self.stack.enter_context(
                connect(self._page_target(), max_size=None, open_timeout=10))
            self.call("Page.enable")
            self.call("Runtime.enable")
            self.navigate(url)
        except BaseException:
            self.close()
            raise

    def _page_target(self, timeout: float = 30.0) -> str:
        """The page's DevTools WebSocket, once chromium has written its port."""
        active = self.profile / "DevToolsActivePort"
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"chromium exited with {self.proc.returncode}: "
                                   f"{self.log.read_text()[-2000:]}")
            if active.exists() and active.read_text().strip():
                port = active.read_text().split()[0]
                try:
                    with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list",
                                                timeout=5) as answer:
                        targets = json.load(answer)
                except OSError:
                    targets = []
                pages = [t for t in targets if t.get("type") == "page"]
                if pages:
                    return pages[0]["webSocketDebuggerUrl"]
            time.sleep(0.1)
        raise TimeoutError("chromium's DevTools did not come up")

    def call(self, method: str, timeout: float = 30.0, **params) -> dict:
        """One DevTools command and its result (events in between are skipped)."""
        request = next(self.ids)
        self.socket.send(json.dumps({"id": request, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no answer to {method} within {timeout} s")
            message = json.loads(self.socket.recv(timeout=left))
            if message.get("id") == request:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})

    def navigate(self, url: str, timeout: float = 30.0) -> None:
        """Open ``url`` and wait until the page has loaded."""
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + timeout
        while self.evaluate("document.readyState + ' ' + location.href") != f"complete {url}":
            if time.monotonic() > deadline:
                raise TimeoutError(f"{url} did not load within {timeout} s")
            time.sleep(0.05)

    def evaluate(self, expression: str):
        """The value of a JavaScript expression in the page (JSON-serialisable)."""
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def screenshot(self, path: Path) -> Path:
        data = self.call("Page.captureScreenshot", format="png")["data"]
        Path(path).write_bytes(base64.b64decode(data))
        return Path(path)

    def close(self) -> None:
        self.stack.close()
        processes.stop(self.proc)
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> Chromium:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
