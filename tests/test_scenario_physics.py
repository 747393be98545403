"""What the default terrain allows in paper scenario 1: the numbers behind the service figures (README).

T2 (5000, 6000, 10) can be reached from the base through ONE relay only in a thin lens of the
airspace, with at most ~1.4 dB of margin on the worse hop: under 1.5 dB shadowing such a chain
flickers. Two relays keep about 4 dB on every hop. After UAV 4's loss three UAVs cannot give both targets a
two-relay chain, so one target's service is marginal by physics, not by the planner.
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
