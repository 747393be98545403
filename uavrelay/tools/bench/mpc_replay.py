"""`uavrelay bench mpc`, recorded link states: paper and corpus scenarios' steps replayed on one agent alone.

Each scenario flies a short process-free closed loop (agents.step_record: its terrain, its UAVs'
limits and speed set, its MPC settings, chains to its targets); every UAV's recorded steps are then
replayed in order on a fresh planner with a clock, alone. Rows per source (``paper``, ``corpus``,
and each scenario): the step's median and p99 (wall clock, and the thread's CPU time, which the
machine's other work does not inflate) and its split (sampling, path loss, LPs, QP), by kept link
count, and what drives the cost: samples per link profile (SPLAT!'s regular path samples from
a reachable-box sample to the link's other end), DEM lattice points under the reachable box (the
terrain LP's size), and how the planes were fitted (Qhull facet, active-set LP, HiGHS, or the level
terrain plane when the terrain cannot bind). ``identical_plans`` counts replayed steps whose first
velocity equals the recorded one (the replay is deterministic). The timings pool ``PASSES`` replays
of every UAV's steps, so that one transient load on the machine moves them less.
"""

from __future__ import annotations

import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from agents.mpc import reach_box
from agents.planes import box_samples, terrain_samples, unit_samples
from agents.step_record import Recording, StepRecord, record_scenario
from splat.pathloss import links_from_enu
from splat.splat_path import path_geometry
from uavrelay.runtime import build_world
from uavrelay.scenario import load_scenario
from uavrelay.tools.bench.common import summary

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
PARTS = ("sampling", "pathloss", "lp", "qp")
PASSES = 3  # each UAV's recorded steps are replayed this many times (fresh planner each): timings pooled


def sources(quick: bool) -> dict[str, list[Path]]:
    """Scenario files per source: the paper's two and the corpus (quick: one of each)."""
    paper = [SCENARIOS / "paper_scenario1.toml", SCENARIOS / "paper_scenario2.toml"]
    corpus = sorted((SCENARIOS / "corpus").glob("*.toml"))
    if quick:
        return {"paper": paper[:1], "corpus": corpus[:1]}
    return {"paper": paper, "corpus": corpus}


def _drivers(rec: Recording, step: StepRecord) -> tuple[list[float], int]:
    """Samples per link profile (each box sample to each peer) and the DEM points under the step's box."""
    s = rec.settings
    lo, hi = reach_box(step.state.pos_enu_m, step.state.vel_prev_mps, rec.limits[step.uav], s.horizon, s.ts_s)
    pts = box_samples(lo, hi, unit_samples(s.samples))  # before their lift above the ground
    n_loop: list[float] = []
    terrain = rec.model.terrain
    for g in step.goals:
        peer = np.broadcast_to(np.asarray(g.peer_pos_enu_m, dtype=np.float64), pts.shape)
        links = links_from_enu(terrain, rec.site.frame, pts, peer)
        geo = path_geometry(
            links.tx_lat_deg, links.tx_lonw_deg, links.rx_lat_deg, links.rx_lonw_deg, terrain.ppd
        )
        n_loop.extend(float(v) for v in geo.n_loop)
    return n_loop, int(terrain_samples(rec.site, lo[:2], hi[:2])[1].size)


