"""`python -m uavrelay.tools.recorder --scenario F --out DIR`: every message of a run into DIR/recording.rrd.

One process subscribes to the whole bus and logs one Rerun recording on the simulation timeline
``sim_time`` (seconds of Tick.t_s): the terrain mesh, base and targets, each UAV's position, trail and
MPC plan, the topology's links coloured by their margin, events, and time series (heights, speeds,
costs, slacks, solve times, path losses with their limits). Zenoh callbacks only enqueue; one thread
logs. It stops at the final tick or on SIGTERM and closes the file (footer written) before exiting 0.
"""

from __future__ import annotations

import argparse
import itertools
import math
import queue
import signal
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from uavrelay import keys
from uavrelay.bus import add_bus_flags, bus_config
from uavrelay.limits import link_name
from uavrelay.messages import Event, Message, Tick, TopologyMsg, UavReport
from uavrelay.runtime import World, build_world, load_or_exit, open_bus, setup_logging
from uavrelay.scenario import Scenario
from uavrelay.tools.scene import height_colours, scene_extent, terrain_grid

TIMELINE = "sim_time"
RECORDING = "recording.rrd"
DRAIN_S = 1.0  # after the final tick, wait this long (wall) for its last reports and topology
STOP_DRAIN_S = 3.0  # after SIGTERM, wait at most this long (wall) for the world's final tick
GREEN = (40, 200, 60, 255)
RED = (230, 40, 40, 255)


TRAIL_EVERY = 5  # ticks between re-logs of a UAV's whole trail


