"""`uavrelay view`: a run's recording.rrd in the viewer shipped with rerun-sdk, native or on the web.

The native viewer needs a display (winit: X11 or Wayland). Without one, or with ``--web``, the same
``rerun`` executable serves its web viewer (offline, the viewer's wasm ships in the wheel) over HTTP
and the recording over gRPC, both on 127.0.0.1 only; the browser opens the printed URL, whose
``?url=rerun+http://127.0.0.1:<grpc>/proxy`` points the page at the gRPC endpoint.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from types import FrameType
from urllib.parse import quote

from uavrelay.tools.launcher import free_port

HOST = "127.0.0.1"
START_TIMEOUT_S = 60.0


def rerun_command() -> list[str]:
    """The argv prefix that runs the rerun CLI of this environment (the venv's, else PATH's)."""
    exe = Path(sys.executable).parent / "rerun"
    if exe.is_file() and os.access(exe, os.X_OK):
        return [str(exe)]
    found = shutil.which("rerun")
    return [found] if found else [sys.executable, "-m", "rerun"]


def has_display(env: Mapping[str, str] = os.environ) -> bool:
    """Whether a native window can open: always off Linux; on Linux DISPLAY or WAYLAND_DISPLAY is set."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def grpc_url(grpc_port: int) -> str:
    """The viewer's gRPC proxy endpoint on loopback, as `rerun` and the web viewer name it."""
    return f"rerun+http://{HOST}:{grpc_port}/proxy"


def web_url(web_port: int, grpc_port: int) -> str:
    """The page to open: the web viewer on web_port, pointed at the gRPC endpoint on grpc_port."""
    return f"http://{HOST}:{web_port}/?url={quote(grpc_url(grpc_port), safe='')}"


def wait_listening(port: int, proc: subprocess.Popen[bytes], timeout_s: float) -> bool:
    """Wait until 127.0.0.1:port accepts a connection (True), proc exits or timeout_s passes (False)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            with socket.create_connection((HOST, port), timeout=0.5):
                return True
        except OSError:
            time.sleep(0.05)
    return False


def view_native(rrd: Path) -> int:
    """Open rrd in the native viewer (a window); returns its exit status."""
    return subprocess.call([*rerun_command(), str(rrd)])


def view_web(rrd: Path, web_port: int = 0, grpc_port: int = 0) -> int:
    """Serve rrd in the web viewer until SIGINT/SIGTERM, printing the URL to open on stdout.

    Ports of 0 mean a free one each. The rerun child's own output goes to stderr. Returns 0 when
    stopped by a signal, else the child's exit status (1 if it never listened).
    """
    web_port = web_port or free_port()
    while not grpc_port or grpc_port == web_port:
        grpc_port = free_port()
    cmd = [*rerun_command(), str(rrd), "--serve-web", "--bind", HOST]
    cmd += ["--port", str(grpc_port), "--web-viewer-port", str(web_port)]
    # its own process group: `rerun` is a Python wrapper around the real binary, the group holds both
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=sys.stderr.fileno(), start_new_session=True)
    stopped: list[int] = []

    def stop(signum: int, _frame: FrameType | None) -> None:
        stopped.append(signum)
        signal_group(proc, signal.SIGTERM)

    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        if not (wait_listening(web_port, proc, START_TIMEOUT_S) and wait_listening(grpc_port, proc, 5.0)):
            if not stopped:
                print(
                    f"uavrelay view: error: the web viewer did not start ({' '.join(cmd)})", file=sys.stderr
                )
            return 0 if stopped else (proc.poll() or 1)
        print(web_url(web_port, grpc_port), flush=True)
        print(
            f"uavrelay view: serving {rrd} in Rerun's web viewer: open the URL above in a browser "
            f"(gRPC {grpc_url(grpc_port)}); Ctrl-C stops",
            file=sys.stderr,
            flush=True,
        )
        status = proc.wait()
        return 0 if stopped else status
    finally:
        stop_group(proc)
        for s, h in old.items():
            signal.signal(s, h)


def signal_group(proc: subprocess.Popen[bytes], sig: signal.Signals) -> None:
    """Send sig to proc's process group (proc leads it); nothing if it is gone."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)


def stop_group(proc: subprocess.Popen[bytes], timeout_s: float = 10.0) -> None:
    """SIGTERM proc's process group, wait for proc and the group to end, SIGKILL it after timeout_s."""
    signal_group(proc, signal.SIGTERM)
    deadline = time.monotonic() + timeout_s
    try:
        proc.wait(timeout=timeout_s)
        while time.monotonic() < deadline and group_alive(proc.pid):
            time.sleep(0.05)
    except subprocess.TimeoutExpired:
        pass
    if proc.poll() is None or group_alive(proc.pid):
        signal_group(proc, signal.SIGKILL)
        proc.wait()


def group_alive(pgid: int) -> bool:
    """Whether any process is left in process group pgid."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True
