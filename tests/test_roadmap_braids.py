"""Braids (ground_station.roadmap_braids): routes through UAVs at their slots beside the plan's chains."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from system_util import ROOT

from ground_station.model import LossTable, loss_table
from ground_station.roadmap_braids import braid_graph, braids, hops_of, path_cost, table_braids
from ground_station.service import GroundStation
from uavrelay.limits import HopLimits, chain_hops, link_name
from uavrelay.messages import Tick
from uavrelay.runtime import build_world
from uavrelay.scenario import load_scenario
from world.metrics import served

Case = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[list[tuple[int, ...]]]]

LIMIT = 100.0  # every hop's limit (dB)
IN, OUT = 90.0, 130.0  # a hop that holds (10 dB inside), one that does not


def _square() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """UAVs 1..4: the chain base → 1 → 2 → T0; 3 links the base and 2, 4 links 1 and T0."""
    base = np.array([IN, OUT, IN, OUT])
    uav = np.full((4, 4), OUT)
    for a, b in ((0, 1), (2, 1), (0, 3)):
        uav[a, b] = uav[b, a] = IN
    tgt = np.array([[OUT], [IN], [OUT], [IN]])
    return base, uav, tgt


def _table(base: np.ndarray, uav: np.ndarray, tgt: np.ndarray, ids: list[int] | None = None) -> LossTable:
    return loss_table(
        base, uav, tgt, base_limit_db=LIMIT, uav_limit_db=LIMIT, target_limit_db=[LIMIT] * tgt.shape[1],
        uav_ids=ids or list(range(1, base.size + 1)),
    )  # fmt: skip


def _measured(base: np.ndarray, uav: np.ndarray, tgt: np.ndarray, ids: list[int]) -> dict[str, float]:
    """Every link's loss by the world's link names."""
    out = {link_name("base", f"uav{u}"): float(base[i]) for i, u in enumerate(ids)}
    for i, u in enumerate(ids):
        for j, v in enumerate(ids):
            if u < v:
                out[link_name(f"uav{u}", f"uav{v}")] = float(max(uav[i, j], uav[j, i]))
        for l in range(tgt.shape[1]):
            out[link_name(f"uav{u}", f"target{l}")] = float(tgt[i, l])
    return out


def test_with_braids_one_faded_hop_of_the_chain_leaves_the_target_served() -> None:
    base, uav, tgt = _square()
    ids = [1, 2, 3, 4]
    got = table_braids(_table(base, uav, tgt), set(ids), [[(1, 2)]], [[]], 3, 3.0, 1.5, 0.6)
    assert sorted(got[0]) == [(1, 4), (3, 2)]  # one around each end of the chain, nothing more to add
    limits = HopLimits(LIMIT, LIMIT, (LIMIT,))
    fine = _measured(base, uav, tgt, ids)
    chain_hops = ["base|uav1", "uav1|uav2", "uav2|target0"]
    for name in chain_hops:
        faded = {**fine, link_name(*name.split("|")): LIMIT + 5.0}
        assert not served([[0, [1, 2]]], 0, faded, limits, set(ids))  # the chain alone is out
        paths = [[0, [1, 2]], *([0, list(b)] for b in got[0])]
        assert served(paths, 0, faded, limits, set(ids)), name


def test_a_uav_off_its_slot_is_in_no_braid() -> None:
    base, uav, tgt = _square()
    got = table_braids(_table(base, uav, tgt), {1, 2, 4}, [[(1, 2)]], [[]], 3, 3.0, 1.5, 0.6)
    assert got == [[(1, 4)]]  # UAV 3 flies: the braid through it is not offered


def test_a_braid_never_ends_at_another_target_s_uav() -> None:
    base, uav, tgt = _square()
    tgt = np.hstack([tgt, np.array([[OUT], [OUT], [OUT], [IN]])])  # UAV 4 also reaches T1 ...
    chains = [[(1, 2)], [(1, 4)]]  # ... and ends T1's chain
    got = table_braids(_table(base, uav, tgt), {1, 2, 3, 4}, chains, [[], []], 3, 3.0, 1.5, 0.6)
    assert got[0] == [(3, 2)]
    assert all(b[-1] != 4 for b in got[0])


def test_a_braid_published_before_is_kept_while_it_holds() -> None:
    base, uav, tgt = _square()
    uav[2, 3] = uav[3, 2] = IN  # a second way round: base → 3 → 4 → T0
    t = _table(base, uav, tgt)
    first = table_braids(t, {1, 2, 3, 4}, [[(1, 2)]], [[]], 1, 3.0, 1.5, 0.6)
    other = [(3, 4)] if first[0] != [(3, 4)] else [(3, 2)]
    again = table_braids(t, {1, 2, 3, 4}, [[(1, 2)]], [other], 1, 3.0, 1.5, 0.6)
    assert again[0] == other


def test_no_braid_below_the_admission_probability() -> None:
    base, uav, tgt = _square()
    weak = np.where(uav == IN, LIMIT - 3.1, uav)  # hops 3.1 dB inside: Φ(3.1/1.5) ≈ 0.98 each
    t = _table(base, weak, tgt)
    assert table_braids(t, {1, 2, 3, 4}, [[(1, 2)]], [[]], 3, 3.0, 1.5, 0.9)[0]
    thin = np.where(uav == IN, LIMIT - 1.6, uav)  # 1.6 dB: ≈ 0.86 a hop
    t = _table(base, thin, tgt)
    assert table_braids(t, {1, 2, 3, 4}, [[(1, 2)]], [[]], 3, 1.5, 1.5, 0.9)[0] == []


@st.composite
def cases(
    draw: st.DrawFn,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[list[tuple[int, ...]]]]:
    m = draw(st.integers(2, 9))
    n_t = draw(st.integers(1, 3))
    losses = st.floats(80.0, 120.0)
    base = np.array(draw(st.lists(losses, min_size=m, max_size=m)))
    uav = np.array(draw(st.lists(losses, min_size=m * m, max_size=m * m))).reshape(m, m)
    tgt = np.array(draw(st.lists(losses, min_size=m * n_t, max_size=m * n_t))).reshape(m, n_t)
    el = np.array(draw(st.lists(st.booleans(), min_size=m, max_size=m)))
    order = draw(st.permutations(list(range(m))))
    chains: list[list[tuple[int, ...]]] = []
    for l in range(n_t):  # disjoint chains with distinct ends, some targets without one
        k = draw(st.integers(0, 2))
        chains.append([tuple(order[2 * l : 2 * l + k])] if 2 * l + k <= m and k else [])
    return base, uav, tgt, el, chains


@settings(max_examples=200, deadline=None)
@given(cases(), st.integers(1, 3), st.floats(0.0, 4.0), st.floats(0.0, 0.9))
def test_every_braid_holds_at_its_margin_through_eligible_uavs_with_an_end_of_its_own(
    case: Case,
    per: int,
    margin: float,
    p_min: float,
) -> None:
    base, uav, tgt, el, chains = case
    m, n_t = tgt.shape
    lim = np.full((m,), LIMIT)
    g = braid_graph(base, uav, tgt, lim, np.full((m, m), LIMIT), np.full((m, m), -np.inf),
                    np.full((m, n_t), LIMIT), el, margin, 1.5)  # fmt: skip
    got = braids(g, chains, [[] for _ in range(n_t)], per, p_min)
    assert got == braids(g, chains, [[] for _ in range(n_t)], per, p_min)  # deterministic
    ends: dict[int, int] = {c[-1]: l for l, cs in enumerate(chains) for c in cs}
    for l, bs in enumerate(got):
        assert len(bs) <= per
        used = {h for c in chains[l] for h in hops_of(c, l)}
        for b in bs:
            assert b and len(set(b)) == len(b) and all(el[u] for u in b)
            assert b not in chains[l]
            assert base[b[0]] <= LIMIT - margin and tgt[b[-1], l] <= LIMIT - margin
            assert all(max(uav[a, c], uav[c, a]) <= LIMIT - margin for a, c in itertools.pairwise(b))
            assert math.exp(-path_cost(g, b, l)) >= p_min - 1e-12
            assert ends.setdefault(b[-1], l) == l  # no UAV ends two targets' routes
            assert not set(hops_of(b, l)) <= used  # each braid adds a hop
            used |= set(hops_of(b, l))


def test_the_station_publishes_braids_that_keep_targets_served_through_a_faded_hop() -> None:
    """islands_se_m20 at tick 0, every UAV then at its slot: the station's message routes braids."""
    scn = load_scenario(ROOT / "scenarios" / "corpus" / "islands_se_m20.toml")
    scn = dataclasses.replace(
        scn, reconfiguration=dataclasses.replace(scn.reconfiguration, planner="roadmap")
    )
    model = build_world(scn).model
    gs = GroundStation(scn, model)
    assert gs.warm_up()
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs if u.start_t_s <= 0}
    tg = [np.asarray(t.start_enu_m, dtype=np.float64) for t in scn.targets]

    def world_losses(at: dict[int, np.ndarray]) -> dict[str, float]:
        """Every link's model loss, measured as the world does (the lower UAV id transmits)."""
        names, tx, rx = [], [], []
        for u in sorted(at):
            names.append(("base", f"uav{u}"))
            tx.append(np.asarray(scn.base.pos_enu_m, dtype=np.float64))
            rx.append(at[u])
            for v in (v for v in sorted(at) if v > u):
                names.append((f"uav{u}", f"uav{v}"))
                tx.append(at[u])
                rx.append(at[v])
            for l, t in enumerate(tg):
                names.append((f"uav{u}", f"target{l}"))
                tx.append(at[u])
                rx.append(t)
        loss = model.loss_db(np.array(tx), np.array(rx))
        return {link_name(a, b): float(x) for (a, b), x in zip(names, loss, strict=True)}

    def tick(k: int, at: dict[int, np.ndarray], measured: dict[str, float]) -> Tick:
        states = {str(u): {"pos": p.tolist(), "vel": [0.0, 0.0, 0.0]} for u, p in at.items()}
        return Tick(k=k, t_s=float(k), live=sorted(at), states=states,
                    targets_enu_m=[t.tolist() for t in tg], measured_db=measured, final=False,
                    topology_version=0)  # fmt: skip

    msg = gs.on_tick(tick(0, pos, world_losses(pos)), set()).topology
    assert msg is not None and msg.slots
    pos = {u: np.asarray(msg.slots[str(u)]) if str(u) in msg.slots else p for u, p in pos.items()}
    fine = world_losses(pos)
    for k in range(1, 4):  # the plan's chains are admitted, then the braids published with them
        if (got := gs.on_tick(tick(k, pos, fine), set()).topology) is not None:
            msg = got
    assert msg is not None
    rm = gs.chains
    assert rm is not None and rm.plan is not None
    planned = [[list(c) for c in cs] for cs in rm.plan.chains_uav]
    extra = [e for e in msg.paths if list(e[1]) not in planned[int(e[0])]]
    assert extra, "no braid routed"
    slots = {int(u) for u in msg.slots}
    assert all(int(u) in slots for e in extra for u in e[1])  # through UAVs at their slots only
    limits, live = scn.to_hop_limits(), set(pos)
    plan_only = [e for e in msg.paths if list(e[1]) in planned[int(e[0])]]
    rescued = 0
    for l, cs in enumerate(planned):
        if not cs:
            continue
        for a, b, kind in chain_hops_of(cs[0], l):
            faded = {**fine, link_name(a, b): limits.of(kind, l) + 10.0}
            if not served(plan_only, l, faded, limits, live) and served(msg.paths, l, faded, limits, live):
                rescued += 1
    assert rescued >= 3  # hops whose fade the plan's chains alone would not survive
    # a braid's own fade is no reason to re-plan; a planned chain's is
    braid_only = {link_name(a, b) for e in extra for a, b, _ in chain_hops_of(list(e[1]), int(e[0]))} - {
        link_name(a, b) for e in plan_only for a, b, _ in chain_hops_of(list(e[1]), int(e[0]))
    }
    name = sorted(braid_only)[0]
    dec = gs.on_tick(tick(4, pos, {**fine, name: fine[name] + 30.0}), set())
    assert dec.topology is None or "link fade" not in dec.topology.reason
    a, b, _ = chain_hops_of(planned[0][0], 0)[0]
    dec = gs.on_tick(tick(5, pos, {**fine, link_name(a, b): fine[link_name(a, b)] + 30.0}), set())
    assert dec.topology is not None and "link fade" in dec.topology.reason


def chain_hops_of(uavs: list[int], l: int) -> list[tuple[str, str, str]]:
    """The hops (a, b, kind) of a chain of UAV ids to target l."""
    return chain_hops([int(u) for u in uavs], l)