def blueprint(scn: Scenario) -> rrb.Blueprint:
    """The viewer layout: 3-D scene and topology graph, events, one time-series panel per quantity."""
    uavs = [u.id for u in scn.uavs]

    def series(name: str, paths: list[str]) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, origin="/", contents=paths)

    per_uav = [series(q, [f"/world/uav/{u}/{q}" for u in uavs]) for q in ("height", "speed")] + [
        series(q, [f"/uav/{u}/{q}" for u in uavs]) for q in ("cost", "solve_ms")
    ]
    per_uav.append(series("slacks", [f"/uav/{u}/slacks/**" for u in uavs]))
    losses = [
        series("loss UAV–base", ["/world/loss/base/**"]),
        series("loss UAV–UAV", ["/world/loss/uav/**"]),
    ]
    losses += [series(f"loss UAV–{t.name}", [f"/world/loss/target{l}/**"]) for l, t in enumerate(scn.targets)]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="scene", origin="/", contents=["/world/**", "/gs/topology/links"]),
                rrb.Horizontal(
                    rrb.GraphView(name="topology", origin="/gs/topology/graph"),
                    rrb.TextLogView(
                        name="events", origin="/", contents=["/world/event", "/gs/topology/reason"]
                    ),
                ),
                row_shares=[3, 2],
            ),
            rrb.Vertical(rrb.Tabs(*per_uav, name="UAVs"), rrb.Tabs(*losses, name="path losses")),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class Recorder:
    """Bus → Rerun: the callbacks enqueue, `run` logs from one thread."""

    def __init__(self, scn: Scenario, world: World, rec: rr.RecordingStream) -> None:
        self.scn = scn
        self.world = world
        self.rec = rec
        self.q: queue.Queue[tuple[str, Message]] = queue.Queue()
        self.trails: dict[int, list[list[float]]] = {}
        self.topology: TopologyMsg | None = None
        self.stop = False
        self.final_seen = False
        self.ticks = 0
        self.now = 0.0
        self.series: dict[str, tuple[list[float], list[float]]] = {}
        self.limits = {"base": scn.base.max_loss_db, "uav": scn.links.uav_max_loss_db}
        self.target_limits = [t.max_loss_db for t in scn.targets]

    def at(self, t_s: float) -> None:
        """Set the simulation time of what is logged next."""
        self.now = float(t_s)
        self.rec.set_time(TIMELINE, duration=t_s)

    def scalar(self, path: str, value: float) -> None:
        """Buffer one time-series value at the current simulation time (sent as columns at the end)."""
        ts, vs = self.series.setdefault(path, ([], []))
        ts.append(self.now)
        vs.append(float(value))

    def flush_series(self) -> None:
        """Send every buffered time series in one columnar call per entity."""
        for path, (ts, vs) in self.series.items():
            self.rec.send_columns(
                path, indexes=[rr.TimeColumn(TIMELINE, duration=ts)], columns=rr.Scalars.columns(scalars=vs)
            )
        self.series.clear()

    def put(self, kind: str, msg: Message) -> None:
        """Queue a message (Zenoh callback threads)."""
        self.q.put((kind, msg))

    def log_static(self) -> None:
        """Terrain mesh, base and the scenario's limits (static)."""
        xs, ys, h = terrain_grid(self.world, scene_extent(self.scn))
        gx, gy = np.meshgrid(xs, ys)
        verts = np.stack([gx.ravel(), gy.ravel(), h.ravel()], axis=1)
        ny, nx = h.shape
        idx = np.arange(ny * nx).reshape(ny, nx)
        a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
        tris = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
        self.rec.log(
            "world/terrain",
            rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, vertex_colors=height_colours(h.ravel())),
            static=True,
        )
        self.rec.log(
            "world/base", rr.Points3D([self.scn.base.pos_enu_m], labels=["base"], radii=60.0), static=True
        )
        lines = [rr.SeriesLines(colors=[RED], names=["limit"], widths=[2.0])]
        self.rec.log("world/loss/base/limit", *lines, static=True)
        self.rec.log("world/loss/uav/limit", *lines, static=True)
        for l in range(len(self.scn.targets)):
            self.rec.log(f"world/loss/target{l}/limit", *lines, static=True)

    def handle(self, kind: str, msg: Message) -> None:
        """Log one message at its simulation time."""
        if kind == "tick" and isinstance(msg, Tick):
            self.on_tick(msg)
        elif kind == "report" and isinstance(msg, UavReport):
            self.on_report(msg)
        elif kind == "topology" and isinstance(msg, TopologyMsg):
            self.on_topology(msg)
        elif kind == "event" and isinstance(msg, Event):
            self.at(msg.t_s)
            text = f"{msg.kind} uav {msg.uav}" + (f": {msg.detail}" if msg.detail else "")
            self.rec.log("world/event", rr.TextLog(text, level="WARN" if "lost" in msg.kind else "INFO"))

    def on_tick(self, t: Tick) -> None:
        """Positions, trails, heights, speeds, targets, links and path losses of one tick."""
        rec = self.rec
        self.at(t.t_s)
        self.ticks += 1
        pos: dict[str, list[float]] = {"base": list(self.scn.base.pos_enu_m)}
        for key, s in t.states.items():
            u = int(key)
            p, v = list(s["pos"]), list(s["vel"])
            pos[f"uav{u}"] = p
            trail = self.trails.setdefault(u, [])
            trail.append(p)
            rec.log(f"world/uav/{u}/position", rr.Points3D([p], labels=[f"UAV {u}"], radii=40.0))
            if len(trail) % TRAIL_EVERY == 1 or t.final:  # the whole strip, every few ticks: O(T²/5) points
                rec.log(f"world/uav/{u}/trail", rr.LineStrips3D([trail], radii=8.0))
            self.scalar(f"world/uav/{u}/height", p[2])
            self.scalar(f"world/uav/{u}/speed", math.sqrt(sum(x * x for x in v)))
        for gone in list(self.trails):
            if str(gone) not in t.states:  # gone: clear its marker, keep its trail
                rec.log(f"world/uav/{gone}/position", rr.Clear(recursive=False))
        names = [tg.name for tg in self.scn.targets]
        for l, p in enumerate(t.targets_enu_m):
            pos[f"target{l}"] = list(p)
        if t.targets_enu_m:
            rec.log(
                "world/targets",
                rr.Points3D(t.targets_enu_m, labels=names[: len(t.targets_enu_m)], radii=60.0),
            )
        self.log_losses(t)
        self.log_links(t, pos)
        if t.final:
            self.final_seen = True

    def limit_of(self, a: str, b: str) -> float:
        """The loss limit of a link between two nodes."""
        for n in (a, b):
            if n.startswith("target"):
                return float(self.target_limits[int(n[6:])])
        return float(self.limits["base" if "base" in (a, b) else "uav"])

    def log_losses(self, t: Tick) -> None:
        """Measured loss of every link (UAV–base, UAV–target l, UAV–UAV) and the limits."""
        for name, db in t.measured_db.items():
            a, _, b = name.partition("|")
            if a == "base" or b == "base":
                uav = b if a == "base" else a
                self.scalar(f"world/loss/base/{uav}", db)
            elif a.startswith("target") or b.startswith("target"):
                tgt, uav = (a, b) if a.startswith("target") else (b, a)
                self.scalar(f"world/loss/{tgt}/{uav}", db)
            else:
                self.scalar(f"world/loss/uav/{a}-{b}", db)
        self.scalar("world/loss/base/limit", self.limits["base"])
        self.scalar("world/loss/uav/limit", self.limits["uav"])
        for l, lim in enumerate(self.target_limits):
            self.scalar(f"world/loss/target{l}/limit", lim)

    def log_links(self, t: Tick, pos: dict[str, list[float]]) -> None:
        """The topology's active hops between the nodes, green within their limit and red beyond."""
        topo = self.topology
        hops: dict[tuple[str, str], None] = {}
        if topo is not None:
            for entry in topo.paths:
                l, uavs = int(entry[0]), [int(u) for u in entry[1]]
                nodes = ["base", *(f"uav{u}" for u in uavs), f"target{l}"]
                for a, b in itertools.pairwise(nodes):
                    hops[(a, b)] = None
        strips, colours, labels = [], [], []
        for a, b in hops:
            if a not in pos or b not in pos:
                continue
            db = t.measured_db.get(link_name(a, b))
            lim = self.limit_of(a, b)
            strips.append([pos[a], pos[b]])
            colours.append(GREEN if db is not None and db <= lim else RED)
            labels.append(f"{db:.1f}/{lim:.0f} dB" if db is not None else "?")
        self.rec.log("gs/topology/links", rr.LineStrips3D(strips, colors=colours, labels=labels, radii=12.0))

    def on_report(self, r: UavReport) -> None:
        """A UAV's MPC plan, cost, slacks and solve time."""
        rec = self.rec
        self.at(r.t_s)
        if r.plan_enu_m:
            rec.log(
                f"world/uav/{r.uav}/plan", rr.LineStrips3D([r.plan_enu_m], radii=6.0, colors=[(90, 160, 255)])
            )
        self.scalar(f"uav/{r.uav}/cost", r.cost)
        self.scalar(f"uav/{r.uav}/solve_ms", r.solve_ms)
        for name, val in r.slacks.items():
            self.scalar(f"uav/{r.uav}/slacks/{name}", float(val))

    def on_topology(self, m: TopologyMsg) -> None:
        """A new topology: the reason as a text log, the relay graph with its flows."""
        if self.topology is not None and m.version <= self.topology.version:
            return
        self.topology = m
        rec = self.rec
        self.at(m.t_s)
        names = [tg.name for tg in self.scn.targets]
        paths = "; ".join(
            f"{names[int(p[0])] if int(p[0]) < len(names) else p[0]}: base→"
            + "→".join(str(u) for u in p[1])
            + f" (flow {float(p[2]):.2f})"
            for p in m.paths
        )
        waiting = "; ".join(
            f"{names[int(p[0])] if int(p[0]) < len(names) else p[0]}: base→" + "→".join(str(u) for u in p[1])
            for p in m.pending
        )
        waiting = f" (pending: {waiting})" if waiting else ""
        rec.log("gs/topology/reason", rr.TextLog(f"v{m.version} {m.reason}: {paths or 'no path'}{waiting}"))
        nodes = ["base", *(f"uav{u}" for u in m.uavs), *(f"target{l}" for l in range(len(names)))]
        labels = ["base", *(f"UAV {u}" for u in m.uavs), *names]
        edges: dict[tuple[str, str], None] = {}
        for p in m.paths:
            seq = ["base", *(f"uav{int(u)}" for u in p[1]), f"target{int(p[0])}"]
            for a, b in itertools.pairwise(seq):
                edges[(a, b)] = None
        rec.log("gs/topology/graph", rr.GraphNodes(nodes, labels=labels))
        rec.log("gs/topology/graph", rr.GraphEdges(list(edges), graph_type="directed"))

    def run(self, deadline_s: float | None = None) -> None:
        """Log queued messages until the final tick, then drain DRAIN_S.

        A stop request (SIGTERM) waits up to STOP_DRAIN_S for the final tick that a world stopped at
        the same time publishes, and ends as soon as it is in and logged.
        """
        end: float | None = None
        stop_end: float | None = None
        while True:
            now = time.monotonic()
            if end is None and self.final_seen:
                end = now + DRAIN_S
            if end is not None and now >= end:
                break
            if self.stop:
                stop_end = stop_end or now + STOP_DRAIN_S
                if now >= stop_end or (self.final_seen and self.q.empty()):
                    break
            if deadline_s is not None and now >= deadline_s:
                break
            try:
                kind, msg = self.q.get(timeout=0.1)
            except queue.Empty:
                continue
            self.handle(kind, msg)


