"""What the default terrain allows in paper scenario 1: the numbers behind the service figures (README).

T2 (5000, 6000, 10) can be reached from the base through ONE relay only in a thin lens of the
airspace, with at most ~1.4 dB of margin on the worse hop: under 1.5 dB shadowing such a chain
flickers. Two relays keep about 4 dB on every hop. After UAV 4's loss three UAVs cannot give both
targets disjoint two-relay chains; two relays shared by both chains (a trunk) can serve both.
"""

from __future__ import annotations

import numpy as np

from splat.geo import EnuFrame
from splat.pathloss import ItmModel
from splat.terrain import SiteTerrain, Terrain

BASE = np.array([6000.0, 1000.0, 150.0])
T2 = np.array([5000.0, 6000.0, 10.0])


def _airspace_points(site: SiteTerrain) -> np.ndarray:
    xs, ys, zs = (
        np.linspace(500, 5800, 54),
        np.linspace(1250, 5500, 44),
        np.array([300.0, 400.0, 500.0, 600.0]),
    )
    p = np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), axis=-1).reshape(-1, 3)
    return p[p[:, 2] >= site.height_bilinear_enu(p[:, 0], p[:, 1]) + 100.0]  # above Δh = 100 m


def test_one_relay_to_t2_is_marginal_and_two_relays_are_not(terrain: Terrain, frame: EnuFrame) -> None:
    site, model = SiteTerrain(terrain, frame), ItmModel(terrain, frame)
    p = _airspace_points(site)
    margin_b = 110.0 - model.loss_db(np.broadcast_to(BASE, p.shape), p)
    margin_t = 108.0 - model.loss_db(p, np.broadcast_to(T2, p.shape))
    margin = np.minimum(margin_b, margin_t)
    assert 0.0 < margin.max() < 3.0  # a single relay exists, but with under 3 dB (2σ of shadowing) to spare
    assert np.mean(margin >= 0) < 0.05  # and only in a few per cent of the airspace
    # two relays: the best chain's worst hop (base, UAV–UAV 105 dB, T2) keeps more than 2σ = 3 dB
    ok_b, ok_t = margin_b >= 0, margin_t >= 0
    ia = np.random.default_rng(0).choice(int(ok_b.sum()), 400, replace=False)
    it = np.random.default_rng(1).choice(int(ok_t.sum()), 400, replace=False)
    a, b = p[ok_b][ia], p[ok_t][it]
    hop = 105.0 - model.loss_db(np.repeat(a, len(b), axis=0), np.tile(b, (len(a), 1)))
    worst = np.minimum(
        np.minimum(np.repeat(margin_b[ok_b][ia], len(b)), np.tile(margin_t[ok_t][it], len(a))), hop
    )
    assert worst.max() > 3.0 > margin.max()


def test_after_uav4_is_lost_separate_chains_flicker_but_a_shared_trunk_holds(
    terrain: Terrain, frame: EnuFrame
) -> None:
    """Scenario 1 after t = 120 s: three UAVs, two targets that each need two relays.

    With UAV-disjoint chains (the paper's (35)) one target has a single relay. Its best point keeps
    less than 1.28 σ on its worse hop, so even parked there, shadowing alone breaks that hop more than
    10 % of the time (Φ(1.28) = 0.90): the ≥ 90 % goal cannot hold for both targets. Relays shared
    by both chains (a trunk of two, then one more relay to T1: ground_station.planner) keep more than
    2σ on every hop from t = 120 s on, so it can.
    """
    from scipy.stats import norm

    from ground_station.chain_mode import chain_planner
    from ground_station.chains import Layout
    from uavrelay.scenario import load_scenario

    scn = load_scenario("scenarios/paper_scenario1.toml")
    sigma = scn.fading.shadowing_sigma_db
    site, model = SiteTerrain(terrain, frame), ItmModel(terrain, frame)
    p = _airspace_points(site)
    margin_b = scn.base.max_loss_db - model.loss_db(np.broadcast_to(BASE, p.shape), p)
    t1 = scn.targets[0]
    best_t1 = []
    planner = chain_planner(scn, model)
    for t in (120.0, 180.0, 240.0, 300.0):
        pos = np.asarray(t1.start_enu_m) + t * np.asarray(t1.velocity_enu_mps)
        margin_t = t1.max_loss_db - model.loss_db(p, np.broadcast_to(pos, p.shape))
        best_t1.append(float(np.minimum(margin_b, margin_t).max()))
        trunk = planner.layout_plan(Layout(2, (1, 0)), np.array([pos, T2]))
        assert trunk.margin_db > 2 * sigma, (t, trunk.hop_margin_db)
    margin_t2 = scn.targets[1].max_loss_db - model.loss_db(p, np.broadcast_to(T2, p.shape))
    best_t2 = float(np.minimum(margin_b, margin_t2).max())
    assert max(best_t1) < 1.28 * sigma and best_t2 < 1.28 * sigma
    assert norm.cdf(max(max(best_t1), best_t2) / sigma) < 0.9
