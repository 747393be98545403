"""Topology core: input checks, flow properties, and reference ≡ production on random instances (issue 4)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ground_station.flows import path_edges
from ground_station.model import LossTable, Topology, loss_table
from ground_station.reconfigure import reconfigure
from uavrelay.tools.bench.topology import random_loss_table


def brute_min_cut(cap: np.ndarray) -> float:
    """Minimum s–t cut of a small graph (node 0 → node K−1) by enumerating every cut."""
    k = cap.shape[0]
    best = np.inf
    for side in itertools.product((False, True), repeat=k - 2):
        s = np.array([True, *side, False])
        best = min(best, float(cap[np.ix_(s, ~s)].sum()))
    return best


def check_topology(t: Topology, table: LossTable) -> None:
    """Every property of issue 4 §3 that a single topology must have."""
    m, n_t = table.m, table.n_targets
    k = m + 2
    idx = {u: i + 1 for i, u in enumerate(t.uav_ids)}
    for l in range(n_t):
        cap, f = t.capacity[l], t.max_flow_edges[l]
        tol = 1e-7 * max(1.0, float(cap.max(initial=0.0)))
        assert (f >= -tol).all() and (f <= cap + tol).all()  # capacity bounds
        net = f.sum(axis=0) - f.sum(axis=1)
        assert np.allclose(net[1 : k - 1], 0.0, atol=1e-6)  # conservation at every UAV
        assert abs(t.max_flow[l] - net[k - 1]) < 1e-6
        assert abs(t.max_flow[l] - brute_min_cut(cap)) < 1e-6  # max-flow = min cut
        used = np.zeros((k, k))
        for p in t.paths[l]:
            assert p.flow > 0
            for a, b in path_edges([idx[u] for u in p.uavs], k):
                used[a, b] += p.flow
        assert (used <= cap + tol).all()  # chosen paths within the capacities
        assert abs(t.flow[l] - sum(p.flow for p in t.paths[l])) < 1e-9
        assert (l in t.unserved) == (not t.paths[l])
    own = [{u for p in ps if not p.shared for u in p.uavs} for ps in t.paths]
    for a, b in itertools.combinations(range(n_t), 2):
        assert not own[a] & own[b]  # (35)
    psi = np.zeros((n_t, m, m), dtype=int)
    phi = np.zeros(m, dtype=int)
    last: dict[int, set[int]] = {}
    for l, ps in enumerate(t.paths):
        for p in ps:
            nodes = [idx[u] - 1 for u in p.uavs]
            phi[nodes[0]] = 1
            for a, b in itertools.pairwise(nodes):
                psi[l, a, b] = 1
            last.setdefault(nodes[-1], set()).add(l)
    assert (psi == t.psi).all() and (phi == t.phi).all()
    for i in range(m):
        assert t.xi[i] in ((0,) if i not in last else tuple(m + l + 1 for l in last[i]))
        assert (t.xi[i] == 0) == (i not in last)
    for ps in t.paths:  # no UAV twice in a chain; path direction consistent with Ψ (no reciprocal hops)
        for p in ps:
            assert len(set(p.uavs)) == len(p.uavs)
    assert not (t.psi & t.psi.transpose(0, 2, 1)).any()


def small_table(rng: np.random.Generator, m: int, n_t: int) -> LossTable:
    """A random table; sometimes a link or a target is out of reach (+inf)."""
    t = random_loss_table(rng, m, n_t)
    if m and rng.random() < 0.1:
        tgt = t.target_db.copy()
        tgt[:, rng.integers(n_t)] = np.inf
        t = loss_table(
            t.base_db,
            t.uav_db,
            tgt,
            base_limit_db=t.base_limit_db,
            uav_limit_db=t.uav_limit_db,
            uav_min_db=t.uav_min_db,
            target_limit_db=t.target_limit_db,
        )
    return t


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(0, 4),
    n_t=st.integers(1, 3),
    rule=st.sampled_from(["paper", "limits", "margin"]),
)
def test_properties_production(seed: int, m: int, n_t: int, rule: str) -> None:
    table = small_table(np.random.default_rng(seed), m, n_t)
    check_topology(reconfigure(table, rule=rule), table)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 3), n_t=st.integers(1, 3))
def test_properties_reference(seed: int, m: int, n_t: int) -> None:
    table = small_table(np.random.default_rng(seed), m, n_t)
    check_topology(reconfigure(table, algorithm="reference"), table)


N_AGREEMENT = 520


def test_reference_and_production_agree(capsys: pytest.CaptureFixture[str]) -> None:
    """Same max-flow per target, (34) never below, on ≥ 500 random instances (M ≤ 5, L = 1–3)."""
    rng = np.random.default_rng(20240604)
    better = 0
    count = 0
    for n in range(N_AGREEMENT):
        m = int(rng.choice([1, 2, 3, 4, 5], p=[0.15, 0.25, 0.3, 0.25, 0.05]))
        n_t = int(rng.integers(1, 4))
        rule = ("paper", "limits", "margin")[n % 3]
        table = small_table(rng, m, n_t)
        ref = reconfigure(table, algorithm="reference", rule=rule)
        prod = reconfigure(table, algorithm="production", rule=rule, max_nodes=100_000)
        assert not any("not proved" in s for s in prod.notes)
        np.testing.assert_allclose(prod.max_flow, ref.max_flow, atol=1e-6, err_msg=f"instance {n}")
        n_ref = n_t - len(ref.unserved) - len(ref.relaxed)
        n_prod = n_t - len(prod.unserved) - len(prod.relaxed)
        assert n_prod >= n_ref, f"instance {n}: production serves fewer targets disjointly"
        if n_prod == n_ref:
            assert prod.objective >= ref.objective - 1e-6 * max(1.0, abs(ref.objective)), f"instance {n}"
        better += int(n_prod > n_ref or prod.objective > ref.objective + 1e-6)
        count += 1
    with capsys.disabled():
        print(
            f"\n[topology] {count} random instances: reference and production agree; "
            f"production strictly better on (34) in {better}"
        )
    assert count >= 500


def test_no_uavs_and_unreachable_target() -> None:
    empty = loss_table(
        np.zeros(0),
        np.zeros((0, 0)),
        np.zeros((0, 2)),
        base_limit_db=110,
        uav_limit_db=105,
        target_limit_db=[112, 108],
    )
    t = reconfigure(empty)
    assert t.unserved == (0, 1) and t.reason == "no UAVs" and t.psi.shape == (2, 0, 0)
    rng = np.random.default_rng(3)
    table = random_loss_table(rng, 3, 2)
    tgt = table.target_db.copy()
    tgt[:, 1] = np.inf
    table2 = loss_table(
        table.base_db, table.uav_db, tgt, base_limit_db=110, uav_limit_db=105, target_limit_db=[112, 108]
    )
    for alg in ("production", "reference"):
        t = reconfigure(table2, algorithm=alg)
        assert t.unserved == (1,) and t.max_flow[1] == 0 and t.flow[0] > 0


def test_bad_inputs_raise() -> None:
    ok = {"base_limit_db": 110, "uav_limit_db": 105, "target_limit_db": [112, 108]}
    with pytest.raises(ValueError, match="NaN"):
        loss_table([100.0, np.nan], np.zeros((2, 2)), np.zeros((2, 2)), **ok)
    with pytest.raises(ValueError, match="shape"):
        loss_table([100.0, 90.0], np.zeros((3, 3)), np.zeros((2, 2)), **ok)
    with pytest.raises(ValueError, match="shape"):
        loss_table([100.0, 90.0], np.zeros((2, 2)), np.zeros((3, 2)), **ok)
    with pytest.raises(ValueError, match="target_limit_db"):
        loss_table(
            [100.0, 90.0],
            np.zeros((2, 2)),
            np.zeros((2, 2)),
            base_limit_db=110,
            uav_limit_db=105,
            target_limit_db=[1.0, 2.0, 3.0],
        )
    with pytest.raises(ValueError, match="unique"):
        loss_table([100.0, 90.0], np.zeros((2, 2)), np.zeros((2, 2)), uav_ids=[4, 4], **ok)
    table = loss_table([100.0, 90.0], np.full((2, 2), 90.0), np.full((2, 2), 100.0), **ok)
    with pytest.raises(ValueError, match="rule"):
        reconfigure(table, rule="nope")
    with pytest.raises(ValueError, match="priority"):
        reconfigure(table, priority=[0, 0])


def test_faded_link_loses_capacity() -> None:
    table = random_loss_table(np.random.default_rng(8), 3, 1)
    meas = table.base_db.copy()
    meas[0] += 15.0
    faded = loss_table(
        table.base_db,
        table.uav_db,
        table.target_db,
        base_limit_db=110,
        uav_limit_db=105,
        target_limit_db=table.target_limit_db,
        measured_base_db=meas,
    )
    a, b = reconfigure(table, rule="paper"), reconfigure(faded, rule="paper")
    rel_a = a.capacity[0, 0, 1] - a.capacity[0, 0, 2]  # relative to an unfaded link (c̄ may move too)
    rel_b = b.capacity[0, 0, 1] - b.capacity[0, 0, 2]
    assert rel_b < rel_a - 15.0 + 1e-9 or b.capacity[0, 0, 1] == pytest.approx(1.0)


def test_step7_switching_and_lost_uav() -> None:
    table = random_loss_table(np.random.default_rng(11), 4, 2)
    first = reconfigure(table)
    same = reconfigure(table, first)
    assert same.reason == "no change" and same.version == first.version and not any(same.switched)
    for l in range(2):
        assert [p.uavs for p in same.paths[l]] == [p.uavs for p in first.paths[l]]
    huge = reconfigure(table, first, epsilon=1e9)  # never worth switching: the current paths stay
    assert not any(huge.switched)
    used = sorted({u for ps in first.paths for p in ps for u in p.uavs})
    gone = used[-1]
    keep = [i for i, u in enumerate(table.uav_ids) if u != gone]
    sub = loss_table(
        table.base_db[keep],
        table.uav_db[np.ix_(keep, keep)],
        table.target_db[keep],
        base_limit_db=110,
        uav_limit_db=105,
        target_limit_db=table.target_limit_db[keep],
        uav_ids=[table.uav_ids[i] for i in keep],
    )
    after = reconfigure(sub, first, epsilon=1e9)  # the lost UAV forces its target's switch anyway
    hit = [l for l in range(2) if any(gone in p.uavs for p in first.paths[l])]
    assert all(after.switched[l] for l in hit) and after.version == first.version + 1
    assert all(gone not in p.uavs for ps in after.paths for p in ps)
    check_topology(after, sub)
