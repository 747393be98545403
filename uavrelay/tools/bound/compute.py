"""The placement bound of one scenario: lattice, cached static losses, hop graph, k_l per target, the tree.

A target is taken at its start position and, if it moves, at every `track_step_s` along its track to
the scenario's end; its k_l is the worst (largest) of those. It is servable when k_l ≤ the fleet after
its scheduled losses (every UAV that ever flies, less those lost). The tree bound for all targets is
taken at each of those times with every target where it is then; the figure is the worst time's.
``fleet_short.must_drop`` is the most reachable targets the fleet after its losses must leave
unserved at one of those times (``steiner.fleet_short``: exact from every target set's tree by
Dreyfus–Wagner for up to 8 targets needing relays, else proven by the 3-terminal bounds).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ground_station.roadmap import (
    HopGraph,
    fewest_relays,
    free_space_range_m,
    hop_distances,
    target_hops,
    widest_chain,
)
from ground_station.roadmap_setup import roadmap_spec, scenario_graph, static_losses
from uavrelay.loss_pool import LossPool
from uavrelay.runtime import World, build_world
from uavrelay.scenario import Scenario
from uavrelay.tools.bound.steiner import TargetHops, TreeBound, exact_sets, fleet_short, tree_bound


@dataclass(frozen=True)
class BoundOptions:
    """Lattice step (m, ≤ 400), margin in shadowing σ, range slack (dB), track sampling (s), cache folder."""

    step_m: float = 300.0
    margin_sigma: float = 2.0
    slack_db: float = 3.0  # pairs within the free-space range of limit − margin + slack (ITM can be below FS)
    track_step_s: float = 60.0
    cache_dir: Path | None = None


def fleet_after_losses(scn: Scenario) -> int:
    """UAVs that fly at some time (joins included) less those lost."""
    return len(scn.uavs) - sum(1 for e in scn.events if e.kind == "uav_lost")


def track_times(scn: Scenario, step_s: float) -> list[float]:
    """Sample times 0, step, …, duration (0 only when no target moves)."""
    if not any(any(v != 0.0 for v in t.velocity_enu_mps) for t in scn.targets):
        return [0.0]
    n = int(np.floor(scn.duration_s / step_s + 1e-9))
    times = [i * step_s for i in range(n + 1)]
    return times if times[-1] == scn.duration_s else [*times, scn.duration_s]


def target_at(scn: Scenario, index: int, t_s: float) -> np.ndarray:
    """ENU position (3,) of target `index` at t_s (constant velocity from its start)."""
    t = scn.targets[index]
    return np.asarray(t.start_enu_m, dtype=np.float64) + t_s * np.asarray(
        t.velocity_enu_mps, dtype=np.float64
    )


def _target_hops(
    world: World,
    graph: HopGraph,
    points: np.ndarray,
    pos: np.ndarray,
    base: np.ndarray,
    limit: float,
    rng_m: float,
    margin: float,
) -> tuple[TargetHops, np.ndarray]:
    """A target's hop set at one position (candidate → target losses within range) and its margins."""
    near = np.flatnonzero(np.linalg.norm(points - pos, axis=1) <= rng_m)
    loss = np.full(points.shape[0], np.inf)
    if near.size:
        loss[near] = world.model.loss_db(points[near], np.repeat(pos[None, :], near.size, axis=0))
    idx, tmargin = target_hops(loss, limit, margin)
    direct = float(world.model.loss_db(base[None, :], pos[None, :])[0]) <= limit - margin
    return TargetHops(idx, direct), tmargin


