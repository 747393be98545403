"""A process that cannot reach its router says so in one line and exits 2 (no Zenoh traceback)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from uavrelay.tools.launcher import free_port

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "paper_scenario1.toml"


@pytest.mark.parametrize(
    ("module", "extra"),
    [("agents", ["--uav", "1"]), ("ground_station", []), ("uavrelay.tools.recorder", ["--out", "OUT"])],
)
def test_no_router_is_one_clear_error(tmp_path: Path, module: str, extra: list[str]) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"  # nothing listens there
    args = [str(tmp_path) if a == "OUT" else a for a in extra]
    cmd = [
        sys.executable,
        "-m",
        module,
        "--connect",
        endpoint,
        "--run",
        "r",
        "--scenario",
        str(SCENARIO),
        *args,
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=180, cwd=ROOT)
    assert p.returncode == 2, p.stderr[-2000:]
    errors = [line for line in p.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and "Traceback" not in p.stderr, p.stderr[-2000:]
    assert f"cannot open the bus at {endpoint}" in errors[0] and "unreachable" in errors[0]
