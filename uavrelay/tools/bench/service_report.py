"""The `bench service --corpus` section of docs/results.md: the service goals counted, then per target.

Reads the rows of ``uavrelay.tools.bench.service_corpus`` (one per scenario and seed). Counted over
the targets the placement bound calls servable (``bound_k`` not None), per row:

- served ≥ 90 % of the ticks after first service; first service ≤ 1.5× the straight-flight bound;
- relays of the planner's last primary chain within one of the bound's k_l (served targets);
- after each UAV loss, the targets served before it that are served again within 15 s and 60 s
  (0 s: never interrupted).

Then the same goals with the fleet-short targets aside: where the bound proves that the fleet after
its losses must leave ``fleet_short`` of the reachable targets unserved at once, that many of the
row's targets, the least served ones, are the ones its rule (docs/planner.md, "Priority") left out;
the goals hold for the targets it serves.
"""

from __future__ import annotations

from typing import Any

from uavrelay.tools.bench.common import provenance

SERVED_GOAL = 0.9
FIRST_GOAL = 1.5
REPAIR_S = (15.0, 60.0)


def _fmt(x: float | None, digits: int = 2) -> str:
    """A figure to `digits` decimals, or ✗ for a target never served."""
    return "✗" if x is None else f"{x:.{digits}f}"


GOALS = ("servable", "served", "after_first", "first", "relays", "losses", "repair_15", "repair_60")


def short_targets(r: dict[str, Any]) -> set[int]:
    """The row's targets left out as fleet short: its `fleet_short` least-served servable ones."""
    ks, fr = r.get("bound_k") or [], r.get("served_after_first") or []
    ratio = r.get("first_over_straight") or []
    servable = [i for i, k in enumerate(ks) if k is not None]

    def served(i: int) -> float:
        return fr[i] if i < len(fr) and i < len(ratio) and ratio[i] is not None else -1.0

    return set(sorted(servable, key=lambda i: (served(i), i))[: int(r.get("fleet_short") or 0)])


def goal_counts(rows: list[dict[str, Any]], fleet_short: bool = False) -> dict[str, int]:
    """The goals met over all rows' servable targets (see the module docstring); with `fleet_short`,
    over those the rule serves (each row's fleet-short targets aside)."""
    c = dict.fromkeys(GOALS, 0)
    for r in rows:
        aside = short_targets(r) if fleet_short else set()
        ks, fr, ratio = (
            r.get("bound_k") or [],
            r.get("served_after_first") or [],
            r.get("first_over_straight") or [],
        )
        relays = r.get("planner_relays") or [None] * len(ks)
        first = r.get("first_served_s") or [None] * len(ks)
        for i, k in enumerate(ks):
            if k is None or i in aside:
                continue
            c["servable"] += 1
            served = i < len(ratio) and ratio[i] is not None
            c["served"] += served
            c["after_first"] += served and fr[i] >= SERVED_GOAL
            c["first"] += served and ratio[i] <= FIRST_GOAL
            c["relays"] += served and i < len(relays) and relays[i] is not None and relays[i] <= k + 1
            for e in r.get("outage_after_events") or []:
                t0, out = first[i] if i < len(first) else None, e.get("outage_s") or []
                if e.get("kind") != "uav_lost" or t0 is None or t0 >= e["t"] or i >= len(out):
                    continue
                c["losses"] += 1
                c["repair_15"] += out[i] <= REPAIR_S[0]
                c["repair_60"] += out[i] <= REPAIR_S[1]
    return c


def render_service_corpus(rep: dict[str, Any], source: str) -> str:
    """The section: provenance, the goals met over the corpus, then one line per scenario, seed, target."""
    rows = list(rep.get("results", []))
    prov = provenance(rep, source)
    seeds = sorted({r.get("seed") for r in rows if r.get("seed") is not None})
    c, cs = goal_counts(rows), goal_counts(rows, fleet_short=True)
    n, ns = c["servable"], cs["servable"]
    lines = [f"## {rep['bench']}", "", prov, "", f"Seeds {', '.join(map(str, seeds))}; lockstep.", ""]
    lines += [
        "| goal (servable targets of every scenario and seed) | met |",
        "|---|---|",
        f"| served at all | {c['served']} / {n} |",
        f"| ≥ {SERVED_GOAL:.0%} of the ticks after first service | {c['after_first']} / {n} |",
        f"| first service ≤ {FIRST_GOAL}× straight flight | {c['first']} / {n} |",
        f"| relays within one of the bound's k_l | {c['relays']} / {n} |",
        f"| served again ≤ {REPAIR_S[0]:.0f} s after a UAV loss (targets served before it) "
        f"| {c['repair_15']} / {c['losses']} |",
        f"| served again ≤ {REPAIR_S[1]:.0f} s after a UAV loss | {c['repair_60']} / {c['losses']} |",
        "",
        f"With the fleet-short targets aside ({n - ns} of {n}: where the bound proves the fleet after its "
        "losses must leave targets unserved at once, that many of the run's least-served ones):",
        "",
        "| goal (targets the rule serves) | met |",
        "|---|---|",
        f"| ≥ {SERVED_GOAL:.0%} of the ticks after first service | {cs['after_first']} / {ns} |",
        f"| first service ≤ {FIRST_GOAL}× straight flight | {cs['first']} / {ns} |",
        f"| served again ≤ {REPAIR_S[0]:.0f} s after a UAV loss | {cs['repair_15']} / {cs['losses']} |",
        f"| served again ≤ {REPAIR_S[1]:.0f} s after a UAV loss | {cs['repair_60']} / {cs['losses']} |",
        "",
        "| case | target | bound k_l | relays | served after first | first / straight "
        "| outage after losses (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ks = r.get("bound_k") or []
        relays = r.get("planner_relays") or [None] * len(ks)
        losses = [e for e in r.get("outage_after_events") or [] if e.get("kind") == "uav_lost"]
        for i, name in enumerate(r.get("targets") or []):
            k = ks[i] if i < len(ks) else None
            ratio = (r.get("first_over_straight") or [None] * (i + 1))[i]
            frac = (r.get("served_after_first") or [0.0] * (i + 1))[i]
            out = ", ".join(
                f"{(e.get('outage_s') or [])[i]:.0f}" for e in losses if i < len(e.get("outage_s") or [])
            )
            cells = [
                r.get("case"),
                name,
                "—" if k is None else str(k),
                "—" if i >= len(relays) or relays[i] is None else str(relays[i]),
                "✗" if ratio is None else _fmt(frac),
                _fmt(ratio),
                out or "—",
            ]
            lines.append("| " + " | ".join(str(x) for x in cells) + " |")
    return "\n".join(lines) + "\n"
