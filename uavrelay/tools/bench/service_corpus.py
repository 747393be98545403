"""`uavrelay bench service --corpus`: service of the corpus scenarios under the roadmap planner (lockstep).

Each scenario runs as processes (the launcher, lockstep, no recording) with
``reconfiguration.planner = "roadmap"`` and seeds first_seed … first_seed + runs − 1, for its own
duration (600–900 s: far targets can be reached); the static losses are cached first, so the ground
station plans before tick 0 and a run is the same for a seed. One row per scenario and seed:

- ``bound_k``: the placement bound's k_l per target (docs/results/bound.json, worst over the track);
- ``fleet_short``: how many targets the bound proves the fleet after its losses must leave unserved
  at once (bound.json's ``fleet_short.must_drop``; None without it);
- ``planner_relays`` / ``planner_fewest``: the relays of each target's primary chain in the ground
  station's last plan, and k_l on the hop graph at that plan (its log's topology reasons);
- ``served_after_first``: per target, the fraction of ticks served after its first service;
- ``first_over_straight``: first service time over the straight-flight bound;
- ``first_served_s``: per target, the time of its first service (None: never served);
- ``outage_after_events``: per event (kind, t, UAV), seconds until each target is served again.
"""

from __future__ import annotations

import json
import multiprocessing
import re
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from uavrelay.tools.bench.common import summary
from uavrelay.tools.bench.service import with_seed
from uavrelay.tools.bound.corpus import HELDOUT_DIR
from uavrelay.tools.launcher import run as launch_run

ROOT = Path(__file__).resolve().parents[3]
CORPUS = ROOT / "scenarios" / "corpus"
BOUND = ROOT / "docs" / "results" / "bound.json"
HELDOUT = HELDOUT_DIR  # never tuned on (docs/heldout.md)
HELDOUT_BOUND = ROOT / "docs" / "results" / "bound_heldout.json"
QUICK = ("ridges_ne_m4",)
HELDOUT_QUICK = ("canyon_sw_m8",)  # the smallest held-out scenario
_NOTE = re.compile(r"roadmap: relays (\[[^\]]*\]), fewest (\[[^\]]*\])")


def with_roadmap(text: str) -> str:
    """A scenario's TOML text with reconfiguration.planner = "roadmap" (the table added if missing)."""
    if re.search(r"(?m)^planner\s*=", text):  # only [reconfiguration] has that key
        return re.sub(r'(?m)^planner\s*=\s*"[a-z]*"', 'planner = "roadmap"', text, count=1)
    if re.search(r"(?m)^\[reconfiguration\]", text):
        return re.sub(
            r"(?m)^\[reconfiguration\]\s*\n", '[reconfiguration]\nplanner = "roadmap"\n', text, count=1
        )
    return text.rstrip("\n") + '\n\n[reconfiguration]\nplanner = "roadmap"\n'


def bound_k(path: Path = BOUND) -> dict[str, list[int | None]]:
    """Per scenario, the bound's k_l per target (empty without the bound report, `uavrelay bound`)."""
    return {name: [t.get("k") for t in r["targets"]] for name, r in _bound_rows(path).items()}


def bound_must_drop(path: Path = BOUND) -> dict[str, int]:
    """Per scenario, the targets the bound proves the fleet must leave unserved at once (fleet short)."""
    return {
        name: int(r["fleet_short"]["must_drop"])
        for name, r in _bound_rows(path).items()
        if isinstance(r.get("fleet_short"), dict)
    }


def _bound_rows(path: Path) -> dict[str, dict[str, Any]]:
    """The bound report's per-scenario rows by scenario name (empty without the file)."""
    if not path.is_file():
        return {}
    return {
        r["case"].split(" @")[0]: r
        for r in json.loads(path.read_text()).get("results", [])
        if isinstance(r.get("targets"), list) and "@" in r.get("case", "")
    }


def planner_figures(summ: dict[str, Any]) -> tuple[list[int] | None, list[int | None] | None]:
    """The last plan's relays and fewest per target, from the topology reasons in summary.json."""
    found = _NOTE.findall(" ".join(str(r.get("reason", "")) for r in summ.get("reconfigurations", [])))
    if not found:
        return None, None
    relays, fewest = found[-1]
    return json.loads(relays), json.loads(fewest.replace("None", "null"))


def fewest_over_track(path: Path) -> list[int | None]:
    """The bound's k_l per target (worst over the track, sampled every 60 s; None: unreachable).

    Computed on the roadmap (cached static losses) as `uavrelay bound` does, for scenarios whose
    bound.json rows lack the per-target figures.
    """
    import dataclasses

    import numpy as np

    from ground_station.roadmap import fewest_relays
    from ground_station.roadmap_mode import RoadmapMode
    from uavrelay.runtime import build_world
    from uavrelay.scenario import load_scenario
    from uavrelay.tools.bound.compute import target_at, track_times

    scn = load_scenario(path)
    scn = dataclasses.replace(
        scn, reconfiguration=dataclasses.replace(scn.reconfiguration, planner="roadmap")
    )
    mode = RoadmapMode(scn, build_world(scn).model)
    mode.warm_up()
    assert mode.core is not None
    out: list[int | None] = []
    for l, t in enumerate(scn.targets):
        ks = []
        for t_s in track_times(scn, 60.0):
            idx, _ = mode.target_hops(
                l, np.asarray(target_at(scn, l, t_s if any(t.velocity_enu_mps) else 0.0))
            )
            ks.append(fewest_relays(mode.core.d_base, idx, False))
        out.append(None if any(k is None for k in ks) else max(k for k in ks if k is not None))
    return out


