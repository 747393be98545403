"""The scenario corpus (scenarios/corpus/): its rules, a description of each scenario and the docs tables.

Rules (issue 15): a family terrain, fleets of 4–32 UAVs, 2–6 targets each 3–10 km from the base at
its start; the corpus as a whole spans at least 4 families and 3 lat/lon quadrants, has moving
targets, losses and joins.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from splat.families import is_family_spec, parse_family_spec
from uavrelay.scenario import Scenario

CORPUS_DIR = Path(__file__).resolve().parents[3] / "scenarios" / "corpus"
# scenarios under the same rules, written once and never tuned on (docs/heldout.md)
HELDOUT_DIR = CORPUS_DIR.parent / "heldout"
FLEET_RANGE = (4, 32)
TARGET_RANGE = (2, 6)
DISTANCE_RANGE_M = (3000.0, 10000.0)


def corpus_files(folder: Path = CORPUS_DIR) -> list[Path]:
    """The corpus's scenario files, sorted by name."""
    return sorted(folder.glob("*.toml"))


def quadrant(scn: Scenario) -> str:
    """'NE', 'NW', 'SE' or 'SW' of the scenario's origin."""
    return ("N" if scn.origin.lat_deg >= 0 else "S") + ("E" if scn.origin.lon_deg >= 0 else "W")


def target_distances_m(scn: Scenario) -> list[float]:
    """Horizontal distance (m) of each target's start from the base."""
    b = np.asarray(scn.base.pos_enu_m[:2])
    return [float(np.linalg.norm(np.asarray(t.start_enu_m[:2]) - b)) for t in scn.targets]


def describe(scn: Scenario) -> dict[str, Any]:
    """One row of the corpus table."""
    fam = parse_family_spec(scn.terrain.spec)[0] if is_family_spec(scn.terrain.spec) else scn.terrain.spec
    d = target_distances_m(scn)
    lost = [e for e in scn.events if e.kind == "uav_lost"]
    joins = [e for e in scn.events if e.kind == "uav_joins"]
    return {
        "scenario": scn.name,
        "family": fam,
        "terrain": scn.terrain.spec,
        "quadrant": quadrant(scn),
        "origin": f"{scn.origin.lat_deg:g}, {scn.origin.lon_deg:g}",
        "M": len(scn.uavs),
        "L": len(scn.targets),
        "moving": sum(any(v != 0.0 for v in t.velocity_enu_mps) for t in scn.targets),
        "events": ", ".join(
            [
                f"{len(lost)} lost" if lost else "",
                f"{len(joins)} join" + ("s" if len(joins) > 1 else "") if joins else "",
            ]
        ).strip(", ")
        or "none",
        "duration_s": scn.duration_s,
        "distance_km": f"{min(d) / 1000:.1f}–{max(d) / 1000:.1f}",
    }


def rule_violations(scn: Scenario) -> list[str]:
    """What a corpus scenario breaks of the per-scenario rules (empty: none)."""
    out = []
    if not is_family_spec(scn.terrain.spec):
        out.append(f"terrain {scn.terrain.spec!r} is not a family terrain")
    if not FLEET_RANGE[0] <= len(scn.uavs) <= FLEET_RANGE[1]:
        out.append(f"{len(scn.uavs)} UAVs, expected {FLEET_RANGE[0]}–{FLEET_RANGE[1]}")
    if not TARGET_RANGE[0] <= len(scn.targets) <= TARGET_RANGE[1]:
        out.append(f"{len(scn.targets)} targets, expected {TARGET_RANGE[0]}–{TARGET_RANGE[1]}")
    for t, d in zip(scn.targets, target_distances_m(scn), strict=True):
        if not DISTANCE_RANGE_M[0] <= d <= DISTANCE_RANGE_M[1]:
            out.append(f"target {t.name} starts {d:.0f} m from the base, expected 3–10 km")
    return out


def _md(rows: list[dict[str, Any]], cols: list[tuple[str, str]]) -> str:
    """A markdown table of rows with (key, heading) columns."""
    lines = ["| " + " | ".join(h for _, h in cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append(
            "| "
            + " | ".join(
                "—" if r.get(k) is None else f"{r[k]:g}" if isinstance(r[k], float) else str(r[k])
                for k, _ in cols
            )
            + " |"
        )
    return "\n".join(lines)


CORPUS_COLUMNS = [
    ("scenario", "scenario"),
    ("family", "family"),
    ("quadrant", "quadrant"),
    ("origin", "origin (lat, lon)"),
    ("M", "M"),
    ("L", "L"),
    ("moving", "moving targets"),
    ("events", "events"),
    ("duration_s", "duration (s)"),
    ("distance_km", "targets from base (km)"),
]


def corpus_table(scns: list[Scenario]) -> str:
    """The corpus table (markdown)."""
    return _md([describe(s) for s in scns], CORPUS_COLUMNS)


def bound_table(results: list[dict[str, Any]]) -> str:
    """The bound table (markdown): one row per scenario, lattice step and margin in every row."""
    rows = []
    for r in results:
        ks = ", ".join(
            f"{t['name']} {'∞' if t['k'] is None else t['k']}{'' if t['servable'] else ' ✗'}"
            for t in r["targets"]
        )
        tr = r["tree"]
        rows.append(
            {
                "scenario": r["scenario"],
                "step": f"{r['step_m']:g} m",
                "margin": f"{r['margin_db']:g} dB",
                "fleet": f"{r['fleet']} ({r['fleet_after_losses']} after losses)",
                "ks": ks,
                "servable": f"{r['servable']}/{len(r['targets'])}",
                "tree": "—"
                if tr["lower"] is None
                else f"{tr['lower']}–{tr['upper']}"
                if tr["lower"] != tr["upper"]
                else str(tr["lower"]),
                "method": tr["method"],
                "short": "—"
                if not isinstance(r.get("fleet_short"), dict)
                else str(r["fleet_short"]["must_drop"]),
                "cands": r["candidates"],
                "hops": r["hops"],
            }
        )
    cols = [
        ("scenario", "scenario"),
        ("step", "lattice step"),
        ("margin", "margin"),
        ("fleet", "fleet"),
        ("ks", "k_l per target (✗ not servable)"),
        ("servable", "servable"),
        ("tree", "relays, all targets"),
        ("method", "how"),
        ("short", "fleet short (targets)"),
        ("cands", "candidates"),
        ("hops", "hops"),
    ]
    return _md(rows, cols)
