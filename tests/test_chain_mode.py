"""The "chains" ground station: topology records of planned chains, make before break, target prediction."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_station.chain_mode import ChainMode
from ground_station.chains import Layout
from ground_station.model import LossTable, loss_table
from ground_station.planner import FleetPlan
from ground_station.reconfigure import from_chains
from splat.pathloss import PathLossModel
from uavrelay.messages import Tick, TopologyMsg, decode
from uavrelay.runtime import build_world
from uavrelay.scenario import Scenario, load_scenario


def table(m: int, n_t: int, rng: np.random.Generator, ids: list[int] | None = None) -> LossTable:
    """Random losses around the limits (base 110, UAV 85–105, targets 112 / 108 dB)."""
    return loss_table(
        rng.uniform(95, 120, m),
        rng.uniform(86, 115, (m, m)),
        rng.uniform(95, 125, (m, n_t)),
        base_limit_db=110.0,
        uav_limit_db=105.0,
        uav_min_db=85.0,
        target_limit_db=np.array([112.0, 108.0][:n_t]),
        uav_ids=ids,
    )


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 5), st.booleans())
def test_a_chain_topology_encodes_its_chains(seed: int, m: int, second: bool) -> None:
    """Ψ holds exactly the chains' hops, φ their first UAVs, ξ their last; a flow is the max-flow of them."""
    rng = np.random.default_rng(seed)
    ids = [int(u) for u in rng.choice(np.arange(1, 20), m, replace=False)]
    tab = table(m, 2, rng, ids)
    order = [int(u) for u in rng.permutation(ids)]
    trunk = int(rng.integers(0, m))
    cut = int(rng.integers(trunk, m + 1))
    chains = [[c] if (c := order[:cut]) else [] for _ in range(1)] + [
        [c] if (c := order[:trunk] + order[cut:]) else []
    ]
    if second and chains[1] and len(chains[1][0]) > 1:  # an old chain of T2 sharing its last hop
        chains[1].append([chains[1][0][-1]])
    ends = [{c[-1] for c in cs} for cs in chains]
    if ends[0] & ends[1]:
        with pytest.raises(ValueError, match="single-valued"):
            from_chains(tab, chains)
        return
    topo = from_chains(tab, chains)
    idx = {u: i for i, u in enumerate(ids)}
    uses = [{u for c in cs for u in c} for cs in chains]
    for l, cs in enumerate(chains):
        want = {(idx[a], idx[b]) for c in cs for a, b in itertools.pairwise(c)}
        assert {tuple(map(int, e)) for e in np.argwhere(topo.psi[l])} == want
        cap = topo.capacity[l]
        for c, p in zip(cs, topo.paths[l], strict=True):
            assert p.uavs == tuple(c)
            assert topo.phi[idx[c[0]]] == 1 and topo.xi[idx[c[-1]]] == m + l + 1
            nodes = [0, *(idx[u] + 1 for u in c), m + 1]
            assert p.flow == pytest.approx(min(cap[a, b] for a, b in itertools.pairwise(nodes)))
            assert p.shared == bool(set(c) & uses[1 - l])
        assert (l in topo.unserved) == (not cs)
        # the target's flow: no more than its chains' summed bottlenecks, no less than the best one
        flows = [p.flow for p in topo.paths[l]]
        assert topo.flow[l] <= sum(flows) + 1e-9 and topo.flow[l] >= max(flows, default=0.0) - 1e-9


def test_chains_sharing_a_hop_do_not_count_it_twice() -> None:
    tab = table(2, 2, np.random.default_rng(3), [1, 2])
    topo = from_chains(tab, [[], [(1, 2), (2,)]])  # both end with the hop UAV 2 → T2
    last = topo.capacity[1][2, 3]
    assert topo.flow[1] <= last + 1e-9


def test_two_targets_cannot_end_at_one_uav() -> None:
    tab = table(3, 2, np.random.default_rng(0), [1, 2, 3])
    with pytest.raises(ValueError, match="single-valued"):
        from_chains(tab, [[[1, 2]], [[3, 2]]])
    with pytest.raises(ValueError, match="repeats"):
        from_chains(tab, [[[1, 2, 1]], []])


@pytest.fixture(scope="module")
def world() -> tuple[Scenario, PathLossModel]:
    scn = load_scenario("scenarios/paper_scenario2.toml")
    return scn, build_world(scn).model


@pytest.fixture
def mode(world: tuple[Scenario, PathLossModel]) -> ChainMode:
    return ChainMode(*world)


def tick(t_s: float, targets: list[list[float]], pos: dict[int, list[float]]) -> Tick:
    return Tick(
        k=int(t_s),
        t_s=t_s,
        live=sorted(pos),
        states={str(u): {"pos": p, "vel": [0.0, 0.0, 0.0]} for u, p in pos.items()},
        targets_enu_m=targets,
    )


