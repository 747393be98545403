"""Slots → UAVs by the targets' outages (ground_station.roadmap_assign): cases, and properties on random
tables (never worse than the start on J, slots outside `movable` untouched, one UAV a slot)."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_station.roadmap_assign import PRIMARY_WEIGHT, ChainTerm, ready_assign, ready_cost


def _times(rows: dict[int, list[float]], slots: list[int]) -> dict[tuple[int, int], float]:
    return {(u, c): t for u, ts in rows.items() for c, t in zip(slots, ts, strict=True)}


def test_a_shared_trunk_keeps_its_uav_when_a_far_one_would_have_to_fly_to_it() -> None:
    """Target 1's chain is slot A; target 2's grows A, B → A, B, C. The squared assignment shifts
    (the far UAV 2 to A, 3 to B, 6 to C: 160² + 78² + 68² < 18² + 39² + 230²), and both targets wait
    160 s; kept, target 1 waits for nothing and target 2 is carried 60 s by A, B."""
    a, b, c = 0, 1, 2
    times = _times({2: [160.0, 208.0, 230.0], 3: [18.0, 78.0, 93.0], 6: [7.0, 39.0, 68.0]}, [a, b, c])
    shift = {a: 2, b: 3, c: 6}
    chains = [
        ChainTerm(PRIMARY_WEIGHT, (a,), {a: 3}, float("inf")),
        ChainTerm(PRIMARY_WEIGHT, (a, b, c), {a: 3, b: 6}, 60.0),
    ]
    got = ready_assign(shift, [a, b, c], [], times, chains, dict.fromkeys((a, b, c), PRIMARY_WEIGHT), 147.0)
    assert got == {a: 3, b: 6, c: 2}
    assert ready_cost(got, times, chains) == PRIMARY_WEIGHT * (230.0 - 60.0)
    assert ready_cost(shift, times, chains) == PRIMARY_WEIGHT * 320.0


def test_a_grown_chain_not_carried_shifts_towards_a_free_uav_at_the_base_s_end() -> None:
    """No previous chain carries the target: the chain is complete soonest when each UAV moves one slot
    on and the free UAV (1 km from the base's end, 4 km from the new end) takes the first."""
    slots = [0, 1, 2, 3]
    times = _times(
        {10: [0.0, 50.0, 100.0, 150.0], 11: [50.0, 0.0, 50.0, 100.0], 12: [100.0, 50.0, 0.0, 50.0],
         13: [50.0, 100.0, 150.0, 200.0]},
        slots,
    )  # fmt: skip
    keep = {0: 10, 1: 11, 2: 12, 3: 13}
    chains = [ChainTerm(PRIMARY_WEIGHT, (0, 1, 2, 3))]
    got = ready_assign(keep, slots, [], times, chains, dict.fromkeys(slots, 1.0))
    assert got == {0: 13, 1: 10, 2: 11, 3: 12}


def test_a_move_within_the_times_error_is_not_taken() -> None:
    """ridges_ne_m4 seed 3 at 200 s: keeping UAV 4 on T2's slot and sending UAV 3 to T1's gap lowers J
    by 30 s (10 · (135 + 26) against 10 · 158), less than a step's flight: the squared assignment
    stays; with no margin the move is taken."""
    gap, t2 = 0, 1
    times = {(3, gap): 158.0, (4, gap): 135.0, (3, t2): 26.0, (4, t2): 16.0}
    chains = [ChainTerm(PRIMARY_WEIGHT, (gap,)), ChainTerm(PRIMARY_WEIGHT, (t2,), {t2: 4}, 60.0)]
    start = {gap: 4, t2: 3}
    w = dict.fromkeys((gap, t2), PRIMARY_WEIGHT)
    assert ready_assign(start, [gap, t2], [], times, chains, w, 147.0) == start
    assert ready_assign(start, [gap, t2], [], times, chains, w, 0.0) == {gap: 3, t2: 4}


def test_a_free_uav_takes_a_slot_when_that_completes_a_chain_sooner() -> None:
    """A spare 10 s away replaces the assigned UAV 100 s away; the slot not in `movable` stays."""
    times = {(1, 0): 100.0, (2, 0): 10.0, (3, 1): 500.0}
    chains = [ChainTerm(1.0, (0, 1))]
    got = ready_assign({0: 1, 1: 3}, [0], [2], times, chains, {0: 1.0})
    assert got == {0: 2, 1: 3}


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_ready_assign_never_raises_j_and_keeps_a_valid_assignment(seed: int) -> None:
    """On random flight times and chains: J not above the start's, fixed slots untouched, the UAVs
    distinct and from the owners or the free ones."""
    rng = np.random.default_rng(seed)
    n_slots, n_uavs = int(rng.integers(1, 8)), int(rng.integers(8, 12))
    slots = list(range(n_slots))
    uavs = list(range(100, 100 + n_uavs))
    owner = dict(zip(slots, rng.permutation(uavs)[:n_slots].tolist(), strict=True))
    free = [u for u in uavs if u not in owner.values()]
    times = {(u, c): float(rng.uniform(0.0, 300.0)) for u, c in itertools.product(uavs, slots)}
    movable = [c for c in slots if rng.random() < 0.7]
    chains = []
    for _ in range(int(rng.integers(1, 4))):
        ch = tuple(sorted(rng.choice(slots, size=int(rng.integers(1, n_slots + 1)), replace=False).tolist()))
        was = {c: owner[c] for c in ch} if rng.random() < 0.5 else {}
        w = float(rng.choice([1.0, PRIMARY_WEIGHT]))
        chains.append(ChainTerm(w, ch, was, float(rng.uniform(0, 120))))
    gain = float(rng.choice([0.0, 150.0]))
    got = ready_assign(owner, movable, free, times, chains, dict.fromkeys(movable, 1.0), gain)
    assert ready_cost(got, times, chains) <= ready_cost(owner, times, chains) + 1e-9
    assert all(got[c] == owner[c] for c in slots if c not in movable)
    assert len(set(got.values())) == len(got) == n_slots
    assert set(got.values()) <= set(uavs)
