"""Slots → UAVs by the targets' outages: local search from the squared-flight-time assignment.

A chain carries its target once its last UAV is at its slot, so what a target waits for is the
longest flight among its chain's slots, not the sum of their squares; and a target still carried by
its previous chain waits for nothing while that chain's UAVs stay. The linear assignment on squared
flight time (``ground_station.planner.assign``) spreads long flights over many UAVs: a chain grown
by one relay shifts every relay one slot on, which is right when the free UAV is at the base's end
and the old chain's end is about to lose the target, and wrong when the shift moves a UAV off a slot
that another target's chain still uses (a shared trunk) and a far UAV must fly to it.

``ready_assign`` starts from that assignment and lowers the summed outage

    J = Σ_chains w · outage,   outage = ready                    (no chain in place)
                                      = max(0, ready − hold_s)   (its previous chain's UAVs all stay)

where ready = max over the chain's slots of its UAV's flight time (s) and hold_s how long the previous
chain still carries the target (∞ for one standing still, the look-ahead for a moving one, whose
chain changes because its end will not reach the target that far on). w: ``PRIMARY_WEIGHT`` for a
primary chain, 1 for a second one (no previous chain); only a routed previous primary chain counts
as carrying its target. Moves: swap two slots' UAVs, or give a slot to a UAV with none; a move is
taken when it lowers J by more than ``min_gain`` (``outage_assign``: a primary chain's flight over
one lattice step, what the times' error can account for, so near ties stay with the squared
assignment), or keeps J and lowers Σ w_slot · t², first improvement until none is left. At most
``MAX_PASSES`` passes of O(S · (S + F)) moves each (S slots, F free UAVs), each evaluated on the
chains through its slots: polynomial.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ground_station.planner import flight_time_s

if TYPE_CHECKING:
    from ground_station.roadmap_mode import RoadmapFleet

MAX_PASSES = 20
# a primary chain's slot counts this many times a second chain's in the squared assignment, and its
# outage as many times in J
PRIMARY_WEIGHT = 10.0
_EPS = 1e-9


@dataclass(frozen=True)
class ChainTerm:
    """One planned chain in J: its weight, its slots, and its previous chain (slot → UAV) with how
    long that still carries the target (s; empty ``was``: none in place)."""

    weight: float
    slots: tuple[int, ...]
    was: dict[int, int] = field(default_factory=dict)
    hold_s: float = 0.0

    def outage_s(self, owner: dict[int, int], times: dict[tuple[int, int], float]) -> float:
        """This chain's outage (s) under `owner` (slot → UAV); times: (UAV, slot) → flight time (s)."""
        ready = max((times[(owner[c], c)] for c in self.slots), default=0.0)
        if self.was and all(owner.get(c) == u for c, u in self.was.items()):
            return max(0.0, ready - self.hold_s)
        return ready


def ready_cost(
    owner: dict[int, int], times: dict[tuple[int, int], float], chains: Sequence[ChainTerm]
) -> float:
    """J (s, weighted): Σ over chains of weight × outage."""
    return float(sum(ch.weight * ch.outage_s(owner, times) for ch in chains))


