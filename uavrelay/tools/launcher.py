"""`uavrelay run SCENARIO`: the router, the world, the ground station and every agent as local processes.

It shows progress, SIGKILLs the agent of a "lost" event at its time and starts a joining agent at
its time, stops everything at the end or on Ctrl-C, and exits non-zero naming any process that died
unexpectedly. Each process logs to ``DIR/logs/<name>.log``. A recorder (``uavrelay.tools.recorder``) turns
the bus into ``DIR/recording.rrd``; the world waits for it; ``DIR/figures/`` is drawn at the end.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import queue
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from uavrelay import keys
from uavrelay.bus import Bus, BusConfig
from uavrelay.messages import Event, Tick
from uavrelay.scenario import Scenario, load_scenario
from uavrelay.tools.figures import make_figures

JOIN_LEAD_S = 3.0  # start a joining agent this much simulated time early (it needs a moment to boot)
READY_TIMEOUT_S = 60.0


@dataclass
class Proc:
    """A child process and what is expected of it."""

    name: str
    popen: subprocess.Popen[bytes]
    killed_on_purpose: bool = False


@dataclass
class Launch:
    """Everything one run started."""

    scn: Scenario
    scenario_path: Path
    out: Path
    endpoint: str
    run_id: str
    mode: str
    speed: float
    duration: float
    procs: dict[str, Proc] = field(default_factory=dict)

    def spawn(self, name: str, module: str, *extra: str) -> Proc:
        """Start `python -m module` in its own process group, logging to DIR/logs/<name>.log."""
        logs = self.out / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        fh = (logs / f"{name}.log").open("ab")
        cmd = [sys.executable, "-m", module, "--connect", self.endpoint, "--run", self.run_id, *extra]
        proc = Proc(
            name,
            subprocess.Popen(
                cmd, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
            ),
        )
        self.procs[name] = proc
        return proc

    def common(self) -> list[str]:
        """Flags of world, ground station and agents."""
        return ["--scenario", str(self.scenario_path)]

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Signal a child's process group."""
        p = self.procs.get(name)
        if p is not None and p.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.popen.pid, sig)