def scenario_bound(scn: Scenario, opts: BoundOptions) -> dict[str, Any]:
    """The bound figures of a scenario as one JSON-ready dict (lattice step and margin stated)."""
    if not 0.0 < opts.step_m <= 400.0:
        raise ValueError(f"lattice step must be in (0, 400] m, got {opts.step_m:g}")
    t0 = time.perf_counter()
    world = build_world(scn)
    sigma = max(scn.fading.shadowing_sigma_db, 0.0)
    rspec = roadmap_spec(scn, opts.step_m, opts.margin_sigma, opts.slack_db)
    margin, f, uav_range = rspec.margin_db, scn.propagation.f_mhz, rspec.uav_range_m
    base = np.asarray(scn.base.pos_enu_m, dtype=np.float64)
    with LossPool(world.model) as pool:  # computed (not cached) static losses use every core
        losses, hit = static_losses(
            scn, rspec, world.model.loss_db, world.site.height_bilinear_enu, opts.cache_dir, pool.map
        )
    t_static = time.perf_counter() - t0
    graph = scenario_graph(scn, losses, margin)
    d_base = hop_distances(graph.adj, graph.base_idx)
    times = track_times(scn, opts.track_step_s)
    fleet = fleet_after_losses(scn)
    per_time: list[list[tuple[TargetHops, np.ndarray]]] = []
    for t_s in times:
        row = []
        for li, tgt in enumerate(scn.targets):
            pos = target_at(scn, li, t_s if any(tgt.velocity_enu_mps) else 0.0)
            rng_m = free_space_range_m(tgt.max_loss_db - margin + opts.slack_db, f)
            row.append(_target_hops(world, graph, losses.points, pos, base, tgt.max_loss_db, rng_m, margin))
        per_time.append(row)
    targets = []
    for li, tgt in enumerate(scn.targets):
        ks = [
            fewest_relays(d_base, per_time[ti][li][0].idx, per_time[ti][li][0].direct)
            for ti in range(len(times))
        ]
        worst = None if any(k is None for k in ks) else max(k for k in ks if k is not None)
        th, tm = per_time[0][li]
        chain = widest_chain(graph, d_base, th.idx, tm, ks[0]) if ks[0] else None
        targets.append(
            {
                "name": tgt.name,
                "moving": any(v != 0.0 for v in tgt.velocity_enu_mps),
                "distance_m": round(float(np.linalg.norm(target_at(scn, li, 0.0)[:2] - base[:2])), 1),
                "k_start": ks[0],
                "k": worst,
                "positions": len(ks) if any(tgt.velocity_enu_mps) else 1,
                "widest_margin_db": None if chain is None else round(chain.margin_db, 2),
                "servable": worst is not None and worst <= fleet,
            }
        )
    trees: list[TreeBound] = []
    short: list[int] = []  # per time: reachable targets the fleet must leave unserved (proven)
    for ti in range(len(times)):
        ths = [per_time[ti][li][0] for li in range(len(scn.targets))]
        ks_t = [fewest_relays(d_base, th.idx, th.direct) for th in ths]
        d_tgts = [hop_distances(graph.adj, th.idx) for th in ths]
        sets = exact_sets(graph, d_base, ths, ks_t, d_tgts)
        trees.append(tree_bound(graph, d_base, ths, ks_t, d_tgts, sets))
        short.append(fleet_short(d_base, d_tgts, ks_t, fleet, sets))
    worst_tree = max(trees, key=lambda tb: (tb.lower is None, tb.lower or 0, tb.upper or 0))
    return {
        "scenario": scn.name,
        "step_m": opts.step_m,
        "margin_db": round(margin, 3),
        "sigma_db": sigma,
        "fleet": len(scn.uavs),
        "fleet_after_losses": fleet,
        "candidates": int(losses.points.shape[0]),
        "pairs": int(losses.pair_i.size),
        "hops": graph.n_edges,
        "base_hops": int(graph.base_idx.size),
        "min_excess_db": _min_excess(losses, f, uav_range),
        "targets": targets,
        "servable": sum(t["servable"] for t in targets),
        "tree": {
            "lower": worst_tree.lower,
            "upper": worst_tree.upper,
            "method": worst_tree.method,
            "times": len(times),
            "milp_vars": max(tb.milp_vars for tb in trees),
            "all_servable": worst_tree.upper is not None and worst_tree.upper <= fleet,
            "none_together": worst_tree.lower is None or worst_tree.lower > fleet,
        },
        "fleet_short": {"must_drop": max(short), "at_t_s": times[int(np.argmax(short))]},
        "cache_hit": hit,
        "static_s": round(t_static, 3),
        "wall_s": round(time.perf_counter() - t0, 3),
    }


def _min_excess(losses: Any, f_mhz: float, uav_range: float) -> float | None:
    """Smallest ITM − free-space loss (dB) among pairs beyond half the range: the range slack's check."""
    from splat.itm import free_space_loss_db

    d = np.linalg.norm(losses.points[losses.pair_i] - losses.points[losses.pair_j], axis=1)
    far = d > 0.5 * uav_range
    if not far.any():
        return None
    return round(float(np.min(losses.pair_loss_db[far] - free_space_loss_db(d[far], f_mhz))), 2)