def ready_assign(
    owner: dict[int, int],
    movable: Sequence[int],
    free: Sequence[int],
    times: dict[tuple[int, int], float],
    chains: Sequence[ChainTerm],
    slot_weight: dict[int, float],
    min_gain: float = 0.0,
) -> dict[int, int]:
    """The assignment `owner` (slot → UAV) improved on J by moves among the `movable` slots.

    A move is taken when it lowers J by more than `min_gain` (weighted s: what the flight times'
    error can account for), or leaves J as it is and lowers Σ w · t².

    free: UAVs with no slot that a movable slot may take; times: (UAV, slot) → flight time (s) for
    every movable slot and every UAV of `owner` or `free`, and for every other slot its UAV's;
    slot_weight: each movable slot's weight in the tie-break Σ w · t². Returns a new dict; the
    slots outside `movable` keep their UAVs.
    """
    out = dict(owner)
    spare = [u for u in free if u not in out.values()]
    through: dict[int, set[int]] = {}
    for k, ch in enumerate(chains):
        for c in (*ch.slots, *ch.was):
            through.setdefault(c, set()).add(k)

    def part(cs: Sequence[int]) -> tuple[float, float]:
        ks = set().union(*(through.get(c, set()) for c in cs))
        j = sum(chains[k].weight * chains[k].outage_s(out, times) for k in ks)
        sq = sum(slot_weight.get(c, 1.0) * times[(out[c], c)] ** 2 for c in cs)
        return j, sq

    def better(a: tuple[float, float], b: tuple[float, float]) -> bool:
        return a[0] < b[0] - min_gain - _EPS or (abs(a[0] - b[0]) <= _EPS and a[1] < b[1] - _EPS)

    movable = [c for c in movable if c in out]
    for _ in range(MAX_PASSES):
        moved = False
        for i, a in enumerate(movable):
            for b in movable[i + 1 :]:
                before = part((a, b))
                out[a], out[b] = out[b], out[a]
                if better(part((a, b)), before):
                    moved = True
                else:
                    out[a], out[b] = out[b], out[a]
            for k, u in enumerate(spare):
                before = part((a,))
                was, out[a] = out[a], u
                if better(part((a,)), before):
                    spare[k], moved = was, True
                else:
                    out[a] = was
        if not moved:
            break
    return out


def outage_assign(
    chains: Sequence[Sequence[tuple[int, ...]]],
    previous: RoadmapFleet | None,
    owner: dict[int, int],
    todo: Sequence[int],
    pos: dict[int, np.ndarray],
    speeds: dict[int, tuple[float, float]],
    points: np.ndarray,
    octagon: bool,
    weights: Sequence[float],
    hold_s: Sequence[float],
    carried: frozenset[int],
    step_m: float,
) -> dict[int, int]:
    """The plan's assignment `owner` (candidate → UAV) improved on the targets' summed outage.

    chains: per target its planned chains (candidates, primary first); todo: the candidates not
    kept (``weights`` their tie-break weights); speeds: the live UAVs' speed limits (m/s; (3)–(4)),
    pos their positions (ENU m; other UAVs' are ignored); points: the candidates (n, 3, ENU m);
    hold_s: per target how long its previous chain still carries it (s); carried: the targets whose
    previous primary chain is routed. Flight times go to the new slots' lattice points, and for kept
    slots to where they were held; a carried target's previous primary chain, all its UAVs alive,
    carries it while they stay. A slot is refined up to a lattice step (`step_m`) off its point, so
    a move must gain more than a primary chain's flight over one step at the slowest speed.
    """
    held = previous.slots if previous is not None else {}
    fixed = {c: u for c, u in owner.items() if c not in todo}
    times = {
        (u, c): flight_time_s(pos[u], np.asarray(held.get(u, points[c])), *speeds[u], octagon)
        for c, u in fixed.items()
    }
    movers = [u for u in speeds if u not in fixed.values()]
    times.update(
        {(u, c): flight_time_s(pos[u], points[c], *speeds[u], octagon) for u in movers for c in todo}
    )
    old = previous.plan.chains if previous is not None else ()
    live = {c: u for c, u in previous.owner.items() if u in speeds} if previous is not None else {}
    terms: list[ChainTerm] = []
    for l, cs in enumerate(chains):
        if not cs:
            continue
        was = old[l][0] if l < len(old) and old[l] else ()
        intact = {c: live[c] for c in was} if l in carried and all(c in live for c in was) else {}
        terms.append(ChainTerm(PRIMARY_WEIGHT, tuple(cs[0]), intact, hold_s[l]))
        terms += [ChainTerm(1.0, tuple(ch)) for ch in cs[1:]]
    free = [u for u in movers if u not in owner.values()]
    gain = PRIMARY_WEIGHT * step_m / min(sp[0] for sp in speeds.values())  # s̄ > 0 (the schema)
    return ready_assign(owner, todo, free, times, terms, dict(zip(todo, weights, strict=True)), gain)
