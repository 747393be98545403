"""`uavrelay creds`: every role's credential and the router's ACL, private, random, never committed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from uavrelay import acl

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "paper_scenario1.toml"
ROLES = ["world", "ground_station", "recorder", "launcher", "uav1", "uav2", "uav3", "uav4"]


def creds(out: Path, *flags: str) -> subprocess.CompletedProcess[str]:
    """`uavrelay creds` as a user types it."""
    cmd = [sys.executable, "-m", "uavrelay.tools.cli", "creds", str(SCENARIO), "--out", str(out), *flags]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)


def test_every_role_gets_its_own_private_random_credential(tmp_path: Path) -> None:
    assert creds(tmp_path / "a", "--run", "r1").returncode == 0
    assert creds(tmp_path / "b", "--run", "r1").returncode == 0
    logins = {}
    for role in ROLES:
        path = tmp_path / "a" / role / "login.json"
        assert path.stat().st_mode & 0o777 == 0o600 and path.parent.stat().st_mode & 0o777 == 0o700
        logins[role] = json.loads(path.read_text())
        assert logins[role]["user"] == role and len(logins[role]["password"]) >= 32
        other = json.loads((tmp_path / "b" / role / "login.json").read_text())["password"]
        assert other != logins[role]["password"]  # new at each call
    assert len({v["password"] for v in logins.values()}) == len(ROLES)
    router = tmp_path / "a" / "router"
    assert (router / "users.txt").stat().st_mode & 0o777 == 0o600
    users = dict(line.split(":", 1) for line in (router / "users.txt").read_text().splitlines())
    assert users == {r: v["password"] for r, v in logins.items()}
    assert json.loads((router / "acl.json").read_text()) == acl.acl_config("r1", [1, 2, 3, 4])


def test_the_run_id_defaults_to_the_scenario_name_and_a_bad_one_writes_nothing(tmp_path: Path) -> None:
    assert creds(tmp_path / "a").returncode == 0
    written = json.loads((tmp_path / "a" / "router" / "acl.json").read_text())
    assert written == acl.acl_config("paper_scenario1", [1, 2, 3, 4])
    bad = creds(tmp_path / "b", "--run", "no/slash")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "run id" in bad.stderr, bad.stderr
    assert not (tmp_path / "b").exists()


def test_credentials_are_never_committed() -> None:
    for path in ("creds/uav1/login.json", "runs/x/creds/router/users.txt", "build/creds/x"):
        p = subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT, timeout=30)
        assert p.returncode == 0, f"{path} is not ignored by .gitignore"
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert not [f for f in tracked.stdout.splitlines() if f.endswith(("login.json", "users.txt"))]
