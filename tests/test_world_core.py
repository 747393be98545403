"""World core without processes: target reports, seeded fading, service of targets."""

from __future__ import annotations

import numpy as np
import pytest

from uavrelay.limits import HopLimits, chain_hops, link_name
from world.dynamics import DeepFade, Fading, TargetTrack
from world.metrics import RunMetrics, served


def test_moving_target_is_reported_every_30_s() -> None:
    t1 = TargetTrack("T1", (100.0, 6000.0, 10.0), (8.0, 0.0, 0.0), 30.0)
    assert np.allclose(t1.true_pos(45.0), [460.0, 6000.0, 10.0])
    assert np.allclose(t1.reported_pos(45.0), [340.0, 6000.0, 10.0])
    assert np.allclose(t1.reported_pos(60.0), t1.true_pos(60.0))
    still = TargetTrack("T2", (5000.0, 6000.0, 10.0))
    assert np.allclose(still.reported_pos(123.0), [5000.0, 6000.0, 10.0])


def test_fading_is_seeded_per_link_and_has_its_sigma() -> None:
    a = Fading(seed=7, sigma_db=2.0, correlation_time_s=20.0, tick_s=1.0)
    b = Fading(seed=7, sigma_db=2.0, correlation_time_s=20.0, tick_s=1.0)
    c = Fading(seed=8, sigma_db=2.0, correlation_time_s=20.0, tick_s=1.0)
    xa = [a.fade_db("uav1", "base", k) for k in range(3000)]
    xb = [b.fade_db("base", "uav1", k) for k in range(3000)]  # order-free link name
    assert xa == xb
    assert xa[:50] != [c.fade_db("uav1", "base", k) for k in range(50)]
    assert 1.4 < np.std(xa) < 2.6 and abs(np.corrcoef(xa[:-1], xa[1:])[0, 1] - np.exp(-1 / 20)) < 0.05
    assert a.fade_db("uav2", "uav3", 5) != a.fade_db("uav1", "base", 5)


def test_deep_fade_window() -> None:
    f = Fading(
        seed=1,
        sigma_db=0.0,
        correlation_time_s=20.0,
        tick_s=1.0,
        deep_fades=(DeepFade("base", "uav1", 90.0, 20.0, 30.0),),
    )
    assert f.fade_db("uav1", "base", 89) == 0.0
    assert f.fade_db("uav1", "base", 90) == 30.0 and f.fade_db("uav1", "base", 109) == 30.0
    assert f.fade_db("uav1", "base", 110) == 0.0 and f.fade_db("uav2", "base", 95) == 0.0


def test_service_needs_every_hop_within_its_limit() -> None:
    lim = HopLimits(110.0, 105.0, (112.0, 108.0))
    assert chain_hops([1, 3], 0) == [
        ("base", "uav1", "base"),
        ("uav1", "uav3", "uav"),
        ("uav3", "target0", "target"),
    ]
    loss = {
        link_name("base", "uav1"): 100.0,
        link_name("uav1", "uav3"): 104.0,
        link_name("uav3", "target0"): 111.0,
    }
    paths = [[0, [1, 3], 5.0]]
    assert served(paths, 0, loss, lim, {1, 3})
    assert not served(paths, 0, loss, lim, {1})  # a relay is gone
    assert not served(paths, 1, loss, lim, {1, 3})  # no path to target 1
    loss[link_name("uav1", "uav3")] = 105.5
    assert not served(paths, 0, loss, lim, {1, 3})


def test_metrics_first_served_and_outage() -> None:
    m = RunMetrics(n_targets=1, tick_s=1.0)
    for t in range(10):
        m.record_service(float(t), [t >= 3 and not 5 <= t < 8])
    m.events = [{"kind": "uav_lost", "uav": 4, "t": 5.0, "detected_t": 5.0, "reconfigured_t": 6.0}]
    s = m.summary()
    assert s["targets"][0]["first_served_t"] == 3.0
    assert s["targets"][0]["served_fraction"] == 0.4
    assert abs(s["targets"][0]["served_fraction_since_first"] - 4 / 7) < 1e-12
    assert s["events"][0]["outage_s"] == [3.0]


def test_straight_flight_counts_the_chain_that_first_served_the_target() -> None:
    """first_served_t is held against the relays that served first, not those of the final topology."""
    from system_util import ROOT

    from uavrelay.messages import TopologyMsg
    from uavrelay.runtime import build_world
    from uavrelay.scenario import load_scenario
    from world.sim import WorldSim

    scn = load_scenario(ROOT / "scenarios" / "paper_scenario1.toml")
    sim = WorldSim(scn, build_world(scn))
    common = dict(t_s=0.0, k=0, reason="test", edges=[], target_of={}, objective=0.0, unserved=[], slots={})

    def topo(version: int, uav: int) -> TopologyMsg:
        return TopologyMsg(version=version, base_uavs=[uav], paths=[[0, [uav], 1.0]], uavs=[1, 2], **common)

    start = {u: np.asarray(scn.uav(u).start_enu_m, dtype=np.float64) for u in (1, 2)}
    sim.adopt_topology(topo(1, 1))
    sim.uavs[1].pos = start[1] + np.array([600.0, 0.0, 0.0])
    good = {link_name("base", "uav1"): 0.0, link_name("uav1", "target0"): 0.0}
    sim.record(10, [1, 2], good)
    sim.adopt_topology(topo(2, 2))
    sim.uavs[1].pos = start[1] + np.array([6000.0, 0.0, 0.0])
    sim.uavs[2].pos = start[2] + np.array([3000.0, 0.0, 0.0])
    lim = scn.to_uav_limits(1)
    v1, a1 = lim.v_xy_bar_mps, lim.accel_mps2[0]  # along x: the speed set's axis bound, from rest
    assert sim.straight_flight_s(0) == pytest.approx(600.0 / v1 + v1 / (2 * a1) + sim.service_latency_s())
    assert sim.straight_flight_s(1) is None  # target 1: never served, no path in the final topology
