"""A process that cannot reach its router says so in one line and exits 2 (no Zenoh traceback)."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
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
    assert "most likely unreachable" in errors[0], errors[0]


@pytest.fixture(scope="module")
def acl_router(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    """The real router with access control (credentials of `uavrelay creds`): (endpoint, creds folder)."""
    creds = tmp_path_factory.mktemp("creds") / "creds"
    cli = [sys.executable, "-m", "uavrelay.tools.cli", "creds", str(SCENARIO), "--out", str(creds)]
    assert subprocess.run([*cli, "--run", "r"], capture_output=True, timeout=120, cwd=ROOT).returncode == 0
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cmd = [
        sys.executable,
        "-m",
        "uavrelay.tools.router",
        "--listen",
        endpoint,
        "--auth",
        str(creds / "router"),
    ]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, cwd=ROOT)
    try:
        assert p.stdout is not None and p.stdout.readline().strip() == b"ready"
        yield endpoint, creds
    finally:
        p.terminate()
        p.wait(timeout=30)


def agent(endpoint: str, *creds: str) -> subprocess.CompletedProcess[str]:
    """UAV 1's agent started by hand against endpoint with the given --creds flags."""
    cmd = [sys.executable, "-m", "agents", "--connect", endpoint, "--run", "r", "--scenario", str(SCENARIO)]
    return subprocess.run([*cmd, "--uav", "1", *creds], capture_output=True, text=True, timeout=180, cwd=ROOT)


def one_error(p: subprocess.CompletedProcess[str]) -> str:
    """The only line on stderr of a process that exited 2."""
    assert p.returncode == 2, p.stderr[-2000:]
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr[-2000:]
    assert lines[0].startswith("agents: error: ")
    return lines[0]


def test_refused_credentials_are_one_error_naming_both_causes(
    acl_router: tuple[str, Path], tmp_path: Path
) -> None:
    endpoint, creds = acl_router
    login = json.loads((creds / "uav1" / "login.json").read_text())
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"user": "uav1", "password": login["password"] + "x"}))
    for flags, who in ((["--creds", str(wrong)], "user 'uav1'"), ([], "no credentials")):
        line = one_error(agent(endpoint, *flags))
        assert f"cannot open the bus at {endpoint} with {who}" in line, line
        assert "unreachable" in line and "refused this client's credentials" in line, line
        assert "most likely the credentials" in line, line


def test_a_missing_credential_file_is_one_error(tmp_path: Path) -> None:
    line = one_error(agent(f"tcp/127.0.0.1:{free_port()}", "--creds", str(tmp_path / "none.json")))
    assert f"credential file {tmp_path / 'none.json'}: cannot use it" in line, line
