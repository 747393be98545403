"""`python -m world --scenario F`: the world process — clock, targets, fading, truth, metrics, summary.json.

Lockstep: tick k+1 is published when every live agent has reported for tick k and the ground station
has acknowledged it, or when the deadline passes (reported as missed). Realtime: ticks follow the
wall clock (optionally sped up); late agents are reported, not waited for. The same code runs both.
Before tick 0 it waits for the ground station, the recorder (--wait-recorder) and every UAV that starts
at t = 0, each until it is up, its process is known to have ended (its token came and went, or the
launcher's ``uav_exited`` event), or START_WAIT_S has passed; a UAV not up then is lost at its start
(an unscheduled ``uav_lost`` event, as one whose token goes during the run). SIGTERM ends the run
early: a final tick at the current time, the files, exit 0. Wall-clock (Unix) times of each event,
its detection and its reconfiguration go to ``events_wall_clock``.
"""

from __future__ import annotations

import argparse
import json
import os
import threading
import time
from pathlib import Path
from typing import Any

from uavrelay import keys
from uavrelay.bus import add_bus_flags, bus_config
from uavrelay.messages import Event, GsAck, TopologyMsg, UavReport
from uavrelay.runtime import (
    add_scenario_flag,
    build_world,
    load_or_exit,
    open_bus,
    setup_logging,
    stop_on_signals,
)
from world.presence import BusLink
from world.sim import WorldSim

TOPOLOGY_WAIT_S = 2.0  # how long a tick waits for the acknowledged topology's message
START_WAIT_S = 120.0  # agents import numpy, zenoh and build the terrain before their token appears


