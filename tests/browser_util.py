"""Debian's Chromium, headless, driven through the DevTools protocol over its pipe (fds 3 and 4).

No websocket and no downloaded browser: ``--remote-debugging-pipe`` makes Chromium read commands
from fd 3 and write replies and events to fd 4, as NUL-separated JSON.
"""

from __future__ import annotations

import base64
import contextlib
import fcntl
import json
import os
import select
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest

# Under these flags the Rerun web viewer draws its 3-D view in a headless Chromium without a GPU: WebGL
# through ANGLE on SwiftShader (the page then shows "Software rasterizer").
CHROMIUM_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-extensions",
    "--disable-background-networking",
)


def chromium_path() -> str | None:
    """Debian's chromium on PATH, or None."""
    return shutil.which("chromium")


def require_chromium() -> str:
    """Chromium's path; skip without it on a developer machine, fail under CI (CI=true)."""
    exe = chromium_path()
    if exe:
        return exe
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail("Chromium is required under CI (apt-get install chromium), but it is not on PATH")
    pytest.skip("Chromium is not installed (apt-get install chromium)")


class Chromium:
    """A headless Chromium child (own process group) with one page attached over the DevTools pipe."""

    def __init__(self, exe: str, profile: Path, log: Path, width: int = 1280, height: int = 800) -> None:
        """Start Chromium with a fresh profile dir, its output in log, and attach to its blank page."""
        cmd_r, cmd_w = os.pipe()
        ev_r, ev_w = os.pipe()

        def child_fds() -> None:
            a = fcntl.fcntl(cmd_r, fcntl.F_DUPFD, 10)
            b = fcntl.fcntl(ev_w, fcntl.F_DUPFD, 10)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self._log = log.open("wb")
        flags = [*CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}"]
        self.proc = subprocess.Popen(
            [exe, "--remote-debugging-pipe", *flags, "about:blank"],
            preexec_fn=child_fds,
            close_fds=False,
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        os.close(cmd_r)
        os.close(ev_w)
        self._w, self._r = cmd_w, ev_r
        self._buf = b""
        self._id = 0
        self.events: list[dict[str, Any]] = []
        targets = self.send("Target.getTargets")["targetInfos"]
        page = next(t for t in targets if t["type"] == "page")
        self.session = self.send("Target.attachToTarget", {"targetId": page["targetId"], "flatten": True})[
            "sessionId"
        ]
        for domain in ("Page", "Runtime", "Log"):
            self.send(f"{domain}.enable", session=self.session)
        metrics = {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False}
        self.send("Emulation.setDeviceMetricsOverride", metrics, session=self.session)

    def _message(self, deadline: float) -> dict[str, Any]:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._r], [], [], left)[0]:
                raise TimeoutError("no answer from Chromium")
            data = os.read(self._r, 1 << 20)
            if not data:
                raise EOFError("Chromium closed its DevTools pipe")
            self._buf += data
        raw, self._buf = self._buf.split(b"\0", 1)
        msg: dict[str, Any] = json.loads(raw)
        return msg

    def send(
        self,
        method: str,
        params: dict[str, Any] | None = None,
        session: str | None = None,
        timeout_s: float = 60,
    ) -> dict[str, Any]:
        """One DevTools command and its result (events received meanwhile go to self.events)."""
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout_s
        while True:
            reply = self._message(deadline)
            if reply.get("id") != self._id:
                self.events.append(reply)
                continue
            if "error" in reply:
                raise RuntimeError(f"{method}: {reply['error']}")
            result: dict[str, Any] = reply.get("result", {})
            return result

    def navigate(self, url: str, timeout_s: float = 60.0) -> None:
        """Load url in the page and wait for its load event."""
        seen = len(self.events)
        self.send("Page.navigate", {"url": url}, session=self.session)
        deadline = time.monotonic() + timeout_s
        while True:
            if any(e.get("method") == "Page.loadEventFired" for e in self.events[seen:]):
                return
            self.events.append(self._message(deadline))

    def screenshot(self) -> bytes:
        """The page as PNG bytes."""
        shot = self.send("Page.captureScreenshot", {"format": "png"}, session=self.session, timeout_s=90)
        return base64.b64decode(shot["data"])

    def console(self) -> list[str]:
        """The page's console messages, exceptions and log entries so far (one line each, shortened)."""
        out = []
        for e in self.events:
            p = e.get("params", {})
            if e.get("method") == "Runtime.consoleAPICalled":
                text = " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", []))
                out.append(f"console.{p.get('type')}: {text[:200]}")
            elif e.get("method") == "Runtime.exceptionThrown":
                out.append(f"exception: {json.dumps(p.get('exceptionDetails'))[:300]}")
            elif e.get("method") == "Log.entryAdded":
                out.append(f"log.{p['entry']['level']}: {p['entry']['text'][:200]}")
        return out

    def close(self) -> None:
        """Close the browser; kill its process group if it does not exit within 10 s."""
        with contextlib.suppress(TimeoutError, EOFError, RuntimeError, OSError):
            self.send("Browser.close", timeout_s=5)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, 9)
            self.proc.wait()
        for fd in (self._w, self._r):
            os.close(fd)
        self._log.close()