def test_a_moving_target_is_predicted_from_its_last_two_reports(mode: ChainMode) -> None:
    m = mode
    still = [5000.0, 6000.0, 10.0]
    m.observe(tick(0.0, [[100.0, 6000.0, 10.0], still], {}))
    assert np.allclose(m.predicted_targets(10.0)[0], [100.0, 6000.0, 10.0])  # one report: no velocity yet
    m.observe(tick(1.0, [[100.0, 6000.0, 10.0], still], {}))  # unchanged: not a new report
    m.observe(tick(30.0, [[340.0, 6000.0, 10.0], still], {}))
    ahead = m.scn.reconfiguration.lookahead_s
    assert np.allclose(m.predicted_targets(45.0)[0], [340.0 + 8.0 * (15.0 + ahead), 6000.0, 10.0])
    assert np.allclose(m.predicted_targets(45.0)[1], still)
    # no new position for more than 1.5 report intervals (30 s): taken as stopped, not extrapolated
    assert np.allclose(m.predicted_targets(76.0)[0], [340.0, 6000.0, 10.0])


@pytest.mark.parametrize("admit", [False, True])
def test_old_chains_are_kept_until_the_new_one_holds(
    world: tuple[Scenario, PathLossModel], admit: bool
) -> None:
    """Make before break: a target whose planned chain has no capacity yet keeps the chain that serves it.

    Without route admission the old chain goes once the new one holds under the model; with it, once
    the new one is also admitted (ground_station.admission).
    """
    scn, model = world
    rc = dataclasses.replace(scn.reconfiguration, admit_ticks=1 if admit else 0, admit_p=0.0)
    m = ChainMode(dataclasses.replace(scn, reconfiguration=rc), model)
    ids = [1, 2, 3]
    good, bad = 100.0, 130.0

    def tab(new_ok: bool) -> LossTable:
        # the old chain base → 1 → 2 → T2 holds; the planned one base → 3 → 2 → T2 holds once 3 is in place
        base = np.array([good, good, good if new_ok else bad])
        uav = np.full((3, 3), 95.0)
        tgt = np.array([[bad, bad], [bad, good], [bad, bad]])
        return loss_table(
            base,
            uav,
            tgt,
            base_limit_db=110.0,
            uav_limit_db=105.0,
            uav_min_db=85.0,
            target_limit_db=np.array([112.0, 108.0]),
            uav_ids=ids,
        )

    current = from_chains(tab(False), [[], [(1, 2)]])
    m.admission.resume([[1, [1, 2], 1.0]])  # the chain in force is routed
    plan = FleetPlan(Layout(0, (0, 2)), (3, 2), {3: (0.0, 0.0, 0.0), 2: (0.0, 0.0, 0.0)}, (0.0, 0.95))
    m.planner.plan = lambda *a, **k: plan  # type: ignore[method-assign]
    m.reports = [[(0.0, np.array([100.0, 6000.0, 10.0]))], [(0.0, np.array([5000.0, 6000.0, 10.0]))]]
    pos = {u: [5000.0, 3000.0 + 100 * u, 400.0] for u in ids}
    topo = m.topology(tick(10.0, [[100.0, 6000.0, 10.0], [5000.0, 6000.0, 10.0]], pos), tab(False), current)
    assert [p.uavs for p in topo.paths[1]] == [(3, 2), (1, 2)]
    assert m.settle(tab(False), topo) is None  # the new chain does not hold yet: nothing changes
    if admit:
        assert m.admission.pending() == [(1, (3, 2))]
        assert m.settle(tab(True), topo) is None  # it holds under the model, but is not admitted yet
        held = {"base|uav3": 100.0, "uav2|uav3": 95.0, "target1|uav2": 100.0}  # measured: every hop holds
        assert m.admission.sense(held, lambda k: 0.0)
        done = m.admitted(tab(True), topo)
    else:
        assert m.admission.pending() == []
        done = m.settle(tab(True), topo)
    assert done is not None and [p.uavs for p in done.paths[1]] == [(3, 2)] and not m.old
    assert m.admission.routed == {(1, (3, 2))}


def test_slots_travel_in_the_topology_message() -> None:
    msg = TopologyMsg(
        2, 10.0, 10, "periodic", [1], [[1, 2, 0]], {"2": 0}, [[0, [1, 2], 3.0]], 3.0, [], [1, 2]
    )
    with_slots = dataclasses.replace(msg, slots={"1": [1.0, 2.0, 3.0]})
    back = decode(with_slots.encode(), TopologyMsg)
    assert isinstance(back, TopologyMsg)
    assert np.allclose(back.slot_of(1), [1, 2, 3]) and back.slot_of(2) is None
    assert decode(msg.encode(), TopologyMsg) == msg  # a message without slots still decodes
    bad = dataclasses.replace(msg, slots={"1": [1.0, 2.0]})  # type: ignore[dict-item]
    with pytest.raises(ValueError, match="slots"):
        decode(bad.encode(), TopologyMsg)
