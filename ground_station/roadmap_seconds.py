"""Rule 3 of the roadmap planner (``ground_station.roadmap_plan``): second chains from the UAVs left.

Pure: given the core's chain search and placement (``RoadmapCore._chain``, ``_place``, or a
subclass's, e.g. ``roadmap_tiers``), it places each target's second chain, disjoint from every other
relay and of at most k_l + 1 relays, in the order that makes a few spares protect the most.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from ground_station.roadmap_types import BoolArray, Nodes, RoadmapPlan, TargetHopSet, _State, old_chain

# (state, hop set, k, old chain, share, avoid) → (nodes, margin dB, new relays) or None
ChainFn = Callable[
    [_State, TargetHopSet, int, Nodes, bool, BoolArray | None], tuple[Nodes, float, int] | None
]
PlaceFn = Callable[[_State, Nodes], None]


def place_seconds(
    chain: ChainFn,
    place: PlaceFn,
    st: _State,
    hops: Sequence[TargetHopSet],
    fewest: list[int | None],
    chains: list[list[Nodes]],
    margins: list[list[float]],
    order: tuple[int, ...],
    previous: RoadmapPlan | None,
    others: Callable[[int], BoolArray | None],
) -> None:
    """Second chains placed into `chains` and `margins` (per target, after its primary) in turn.

    Order: targets that had a second chain first (stability), then those whose second chain
    protects the most primary relays per UAV it takes (len(primary) / len(second), each chain
    sized alone with the UAVs left), then the cheapest, then the weakest (smallest primary margin,
    dB): so a few spares cover as many relays, and targets, as they can rather than one long
    chain's. `others(l)`: candidates near other targets' previous chains, kept off where possible.
    """
    size: dict[int, int] = {}
    for l in order:
        if chains[l] and st.left > 0:
            k = fewest[l]
            assert k is not None
            alone = chain(st, hops[l], k, old_chain(previous, l, 1), False, others(l))
            if alone is not None:
                size[l] = len(alone[0])

    def key(l: int) -> tuple[bool, float, int, float, int]:
        n = size[l]
        return (not old_chain(previous, l, 1), -len(chains[l][0]) / n, n, margins[l][0], l)

    for l in sorted(size, key=key):
        k = fewest[l]
        assert k is not None
        got = None
        if st.left > 0:
            got = chain(st, hops[l], k, old_chain(previous, l, 1), False, others(l))
        if got is not None:
            place(st, got[0])
            chains[l].append(got[0])
            margins[l].append(got[1])
