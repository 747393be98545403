"""`uavrelay view` without a display, and `view --web`: the web viewer and the run's data on loopback.

The page and its wasm come over HTTP; the recording is read back through the viewer's gRPC endpoint
with `rerun download` and compared with recording.rrd; Debian's headless Chromium opens the printed
URL and the 3-D view's terrain is found in its screenshot.
"""

from __future__ import annotations

import io
import os
import selectors
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pyarrow as pa
import pytest
import rerun.chunk as rrc
from browser_util import Chromium, require_chromium
from PIL import Image

from uavrelay.tools import launcher
from uavrelay.tools.scene import height_colours
from uavrelay.tools.webview import stop_group

SCENARIO = Path("scenarios/paper_scenario1.toml")
UAVRELAY = [sys.executable, "-m", "uavrelay.tools.cli"]
Served = tuple[subprocess.Popen[bytes], str]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 3 s lockstep run of scenario 1 (its recording.rrd holds the terrain and 4 UAVs)."""
    out = tmp_path_factory.mktemp("view") / "run"
    assert launcher.run(SCENARIO, out, "lockstep", None, 3.0, quiet=True) == 0
    return out


def entity_times(rrd: Path) -> dict[str, set[int]]:
    """Entity path → its sim_time values (ns), with -1 standing for static data."""
    out: dict[str, set[int]] = {}
    for ch in rrc.RrdReader(rrd).stream():
        times = out.setdefault(ch.entity_path, set())
        if ch.is_static:
            times.add(-1)
            continue
        batch = ch.to_record_batch()
        if "sim_time" in batch.schema.names:
            times.update(x for x in batch.column("sim_time").cast(pa.int64()).to_pylist() if x is not None)
    return out


def read_line(proc: subprocess.Popen[bytes], timeout_s: float) -> str:
    """The first line proc writes on stdout; fails if it exits or timeout_s passes first."""
    assert proc.stdout is not None
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    buf = b""
    deadline = time.monotonic() + timeout_s
    while b"\n" not in buf:
        left = deadline - time.monotonic()
        assert left > 0 and proc.poll() is None, f"no URL on stdout (exit {proc.poll()}), got {buf!r}"
        if sel.select(left):
            chunk = os.read(proc.stdout.fileno(), 4096)
            assert chunk, "stdout closed before a URL"
            buf += chunk
    return buf.split(b"\n", 1)[0].decode().strip()


@contextmanager
def viewer(
    args: list[str], env: dict[str, str], stderr: Path
) -> Iterator[tuple[subprocess.Popen[bytes], str]]:
    """`uavrelay view ARGS` as a child (own process group) and the URL it prints; SIGTERM at the end."""
    with stderr.open("wb") as err:
        proc = subprocess.Popen(
            [*UAVRELAY, "view", *args], env=env, stdout=subprocess.PIPE, stderr=err, start_new_session=True
        )
        try:
            yield proc, read_line(proc, 60.0)
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                raise


def ports(url: str) -> tuple[int, int]:
    """The web viewer's HTTP port and the gRPC port named in its ?url=."""
    u = urlparse(url)
    grpc = urlparse(unquote(u.query.removeprefix("url=")))
    assert u.hostname == "127.0.0.1" and grpc.hostname == "127.0.0.1" and grpc.path == "/proxy", url
    assert u.port is not None and grpc.port is not None
    return u.port, grpc.port


def listening(port: int) -> bool:
    """Whether 127.0.0.1:port accepts a connection now."""
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=1.0):
            return True
    except OSError:
        return False


def env_without_display(**extra: str) -> dict[str, str]:
    """The environment minus DISPLAY and WAYLAND_DISPLAY, plus extra."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    return {**env, **extra}


def read_back(grpc_port: int, dest: Path, want: dict[str, set[int]], timeout_s: float) -> dict[str, set[int]]:
    """Stream the recording from the gRPC endpoint with `rerun download` until it holds every entity
    and time of want (or timeout_s passes); returns what was read."""
    dest.mkdir()
    rerun = Path(sys.executable).parent / "rerun"
    url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
    got: dict[str, set[int]] = {}
    with (dest / "download.log").open("wb") as log:
        dl = subprocess.Popen(
            [str(rerun), "download", "-o", str(dest), url], stdout=log, stderr=log, start_new_session=True
        )
        try:
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline and got != want:
                for rrd in dest.glob("*.rrd"):
                    try:
                        got = entity_times(rrd)
                    except Exception:  # a message still being written: read again
                        continue
                time.sleep(0.2)
        finally:
            stop_group(dl)  # `rerun` is a wrapper: its group holds the real binary
    return got


def test_view_without_a_display_serves_the_page_and_the_recording(run_dir: Path, tmp_path: Path) -> None:
    """With neither DISPLAY nor WAYLAND_DISPLAY, `uavrelay view DIR` says so, serves the viewer's page and
    wasm over HTTP and the run's whole recording over gRPC, on 127.0.0.1, until SIGTERM."""
    err = tmp_path / "view.err"
    with viewer([str(run_dir)], env_without_display(), err) as (proc, url):
        web, grpc = ports(url)
        with urllib.request.urlopen(url, timeout=10) as page:
            assert page.status == 200
            html = page.read().decode()
        assert "re_viewer" in html, html[:500]
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/re_viewer_bg.wasm", timeout=30) as wasm:
            assert wasm.status == 200 and wasm.read(4) == b"\0asm"
        want = entity_times(run_dir / "recording.rrd")
        assert {"/world/terrain", "/world/uav/1/position", "/gs/topology/links"} <= set(want)
        got = read_back(grpc, tmp_path / "dl", want, 60.0)
        assert got == want
        assert max(want["/world/uav/4/position"]) == 3_000_000_000
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 0
    assert not listening(web) and not listening(grpc)
    text = err.read_text()
    assert "no display" in text and "web viewer" in text, text


def terrain_fraction(png: bytes) -> float:
    """The share of the screenshot's pixels in the terrain's lowland colours (recorder.height_colours
    at the low end: green, G well above R and B), which no other element of the viewer shows in bulk."""
    a = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    return float(((g > 120) & (g > r + 30) & (g > b + 30)).mean())


def test_web_viewer_draws_the_terrain_in_headless_chromium(run_dir: Path, tmp_path: Path) -> None:
    """`uavrelay view --web DIR` (even with DISPLAY set) serves a page that headless Chromium, without a
    GPU, draws: the 3-D view shows the terrain mesh's colours within the deadline."""
    exe = require_chromium()
    low = height_colours(np.array([0.0, 1.0, 2.0]))[0]
    assert low[1] > low[0] + 30 and low[1] > low[2] + 30, low  # the lowest land is green
    env = env_without_display(DISPLAY=":99")
    with viewer(["--web", str(run_dir)], env, tmp_path / "view.err") as (proc, url):
        ports(url)
        browser = Chromium(exe, tmp_path / "profile", tmp_path / "chromium.log")
        try:
            browser.navigate(url)
            deadline = time.monotonic() + 75.0
            frac, png = 0.0, b""
            while frac < 0.01 and time.monotonic() < deadline:
                png = browser.screenshot()
                frac = terrain_fraction(png)
            (tmp_path / "viewer.png").write_bytes(png)
            if keep := os.environ.get("UAVRELAY_KEEP_SCREENSHOT"):
                Path(keep).write_bytes(png)
            assert frac >= 0.01, (frac, tmp_path / "viewer.png", browser.console()[-20:])
        finally:
            browser.close()
        assert proc.poll() is None