def main(argv: list[str] | None = None) -> int:
    """Parse flags, record the run, close the file; returns 0."""
    p = argparse.ArgumentParser(prog="python -m uavrelay.tools.recorder", description=__doc__)
    p.add_argument("--scenario", required=True, type=Path, help="scenario TOML file")
    p.add_argument("--out", required=True, type=Path, help="run directory (DIR/recording.rrd)")
    add_bus_flags(p)
    args = p.parse_args(argv)
    log = setup_logging("recorder")
    stopping: list[bool] = []  # a stop request that came before the recorder was built
    recorder: Recorder | None = None

    def on_term(_sig: int, _frame: Any) -> None:  # from the start: the file is always closed whole
        stopping.append(True)
        if recorder is not None:
            recorder.stop = True

    signal.signal(signal.SIGTERM, on_term)
    signal.signal(signal.SIGINT, on_term)
    scn = load_or_exit(args.scenario, "recorder")
    cfg = bus_config(args)
    args.out.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("uavrelay", recording_id=cfg.run)
    rec.save(args.out / RECORDING, default_blueprint=blueprint(scn))
    recorder = Recorder(scn, build_world(scn), rec)
    recorder.stop = bool(stopping)
    recorder.log_static()
    bus = open_bus(cfg, "recorder")
    run = cfg.run
    bus.subscribe(keys.tick(run), Tick, lambda m, _k: recorder.put("tick", m))
    bus.subscribe(keys.states(run), UavReport, lambda m, _k: recorder.put("report", m))
    bus.subscribe(keys.topology(run), TopologyMsg, lambda m, _k: recorder.put("topology", m))
    bus.subscribe(keys.events_any(run), Event, lambda m, _k: recorder.put("event", m))
    bus.token(keys.recorder_alive(run))
    log.info("recording to %s", args.out / RECORDING)
    try:
        recorder.run()
    finally:
        bus.close()
        while not recorder.q.empty():  # what arrived before the session closed
            recorder.handle(*recorder.q.get_nowait())
        recorder.flush_series()
        rec.flush(timeout_sec=30.0)
        rec.disconnect()
    log.info("done: %d ticks recorded", recorder.ticks)
    return 0


if __name__ == "__main__":
    sys.exit(main())
