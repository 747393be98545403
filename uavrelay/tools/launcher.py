"""`uavrelay run SCENARIO`: the router, the world, the ground station and every agent as local processes.

It shows progress and SIGKILLs the agent of a "lost" event at its time. Every agent starts at once,
a joining one too (as in compose): the world lets it fly from its time, so a join never waits for an
agent's start-up (seconds of imports and terrain, many simulated seconds in lockstep). Each process
logs to ``DIR/logs/<name>.log``; ``DIR/run.json`` holds the run id, the endpoint and every process's
PID (also its process group) while the run runs. A recorder (``uavrelay.tools.recorder``) turns the
bus into ``DIR/recording.rrd``; the world waits for it; ``DIR/figures/`` is drawn at the end. Unless
``--no-acl``, each process logs in as its role with a credential in ``DIR/creds/`` (deleted at the
end) and the router enforces the ACL (docs/security.md).

Only the world's end ends a run. An agent that dies (any signal, any time, before or after tick 0) is
a lost UAV: the launcher says so, tells the world (a ``uav_exited`` event, repeated until the world
declares the UAV lost) and the run goes on; it is in summary.json's events (``"scheduled": false``).
A ground station, recorder or router that dies is named at once and the run goes on without it; the
exit status is then 1. If the world dies, the launcher stops the rest, names the world (and whatever
else died on its own) and exits 1. SIGTERM, SIGINT or SIGHUP stop every child: SIGTERM to each
process group (the router last), STOP_WAIT_S, then SIGKILL; the exit status is 128 + the signal.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavrelay import keys
from uavrelay.bus import Bus, BusConfig, BusError
from uavrelay.messages import Event, Tick
from uavrelay.scenario import Scenario, load_scenario
from uavrelay.tools.creds import login_file, login_flags, make_creds, router_flags
from uavrelay.tools.figures import make_figures
from uavrelay.tools.stopping import SignalStop, Stopped, how

READY_TIMEOUT_S = 60.0
FINISH_WAIT_S = 20.0  # after the world's end, how long (wall) the others may take to end by themselves
STOP_WAIT_S = 20.0  # after SIGTERM, how long (wall) a child may take to end before SIGKILL
EXIT_NOTICE_S = 1.0  # repeat a uav_exited event this often (wall) until the world declares the UAV lost
RUN_FILE = "run.json"


@dataclass
class Proc:
    """A child process and what is expected of it."""

    name: str
    popen: subprocess.Popen[bytes]
    killed_on_purpose: bool = False  # the launcher killed it (a scheduled loss)
    judged: bool = False  # its end has been noticed and judged

    @property
    def uav(self) -> int | None:
        """The UAV id of an agent (uav3 → 3), else None."""
        rest = self.name.removeprefix("uav")
        return int(rest) if rest != self.name and rest.isdigit() else None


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
    guard: SignalStop = field(default_factory=SignalStop)
    creds: Path | None = None  # the run's credentials (uavrelay creds); None: access control off

    def bus_config(self, role: str = "launcher") -> BusConfig:
        """The BusConfig of a client of this run with a role's identity."""
        return BusConfig(endpoint=self.endpoint, run=self.run_id, creds=login_file(self.creds, role))

    def spawn(self, name: str, module: str, *extra: str) -> Proc:
        """Start `python -m module` in its own process group, logging to DIR/logs/<name>.log."""
        logs = self.out / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        cmd = [sys.executable, "-m", module, "--connect", self.endpoint, "--run", self.run_id]
        cmd += [*login_flags(self.creds, name), *extra]
        with self.guard.held(), (logs / f"{name}.log").open("ab") as fh:  # no stop between start and note
            popen = subprocess.Popen(
                cmd, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
            )
            proc = self.procs[name] = Proc(name, popen)
            self.write_run_file()
        return proc

    def write_run_file(self) -> None:
        """DIR/run.json: run id, endpoint, the launcher's PID and each child's (written whole)."""
        data = {
            "run": self.run_id,
            "endpoint": self.endpoint,
            "launcher": os.getpid(),
            "creds": self.creds and str(self.creds),
            "pids": {n: p.popen.pid for n, p in self.procs.items()},
        }
        tmp = self.out / f".{RUN_FILE}.tmp"
        tmp.write_text(json.dumps(data, indent=1) + "\n")
        os.replace(tmp, self.out / RUN_FILE)

    def log_of(self, name: str) -> Path:
        """DIR/logs/<name>.log."""
        return self.out / "logs" / f"{name}.log"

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
    """Start the router and wait until it listens; then write DIR/run.json."""
    logs = launch.out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    with launch.guard.held(), (logs / "router.log").open("ab") as err:
        cmd = [sys.executable, "-m", "uavrelay.tools.router", "--listen", launch.endpoint]
        p = subprocess.Popen(
            [*cmd, *router_flags(launch.creds)],
            stdout=subprocess.PIPE,
            stderr=err,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        launch.procs["router"] = Proc("router", p)
    assert p.stdout is not None
    deadline = time.monotonic() + READY_TIMEOUT_S
    while time.monotonic() < deadline:
        line = p.stdout.readline()
        if line.strip() == b"ready":
            launch.write_run_file()  # run.json appears once its endpoint listens
            return
        if p.poll() is not None:
            break
    raise RuntimeError(f"the router did not start (see {logs / 'router.log'})")


@dataclass
class Watch:
    """What the launcher knows of a run while it goes on."""

    t_s: float = -math.inf  # the newest tick's time
    final: bool = False  # the world's final tick has come
    exited: dict[int, str] = field(default_factory=dict)  # dead agent → how, until the world's uav_lost
    lost: set[int] = field(default_factory=set)  # UAVs the world has declared lost
    failed: list[str] = field(default_factory=list)  # processes (not agents) that died on their own
    noticed: float = -math.inf  # when (monotonic) the last uav_exited events went out


def judge(launch: Launch, w: Watch, quiet: bool, running: bool = True) -> None:
    """Notice the children that ended since the last call: an agent is a lost UAV, another a failure.

    Exit 0 once the last tick has come is a normal end; any other end before it, or non-zero, is a
    death. The world is judged by `run` itself.
    """
    near_end = w.final or w.t_s >= launch.duration - launch.scn.clock.tick_s - 1e-6
    for p in launch.procs.values():
        code = p.popen.poll()
        if p.name == "world" or p.judged or code is None:
            continue
        p.judged = True
        if code == 0 and near_end:
            continue
        what = f"{p.name} ({how(code)}, log {launch.log_of(p.name)})"
        if p.uav is None:
            w.failed.append(what)
            print(f"{what} died: the run goes on without it", file=sys.stderr, flush=True)
        elif p.killed_on_purpose:
            continue
        elif running:
            if p.uav not in w.lost:
                w.exited[p.uav] = how(code)
            t = f"t={w.t_s:.0f} s" if w.t_s >= 0 else "before tick 0"
            if not quiet:
                print(f"  {what} ended {t}: UAV {p.uav} is lost, the run goes on", flush=True)
        elif code != 0 and not quiet:
            print(f"  {what} ended after the world", flush=True)


def tell_world(launch: Launch, bus: Bus, w: Watch) -> None:
    """Publish uav_exited for every dead agent the world has not declared lost yet (every EXIT_NOTICE_S)."""
    now = time.monotonic()
    if not w.exited or now - w.noticed < EXIT_NOTICE_S:
        return
    w.noticed = now
    for uav, what in w.exited.items():
        ev = Event(kind="uav_exited", t_s=max(w.t_s, 0.0), uav=uav, detail=what)
        bus.publish(keys.launcher_event(launch.run_id), ev)


def supervise(launch: Launch, bus: Bus, events: queue.Queue[tuple[Any, ...]], quiet: bool) -> Watch:
    """Follow the run until the world ends: scheduled losses, progress, deaths."""
    scn = launch.scn
    lost = {e.uav: e.t_s for e in scn.events if e.kind == "uav_lost"}
    w = Watch()
    last_print = -1e9
    while launch.procs["world"].popen.poll() is None:
        items: list[tuple[Any, ...]] = []
        with contextlib.suppress(queue.Empty):
            items.append(events.get(timeout=0.5))
            while True:
                items.append(events.get_nowait())
        for item in items:
            if item[0] == "event":
                _, kind, uav, t_s = item
                if kind == "uav_lost":
                    w.lost.add(uav)
                    w.exited.pop(uav, None)
                if kind != "uav_exited" and not quiet:
                    print(f"  t={t_s:6.1f} s  {kind}:{uav}", flush=True)
                continue
            _, w.t_s, final = item
            w.final |= final
            for lost_id, t_l in lost.items():
                p = launch.procs.get(f"uav{lost_id}")
                if w.t_s >= t_l and p is not None and not p.killed_on_purpose and p.popen.poll() is None:
                    p.killed_on_purpose = True
                    launch.kill(p.name)
            if not quiet and w.t_s - last_print >= 30.0:
                last_print = w.t_s
                print(f"  t={w.t_s:6.1f} s / {launch.duration:.0f} s", flush=True)
        judge(launch, w, quiet)
        tell_world(launch, bus, w)
    return w


def run(
    scenario: Path,
    out: Path | None,
    mode: str | None,
    speed: float | None,
    duration: float | None,
    quiet: bool = False,
    recording: bool = True,
    acl: bool = True,
    figures: bool = True,
) -> int:
    """Run a scenario as processes (recorder unless not recording, ACL unless not acl, DIR/figures/
    unless not figures); the exit status."""
    scn = load_scenario(scenario)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = out or Path("runs") / f"{scn.name}-{stamp}"
    out.mkdir(parents=True, exist_ok=True)
    run_id = "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in out.name)[:64] or "run"
    launch = Launch(
        scn, scenario, out, f"tcp/127.0.0.1:{free_port()}", run_id, mode or scn.clock.mode,
        speed if speed is not None else scn.clock.speed, duration or scn.duration_s,
    )  # fmt: skip
    launch.creds = make_creds(out / "creds", run_id, [u.id for u in scn.uavs]) if acl else None
    guard = launch.guard
    guard.install()
    status = 1
    bus: Bus | None = None
    try:
        start_router(launch)
        bus = Bus(launch.bus_config())
        status = _run(launch, bus, quiet, recording, figures)
    except Stopped:
        pass
    finally:
        guard.disarm()  # from here a signal only counts: a second one kills what is left at once
        if guard.signum is not None:
            print(f"{guard.name()}: stopping every process of the run", file=sys.stderr, flush=True)
        if bus is not None:
            bus.close()
        stop_all(launch, urgent=guard.urgent)
        (out / RUN_FILE).unlink(missing_ok=True)
        if launch.creds is not None:  # the credentials are of this run only
            shutil.rmtree(launch.creds, ignore_errors=True)
        guard.restore()
    if guard.signum is not None:
        return 128 + guard.signum
    if status == 0 and not quiet:
        print(f"run finished: {out / 'summary.json'}, {out / 'recording.rrd'}, {out / 'figures'}/")
    return status


def _run(launch: Launch, bus: Bus, quiet: bool, recording: bool, figures: bool = True) -> int:
    """Start the processes, follow the run, wait for its end, draw the figures; the exit status."""
    events: queue.Queue[tuple[Any, ...]] = queue.Queue()
    run_id, out = launch.run_id, launch.out
    bus.subscribe(keys.tick(run_id), Tick, lambda t, _k: events.put(("tick", t.t_s, t.final)))
    bus.subscribe(keys.events_any(run_id), Event, lambda e, _k: events.put(("event", e.kind, e.uav, e.t_s)))
    world_flags = ["--out", str(out), "--mode", launch.mode, "--speed", str(launch.speed)]
    world_flags += ["--duration", str(launch.duration)]
    if recording:
        world_flags.append("--wait-recorder")
        launch.spawn("recorder", "uavrelay.tools.recorder", *launch.common(), "--out", str(out))
    launch.spawn("world", "world", *launch.common(), *world_flags)
    launch.spawn("ground_station", "ground_station", *launch.common())
    for u in launch.scn.uavs:  # a joining UAV's agent too: it waits for its time (the world decides)
        launch.spawn(f"uav{u.id}", "agents", *launch.common(), "--uav", str(u.id))
    w = supervise(launch, bus, events, quiet)
    code = launch.procs["world"].popen.wait()
    if code != 0:
        judge(launch, w, quiet, running=False)
        died = [f"world ({how(code)}, log {launch.log_of('world')})", *w.failed]
        print("the run is over, died: " + "; ".join(died), file=sys.stderr, flush=True)
        return 1
    deadline = time.monotonic() + FINISH_WAIT_S  # the others end by themselves after the final tick
    while time.monotonic() < deadline and any(
        p.popen.poll() is None for n, p in launch.procs.items() if n != "router"
    ):
        time.sleep(0.05)
    with contextlib.suppress(queue.Empty):
        while True:
            if (item := events.get_nowait())[0] == "tick":
                w.final |= item[2]
    judge(launch, w, quiet, running=False)
    if w.failed:
        print("processes that died: " + "; ".join(w.failed), file=sys.stderr, flush=True)
    if not quiet:
        report_losses(out)
    if figures:
        with launch.guard.held():
            make_figures(out, launch.scenario_path)
    return 1 if w.failed else 0


def report_losses(out: Path) -> None:
    """Print the unscheduled losses of summary.json (if the world wrote it)."""
    with contextlib.suppress(OSError, ValueError):
        events = json.loads((out / "summary.json").read_text()).get("events", [])
        lost = [f"UAV {e['uav']} at t={e['t']:.0f} s" for e in events if e.get("scheduled") is False]
        if lost:
            print("  lost without a schedule: " + ", ".join(lost), flush=True)


def stop_all(launch: Launch, wait_s: float = STOP_WAIT_S, urgent: Callable[[], bool] | None = None) -> None:
    """SIGTERM every child's process group, wait up to wait_s for them, SIGKILL the rest; the router last.

    urgent() true (a second stop signal) skips the rest of the wait.
    """
    names = [n for n in launch.procs if n != "router"]
    for group in (names, [n for n in ("router",) if n in launch.procs]):
        for n in group:
            launch.kill(n, signal.SIGTERM)
        deadline = time.monotonic() + wait_s
        while any(launch.procs[n].popen.poll() is None for n in group) and time.monotonic() < deadline:
            if urgent is not None and urgent():
                break
            time.sleep(0.05)
        for n in group:
            launch.kill(n, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                launch.procs[n].popen.wait(timeout=5.0)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of `uavrelay run`."""
    p.add_argument("scenario", type=Path)
    p.add_argument("--out", type=Path, default=None, help="run directory (default runs/<name>-<time>)")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default=None)
    p.add_argument("--speed", type=float, default=None, help="realtime speed-up factor")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--no-recording", action="store_true", help="no Rerun recording (and no figures from it)")
    p.add_argument("--no-acl", action="store_true", help="access control off: the router admits anyone")


def main(args: argparse.Namespace) -> int:
    """Entry of `uavrelay run`."""
    try:
        flags = (args.quiet, not args.no_recording, not args.no_acl)
        return run(args.scenario, args.out, args.mode, args.speed, args.duration, *flags)
    except (ValueError, BusError) as exc:  # a bad scenario, or the launcher's bus refused
        print(f"uavrelay run: error: {exc}", file=sys.stderr)
        return 2
