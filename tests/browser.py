"""A real browser for the tests: headless Chromium driven over the DevTools protocol on a pipe
(``--remote-debugging-pipe``: JSON messages ending in NUL on file descriptors 3 and 4), so that
no websocket client nor driver package is needed and no port is opened.

``render(path, width)`` loads a local HTML file in a window ``width`` CSS pixels wide and
returns the page's measured widths and a full-page PNG screenshot."""

from __future__ import annotations

import base64
import fcntl
import json
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

# What Chromium needs to run headless as root in a container, and to stay off the network.
FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-dev-shm-usage", "--hide-scrollbars", "--mute-audio", "--remote-debugging-pipe",
]

# Measured in the page once it has loaded (fonts and layout included).
MEASURE = """JSON.stringify({
  scrollWidth: document.documentElement.scrollWidth,
  bodyScrollWidth: document.body.scrollWidth,
  innerWidth: window.innerWidth,
  scrollHeight: document.documentElement.scrollHeight,
  wide: Array.from(document.querySelectorAll('body *'))
    .filter(e => e.getBoundingClientRect().right > window.innerWidth + 0.5)
    .slice(0, 5).map(e => e.tagName + ' ' + (e.textContent || '').slice(0, 60)),
  external: Array.from(document.querySelectorAll('link[href], script[src], img[src], iframe'))
    .map(e => e.outerHTML.slice(0, 80)),
  headings: Array.from(document.querySelectorAll('h2')).map(h => h.textContent),
})"""


def chromium() -> str | None:
    """The Chromium executable on PATH (Debian's ``chromium``), or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


@dataclass
class Rendered:
    scroll_width: int
    body_scroll_width: int
    inner_width: int
    scroll_height: int
    wide: list[str]
    external: list[str]
    headings: list[str]
    png: bytes


class _Pipe:
    """The DevTools protocol over the two pipes: one command at a time, events kept aside."""

    def __init__(self, proc: subprocess.Popen, to_browser: int, from_browser: int):
        self.proc, self.w, self.r = proc, to_browser, from_browser
        self.buf, self.next_id, self.events = b"", 0, []

    def _read_message(self, deadline: float) -> dict:
        while b"\0" not in self.buf:
            if time.monotonic() > deadline:
                raise TimeoutError("Chromium did not answer over the DevTools pipe")
            chunk = os.read(self.r, 1 << 16)
            if not chunk:
                raise RuntimeError(f"Chromium closed the DevTools pipe (exit code {self.proc.poll()})")
            self.buf += chunk
        msg, self.buf = self.buf.split(b"\0", 1)
        return json.loads(msg)

    def send(self, method: str, params: dict | None = None, session: str | None = None,
             timeout: float = 60.0) -> dict:
        self.next_id += 1
        cmd = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            cmd["sessionId"] = session
        os.write(self.w, json.dumps(cmd).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            msg = self._read_message(deadline)
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)

    def wait_event(self, method: str, session: str, timeout: float = 60.0) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            for i, e in enumerate(self.events):
                if e.get("method") == method and e.get("sessionId") == session:
                    return self.events.pop(i)
            self.events.append(self._read_message(deadline))


def render(page: Path, width: int = 1024, height: int = 768) -> Rendered:
    """Loads ``page`` in headless Chromium at a window ``width`` x ``height`` CSS pixels
    (device scale 1) and measures it."""
    exe = chromium()
    if exe is None:
        raise FileNotFoundError("chromium is not installed")
    with tempfile.TemporaryDirectory(prefix="modelfree-chromium-") as profile:
        # fd 3: commands to the browser; fd 4: its answers.
        cmd_r, cmd_w = os.pipe()
        ans_r, ans_w = os.pipe()

        def child_fds():
            # Moved above 10 first, so that placing one on 3 or 4 cannot close the other.
            a, b = fcntl.fcntl(cmd_r, fcntl.F_DUPFD, 10), fcntl.fcntl(ans_w, fcntl.F_DUPFD, 10)
            os.dup2(a, 3)
            os.dup2(b, 4)

        proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            preexec_fn=child_fds, pass_fds=(3, 4))
        os.close(cmd_r)
        os.close(ans_w)
        pipe = _Pipe(proc, cmd_w, ans_r)
        try:
            target = pipe.send("Target.createTarget", {"url": "about:blank"})["targetId"]
            s = pipe.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
            pipe.send("Emulation.setDeviceMetricsOverride",
                      {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False}, s)
            pipe.send("Page.enable", {}, s)
            pipe.send("Page.navigate", {"url": page.resolve().as_uri()}, s)
            pipe.wait_event("Page.loadEventFired", s)
            value = pipe.send("Runtime.evaluate", {"expression": MEASURE, "returnByValue": True,
                                                   "awaitPromise": True}, s)["result"]["value"]
            m = json.loads(value)
            png = base64.b64decode(pipe.send("Page.captureScreenshot",
                                             {"format": "png", "captureBeyondViewport": True}, s)["data"])
            try:
                pipe.send("Browser.close", timeout=10)
            except (RuntimeError, TimeoutError):
                pass
        finally:
            os.close(cmd_w)
            os.close(ans_r)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    return Rendered(m["scrollWidth"], m["bodyScrollWidth"], m["innerWidth"], m["scrollHeight"], m["wide"],
                    m["external"], m["headings"], png)