class WorldShell:
    """Bus, clock and waiting around the WorldSim core."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.log = setup_logging("world")
        self.cv = threading.Condition()
        self.stop = stop_on_signals(self._notify)
        self.scn = load_or_exit(args.scenario, "world")
        self.mode = args.mode or self.scn.clock.mode
        self.speed = args.speed if args.speed is not None else self.scn.clock.speed
        self.duration = args.duration if args.duration is not None else self.scn.duration_s
        self.out = args.out
        self.sim = WorldSim(self.scn, build_world(self.scn))
        self.cfg = bus_config(args)
        self.bus = open_bus(self.cfg, "world")
        self.reports: dict[int, dict[int, UavReport]] = {}
        self.closed_k = -1  # the newest tick whose reports have been taken (later ones for it are late)
        self.acks: set[int] = set()
        self.alive: set[int] = set()
        self.seen: set[int] = set()  # UAVs whose token has appeared at some time
        self.exited: set[int] = set()  # UAVs whose process the launcher saw end (uav_exited events)
        self.gs_alive = False
        self.wait_recorder = bool(getattr(args, "wait_recorder", False))
        self.recorder_alive = False
        self.gs_drops = 0
        self.gs_version = 0  # the topology version of the ground station's last acknowledgement
        self.link = BusLink()  # the world's own link to the router (world/presence.py)
        self.t_now = 0.0  # sim time of the tick being made
        self.outages_told = 0  # bus outages already published as events
        self.closed_k = -1  # the newest tick whose reports were taken: later ones for it are late
        run = self.cfg.run
        self.bus.subscribe(keys.states(run), UavReport, self._on_report)
        self.bus.subscribe(keys.gs_ack(run), GsAck, self._on_ack)
        self.bus.subscribe(keys.topology(run), TopologyMsg, self._on_topology)
        self.bus.subscribe(keys.events_any(run), Event, self._on_event)
        self.bus.watch_alive(keys.alive_all(run), self._on_alive)
        self.bus.watch_alive(keys.gs_alive(run), self._on_gs_alive)
        if self.wait_recorder:
            self.bus.watch_alive(keys.recorder_alive(run), self._on_recorder_alive)
        self.events: list[dict[str, Any]] = []
        self.events_wall: list[dict[str, Any]] = []  # the same events with wall-clock (Unix) times
        # detections that came before the world's own event: the ground station watches liveliness
        # too and may see a loss one tick before the world does; (kind, uav) → (t_s, Unix time)
        self.early: dict[tuple[str, int], tuple[float, float]] = {}
        self.topology_wall = 0.0  # Unix time the newest topology arrived
        self.trajectory: list[list[float]] = []
        self.losses: list[list[Any]] = []  # (t, link, faded loss dB) of every link at every tick
        self.costs: list[list[Any]] = []  # (t, uav, cost (27), solve ms, status) of every report

    # --- bus callbacks (Zenoh threads) ---
    def _on_report(self, rep: UavReport, _key: str) -> None:
        with self.cv:
            if rep.k <= self.closed_k:  # its tick is over (a slow or lossy link): counted, not applied
                self.sim.metrics.count_report(rep.uav, "late")
                return
            self.reports.setdefault(rep.k, {})[rep.uav] = rep
            self.cv.notify_all()

    def _on_ack(self, ack: GsAck, _key: str) -> None:
        with self.cv:
            self.acks.add(ack.k)
            self.gs_drops = ack.drops
            self.gs_version = max(self.gs_version, ack.version)
            self.cv.notify_all()

    def _on_topology(self, msg: TopologyMsg, _key: str) -> None:
        with self.cv:
            if self.sim.topology is None or msg.version > self.sim.topology.version:
                self.topology_wall = time.time()
            self.sim.adopt_topology(msg)
            for ev, wall in zip(self.events, self.events_wall, strict=True):
                # from the event's tick, or from its detection (the ground station may see a loss a
                # tick before the world and publish its topology after the world's event is made)
                since = ev["t"] if ev["detected_t"] is None else min(ev["t"], ev["detected_t"])
                if ev["reconfigured_t"] is None and msg.t_s >= since - 1e-9:
                    inside = ev["uav"] in msg.uavs
                    if (ev["kind"] == "uav_lost") != inside:
                        ev["reconfigured_t"] = msg.t_s
                        wall["reconfigured_unix_s"] = time.time()
            self.cv.notify_all()

    def _on_event(self, ev: Event, _key: str) -> None:
        with self.cv:
            if ev.kind == "uav_exited":
                self.exited.add(ev.uav)
                self.cv.notify_all()
                return
            matched = False
            for e, wall in zip(self.events, self.events_wall, strict=True):
                if e["uav"] == ev.uav and e["detected_t"] is None and ev.kind == f"{e['kind']}_detected":
                    e["detected_t"] = ev.t_s
                    wall["detected_unix_s"] = time.time()
                    matched = True
            if not matched and ev.kind.endswith("_detected"):
                self.early[(ev.kind.removesuffix("_detected"), ev.uav)] = (ev.t_s, time.time())

    def _on_alive(self, key: str, alive: bool) -> None:
        uav = keys.uav_of(key)
        if uav is None:
            return
        with self.cv:
            (self.alive.add if alive else self.alive.discard)(uav)
            if alive:
                self.seen.add(uav)
            # every token goes with the world's own router (not a loss); the first back marks its return
            if not alive or self.link.down_since is not None:
                self.link.observe(self.bus.connected(), self.t_now, time.time())
            self.cv.notify_all()

    def _on_gs_alive(self, _key: str, alive: bool) -> None:
        with self.cv:
            self.gs_alive = alive
            self.cv.notify_all()

    def _on_recorder_alive(self, _key: str, alive: bool) -> None:
        with self.cv:
            self.recorder_alive = alive
            self.cv.notify_all()

    def _gone(self) -> set[int]:
        """UAVs known to be dead (call under the lock): their process ended, or their token came and went."""
        return self.exited | (self.seen - self.alive)

    def _notify(self) -> None:
        """Wake every wait (after a stop request)."""
        with self.cv:
            self.cv.notify_all()

    # --- the clock ---
    def _topology_version(self) -> int:
        """Version of the newest topology received (0 before the first)."""
        return self.sim.topology.version if self.sim.topology is not None else 0

    def _wait(self, pred: Any, timeout_s: float) -> bool:
        """Wait (wall clock) until pred() or a stop request under the lock, or the timeout; returns pred()."""
        with self.cv:
            self.cv.wait_for(lambda: self.stop.is_set() or pred(), timeout=timeout_s)
            return bool(pred())

    def _new_event(self, kind: str, uav: int, t_s: float, scheduled: bool = True) -> None:
        """Record an event (scheduled: the scenario's, or a UAV lost without a schedule) and publish it."""
        ev: dict[str, Any] = {"kind": kind, "uav": uav, "t": t_s, "scheduled": scheduled}
        ev |= {"detected_t": None, "reconfigured_t": None}
        wall: dict[str, Any] = {"kind": kind, "uav": uav, "t": t_s, "noticed_unix_s": time.time()}
        wall |= {"detected_unix_s": None, "reconfigured_unix_s": None}
        with self.cv:
            early = self.early.pop((kind, uav), None)
            if early is not None:  # the ground station saw it first; its topology may be in already
                ev["detected_t"], wall["detected_unix_s"] = early
                topo = self.sim.topology
                if (
                    topo is not None
                    and topo.t_s >= early[0] - 1e-9
                    and (kind == "uav_lost") != (uav in topo.uavs)
                ):
                    ev["reconfigured_t"], wall["reconfigured_unix_s"] = topo.t_s, self.topology_wall
            self.events.append(ev)
            self.events_wall.append(wall)
        self.bus.publish(keys.event(self.cfg.run), Event(kind=kind, t_s=t_s, uav=uav))

    def _bus_link(self, t_s: float) -> bool:
        """Note the world's link to the router at tick time; True while losses are held (presence.py)."""
        now = time.time()
        with self.cv:
            self.t_now = t_s
            self.link.observe(self.bus.connected(), t_s, now)
            holding = self.link.holding(now)
            # told once the grace is over, when the other clients have their router back too (the
            # recorder among them: an event put the moment the world's link returns would miss it)
            told = not holding and len(self.link.outages) > self.outages_told
            back = self.link.outages[-1] if told else None
            if told:
                self.outages_told = len(self.link.outages)
        if back is not None:
            t0, t1, wall_s = back["t"], back["end_t"], back["wall_s"]
            self.log.warning("no router from t=%.0f s to t=%.0f s (%.1f s wall)", t0, t1, wall_s)
            detail = f"the world had no router from t={t0:.0f} s to t={t1:.0f} s ({wall_s:.1f} s wall)"
            self.bus.publish(keys.event(self.cfg.run), Event(kind="bus_outage", t_s=t1, detail=detail))
        return holding

    def live_at(self, k: int) -> list[int]:
        """Who flies in tick k: candidates with a live token (in lockstep, waiting for new ones).

        A UAV lost without a schedule whose token is back re-enters as a join (unscheduled); while the
        world's own link to the router is down or just back, no UAV is declared lost (presence.py).
        """
        t_s = k * self.scn.clock.tick_s
        sim = self.sim
        holding = self._bus_link(t_s)
        with self.cv:
            back = [u for u in sorted(sim.lost) if u in self.alive and u not in self.exited]
        for u in back:
            if sim.may_return(u, t_s):
                self.log.info("UAV %d is back at t=%.0f s: a join", u, t_s)
                sim.rejoin(u)
                self._new_event("uav_joins", u, t_s, scheduled=False)
        for u in list(sim.uavs):
            sched = sim.scheduled_lost.get(u)
            if sched is not None and sched <= t_s + 1e-9 and u not in sim.lost:
                sim.mark_lost(u, t_s)
                self._new_event("uav_lost", u, t_s)
        want = sim.candidates(t_s)
        new = [u for u in want if u not in sim.joined]
        if new and self.mode == "lockstep":
            self._wait(lambda: set(new) <= self.alive | self._gone(), START_WAIT_S)
        with self.cv:
            alive, gone = set(self.alive), self._gone()
        for u in want:
            # gone without a schedule: killed or frozen; or it never came (lockstep waited for it)
            waited = self.mode == "lockstep" and not self.stop.is_set()
            never = u not in sim.joined and (u in gone or (waited and u not in alive))
            if holding and u in sim.joined:  # the world cannot hear anyone: not judged now
                continue
            if never or (u in sim.joined and u not in alive):
                sim.mark_lost(u, t_s)
                self._new_event("uav_lost", u, t_s, scheduled=False)
        live = [u for u in sim.candidates(t_s) if u in alive or (holding and u in sim.joined)]
        for u in live:
            if u not in sim.joined:
                sim.joined.add(u)
                if sim.uav_rows[u].start_t_s > 0:
                    self._new_event("uav_joins", u, t_s)
        return live

    def run(self) -> int:
        """Tick until the duration; write summary.json; returns the exit status."""
        ts = self.scn.clock.tick_s
        n_ticks = round(self.duration / ts)
        self.bus.token(keys.world_alive(self.cfg.run))
        self._wait(lambda: self.gs_alive, START_WAIT_S)
        if self.wait_recorder and not self._wait(lambda: self.recorder_alive, START_WAIT_S):
            self.log.warning("no recorder after %.0f s: ticking without it", START_WAIT_S)
        first = {u.id for u in self.scn.uavs if u.start_t_s <= 0}
        self._wait(lambda: first <= self.alive | self._gone(), START_WAIT_S)
        with self.cv:
            missing, gone = sorted(first - self.alive), self._gone()
        for u in missing:
            if self.stop.is_set() and u not in gone:  # stopped before it came up: not a loss
                continue
            why = "its process ended" if u in gone else f"not up after {START_WAIT_S:.0f} s"
            self.log.warning("UAV %d is lost before tick 0 (%s): ticking without it", u, why)
            self.sim.mark_lost(u, 0.0)
            self._new_event("uav_lost", u, 0.0, scheduled=False)
        wall0 = time.monotonic()
        k = 0
        for k in range(n_ticks + 1):
            final = k == n_ticks or self.stop.is_set()
            live = self.live_at(k)
            measured = self.sim.measured_losses(k, live)
            # the topology in force is the acknowledged one; its message may still be on its way (each
            # subscriber's callback runs in its own thread): wait for it, so service is judged on it
            with self.cv:
                version = self.gs_version
            self._wait(lambda v=version: self._topology_version() >= v, TOPOLOGY_WAIT_S)
            self.sim.record(k, live, measured)
            self.trajectory.extend(self.sim.trajectory_rows(k, live))
            self.losses.extend([k * ts, name, db] for name, db in measured.items())
            tick = self.sim.tick(k, live, measured, final=final, topology_version=version)
            self.bus.publish(keys.tick(self.cfg.run), tick)
            if k % 30 == 0:
                self.log.info("t=%.0f s live=%s", k * ts, live)
            if final:
                break
            if self.mode == "lockstep":
                # a UAV or a ground station that is gone is not waited for
                done = self._wait(
                    lambda live=live, k=k: (
                        set(live) - self._gone() <= set(self.reports.get(k, {}))
                        and (k in self.acks or not self.gs_alive)
                    ),
                    self.scn.clock.lockstep_deadline_s,
                )
                if not done and not self.stop.is_set():
                    no_ack = k not in self.acks and self.gs_alive
                    self.sim.metrics.missed_acks += int(no_ack)
                    self.log.warning(
                        "tick %d: deadline passed, missing %s%s",
                        k,
                        sorted(set(live) - set(self.reports.get(k, {}))),
                        " and the ground station's acknowledgement" if no_ack else "",
                    )
            else:
                next_wall = wall0 + (k + 1) * ts / max(self.speed, 1e-9)
                ahead_s = next_wall - time.monotonic()
                if ahead_s < 0:  # this tick's work took longer than its period: the next one is late
                    self.sim.metrics.late_ticks += 1
                self.stop.wait(max(0.0, ahead_s))
            with self.cv:
                got = self.reports.pop(k, {})
                self.closed_k = k
            for u in set(live) - set(got):
                self.sim.metrics.count_report(u, "missed")
            for rep in got.values():
                self.sim.apply(rep)
                self.costs.append([rep.t_s, rep.uav, rep.cost, rep.solve_ms, rep.status])
        wall = time.monotonic() - wall0
        if self.stop.is_set():
            self.log.info("stopped by a signal at t=%.0f s", k * ts)
        else:
            self._wait(lambda: n_ticks - 1 in self.acks, 2.0)
        self.sim.metrics.events = self.events
        duration = k * ts if self.stop.is_set() else self.duration
        summary = self.sim.summary(self.mode, wall, self.bus.drops.total + self.gs_drops, duration)
        summary["events_wall_clock"] = self.events_wall
        summary["bus_outages"] = self.link.outages  # the world's own link to the router down, then back
        if self.out is not None:
            write_json(self.out / "summary.json", summary)
            write_csv(
                self.out / "trajectories.csv",
                ["t_s", "uav", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps"],
                self.trajectory,
            )
            write_csv(self.out / "losses.csv", ["t_s", "link", "loss_db"], self.losses)
            write_csv(self.out / "costs.csv", ["t_s", "uav", "cost", "solve_ms", "status"], self.costs)
        self.log.info("done: %d ticks in %.1f s", k, wall)
        self.bus.close()
        return 0


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write JSON to a temporary name, then rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=1, default=float))
    os.replace(tmp, path)


def write_csv(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    """Write a CSV (exact float reprs, strings as they are) to a temporary name, then rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w") as fh:
        fh.write(",".join(header) + "\n")
        for r in rows:
            fh.write(",".join(v if isinstance(v, str) else repr(v) for v in r) + "\n")
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    """Parse flags and run the world."""
    p = argparse.ArgumentParser(prog="python -m world", description=__doc__)
    add_scenario_flag(p)
    add_bus_flags(p)
    p.add_argument("--out", type=Path, default=None, help="run directory for summary.json")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default=None)
    p.add_argument("--speed", type=float, default=None, help="realtime speed-up")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds")
    p.add_argument(
        "--wait-recorder", action="store_true", help="wait for the recorder's token before ticking"
    )
    return WorldShell(p.parse_args(argv)).run()


if __name__ == "__main__":
    raise SystemExit(main())
