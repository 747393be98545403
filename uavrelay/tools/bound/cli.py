"""`uavrelay bound`: the placement bound of scenarios (DESIGN.md §11); JSON rows in the bench report shape.

uavrelay bound SCENARIO.toml [--step-m 300] [--margin-sigma 2] [--json] [--cache DIR]
uavrelay bound --corpus [--json --out docs/results/bound.json] [--markdown docs/corpus.md]
uavrelay bound --heldout [--out docs/results/bound_heldout.json] [--markdown docs/heldout.md]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from splat.errors import TerrainError
from uavrelay.scenario import Scenario, ScenarioError, load_scenario
from uavrelay.tools.bench.common import report, summary, write_whole
from uavrelay.tools.bound.compute import BoundOptions, scenario_bound
from uavrelay.tools.bound.corpus import CORPUS_DIR, HELDOUT_DIR, bound_table, corpus_files, corpus_table

DEFAULT_CACHE = Path.home() / ".cache" / "uavrelay" / "roadmap"

PAGE = """# Scenario corpus

The scenarios under `scenarios/corpus/` go beyond the paper: four seeded terrain families with
hundreds of metres of relief (`terrain.spec = "family:NAME:SEED"`, `splat/families.py`), tiles in
four lat/lon quadrants, fleets of 4–32 UAVs, 2–6 targets 3–10 km from the base, moving targets,
UAV losses and joins. Each file says in its comments what it exercises. Made by
`{command}`; do not edit by hand.

## The scenarios

{corpus}

## The placement bound

