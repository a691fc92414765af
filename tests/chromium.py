"""A headless Chromium driven over the Chrome DevTools protocol (tests only).

Debian's ``chromium`` package (``make venv`` installs it as root); the page is opened
from a file with no network, its console errors and exceptions are collected, and a
full-page screenshot and element rectangles are returned. No browser is downloaded.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         # WebGL without a GPU: SwiftShader, which Chromium no longer picks by itself
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def chromium_path() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        p = shutil.which(name)
        if p:
            return p
    return None


class Page:
    """One page of a fresh headless Chromium (context manager)."""

    def __init__(self, width: int = 1280, height: int = 900) -> None:
        self.width, self.height = width, height

    def __enter__(self) -> "Page":
        from websockets.sync.client import connect

        exe = chromium_path()
        if exe is None:
            raise RuntimeError("chromium is not installed")
        self._dir = tempfile.mkdtemp(prefix="rigidfold-chromium-")
        self._proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={self._dir}", "--remote-debugging-port=0",
             f"--window-size={self.width},{self.height}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = Path(self._dir) / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while not (port_file.is_file() and len(port_file.read_text().split()) >= 2):
            if time.monotonic() > deadline or self._proc.poll() is not None:
                self.__exit__()
                raise RuntimeError("chromium did not start its DevTools endpoint")
            time.sleep(0.1)
        port, path = port_file.read_text().split()[:2]
        self._cm = connect(f"ws://127.0.0.1:{port}{path}", max_size=None, open_timeout=20)
        self._ws = self._cm.__enter__()
        self._id = 0
        self.events: list[dict[str, Any]] = []
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        self._session = self.call("Target.attachToTarget",
                                  {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log"):
            self.call(f"{domain}.enable", session=True)
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": self.width, "height": self.height, "deviceScaleFactor": 1,
                   "mobile": False}, session=True)
        return self

    def call(self, method: str, params: dict | None = None, *, session: bool = False,
             timeout: float = 60.0) -> dict[str, Any]:
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = self._session
        self._ws.send(json.dumps(msg))
        deadline = time.monotonic() + timeout
        while True:
            raw = self._ws.recv(timeout=max(deadline - time.monotonic(), 0.01))
            reply = json.loads(raw)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            if "method" in reply:
                self.events.append(reply)

    def open(self, path: str | os.PathLike, ready: str = "true", timeout: float = 90.0) -> None:
        """Navigate to the file and wait until the JS expression ``ready`` is true."""
        self.call("Page.navigate", {"url": Path(path).resolve().as_uri()}, session=True)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            r = self.evaluate(f"document.readyState === 'complete' && ({ready})")
            if r is True:
                return
            time.sleep(0.25)
        raise TimeoutError(f"the page did not become ready ({ready}) in {timeout} s")

    def evaluate(self, expression: str) -> Any:
        r = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                           "awaitPromise": True}, session=True)
        if "exceptionDetails" in r:
            raise RuntimeError(f"evaluate({expression!r}): {r['exceptionDetails']}")
        return r["result"].get("value")

    def errors(self) -> list[str]:
        """Console errors, uncaught exceptions and error log entries seen so far."""
        out = []
        for e in self.events:
            m, p = e.get("method"), e.get("params", {})
            if m == "Runtime.exceptionThrown":
                out.append(json.dumps(p.get("exceptionDetails", {}))[:500])
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append(" ".join(str(a.get("value", a.get("description", "")))
                                    for a in p.get("args", []))[:500])
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                out.append(p["entry"].get("text", "")[:500])
        return out

    def warnings(self) -> list[str]:
        return [" ".join(str(a.get("value", "")) for a in e["params"].get("args", []))
                for e in self.events if e.get("method") == "Runtime.consoleAPICalled"
                and e["params"].get("type") == "warning"]

    def screenshot(self) -> bytes:
        """A PNG of the whole page (the viewport grown to the page's height)."""
        h = int(self.evaluate("Math.ceil(document.documentElement.scrollHeight)"))
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": self.width, "height": h, "deviceScaleFactor": 1,
                   "mobile": False}, session=True)
        time.sleep(0.5)
        r = self.call("Page.captureScreenshot", {"format": "png", "captureBeyondViewport":
                                                 True}, session=True)
        return base64.b64decode(r["data"])

    def rect(self, selector: str) -> dict[str, float] | None:
        """The element's page rectangle (x, y, width, height), or None."""
        return self.evaluate(
            f"(() => {{ const e = document.querySelector({json.dumps(selector)});"
            f" if (!e) return null; const r = e.getBoundingClientRect();"
            f" return {{x: r.left + scrollX, y: r.top + scrollY, width: r.width,"
            f" height: r.height}}; }})()")

    def __exit__(self, *exc: object) -> None:
        try:
            if getattr(self, "_ws", None) is not None:
                try:
                    self.call("Browser.close", timeout=5)
                except Exception:                    # noqa: BLE001 - closing anyway
                    pass
                self._cm.__exit__(None, None, None)
        finally:
            if getattr(self, "_proc", None) is not None:
                try:
                    self._proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    self._proc.kill()
                    self._proc.wait()
            shutil.rmtree(self._dir, ignore_errors=True)