def free_port() -> int:
    """A free TCP port on 127.0.0.1."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_router(launch: Launch) -> None:
    """Start the router and wait until it listens."""
    logs = launch.out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    p = subprocess.Popen(
        [sys.executable, "-m", "uavrelay.tools.router", "--listen", launch.endpoint],
        stdout=subprocess.PIPE,
        stderr=(logs / "router.log").open("ab"),
        stdin=subprocess.DEVNULL,
        start_new_session=True,
    )
    launch.procs["router"] = Proc("router", p)
    assert p.stdout is not None
    deadline = time.monotonic() + READY_TIMEOUT_S
    while time.monotonic() < deadline:
        line = p.stdout.readline()
        if line.strip() == b"ready":
            return
        if p.poll() is not None:
            break
    raise RuntimeError(f"the router did not start (see {logs / 'router.log'})")


def run(
    scenario: Path,
    out: Path | None,
    mode: str | None,
    speed: float | None,
    duration: float | None,
    quiet: bool = False,
    recording: bool = True,
) -> int:
    """Run a scenario as local processes (with the recorder unless recording=False); the exit status."""
    scn = load_scenario(scenario)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = out or Path("runs") / f"{scn.name}-{stamp}"
    out.mkdir(parents=True, exist_ok=True)
    run_id = "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in out.name)[:64] or "run"
    launch = Launch(
        scn,
        scenario,
        out,
        f"tcp/127.0.0.1:{free_port()}",
        run_id,
        mode or scn.clock.mode,
        speed if speed is not None else scn.clock.speed,
        duration or scn.duration_s,
    )
    events: queue.Queue[tuple[str, float]] = queue.Queue()
    lost = {e.uav: e.t_s for e in scn.events if e.kind == "uav_lost"}
    joins = {u.id: u.start_t_s for u in scn.uavs if u.start_t_s > 0}
    status = 0
    bus: Bus | None = None
    try:
        start_router(launch)
        bus = Bus(BusConfig(endpoint=launch.endpoint, run=run_id))
        bus.subscribe(keys.tick(run_id), Tick, lambda t, _k: events.put(("tick", t.t_s)))
        bus.subscribe(keys.event(run_id), Event, lambda e, _k: events.put((f"{e.kind}:{e.uav}", e.t_s)))
        world_flags = [
            "--out",
            str(out),
            "--mode",
            launch.mode,
            "--speed",
            str(launch.speed),
            "--duration",
            str(launch.duration),
        ]
        if recording:
            world_flags.append("--wait-recorder")
            launch.spawn("recorder", "uavrelay.tools.recorder", *launch.common(), "--out", str(out))
        launch.spawn("world", "world", *launch.common(), *world_flags)
        launch.spawn("ground_station", "ground_station", *launch.common())
        for u in scn.uavs:
            if u.start_t_s <= 0:
                launch.spawn(f"uav{u.id}", "agents", *launch.common(), "--uav", str(u.id))
        last_print = -1e9
        while launch.procs["world"].popen.poll() is None:
            try:
                kind, t_s = events.get(timeout=0.5)
            except queue.Empty:
                if any(
                    p.popen.poll() not in (None, 0) and not p.killed_on_purpose for p in launch.procs.values()
                ):
                    break
                continue
            if kind != "tick":
                if not quiet:
                    print(f"  t={t_s:6.1f} s  {kind}", flush=True)
                continue
            for lost_id, t_l in lost.items():
                name = f"uav{lost_id}"
                if t_s >= t_l and name in launch.procs and not launch.procs[name].killed_on_purpose:
                    launch.procs[name].killed_on_purpose = True
                    launch.kill(name)
            for join_id, t_j in joins.items():
                if t_s >= t_j - JOIN_LEAD_S and f"uav{join_id}" not in launch.procs:
                    launch.spawn(f"uav{join_id}", "agents", *launch.common(), "--uav", str(join_id))
            if not quiet and t_s - last_print >= 30.0:
                last_print = t_s
                print(f"  t={t_s:6.1f} s / {launch.duration:.0f} s", flush=True)
        status = finish(launch)
        if status == 0:
            make_figures(out, scenario)
    except KeyboardInterrupt:
        print("interrupted: stopping", file=sys.stderr)
        status = 130
    finally:
        if bus is not None:
            bus.close()
        stop_all(launch)
    if status == 0 and not quiet:
        print(f"run finished: {out / 'summary.json'}, {out / 'recording.rrd'}, {out / 'figures'}/")
    return status


def finish(launch: Launch) -> int:
    """Wait for the others to end after the world; name every process that failed."""
    deadline = time.monotonic() + 20.0
    for p in launch.procs.values():
        if p.name == "router":
            continue
        while p.popen.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
    bad = []
    for p in launch.procs.values():
        code = p.popen.poll()
        if p.name == "router" or p.killed_on_purpose:
            continue
        if code != 0:
            bad.append(f"{p.name} (exit {code}, log {launch.out / 'logs' / (p.name + '.log')})")
    if bad:
        print("processes died unexpectedly: " + "; ".join(bad), file=sys.stderr)
        return 1
    return 0


def stop_all(launch: Launch) -> None:
    """SIGTERM every child still running, then SIGKILL what is left; the router last."""
    names = [n for n in launch.procs if n != "router"] + (["router"] if "router" in launch.procs else [])
    for n in names:
        launch.kill(n, signal.SIGTERM)
        p = launch.procs[n].popen
        try:
            p.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            launch.kill(n, signal.SIGKILL)
            p.wait(timeout=5.0)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of `uavrelay run`."""
    p.add_argument("scenario", type=Path)
    p.add_argument("--out", type=Path, default=None, help="run directory (default runs/<name>-<time>)")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default=None)
    p.add_argument("--speed", type=float, default=None, help="realtime speed-up factor")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--no-recording", action="store_true", help="no Rerun recording (and no figures from it)")


def main(args: argparse.Namespace) -> int:
    """Entry of `uavrelay run`."""
    try:
        return run(
            args.scenario, args.out, args.mode, args.speed, args.duration, args.quiet, not args.no_recording
        )
    except ValueError as exc:
        print(f"uavrelay run: error: {exc}", file=sys.stderr)
        return 2
