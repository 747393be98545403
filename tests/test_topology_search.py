"""The local search of step 6 for many UAVs (ground_station.search): invariants, quality against the
MILP's proven optimum on small instances, and M = 32 topologies that keep every property of issue 4."""

from __future__ import annotations

import networkx as nx
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ground_station.capacity import capacities
from ground_station.flows import max_flow
from ground_station.production import _milp_assign, lp_bound
from ground_station.reconfigure import reconfigure
from ground_station.search import search_assign
from uavrelay.tools.bench.topology import random_loss_table


def caps(seed: int, m: int, n_t: int) -> np.ndarray:
    """Capacities (L, M+2, M+2) of a random bench table under the "limits" rule."""
    return capacities(random_loss_table(np.random.default_rng(seed), m, n_t), "limits", 1.0).cap


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 9), n_t=st.integers(1, 4))
def test_search_invariants(seed: int, m: int, n_t: int) -> None:
    cap = caps(seed, m, n_t)
    res = search_assign(cap)
    assert res.sets.shape == (n_t, m)
    assert (res.sets.sum(axis=0) <= 1).all()  # (35): a UAV serves at most one target
    for l in range(n_t):
        exact, _ = max_flow(cap[l], (np.nonzero(res.sets[l])[0] + 1).tolist())
        assert abs(res.flows_db[l] - exact) <= 1e-6 * max(1.0, exact)  # integer scaling is exact enough
        full, _ = max_flow(cap[l])
        assert res.flows_db[l] <= full + 1e-9
    assert res.bound_db >= res.flows_db.min() - 1e-6
    again = search_assign(cap)  # deterministic: same input, same sets
    assert (again.sets == res.sets).all()


def test_search_matches_the_milp_optimum_on_small_instances(capsys) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(7)
    served = equal = 0
    worst = 1.0
    for _ in range(80):
        m, n_t = int(rng.integers(5, 10)), int(rng.integers(2, 4))
        cap = caps(int(rng.integers(2**32)), m, n_t)
        _, f, proved = _milp_assign(cap, 100_000)
        assert proved
        if f.min() <= 1e-6:
            continue  # the optimum leaves a target unserved: the priority rule's business
        served += 1
        got = search_assign(cap).flows_db.min()
        assert got <= f.min() * (1 + 1e-6) + 1e-9  # never above a proven optimum
        equal += got >= f.min() * (1 - 1e-6)
        worst = min(worst, got / f.min())
    with capsys.disabled():
        print(f"\n[search] {equal}/{served} small instances at the MILP's proven optimum; worst {worst:.3f}")
    assert served >= 40
    assert equal >= 0.8 * served
    assert worst > 0.5  # never a target left unserved where a disjoint family serves every one


def test_m32_topologies_keep_every_property() -> None:
    rng = np.random.default_rng(3204)
    for _ in range(2):
        table = random_loss_table(rng, 32, 4)
        topo = reconfigure(table)
        k = table.m + 2
        own = [{u for p in ps if not p.shared for u in p.uavs} for ps in topo.paths]
        for a in range(4):
            for b in range(a + 1, 4):
                assert not own[a] & own[b]
        for l in range(4):
            cap, f = topo.capacity[l], topo.max_flow_edges[l]
            assert (f >= -1e-9).all() and (f <= cap + 1e-7).all()
            net = f.sum(axis=0) - f.sum(axis=1)
            assert np.allclose(net[1 : k - 1], 0.0, atol=1e-6)
            g = nx.DiGraph()
            src, dst = np.nonzero(cap > 0)
            edges = zip(src.tolist(), dst.tolist(), cap[src, dst].tolist(), strict=True)
            g.add_weighted_edges_from(edges, weight="capacity")
            assert abs(topo.max_flow[l] - nx.minimum_cut_value(g, 0, k - 1, capacity="capacity")) < 1e-6
            assert topo.flow[l] > 0
        assert topo.objective <= lp_bound(topo.capacity) * (1 + 1e-6)
