"""The real SPLAT! against the itm backend on the same exported tiles (needs /usr/bin/splat)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require_splat

from splat.dem_io import load_terrain
from splat.errors import PropagationError
from splat.geo import EnuFrame
from splat.linkgen import uav_links
from splat.pathloss import WARN_SHORT_LINK, ItmModel, links_from_enu
from splat.splat_runner import SplatModel, parse_report
from splat.terrain import SiteTerrain, Terrain

pytestmark = pytest.mark.splat_binary
N_LINKS = 220
TOL_DB = 0.03


def test_splat_and_itm_agree_on_220_uav_links(terrain: Terrain, frame: EnuFrame) -> None:
    require_splat()
    tx, rx = uav_links(SiteTerrain(terrain, frame), N_LINKS, seed=7)
    sm = SplatModel(terrain, frame)
    try:
        exported = load_terrain(str(sm.tile_dir()), None)  # the very tiles SPLAT! reads
        links = links_from_enu(exported, frame, tx, rx)
        ref = sm.evaluate_links(links)
    finally:
        sm.close()
    ours = ItmModel(exported, frame).evaluate_links(links)
    short = (ref.warnings & WARN_SHORT_LINK) != 0
    usable = ~short
    print(f"{int(short.sum())} of {N_LINKS} links too short for SPLAT! (excluded)")
    assert usable.sum() >= 200
    diff = np.abs(ours.loss_db - ref.loss_db)[usable]
    assert diff.max() <= TOL_DB, f"max |Δ| {diff.max():.3f} dB"
    # SPLAT!'s reported ground elevation at each site is our nearest-lattice height.
    assert np.allclose(ref.ground_tx_m[usable], ours.ground_tx_m[usable], atol=0.006, rtol=0)
    assert np.allclose(ref.ground_rx_m[usable], ours.ground_rx_m[usable], atol=0.006, rtol=0)


def test_a_broken_splat_is_an_error_with_its_output(terrain: Terrain, frame: EnuFrame) -> None:
    sm = SplatModel(terrain, frame, binary="false")
    with pytest.raises(PropagationError, match="exit 1"):
        sm.loss_db(np.array([[1000.0, 1000.0, 400.0]]), np.array([[3000.0, 2000.0, 400.0]]))
    sm.close()


def test_report_without_a_loss_line_is_an_error() -> None:
    with pytest.raises(PropagationError, match="lacks"):
        parse_report("Ground elevation: 10.00 meters AMSL\n", "test")


def test_one_arc_second_terrain_with_splat_hd(frame: EnuFrame) -> None:
    require_splat()
    from splat.synthetic import synthetic_terrain

    hd = synthetic_terrain(frame, 1, ppd=3600)
    tx, rx = uav_links(SiteTerrain(hd, frame), 8, seed=5, distance_m=(300.0, 3000.0))
    sm = SplatModel(hd, frame)
    assert sm.binary == "splat-hd"
    try:
        ref = sm.evaluate(tx, rx)
    finally:
        sm.close()
    ours = ItmModel(hd, frame).evaluate(tx, rx)
    assert np.abs(ours.loss_db - ref.loss_db).max() <= TOL_DB
    assert np.allclose(ours.ground_rx_m, ref.ground_rx_m, atol=0.006, rtol=0)


def test_a_hanging_splat_is_stopped_by_the_timeout(tmp_path, terrain: Terrain, frame: EnuFrame) -> None:
    hang = tmp_path / "hang"
    hang.write_text("#!/bin/sh\nexec sleep 60\n")
    hang.chmod(0o755)
    sm = SplatModel(terrain, frame, binary=str(hang), timeout_s=0.5)
    with pytest.raises(PropagationError, match="timed out"):
        sm.loss_db(np.array([[1000.0, 1000.0, 400.0]]), np.array([[3000.0, 2000.0, 400.0]]))
    sm.close()


def test_latitude_guard_avoids_the_hanging_latitudes() -> None:
    from splat.splat_path import DEG2RAD, canonical_sites

    lat = np.random.default_rng(0).uniform(-80, 80, 20000)
    guarded, _ = canonical_sites(lat, np.zeros_like(lat) + 10.0)
    phi = lat * DEG2RAD
    assert np.any(np.sin(phi) ** 2 + np.cos(phi) ** 2 > 1.0)  # the hazard is real
    phi = guarded * DEG2RAD
    assert np.all(np.sin(phi) ** 2 + np.cos(phi) ** 2 <= 1.0)
    assert np.abs(guarded - lat).max() < 1e-8
