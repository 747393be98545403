"""`uavrelay bench planner --corpus`: the roadmap planner over the scenario corpus.

Per corpus scenario (``reconfiguration.planner = "roadmap"``), as the ground station does it:

- **first plan, cold**: from the start of the ground station (terrain, model) to its first full plan
  (a slot for every relay, chains for every servable target) with an empty cache folder: the static
  losses among the candidates are computed, on a ``LossPool`` (every core) as the station's shell
  does (the station holds its UAVs under the interim rule meanwhile); the row also gives the CPU
  seconds of the process and its workers (``cpu_s``: the work, whatever the load), the workers and
  the 1-minute load average at its start (``load_1min``);
- **first plan, warm**: the same with the static losses in the cache (``~/.cache/uavrelay/roadmap``,
  filled by the cold run or by ``uavrelay bound``);
- **re-plan**: every 60 s of the scenario with the targets where they are and 60 s on (moving
  targets: only their loss columns change), the fleet of that time, and after each scheduled loss;
  the UAVs are at the previous plan's slots. Reported with p95.
"""

from __future__ import annotations

import os
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ground_station.roadmap_mode import RoadmapFleet, RoadmapMode
from ground_station.roadmap_setup import default_cache_dir
from uavrelay.loss_pool import LossPool, default_workers
from uavrelay.runtime import build_world
from uavrelay.scenario import Scenario, load_scenario
from uavrelay.tools.bench.common import summary
from uavrelay.tools.bench.service_corpus import HELDOUT, HELDOUT_QUICK, QUICK
from world.sim import WorldSim

CORPUS = Path(__file__).resolve().parents[3] / "scenarios" / "corpus"
REPLAN_EVERY_S = 60.0


def _cpu_s() -> float:
    """CPU seconds of this process and of its ended children (the loss pool's workers)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def corpus_files(names: list[str] | None = None, folder: Path = CORPUS) -> list[Path]:
    """The corpus scenario files (all, or those named; of another folder, e.g. scenarios/heldout/)."""
    files = sorted(folder.glob("*.toml"))
    return [f for f in files if names is None or f.stem in names]


def roadmap_scenario(path: Path) -> Scenario:
    """A corpus scenario with the roadmap planner."""
    import dataclasses

    scn = load_scenario(path)
    rc = dataclasses.replace(scn.reconfiguration, planner="roadmap")
    return dataclasses.replace(scn, reconfiguration=rc)


def first_plan(scn: Scenario, cache_dir: Path | None) -> tuple[float, RoadmapMode, RoadmapFleet, WorldSim]:
    """Seconds from a ground station's start to its first full plan; its mode, plan and the world sim."""
    t0 = time.perf_counter()
    world = build_world(scn)
    with LossPool(world.model) as pool:  # as the ground station's shell: a cold warm-up on every core
        mode = RoadmapMode(scn, world.model, cache_dir, pool.map)
        mode.warm_up()
    sim = WorldSim(scn, world)
    ids = sim.candidates(0.0)
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs}
    now = [track.true_pos(0.0) for track in sim.tracks]
    ahead = [track.true_pos(scn.reconfiguration.lookahead_s) for track in sim.tracks]
    plan = mode.plan_for(ids, pos, now, ahead, None)
    return time.perf_counter() - t0, mode, plan, sim


def replans(scn: Scenario, mode: RoadmapMode, plan: RoadmapFleet, sim: WorldSim) -> dict[str, list[float]]:
    """Seconds of each re-plan: periodic (moving targets, joins) and after each loss."""
    out: dict[str, list[float]] = {"periodic": [], "loss": []}
    look = scn.reconfiguration.lookahead_s
    losses = sorted(e.t_s for e in scn.events if e.kind == "uav_lost")
    times = sorted(
        {*(REPLAN_EVERY_S * i for i in range(1, int(scn.duration_s // REPLAN_EVERY_S) + 1)), *losses}
    )
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs}
    for t in times:
        for u, s in plan.slots.items():
            pos[u] = np.asarray(s, dtype=np.float64)
        ids = sim.candidates(t)
        now = [track.true_pos(t) for track in sim.tracks]
        ahead = [track.true_pos(t + look) for track in sim.tracks]
        # every UAV at its slot: each target's chain carries it (routed), as in service
        carried = frozenset(l for l, cs in enumerate(plan.chains_uav) if cs)
        t0 = time.perf_counter()
        plan = mode.plan_for(ids, pos, now, ahead, plan, carried)
        out["loss" if t in losses else "periodic"].append(time.perf_counter() - t0)
    return out


def run(
    runs: int = 3,
    quick: bool = False,
    names: list[str] | None = None,
    cold: bool = True,
    heldout: bool = False,
) -> list[dict[str, Any]]:
    """Rows per corpus scenario: first plan cold and warm (s), re-plan p95 (s), the plan's figures.

    heldout: the scenarios of scenarios/heldout/ instead (quick: the smallest of them).
    """
    small = list(HELDOUT_QUICK if heldout else QUICK)
    want = names if names is not None else (small if quick else None)
    files = corpus_files(want, HELDOUT if heldout else CORPUS)
    results: list[dict[str, Any]] = []
    for f in files:
        scn = roadmap_scenario(f)
        m, n_t = len(scn.uavs), len(scn.targets)
        case = f"{scn.name} (M={m}, L={n_t})"
        if cold:
            load = os.getloadavg()[0]
            cpu0 = _cpu_s()
            with tempfile.TemporaryDirectory(prefix="uavrelay-roadmap-") as d:
                t_cold, mode, plan, _ = first_plan(scn, Path(d))
            results.append(
                summary(
                    case,
                    "first_plan_cold_cache_s",
                    "s",
                    [t_cold],
                    cache="cold (empty folder)",
                    cpu_s=round(_cpu_s() - cpu0, 3),
                    workers=default_workers(),
                    load_1min=round(load, 2),
                )
            )
        warm = []
        if not RoadmapMode(scn, build_world(scn).model, default_cache_dir()).cached():
            first_plan(scn, default_cache_dir())  # untimed: it fills the cache folder
        for _ in range(1 if quick else max(1, runs)):
            t_warm, mode, plan, sim = first_plan(scn, default_cache_dir())
            warm.append(t_warm)
        results.append(
            summary(case, "first_plan_warm_cache_s", "s", warm, cache="warm", cache_hit=mode.cache_hit)
        )
        p = plan.plan
        assert mode.core is not None
        c = mode.core.counts
        b0, k0 = c.bfs, c.bottleneck
        rp = replans(scn, mode, plan, sim)
        every = rp["periodic"] + rp["loss"]
        counts = (c.bfs - b0, c.bottleneck - k0)
        results.append(
            summary(
                case,
                "replan_s",
                "s",
                every,
                percentiles=True,
                periodic_p95=float(np.percentile(rp["periodic"], 95)) if rp["periodic"] else None,
                loss_max=max(rp["loss"]) if rp["loss"] else None,
                replans=len(every),
                bfs_per_replan=counts[0] / max(1, len(every)),
                bottleneck_per_replan=counts[1] / max(1, len(every)),
                fewest=list(p.fewest),
                relays=[len(cs[0]) if cs else 0 for cs in p.chains],
                chains=[len(cs) for cs in p.chains],
                uavs=m,
                targets=n_t,
            )
        )
    return results