class _Tally:
    """Timings and cost drivers of replayed steps of one source."""

    def __init__(self) -> None:
        self.ms: dict[str, list[float]] = defaultdict(list)
        self.by_links: dict[int, list[float]] = defaultdict(list)
        self.n_loop: list[float] = []
        self.lattice: list[float] = []
        self.fits: Counter[str] = Counter()
        self.terrain: Counter[str] = Counter()
        self.identical = 0
        self.steps = 0
        self.reused = 0  # steps whose terrain window was the previous step's (plane reused)

    def add(self, rec: Recording, uav: int, clock: Any, timings_only: bool = False) -> None:
        """Replay one UAV's steps; the first (it builds the QP) is left out of the timings.

        timings_only: a repeated pass, which adds its timings but not the steps' cost drivers again.
        """
        planner = rec.planner(uav, clock)
        for i, step in enumerate(rec.of_uav(uav)):
            c0 = time.thread_time()
            res = planner.step(step.state, list(step.goals), step.prev)
            cpu_ms = (time.thread_time() - c0) * 1e3
            if i > 0:
                for k in ("total", *PARTS):
                    self.ms[k].append(res.timings_ms[k])
                self.ms["cpu"].append(cpu_ms)
                self.by_links[len(step.goals)].append(res.timings_ms["total"])
            if timings_only:
                continue
            self.identical += bool(np.array_equal(res.v_apply_mps, step.v_apply_mps))
            self.steps += 1
            if i == 0:
                continue
            for name, plane in res.planes.items():
                (self.terrain if name == "terrain" else self.fits)[plane.method] += 1
            n_loop, lattice = _drivers(rec, step)
            self.n_loop.extend(n_loop)
            self.lattice.append(lattice)
        self.reused += planner.terrain.reused

    def merge(self, other: _Tally) -> None:
        """Add another tally's steps to this one."""
        for k, v in other.ms.items():
            self.ms[k].extend(v)
        for n, v in other.by_links.items():
            self.by_links[n].extend(v)
        self.n_loop += other.n_loop
        self.lattice += other.lattice
        self.fits += other.fits
        self.terrain += other.terrain
        self.identical += other.identical
        self.reused += other.reused
        self.steps += other.steps

    def rows(self, source: str, **extra: Any) -> list[dict[str, Any]]:
        """The source's result rows."""
        c = f"replay/{source}"
        out = [
            summary(
                f"{c}/step",
                "ms",
                "ms",
                self.ms["total"],
                percentiles=True,
                steps=self.steps,
                identical_plans=self.identical,
                **extra,
            )
        ]
        out.append(summary(f"{c}/step/cpu", "cpu_ms", "ms", self.ms["cpu"], percentiles=True))
        out += [summary(f"{c}/step/{k}", "ms", "ms", self.ms[k], percentiles=True) for k in PARTS]
        out += [
            summary(f"{c}/step/links={n}", "ms", "ms", v, percentiles=True)
            for n, v in sorted(self.by_links.items())
        ]
        out.append(summary(f"{c}/profile", "samples_per_link", "samples", self.n_loop, percentiles=True))
        out.append(summary(f"{c}/terrain", "lattice_points", "points", self.lattice, percentiles=True))
        fits = sum(self.fits.values())
        out.append(
            summary(
                f"{c}/fits",
                "lp_fallback_pct",
                "%",
                [100.0 * (fits - self.fits["hull"]) / max(fits, 1)],
                link_planes=dict(self.fits),
                terrain_planes=dict(self.terrain),
                terrain_windows_reused=self.reused,
            )
        )
        return out


def run(quick: bool = False) -> list[dict[str, Any]]:
    """Record every source's scenarios, replay each UAV alone, and report per source and scenario."""
    ticks = 6 if quick else 40
    passes = 1 if quick else PASSES
    out: list[dict[str, Any]] = []
    for source, files in sources(quick).items():
        total = _Tally()
        per_scenario = []
        for path in files:
            scn = load_scenario(path)
            world = build_world(scn)
            rec = record_scenario(scn, world.site, world.model, ticks)
            one = _Tally()
            for p in range(passes):  # the passes interleave the UAVs: a transient load hits all alike
                for uav in sorted(rec.limits):
                    one.add(rec, uav, time.perf_counter, timings_only=p > 0)
            total.merge(one)
            per_scenario.append(one.rows(scn.name, terrain=scn.terrain.spec, uavs=len(rec.limits))[0])
        out += total.rows(source, scenarios=len(files), ticks=ticks, passes=passes) + per_scenario
    return out
