"""Wide hops first (design.md §11, docs/planner.md): a roadmap planner that prefers a wider margin.

Every hop of a chain fails at a tick with probability Φ(−m/σ) under shadowing of σ dB at margin m,
so a chain of h hops planned at 2σ each is out about h · 2.3 % of the ticks: a 5-relay chain about
13 %, short of 90 % service however well it is flown. ``TieredCore`` holds two hop graphs on the same
candidates: the scenario's margin (``roadmap_margin_sigma``, what the bound calls servable) and a
wider one (``roadmap_wide_sigma``). Each chain is sought on both graphs, with at most one relay more
than the target's fewest k_l at the base margin; the wide one is taken if it needs no more new
relays than the base one (one more for a target without a previous chain), else the base one.
If the plan with wide chains leaves a reachable target unserved that the base margin alone would
serve, the plan at the base margin is taken instead (the fleet serves as many targets as it can
first, then serves them well).

Margins reported by a plan stay relative to the base margin, so wide and base chains compare.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ground_station.roadmap import HopGraph
from ground_station.roadmap_plan import RoadmapCore
from ground_station.roadmap_types import FloatArray, Nodes, RoadmapPlan, TargetHopSet, _State


def narrowed(tgt: TargetHopSet, extra_db: float) -> TargetHopSet:
    """The hops of a hop set that hold extra_db beyond its margin, margins reduced by extra_db (the
    world's-direction set, what the bound counts, kept as it is)."""
    keep = tgt.margin_db >= extra_db
    return TargetHopSet(tgt.idx[keep], tgt.margin_db[keep] - extra_db, tgt.one_way)


def served(plan: RoadmapPlan) -> int:
    """Number of targets a plan gives a chain."""
    return sum(1 for cs in plan.chains if cs)


class TieredCore(RoadmapCore):
    """A RoadmapCore on the base hop graph that takes chains from a wider graph where it can.

    `wide` is the hop graph of the same candidates at base margin + extra_db (``scenario_graph`` at
    the wider margin). The plan has the same contract as ``RoadmapCore.plan``.
    """

    def __init__(
        self,
        graph: HopGraph,
        points: FloatArray,
        sep_m: float,
        wide: HopGraph,
        near: bool = True,
        flown_cost: float = 0.0,
    ) -> None:
        """`near`, `flown_cost`: as RoadmapCore's, for both graphs."""
        super().__init__(graph, points, sep_m, near, flown_cost)
        self.extra_db = float(wide.margin_db - graph.margin_db)
        if self.extra_db <= 0.0:
            raise ValueError(f"the wide graph's margin {wide.margin_db} dB is not above {graph.margin_db} dB")
        self.wide = RoadmapCore(wide, points, sep_m, near, flown_cost)
        self.wide.counts = self.counts  # one tally of the planner's calls
        self._tiers = True  # while planning: seek wide chains first

    def _chain(
        self,
        st: _State,
        tgt: TargetHopSet,
        k: int,
        old: Nodes,
        share: bool,
        avoid: np.ndarray | None = None,
        in_service: bool = False,
    ) -> tuple[Nodes, float, int] | None:
        """The wide chain if it needs few enough new relays (above), else the base one (margin re base).

        A previous chain that still holds at the base margin but not at the wide one is kept as the
        base planner keeps it (repaired, or grown from its prefix): a chain in place is not traded
        for a wider one that would have to be flown.
        """
        base = super()._chain(st, tgt, k, old, share, avoid, in_service)
        wide_tgt = narrowed(tgt, self.extra_db)
        kept = bool(old) and self.chain_margin(old, tgt) > -np.inf
        if not self._tiers or (kept and self.wide.chain_margin(old, wide_tgt) == -np.inf):
            return base
        got = self.wide._chain(st, wide_tgt, k, old, share, avoid, in_service)
        if got is None:
            return base
        nodes, margin, new = got
        # a wide chain may take one new relay more than the base one for a target planned afresh; a
        # target with a previous chain takes it only for as few new relays (no chain flown anew for it)
        if base is not None and new > base[2] + (0 if old else 1):
            return base
        return nodes, margin + self.extra_db, new

    def plan(
        self,
        hops: Sequence[TargetHopSet],
        budget: int,
        previous: RoadmapPlan | None = None,
        redundancy: bool = True,
        share: bool = True,
        carried: frozenset[int] = frozenset(),
    ) -> RoadmapPlan:
        """RoadmapCore.plan with wide chains first; the base-margin plan if it serves more targets."""
        self._tiers = True
        plan = super().plan(hops, budget, previous, redundancy, share, carried)
        if all(cs for cs, k in zip(plan.chains, plan.fewest, strict=True) if k is not None):
            return plan
        self._tiers = False
        try:
            base = super().plan(hops, budget, previous, redundancy, share, carried)
        finally:
            self._tiers = True
        return base if served(base) > served(plan) else plan