def fill_cache(path: Path) -> None:
    """Compute the scenario's static losses into the ground station's cache folder if missing.

    With them cached, the ground station plans before tick 0 and a lockstep run is the same for a seed.
    """
    import dataclasses

    from ground_station.roadmap_mode import RoadmapMode
    from uavrelay.runtime import build_world
    from uavrelay.scenario import load_scenario

    scn = load_scenario(path)
    scn = dataclasses.replace(
        scn, reconfiguration=dataclasses.replace(scn.reconfiguration, planner="roadmap")
    )
    mode = RoadmapMode(scn, build_world(scn).model)
    if not mode.cached():
        mode.warm_up()


def run_one(path: Path, seed: int, duration: float | None = None) -> dict[str, Any]:
    """Run one corpus scenario (roadmap planner, lockstep) with a seed: its summary.json and plan figures."""
    with tempfile.TemporaryDirectory(prefix="uavrelay-bench-") as d:
        scn = Path(d) / path.name
        scn.write_text(with_roadmap(with_seed(path.read_text(), seed)))
        out = Path(d) / "run"
        if launch_run(scn, out, "lockstep", None, duration, quiet=True, recording=False, figures=False) != 0:
            raise RuntimeError(f"{path.stem} seed {seed} failed (logs were in {out / 'logs'})")
        summ = dict(json.loads((out / "summary.json").read_text()))
        relays, fewest = planner_figures(summ)
    summ["planner_relays"], summ["planner_fewest"] = relays, fewest
    return summ


def _targets(summ: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """The summary's targets as (name, record), in order."""
    t = summ["targets"]
    return list(t.items()) if isinstance(t, dict) else [(str(i), r) for i, r in enumerate(t)]


def _row(
    f: Path, seed: int, duration: float | None, kb: list[int | None] | None, drop: int | None
) -> dict[str, Any]:
    """Run scenario file f with a seed and make its result row."""
    summ = run_one(f, seed, duration)
    tg = _targets(summ)
    frac = [r.get("served_fraction_since_first") or 0.0 for _, r in tg]
    ratio = [
        r["first_served_t"] / r["straight_flight_s"]
        if r.get("first_served_t") is not None and r.get("straight_flight_s")
        else None
        for _, r in tg
    ]
    events = [
        {"kind": e["kind"], "t": e["t"], "uav": e.get("uav"), "outage_s": e.get("outage_s")}
        for e in summ.get("events", [])
        if e.get("kind") in ("uav_lost", "uav_joins")
    ]
    return summary(
        f"{f.stem}/seed {seed}",
        "served_after_first_min",
        "fraction",
        [min(frac) if frac else 0.0],
        seed=seed,
        targets=[n for n, _ in tg],
        bound_k=kb or fewest_over_track(f),
        fleet_short=drop,
        planner_relays=summ.get("planner_relays"),
        planner_fewest=summ.get("planner_fewest"),
        served_after_first=[round(x, 3) for x in frac],
        first_over_straight=[None if x is None else round(x, 3) for x in ratio],
        first_served_s=[r.get("first_served_t") for _, r in tg],
        outage_after_events=events,
        duration_s=summ.get("duration_s"),
        wall_s=summ.get("wall_s"),
    )


def run(
    runs: int = 5,
    quick: bool = False,
    first_seed: int = 1,
    names: list[str] | None = None,
    jobs: int = 1,
    heldout: bool = False,
) -> list[dict[str, Any]]:
    """One row per scenario and seed (quick: one short run of a small scenario).

    jobs: how many runs go at once, each in a process of its own (lockstep runs are the same for a
    seed whatever else runs: the rows do not depend on it, only the wall time of the sweep).
    heldout: the scenarios of scenarios/heldout/ with their bound (docs/results/bound_heldout.json).
    """
    files = sorted((HELDOUT if heldout else CORPUS).glob("*.toml"))
    want = list(HELDOUT_QUICK if heldout else QUICK) if quick and names is None else names
    files = [f for f in files if want is None or f.stem in want]
    seeds = [first_seed] if quick else list(range(first_seed, first_seed + max(1, runs)))
    bound = HELDOUT_BOUND if heldout else BOUND
    kb, drop = bound_k(bound), bound_must_drop(bound)
    for f in files:
        fill_cache(f)
    cases = [
        (f, seed, 60.0 if quick else None, kb.get(f.stem), drop.get(f.stem)) for f in files for seed in seeds
    ]
    if jobs <= 1:
        return [_row(*c) for c in cases]
    ctx = multiprocessing.get_context("spawn")  # a fresh interpreter per worker: no inherited state
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        return list(pool.map(_row, *zip(*cases, strict=True)))
