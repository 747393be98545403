"""A scenario's roadmap (design.md §11): lattice, cached static losses, hop graph at a margin.

Shared by the placement bound (``uavrelay bound``) and the roadmap planner, so both read the same
cache files (``~/.cache/uavrelay/roadmap`` by default, ``$UAVRELAY_ROADMAP_CACHE`` to change it, an
empty value for none). The cache key (``description``) holds everything the static losses depend on.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ground_station.roadmap import (
    LIFT_M,
    BatchMap,
    HopGraph,
    LatticeSpec,
    RoadmapLosses,
    candidates,
    free_space_range_m,
    hop_graph,
    roadmap_losses,
)
from ground_station.roadmap_cache import cache_path, cached_losses
from uavrelay.scenario import Scenario

CACHE_VERSION = 2
DEFAULT_CACHE = Path.home() / ".cache" / "uavrelay" / "roadmap"
ENV_CACHE = "UAVRELAY_ROADMAP_CACHE"
LossFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
HeightFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


def default_cache_dir() -> Path | None:
    """The cache folder: $UAVRELAY_ROADMAP_CACHE if set (empty: no cache), else DEFAULT_CACHE."""
    env = os.environ.get(ENV_CACHE)
    if env is None:
        return DEFAULT_CACHE
    return Path(env) if env else None


def model_version() -> str:
    """SHA-256 (16 hex) of the terrain and propagation sources, so a change to them misses the cache."""
    import splat

    root = Path(splat.__file__).parent
    h = hashlib.sha256()
    for name in sorted(p.name for p in root.glob("*.py")):
        h.update(name.encode() + (root / name).read_bytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class RoadmapSpec:
    """What a roadmap is built from: the lattice, the hop margin (dB) and the ranges (m)."""

    lattice: LatticeSpec
    margin_db: float
    uav_range_m: float
    base_range_m: float
    slack_db: float

    def target_range_m(self, limit_db: float, f_mhz: float) -> float:
        """Range (m) within which a candidate's hop to a target of this limit can hold."""
        return free_space_range_m(limit_db - self.margin_db + self.slack_db, f_mhz)


def roadmap_spec(scn: Scenario, step_m: float, margin_sigma: float, slack_db: float = 3.0) -> RoadmapSpec:
    """The lattice over the scenario's airspace and the ranges at a margin of margin_sigma × σ."""
    a = scn.airspace
    spec = LatticeSpec(step_m, a.x_min_m, a.x_max_m, a.y_min_m, a.y_max_m, a.z_max_m, a.clearance_m)
    margin = margin_sigma * max(scn.fading.shadowing_sigma_db, 0.0)
    f = scn.propagation.f_mhz
    uav_range = free_space_range_m(scn.links.uav_max_loss_db - margin + slack_db, f)
    base_range = free_space_range_m(scn.base.max_loss_db - margin + slack_db, f)
    return RoadmapSpec(spec, margin, uav_range, base_range, slack_db)


def two_way_caps_db(scn: Scenario, spec: RoadmapSpec) -> tuple[float, float]:
    """Losses (UAV hop, base hop) at or below which a static link is evaluated both ways.

    A hop is in the graph at the spec's margin only if it holds there both ways, so only links
    within limit − margin one way need the other way: the graph is the same as with every link
    evaluated both ways, at about half the extra cost.
    """
    return scn.links.uav_max_loss_db - spec.margin_db, scn.base.max_loss_db - spec.margin_db


def description(scn: Scenario, spec: RoadmapSpec) -> dict[str, Any]:
    """What determines the static losses (the cache key)."""
    return {
        "version": CACHE_VERSION,
        "model": model_version(),
        "terrain": scn.terrain.spec,
        "ppd": scn.terrain.ppd,
        "origin": [scn.origin.lat_deg, scn.origin.lon_deg],
        "lattice": dataclasses.asdict(spec.lattice),
        "two_way_below_db": [round(x, 6) for x in two_way_caps_db(scn, spec)],
        "lift_m": LIFT_M,
        "radio": dataclasses.asdict(scn.radio_params()),
        "profile": scn.propagation.profile,
        "backend": "itm",
        "base": list(scn.base.pos_enu_m),
        "uav_range_m": round(spec.uav_range_m, 3),
        "base_range_m": round(spec.base_range_m, 3),
    }


def is_cached(scn: Scenario, spec: RoadmapSpec, cache_dir: Path | None) -> bool:
    """True if the static losses of this roadmap are in the cache folder (a file of its key exists)."""
    return cache_dir is not None and cache_path(cache_dir, description(scn, spec)).is_file()


def static_losses(
    scn: Scenario,
    spec: RoadmapSpec,
    loss_fn: LossFn,
    height: HeightFn,
    cache_dir: Path | None,
    batch_map: BatchMap | None = None,
) -> tuple[RoadmapLosses, bool]:
    """(losses, cache hit): the candidates and their static losses, from the cache or computed.

    `batch_map` evaluates the pairs' batches when they are computed (a shell's ``LossPool.map``: every core).
    """
    points = candidates(spec.lattice, height)
    base = np.asarray(scn.base.pos_enu_m, dtype=np.float64)
    return cached_losses(
        cache_dir,
        description(scn, spec),
        lambda: roadmap_losses(
            points,
            base,
            loss_fn,
            spec.uav_range_m,
            spec.base_range_m,
            batch_map,
            two_way_below_db=two_way_caps_db(scn, spec),
        ),
    )


def scenario_graph(scn: Scenario, losses: RoadmapLosses, margin_db: float) -> HopGraph:
    """The hop graph of the scenario's limits at margin_db."""
    return hop_graph(
        losses, scn.base.max_loss_db, scn.links.uav_max_loss_db, scn.links.uav_min_loss_db, margin_db
    )
