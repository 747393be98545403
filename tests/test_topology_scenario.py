"""Topology at the paper's geometry (design.md §9) with the ITM model: paths a radio engineer accepts."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from ground_station.capacity import capacities
from ground_station.model import LossTable, Topology, loss_table
from ground_station.reconfigure import reconfigure
from splat.geo import EnuFrame
from splat.pathloss import ItmModel
from splat.synthetic import DEFAULT_ORIGIN, synthetic_terrain

BASE = np.array([6000.0, 1000.0, 150.0])
TARGETS = np.array([[100.0, 6000.0, 10.0], [5000.0, 6000.0, 10.0]])
INITIAL = np.array([(5500, 1500, 300), (5750, 1500, 300), (5500, 1750, 300), (5750, 1750, 300)], dtype=float)
MID_WAY = np.array([(4033, 2667, 400), (2067, 4333, 400), (5667, 2667, 400), (5333, 4333, 400)], dtype=float)


@pytest.fixture(scope="module")
def model() -> ItmModel:
    frame = EnuFrame(*DEFAULT_ORIGIN)
    return ItmModel(synthetic_terrain(frame, 1), frame)


def table_at(model: ItmModel, uav: np.ndarray, ids: list[int]) -> LossTable:
    """The loss table of UAVs at uav (M, 3), one batched ITM call; the paper's limits (Table 1)."""
    m = len(uav)
    tx = (
        [BASE] * m
        + [uav[i] for i in range(m) for _ in range(m)]
        + [uav[i] for i in range(m) for _ in TARGETS]
    )
    rx = (
        list(uav)
        + [uav[j] if j != i else uav[i] + 1.0 for i in range(m) for j in range(m)]
        + [t for _ in range(m) for t in TARGETS]
    )
    loss = model.loss_db(np.array(tx), np.array(rx))
    return loss_table(
        loss[:m],
        loss[m : m + m * m].reshape(m, m),
        loss[m + m * m :].reshape(m, 2),
        base_limit_db=110.0,
        uav_limit_db=105.0,
        uav_min_db=85.0,
        target_limit_db=[112.0, 108.0],
        uav_ids=ids,
    )


def hops_within(topo: Topology, table: LossTable, l: int) -> bool:
    """Every hop of target l's chosen paths is within its limit."""
    idx = {u: i for i, u in enumerate(table.uav_ids)}
    base, uav, tgt = table.effective()
    for p in topo.paths[l]:
        n = [idx[u] for u in p.uavs]
        if base[n[0]] > table.base_limit_db[n[0]] or tgt[n[-1], l] > table.target_limit_db[n[-1], l]:
            return False
        if any(uav[a, b] > table.uav_limit_db[a, b] for a, b in itertools.pairwise(n)):
            return False
    return True


def accept(topo: Topology, table: LossTable) -> None:
    """Each target's paths are within every hop's limit wherever any chain can be; base hops always are."""
    chain = capacities(table, "limits").chain_within_limits
    for l in range(table.n_targets):
        if chain[l]:
            assert topo.paths[l], f"target {l} has a within-limit chain but no path"
            assert hops_within(topo, table, l), f"target {l}: a hop over its limit although a chain exists"


@pytest.mark.parametrize("where", ["initial", "mid-way"])
def test_paper_geometry(model: ItmModel, where: str) -> None:
    table = table_at(model, INITIAL if where == "initial" else MID_WAY, [1, 2, 3, 4])
    topo = reconfigure(table)
    accept(topo, table)
    assert topo.unserved == ()
    ref = reconfigure(table, algorithm="reference", rule="limits")
    np.testing.assert_allclose(topo.max_flow, ref.max_flow, atol=1e-6)
    assert topo.objective >= ref.objective - 1e-6
    if where == "mid-way":  # T2 has relays on its line: its chain must be a clean one
        assert capacities(table, "limits").chain_within_limits[1]
        assert hops_within(topo, table, 1)


def test_uav4_lost(model: ItmModel) -> None:
    full = table_at(model, MID_WAY, [1, 2, 3, 4])
    first = reconfigure(full)
    lost = table_at(model, MID_WAY[:3], [1, 2, 3])
    after = reconfigure(lost, first, epsilon=1e9)
    for l in range(2):
        if any(4 in p.uavs for p in first.paths[l]):
            assert after.switched[l]
        assert all(4 not in p.uavs for p in after.paths[l])
    accept(after, lost)
    assert after.psi.shape == (2, 3, 3) and set(after.xi.tolist()) <= {0, 4, 5}
