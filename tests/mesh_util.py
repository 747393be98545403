"""Helpers of the mesh compose tests: a generated two-host compose file, a project of it, router load.

The file is written by the user's command (`uavrelay compose SCENARIO --hosts 2 --out FILE`); the
project has a unique name and the caller always takes it down. A router's load is read two ways: the
mesh as Zenoh's admin space shows it (`uavrelay routers --json`, run inside router-a), and the bytes
and packets of each of the router container's interfaces (the router is the only process in it),
each interface named by the docker network it is on.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from test_compose import Compose, compose_command

ROOT = Path(__file__).resolve().parents[1]
IMAGE = os.environ.get("UAVRELAY_IMAGE", "uavrelay:latest")

_IFACES = (
    "import json, os; b = '/sys/class/net'; print(json.dumps({i: dict(mac=open(f'{b}/{i}/address').read()"
    ".strip(), **{k: int(open(f'{b}/{i}/statistics/{k}').read()) for k in ('rx_bytes', 'tx_bytes', "
    "'rx_packets', 'tx_packets')}) for i in os.listdir(b) if i != 'lo'}))"
)


def require_image() -> None:
    """Fail (never skip) without the image: `make image`, or UAVRELAY_IMAGE naming one that exists."""
    if subprocess.run(["docker", "image", "inspect", IMAGE], capture_output=True).returncode != 0:
        pytest.fail(f"no image {IMAGE}: build it with `make image` (or set UAVRELAY_IMAGE)")


def write_mesh_file(scenario: Path, out: Path) -> str:
    """The two-host compose file of a scenario, written by `uavrelay compose --hosts 2`; its text."""
    cmd = [sys.executable, "-m", "uavrelay.tools.cli", "compose", str(scenario), "--hosts", "2"]
    p = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return out.read_text()


class MeshCompose(Compose):
    """One compose project (a unique name) of a generated compose file."""

    def __init__(self, file: Path, project: str, env: dict[str, str]) -> None:
        super().__init__(compose_command(), project, env)
        self.base = [*self.base[: self.base.index("-f") + 1], str(file)]
        self.project = project

    def wait_all(self, timeout_s: float) -> dict[str, int]:
        """Wait until every container has stopped (`docker wait`); their exit codes by service."""
        names = sorted(self.ids)
        try:
            subprocess.run(
                ["docker", "wait", *(self.ids[n] for n in names)],
                capture_output=True,
                timeout=timeout_s,
                check=True,
            )
        except subprocess.TimeoutExpired:
            running = [n for n in names if self.state(n)["Running"]]
            raise AssertionError(f"containers still running after {timeout_s:.0f} s: {running}") from None
        return {n: int(self.state(n)["ExitCode"]) for n in names}

    def kill(self, *services: str) -> tuple[float, float]:
        """`docker kill` of the services' containers in one command; the wall-clock window around it."""
        t0 = time.time()
        out = subprocess.run(
            ["docker", "kill", *(self.ids[s] for s in services)], capture_output=True, text=True, timeout=60
        )
        assert out.returncode == 0, out.stderr
        return t0, time.time()

    def networks_of(self, service: str) -> dict[str, str]:
        """MAC address → compose network name (without the project prefix) of a service's container."""
        out = subprocess.run(
            ["docker", "inspect", "-f", "{{json .NetworkSettings.Networks}}", self.ids[service]],
            capture_output=True,
            text=True,
            timeout=60,
            check=True,
        ).stdout
        nets = json.loads(out)
        prefix = f"{self.project}_"
        return {v["MacAddress"]: k.removeprefix(prefix) for k, v in nets.items()}

    def traffic(self, service: str) -> dict[str, dict[str, int]] | None:
        """Bytes and packets of each interface of a running container, by the network it is on; None
        when the container has stopped."""
        p = subprocess.run(
            ["docker", "exec", self.ids[service], "python", "-c", _IFACES],
            capture_output=True,
            text=True,
            timeout=60,
        )
        if p.returncode != 0:
            assert not self.state(service)["Running"], p.stderr
            return None
        by_mac = self.networks_of(service)
        return {by_mac.get(v.pop("mac"), iface): v for iface, v in json.loads(p.stdout).items()}

    def routers(self) -> list[dict[str, Any]]:
        """The mesh as Zenoh's admin space shows it: `uavrelay routers --json` inside router-a, as the
        operator (the launcher's login, from router A's users.txt: its only credential volume)."""
        cmd = ["python", "-m", "uavrelay.tools.cli", "routers", "--connect", "tcp/127.0.0.1:7447", "--json"]
        cmd += ["--creds", "/tmp/launcher.json"]
        p = subprocess.run(
            ["docker", "exec", self.ids["router-a"], "sh", "-c", f"{_LAUNCHER_LOGIN} && {' '.join(cmd)}"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert p.returncode == 0, p.stderr
        return list(json.loads(p.stdout))


_LAUNCHER_LOGIN = (
    "python -c \"import json; u = dict(l.strip().split(':', 1) for l in open('/creds/router/users.txt')); "
    "open('/tmp/launcher.json', 'w').write(json.dumps({'user': 'launcher', 'password': u['launcher']}))\""
)


def load_line(name: str, traffic: dict[str, dict[str, int]] | None) -> str:
    """One line of a router's load: bytes and packets in and out on each network."""
    if traffic is None:
        return f"{name}: not read (its container had stopped)"
    parts = [
        f"{net}: rx {v['rx_bytes'] / 1e6:.2f} MB / {v['rx_packets']} pkt, "
        f"tx {v['tx_bytes'] / 1e6:.2f} MB / {v['tx_packets']} pkt"
        for net, v in sorted(traffic.items())
    ]
    return f"{name}: " + "; ".join(parts)
