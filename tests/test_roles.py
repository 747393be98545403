"""Roles for UAVs outside every path: the standby hop (agents.standby) and step 7's idle-UAV switch."""

from __future__ import annotations

import numpy as np

from agents.standby import standby_hop, weakest_target
from ground_station.model import LossTable, loss_table
from ground_station.reconfigure import reconfigure


def test_weakest_target_is_an_unserved_one_first_then_the_smallest_flow() -> None:
    paths = [[0, [1, 2], 40.0], [1, [3], 10.0], [1, [4], 5.0]]
    assert weakest_target(paths, 2) == 1
    assert weakest_target(paths, 3) == 2  # target 2 has no path at all
    assert weakest_target([], 0) is None


def test_standby_hop_is_the_longest_hop_of_the_widest_chain() -> None:
    base = np.array([0.0, 0.0, 100.0])
    targets = [np.array([0.0, 5000.0, 10.0]), np.array([4000.0, 0.0, 10.0])]
    pos = {
        1: np.array([0.0, 1000.0, 300.0]),
        2: np.array([0.0, 2000.0, 300.0]),
        3: np.array([3000.0, 0, 300]),
    }
    paths = [[0, [1, 2], 50.0], [1, [3], 20.0], [1, [2], 1.0]]
    a, b = standby_hop(paths, base, pos, targets)  # type: ignore[misc]
    assert (a.kind, a.ident, b.kind, b.ident) == (
        "base",
        0,
        "uav",
        3,
    )  # target 1, chain [3]: base–3 is longest
    paths = [[0, [1, 2], 5.0], [1, [3], 20.0]]
    a, b = standby_hop(paths, base, pos, targets)  # type: ignore[misc]
    assert (a.kind, a.ident, b.kind, b.ident) == ("uav", 2, "target", 0)  # 2 → T1 is 3 km, the longest
    a, b = standby_hop([], base, pos, targets)  # type: ignore[misc]
    assert (a.kind, b.kind, b.ident) == ("base", "target", 0)  # nothing served: straight between them


def _table(ids: list[int]) -> LossTable:
    m = len(ids)
    return loss_table(
        np.full(m, 100.0),
        np.where(np.eye(m, dtype=bool), 0.0, 90.0),
        np.full((m, 1), 100.0),
        base_limit_db=110.0,
        uav_limit_db=105.0,
        target_limit_db=[112.0],
        uav_ids=ids,
    )


def test_step7_takes_an_idle_uav_even_below_epsilon() -> None:
    current = reconfigure(_table([1]))
    assert [p.uavs for p in current.paths[0]] == [(1,)]
    both = _table([1, 2])
    gain = reconfigure(both).flow[0] - current.flow[0]
    assert 0 < gain < 5.0
    topo = reconfigure(both, current, epsilon=5.0)
    assert topo.switched == (True,)
    assert {u for p in topo.paths[0] for u in p.uavs} == {1, 2}
    again = reconfigure(both, topo, epsilon=5.0)
    assert again.switched == (False,)  # no idle UAV left: ε rules again


def test_standby_hop_by_margin_picks_the_hop_nearest_its_limit() -> None:
    base = np.array([0.0, 0.0, 100.0])
    targets = [np.array([0.0, 5000.0, 10.0])]
    pos = {1: np.array([0.0, 1000.0, 300.0])}
    paths = [[0, [1], 5.0]]

    def margins(hops: list) -> np.ndarray:  # the short hop base → 1 is the weak one here
        assert [(a.kind, b.kind) for a, b in hops] == [("base", "uav"), ("uav", "target")]
        return np.array([-2.0, 4.0])

    a, b = standby_hop(paths, base, pos, targets, margins)  # type: ignore[misc]
    assert (a.kind, b.kind, b.ident) == ("base", "uav", 1)
