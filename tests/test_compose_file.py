"""`uavrelay compose`: the committed docker-compose.yml is what it writes; any UAV count; the router's end."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from uavrelay import keys
from uavrelay.bus import Bus, BusConfig
from uavrelay.messages import Tick
from uavrelay.tools.compose import render, write_compose
from uavrelay.tools.launcher import free_port

ROOT = Path(__file__).resolve().parents[1]
SCENARIO1 = ROOT / "scenarios" / "paper_scenario1.toml"


def services(text: str) -> dict[str, str]:
    """Service name → its block of the compose text."""
    body = text.split("\nservices:\n", 1)[1]
    parts = re.split(r"^  ([a-z0-9-]+):\n", body, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2], strict=True))


def command(block: str) -> list[str]:
    """The command of a service block (a JSON array: the generator writes flow sequences of JSON strings)."""
    start = block.index("command: [") + len("command: ")
    return json.loads(block[start : block.index("]", start) + 1])


def test_the_committed_compose_file_is_what_uavrelay_compose_writes() -> None:
    committed = (ROOT / "docker-compose.yml").read_text()
    assert render(SCENARIO1, ROOT / "docker-compose.yml") == committed, (
        "docker-compose.yml is stale: run `uavrelay compose scenarios/paper_scenario1.toml`"
    )


def test_compose_of_scenario_1_has_every_process_as_a_client_of_the_router() -> None:
    text = (ROOT / "docker-compose.yml").read_text()
    svc = services(text)
    assert sorted(svc) == sorted(
        ["creds", "router", "world", "ground-station", "recorder", "uav-1", "uav-2", "uav-3", "uav-4"]
    )
    anchor = text.split("\nservices:\n", 1)[0]
    for line in (
        "pull_policy: never",
        "init: true",
        "condition: service_healthy",
        "condition: service_completed_successfully",
    ):
        assert line in anchor, line
    assert "pull_policy: never" in svc["router"] and "init: true" in svc["router"]
    assert '"--listen", "tcp/0.0.0.0:7447"' in svc["router"]
    for name, block in svc.items():
        if name not in ("router", "creds"):
            assert '"./scenarios:/scenarios:ro"' in block, name
            assert "<<: *uavrelay" in block, name
            cmd = command(block)
            assert cmd[cmd.index("--connect") + 1] == "tcp/router:7447", name
            assert cmd[cmd.index("--run") + 1] == "${UAVRELAY_RUN:-paper_scenario1}", name
    world = command(svc["world"])
    assert world[world.index("--mode") + 1] == "realtime" and "--wait-recorder" in world
    assert world[world.index("--speed") + 1] == "${UAVRELAY_SPEED:-1}"
    assert world[world.index("--out") + 1] == "/runs/${UAVRELAY_RUN:-paper_scenario1}"
    assert "UAV 4 is lost at t = 120 s" in text


def creds_mounts(block: str) -> list[str]:
    """The credential volumes a service block mounts."""
    return re.findall(r'^      - "(creds-[a-z0-9-]+:/creds/[a-z0-9_]+(?::ro)?)"$', block, flags=re.M)


def test_each_container_mounts_only_its_own_credential_after_the_creds_service() -> None:
    text = (ROOT / "docker-compose.yml").read_text()
    svc = services(text)
    roles = {"router": "router", "world": "world", "ground-station": "ground_station"}
    roles |= {"recorder": "recorder"} | {f"uav-{i}": f"uav{i}" for i in range(1, 5)}
    for name, role in roles.items():
        own = f"creds-{role.replace('_', '-')}:/creds/{role}:ro"
        assert creds_mounts(svc[name]) == [own], (name, creds_mounts(svc[name]))
        cmd = command(svc[name])
        flag = ["--auth", "/creds/router"] if role == "router" else ["--creds", f"/creds/{role}/login.json"]
        assert cmd[cmd.index(flag[0]) : cmd.index(flag[0]) + 2] == flag, name
    assert "condition: service_completed_successfully" in svc["router"]  # the router waits for it too
    made = command(svc["creds"])
    assert made[:3] == ["python", "-m", "uavrelay.tools.creds"]
    assert made[made.index("--run") + 1] == "${UAVRELAY_RUN:-paper_scenario1}"
    every = sorted(m for m in creds_mounts(svc["creds"]))
    assert every == sorted(m.removesuffix(":ro") for n in roles for m in creds_mounts(svc[n]))
    top = text.split("\nvolumes:\n", 1)[1]
    assert sorted(re.findall(r"^  (creds-[a-z0-9-]+): \{\}$", top, flags=re.M)) == sorted(
        m.split(":")[0] for m in every
    )


def test_eight_uavs_need_no_hand_editing(tmp_path: Path) -> None:
    scn = SCENARIO1.read_text()
    rows = re.findall(r"\[\[uavs\]\]\n(?:[^\[\n].*\n)+", scn)
    extra = []
    for i, row in enumerate(rows, start=5):
        row = re.sub(r"^id = \d+", f"id = {i}", row, flags=re.M)
        extra.append(
            re.sub(
                r"start_enu_m = \[(\d+)\.0, (\d+)\.0",
                lambda m: f"start_enu_m = [{m[1]}.0, 2{m[2][1:]}.0",
                row,
            )
        )
    folder = tmp_path / "scn"
    folder.mkdir()
    (folder / "eight.toml").write_text(scn + "\n" + "\n".join(extra))
    out = tmp_path / "deploy" / "docker-compose.yml"
    out.parent.mkdir()
    assert (
        subprocess.call(
            [
                sys.executable,
                "-m",
                "uavrelay.tools.cli",
                "compose",
                str(folder / "eight.toml"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    text = out.read_text()
    svc = services(text)
    assert [n for n in svc if n.startswith("uav-")] == [f"uav-{i}" for i in range(1, 9)]
    for i in range(1, 9):
        cmd = command(svc[f"uav-{i}"])
        assert cmd[:3] == ["python", "-m", "agents"] and cmd[cmd.index("--uav") + 1] == str(i)
    assert '"../scn:/scenarios:ro"' in text and "/scenarios/eight.toml" in text
    assert text == write_compose(folder / "eight.toml", out)  # the same text when written again


def test_a_joining_uav_is_a_service_that_the_world_brings_in_at_its_time() -> None:
    text = render(ROOT / "scenarios" / "paper_scenario2.toml", ROOT / "docker-compose.yml")
    assert "uav-4" in services(text)
    assert "UAV 4 joins at t = 120 s" in text


def test_a_terrain_file_outside_the_scenario_folder_is_refused(tmp_path: Path) -> None:
    (tmp_path / "s").mkdir()
    bad = SCENARIO1.read_text().replace('spec = "synthetic:1"', 'spec = "../N63E010.hgt"')
    (tmp_path / "s" / "x.toml").write_text(bad)
    with pytest.raises(ValueError, match="inside the scenario's folder"):
        render(tmp_path / "s" / "x.toml", tmp_path / "docker-compose.yml")


def test_the_router_of_a_run_ends_when_the_run_is_over() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen(
        [sys.executable, "-m", "uavrelay.tools.router", "--listen", endpoint, "--run", "r1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    try:
        assert router.stdout is not None and router.stdout.readline().strip() == b"ready"
        agent, world = (
            Bus(BusConfig(endpoint=endpoint, run="r1")),
            Bus(BusConfig(endpoint=endpoint, run="r1")),
        )
        agent.token(keys.alive("r1", 1))
        world.token(keys.world_alive("r1"))
        deadline = time.monotonic() + 10.0
        while len(list(agent.session.liveliness().get(keys.alive_any("r1"), timeout=1.0))) < 2:
            assert time.monotonic() < deadline, "the router did not see both tokens within 10 s"
        final = Tick(k=3, t_s=3.0, live=[], states={}, targets_enu_m=[], measured_db={}, final=True)
        world.publish(keys.tick("r1"), final)
        agent.close()
        with pytest.raises(subprocess.TimeoutExpired):
            router.wait(timeout=1.0)  # the world still holds its token
        t0 = time.monotonic()
        world.close()
        assert router.wait(timeout=10.0) == 0
        assert time.monotonic() - t0 < 5.0
    finally:
        if router.poll() is None:
            router.kill()
            router.wait()
