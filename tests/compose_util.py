"""Helpers of the compose fault tests: a compose project with an override file, log waits with deadlines,
network impairments (iptables in a container's network namespace, a delaying TCP proxy on the host).

The image is ``UAVRELAY_IMAGE`` (default uavrelay:latest). Every wait has a deadline and fails loudly.
"""

from __future__ import annotations

import asyncio
import json
import os
import selectors
import shutil
import socket
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from test_compose import ROOT, compose_command

IMAGE = os.environ.get("UAVRELAY_IMAGE", "uavrelay:latest")
SCENARIO = "/scenarios/paper_scenario1.toml"


def need_image() -> list[str]:
    """The compose command, once docker answers and the image exists (else skip, or fail under CI)."""
    cmd = compose_command()
    if subprocess.run(["docker", "image", "inspect", IMAGE], capture_output=True).returncode != 0:
        pytest.fail(f"no image {IMAGE}: build it with `make image` (make test-compose does)")
    return cmd


def docker(*args: str, timeout_s: float = 60.0, check: bool = True) -> str:
    """Run a docker command; its stdout (a failure shows stderr)."""
    p = subprocess.run(["docker", *args], capture_output=True, text=True, timeout=timeout_s)
    if check and p.returncode != 0:
        raise AssertionError(f"docker {' '.join(args)} failed ({p.returncode}): {p.stderr}")
    return p.stdout


def generated_command(service: str, compose_file: Path = ROOT / "docker-compose.yml") -> list[str]:
    """A service's command as the generated compose file has it (its ``command: [...]`` flow sequence of
    JSON strings), with its credential flags and ``${UAVRELAY_...}`` variables, which compose fills in."""
    lines = compose_file.read_text().splitlines()
    start = lines.index(f"  {service}:")
    for i in range(start + 1, len(lines)):
        if lines[i].startswith("  ") and not lines[i].startswith("   "):
            break  # the next service: this one has no command
        if lines[i].startswith("    command: ["):
            text = lines[i].removeprefix("    command: ")
            for more in lines[i + 1 :]:
                try:
                    return [str(x) for x in json.loads(text)]
                except ValueError:
                    text += more
    raise AssertionError(f"no command of service {service} in {compose_file}")


def with_flags(cmd: list[str], **values: str) -> list[str]:
    """cmd with flags set (``scenario="x"`` sets ``--scenario x``): a value replaced where the flag is,
    else the flag appended."""
    out = list(cmd)
    for name, value in values.items():
        flag = "--" + name.replace("_", "-")
        if flag in out:
            out[out.index(flag) + 1] = value
        else:
            out += [flag, value]
    return out


def world_command(run: str, speed: float, duration_s: float, scenario: str = SCENARIO) -> list[str]:
    """The world's command of the committed file with a duration of the test's."""
    cmd = generated_command("world")
    return with_flags(cmd, scenario=scenario, run=run, speed=str(speed), duration=str(duration_s))


def agent_command(
    run: str, uav: int, *extra: str, endpoint: str = "tcp/router:7447", scenario: str = SCENARIO
) -> list[str]:
    """An agent's command of the committed file (its credential included), with extra flags."""
    cmd = with_flags(generated_command(f"uav-{uav}"), scenario=scenario, run=run, connect=endpoint)
    return [*cmd, *extra]


def service_command(service: str, run: str, scenario: str = SCENARIO, **values: str) -> list[str]:
    """Any service's command of the committed file with its run, its scenario and other flags set."""
    cmd = generated_command(service)
    return with_flags(cmd, run=run, **({"scenario": scenario} if "--scenario" in cmd else {}), **values)