For every scenario, `uavrelay bound` puts candidate relay points on a lattice over the airspace
(x, y step {step:g} m; up to three heights per column: terrain + clearance + 10 m, mid, ceiling − 10 m),
computes the ITM losses among them once (cached), keeps the hops that hold at a margin of 2σ both ways
below their limit (σ the scenario's shadowing), and counts the fewest relays k_l per target (the
worst over its track for a moving target, sampled every 60 s) and the fewest for all targets
together (a node-weighted Steiner tree, exact by Dreyfus–Wagner's dynamic programme for up to 8
targets needing relays, at every sampled time). A target is servable when k_l ≤ the fleet after its
scheduled losses. "Fleet short" is how many of the reachable targets that fleet must leave unserved
at once at some time of the track: no set of more targets has a tree within it (each set's exact
tree; beyond 8 targets a 3-terminal bound), so no plan serves them all; the planner's rule then
decides which ([planner.md](planner.md), "Priority"). See
[planner.md](planner.md#the-placement-bound). Servable targets of the corpus:
**{servable} of {total} ({share:.0f} %)** at lattice step {step:g} m.

{bound}
"""

HELDOUT_PAGE = """# Held-out scenarios

The scenarios under `scenarios/heldout/` follow the corpus's rules ([corpus.md](corpus.md)) on
terrain seeds and places that no scenario of the corpus has, some with settings it lacks (UAVs at
22 and 28 m/s, a 550 m ceiling over islands, a UAV hop limit of 106 dB, fleets of 18 and 30). They
were written once and not run until every default of the planner and the
MPC was chosen; nothing is tuned on them: `uavrelay bench service --heldout` measures what a user's
own scenario would get ([planner.md](planner.md#held-out-scenarios)). Made by `{command}`; do not
edit by hand.

## The scenarios

{corpus}

## The placement bound

As for the corpus ([corpus.md](corpus.md#the-placement-bound)): lattice step {step:g} m, hops at
2σ. Servable targets: **{servable} of {total} ({share:.0f} %)**.

{bound}
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of `uavrelay bound`."""
    p.add_argument("scenarios", nargs="*", type=Path, help="scenario TOML files")
    p.add_argument("--corpus", action="store_true", help=f"every scenario in {CORPUS_DIR}")
    p.add_argument("--heldout", action="store_true", help=f"every scenario in {HELDOUT_DIR}")
    p.add_argument("--step-m", type=float, default=300.0, help="lattice step in x and y, m (<= 400)")
    p.add_argument("--margin-sigma", type=float, default=2.0, help="hop margin in shadowing σ")
    p.add_argument("--track-step-s", type=float, default=60.0, help="sampling of a moving target's track")
    p.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="folder of cached static losses")
    p.add_argument("--no-cache", action="store_true", help="compute the static losses, store nothing")
    p.add_argument("--json", action="store_true", help="print the JSON report (bench shape)")
    p.add_argument("--out", type=Path, default=None, help="write the JSON report to this file too")
    p.add_argument("--markdown", type=Path, default=None, help="write the corpus page (tables) here")


def _rows(r: dict[str, Any]) -> list[dict[str, Any]]:
    """Report rows of one scenario: the tree bound and the wall time, the lattice step in each."""
    case = f"{r['scenario']} @ {r['step_m']:g} m"
    tr = r["tree"]
    extra = {k: v for k, v in r.items() if k not in ("scenario",)}
    rows = []
    if tr["lower"] is not None:
        kind = "exact" if tr["lower"] == tr.get("upper") else "lower bound"
        rows.append(summary(case, f"relays, all targets ({kind})", "relays", [tr["lower"]], **extra))
    rows.append(
        summary(
            case, "servable targets", "targets", [r["servable"]], step_m=r["step_m"], of=len(r["targets"])
        )
    )
    rows.append(
        summary(
            case,
            "wall time " + ("(cached)" if r["cache_hit"] else "(cold)"),
            "s",
            [r["wall_s"]],
            step_m=r["step_m"],
        )
    )
    return rows


def _share(results: list[dict[str, Any]]) -> tuple[int, int]:
    """(servable targets, all targets) over the results."""
    return sum(r["servable"] for r in results), sum(len(r["targets"]) for r in results)


def run(args: argparse.Namespace) -> int:
    """Compute and print the bound of the scenarios; 2 with one error line on bad input."""
    paths = list(args.scenarios) + (corpus_files() if args.corpus else [])
    paths += corpus_files(HELDOUT_DIR) if args.heldout else []
    if not paths:
        raise ValueError("give scenario files, --corpus or --heldout")
    scns: list[Scenario] = [load_scenario(p) for p in paths]
    opts = BoundOptions(
        args.step_m,
        args.margin_sigma,
        track_step_s=args.track_step_s,
        cache_dir=None if args.no_cache else args.cache,
    )
    if not 0.0 < opts.step_m <= 400.0:
        raise ValueError(f"--step-m must be in (0, 400] m, got {opts.step_m:g}")
    results = []
    for scn in scns:
        r = scenario_bound(scn, opts)
        results.append(r)
        if not args.json:
            tr = r["tree"]
            ks = " ".join(f"{t['name']}:{t['k']}{'' if t['servable'] else '(no)'}" for t in r["targets"])
            print(
                f"{r['scenario']:<28} step {r['step_m']:g} m margin {r['margin_db']:g} dB fleet "
                f"{r['fleet_after_losses']}  k {ks}  tree {tr['lower']}–{tr['upper']} ({tr['method']})  "
                f"{r['wall_s']:.1f} s{' cached' if r['cache_hit'] else ''}"
            )
    servable, total = _share(results)
    share = 100.0 * servable / total
    rows = [row for r in results for row in _rows(r)]
    rows.append(
        summary(
            f"all @ {opts.step_m:g} m",
            "servable share of targets",
            "%",
            [share],
            step_m=opts.step_m,
            servable=servable,
            targets=total,
        )
    )
    rep = report(
        "bound",
        rows,
        step_m=opts.step_m,
        margin_sigma=opts.margin_sigma,
        servable_share=share,
        servable=servable,
        targets=total,
    )
    text = json.dumps(rep, indent=1)
    if args.json:
        print(text)
    else:
        print(f"servable: {servable} of {total} targets ({share:.0f} %) at lattice step {opts.step_m:g} m")
    if args.out is not None:
        write_whole(args.out, text + "\n")
    if args.markdown is not None:
        flags = [f for f, on in (("--corpus", args.corpus), ("--heldout", args.heldout)) if on]
        cmd = "uavrelay bound " + " ".join(flags or map(str, args.scenarios))
        cmd += f" --markdown {args.markdown}"
        page = (HELDOUT_PAGE if args.heldout and not args.corpus else PAGE).format(
            command=cmd,
            corpus=corpus_table(scns),
            bound=bound_table(results),
            step=opts.step_m,
            servable=servable,
            total=total,
            share=share,
        )
        write_whole(args.markdown, page)
    return 0


def main(args: argparse.Namespace) -> int:
    """Entry of `uavrelay bound`: bad input is one error line and exit status 2."""
    try:
        return run(args)
    except (ScenarioError, TerrainError, ValueError, OSError) as exc:
        print(f"uavrelay bound: error: {exc}", file=sys.stderr)
        return 2