def maxflow_scenario(folder: Path) -> dict[str, Any]:
    """Paper scenario 1 with the max-flow planner, written to folder; the override entry that mounts it at
    /faults. The ground station is then up at once (no warm-up of minutes) and cheap per tick, which
    the bus faults do not depend on."""
    text = (ROOT / "scenarios" / "paper_scenario1.toml").read_text()
    assert "\n[reconfiguration]\n" in text
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "paper_scenario1.toml").write_text(
        text.replace("\n[reconfiguration]\n", '\n[reconfiguration]\nplanner = "maxflow"\n', 1)
    )
    return {"volumes": [f"{folder}:/faults:ro"]}


class Project:
    """One compose project (a unique name): the committed docker-compose.yml plus an override file."""

    def __init__(self, name: str, runs: Path, run: str, speed: float, services: dict[str, Any]) -> None:
        self.override = runs / f"{name}.override.yml"
        self.override.write_text(json.dumps({"services": services}, indent=1))  # JSON is YAML
        self.base = [
            *need_image(),
            "-p",
            name,
            "-f",
            str(ROOT / "docker-compose.yml"),
            "-f",
            str(self.override),
        ]
        self.env = {
            **os.environ,
            "UAVRELAY_RUNS": str(runs),
            "UAVRELAY_RUN": run,
            "UAVRELAY_SPEED": str(speed),
            "UAVRELAY_IMAGE": IMAGE,
        }
        self.out = runs / run
        self.ids: dict[str, str] = {}

    def run(self, *args: str, timeout_s: float = 180.0, check: bool = True) -> str:
        """Run a compose command; its output, or a failure that shows it."""
        p = subprocess.run(
            [*self.base, *args], env=self.env, cwd=ROOT, capture_output=True, text=True, timeout=timeout_s
        )
        if check and p.returncode != 0:
            raise AssertionError(f"{' '.join(args)} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
        return p.stdout + p.stderr

    def up(self) -> None:
        """`up -d` and the container id of every service."""
        self.run("up", "-d", timeout_s=600.0)  # the router's healthcheck first: slow on a loaded machine
        for name in self.run("config", "--services").split():
            cid = self.run("ps", "-a", "-q", name).strip()
            assert cid, f"no container for service {name}"
            self.ids[name] = cid

    def cid(self, name: str) -> str:
        """A service's container id: from `up`, or looked up now (the delay proxy's first connection
        can come before `up` has listed the containers: the agent starts as soon as the router is
        healthy)."""
        if name not in self.ids:
            cid = self.run("ps", "-a", "-q", name).strip()
            assert cid, f"no container for service {name}"
            self.ids[name] = cid
        return self.ids[name]

    def state(self, name: str) -> dict[str, Any]:
        """docker's State of a service's container."""
        return dict(json.loads(docker("inspect", "-f", "{{json .State}}", self.cid(name))))

    def network(self) -> str:
        """The project's network (the one the router is on)."""
        nets = json.loads(docker("inspect", "-f", "{{json .NetworkSettings.Networks}}", self.cid("router")))
        (name,) = nets
        return str(name)

    def ip(self, name: str) -> str:
        """A service's address on the project's network."""
        fmt = "{{range .NetworkSettings.Networks}}{{.IPAddress}}{{end}}"
        return docker("inspect", "-f", fmt, self.cid(name)).strip()

    def pid(self, name: str) -> int:
        """The host PID of a service's container (its network namespace)."""
        pid = int(docker("inspect", "-f", "{{.State.Pid}}", self.cid(name)).strip())
        assert pid > 0, f"{name} is not running: {self.state(name)}"
        return pid

    def wait_log(self, name: str, text: str, timeout_s: float, since: float | None = None) -> str:
        """Follow a service's output (from Unix time `since`, else the start) until a line holds text;
        fail if the deadline passes or the output ends first. Returns the line."""
        args = ["docker", "logs", "-f", *(["--since", f"{since:.3f}"] if since else []), self.cid(name)]
        p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        assert p.stdout is not None
        seen: list[str] = []
        deadline = time.monotonic() + timeout_s
        try:
            with selectors.DefaultSelector() as sel:
                sel.register(p.stdout, selectors.EVENT_READ)
                while True:
                    left = deadline - time.monotonic()
                    if left <= 0 or not sel.select(timeout=left):
                        tail = "".join(seen[-20:])
                        raise AssertionError(
                            f"{name}: timed out after {timeout_s:.0f} s waiting for {text!r}:\n{tail}"
                        )
                    line = p.stdout.readline()
                    if not line:
                        raise AssertionError(f"{name}: output ended before {text!r}:\n{''.join(seen[-40:])}")
                    seen.append(line)
                    if text in line:
                        return line
        finally:
            p.kill()
            p.wait()

    def wait_all(self, timeout_s: float) -> dict[str, int]:
        """Wait until every container has stopped; their exit codes."""
        names = sorted(self.ids)
        try:
            docker("wait", *(self.ids[n] for n in names), timeout_s=timeout_s)
        except subprocess.TimeoutExpired:
            running = [n for n in names if self.state(n)["Running"]]
            raise AssertionError(f"containers still running: {running}") from None
        return {n: int(self.state(n)["ExitCode"]) for n in names}

    def down(self) -> None:
        """Keep the services' output in the run folder, then take the project down."""
        logs = self.run("logs", "--no-color", check=False, timeout_s=120.0)
        if self.out.is_dir():
            (self.out / "compose.log").write_text(logs)
        self.run("down", "-v", "--remove-orphans", check=False, timeout_s=180.0)


def need_nsenter() -> None:
    """nsenter and iptables on the host, as root (they reach into a container's network namespace)."""
    from test_compose import in_ci

    if os.geteuid() == 0 and shutil.which("nsenter") and shutil.which("iptables"):
        return
    problem = "dropping packets needs nsenter and iptables on the host, run as root"
    if in_ci():
        pytest.fail(problem)
    pytest.skip(problem)


def drop_packets(pid: int, probability: float) -> None:
    """Drop packets at random, both ways, in the network namespace of a process (iptables from the host)."""
    for chain in ("INPUT", "OUTPUT"):
        rule = ["-m", "statistic", "--mode", "random", "--probability", str(probability), "-j", "DROP"]
        subprocess.run(
            ["nsenter", "-t", str(pid), "-n", "iptables", "-A", chain, *rule], check=True, timeout=30
        )


def dropped_packets(pid: int) -> dict[str, int]:
    """Packets the drop rules of drop_packets have dropped so far, by chain."""
    out: dict[str, int] = {}
    for chain in ("INPUT", "OUTPUT"):
        text = subprocess.run(
            ["nsenter", "-t", str(pid), "-n", "iptables", "-L", chain, "-v", "-n", "-x"],
            capture_output=True, text=True, check=True, timeout=30,
        ).stdout  # fmt: skip
        out[chain] = sum(int(line.split()[0]) for line in text.splitlines() if "statistic" in line)
    return out


class DelayProxy:
    """A TCP proxy on the host that holds every chunk `delay_s` in each direction, in order.

    It listens on all addresses (containers reach it through the host's gateway address) and connects
    each client to target() (looked up per connection: a restarted router may move). It counts the
    connections and records the longest silence of its clients (the gaps the lossy link made)."""

    def __init__(self, target: Callable[[], tuple[str, int]], delay_s: float) -> None:
        self.target, self.delay_s = target, delay_s
        self.connections = 0
        self.max_gap_s = 0.0  # the longest time between two chunks from a client, over its connection
        self.loop = asyncio.new_event_loop()
        self.sock = socket.create_server(("0.0.0.0", 0))
        self.port = int(self.sock.getsockname()[1])
        self.thread = threading.Thread(target=self._serve, daemon=True, name="delay proxy")
        self.thread.start()

    def _serve(self) -> None:
        asyncio.set_event_loop(self.loop)
        server = self.loop.run_until_complete(asyncio.start_server(self._client, sock=self.sock))
        self.loop.run_forever()
        server.close()

    async def _pipe(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, client: bool) -> None:
        """Copy reader to writer, each chunk held delay_s; returns when the reader ends or a write fails."""
        queue: asyncio.Queue[tuple[float, bytes]] = asyncio.Queue()

        async def send() -> None:
            while True:
                due, data = await queue.get()
                await asyncio.sleep(max(0.0, due - time.monotonic()))
                writer.write(data)
                await writer.drain()

        sender = asyncio.ensure_future(send())
        last = time.monotonic()
        try:
            while (data := await reader.read(65536)) and not sender.done():
                now = time.monotonic()
                if client:
                    self.max_gap_s = max(self.max_gap_s, now - last)
                last = now
                queue.put_nowait((now + self.delay_s, data))
        except OSError:
            pass
        finally:
            sender.cancel()

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.connections += 1
        try:
            host, port = self.target()
            up_reader, up_writer = await asyncio.open_connection(host, port)
        except OSError:
            writer.close()
            return
        pipes = [
            asyncio.ensure_future(self._pipe(reader, up_writer, True)),
            asyncio.ensure_future(self._pipe(up_reader, writer, False)),
        ]
        # one side closed: close the other at once (a reset, as a broken path gives), not after the backlog
        await asyncio.wait(pipes, return_when=asyncio.FIRST_COMPLETED)
        for task in pipes:
            task.cancel()
        for w in (writer, up_writer):
            w.transport.abort()

    def close(self) -> None:
        """Stop serving."""
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(timeout=10)


def launcher_login(p: Project, folder: Path) -> str:
    """A login.json of the run's ``launcher`` role (the operator: it may read the ticks), from the router's
    users.txt (its credential volume): the probe's credential. Its path."""
    users = docker("exec", p.ids["router"], "cat", "/creds/router/users.txt")
    password = dict(line.split(":", 1) for line in users.split())["launcher"]
    path = folder / "launcher.json"
    path.write_text(json.dumps({"user": "launcher", "password": password}))
    return str(path)


def tick_lag_s(direct: str, proxied: str, run: str, creds: str, n: int = 10) -> float:
    """The median lag of the world's ticks through the proxy behind the same ticks straight from the
    router: two sessions of the launcher (under access control it may read ``world/tick``), one at
    `direct` (the router), one at `proxied` (the proxy to it). A tick leaves the router once to each;
    the proxied one is held for the proxy's delay on its way out."""
    from uavrelay import keys
    from uavrelay.bus import Bus, BusConfig

    seen: dict[str, dict[bytes, float]] = {"direct": {}, "proxied": {}}
    lock = threading.Condition()  # notified by each sample
    buses = [Bus(BusConfig(endpoint=e, run=run, creds=creds)) for e in (direct, proxied)]

    def note(which: str) -> Callable[[Any], None]:
        def on(sample: Any) -> None:
            with lock:
                seen[which].setdefault(sample.payload.to_bytes(), time.monotonic())
                lock.notify_all()

        return on

    subs = [b.session.declare_subscriber(keys.tick(run), note(w)) for b, w in zip(buses, seen, strict=True)]
    try:
        deadline = time.monotonic() + 120.0
        with lock:
            while True:
                both = [t for t in seen["proxied"] if t in seen["direct"]]
                lags = [seen["proxied"][t] - seen["direct"][t] for t in both]
                if len(lags) >= n:
                    return sorted(lags)[len(lags) // 2]
                left = deadline - time.monotonic()
                assert left > 0, f"only {len(lags)} ticks seen both ways: {seen}"
                lock.wait(left)  # until the next sample arrives
    finally:
        for sub in subs:
            sub.undeclare()
        for b in buses:
            b.close()


def events(summary: dict[str, Any], kind: str, uav: int) -> list[dict[str, Any]]:
    """The summary's events of a kind for a UAV."""
    return [e for e in summary["events"] if e["kind"] == kind and e["uav"] == uav]
