"""The real SPLAT! against the itm backend on relief tiles in every quadrant and across tile seams.

Each case (splat.validation.CASES) exports a seeded relief terrain (ridges and valleys of several
hundred metres, varying E–W and N–S) to .sdf tiles, runs the real SPLAT! 1.4.2 -olditm on UAV links
over it, and reads the very tiles back for the itm backend. Agreement is checked apart for links
SPLAT! reports as line of sight and beyond it, and the terrain profile SPLAT! plots for a link is
compared with the one our splat profile hands ITM. Needs /usr/bin/splat (fails under CI without it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from conftest import require_splat

from splat.dem_io import load_terrain
from splat.pathloss import WARN_SHORT_LINK, ItmModel, LinkLoss, Links, links_from_enu
from splat.splat_path import splat_profiles
from splat.splat_runner import WARN_SPLAT_UNLOADED_TILE, SplatModel
from splat.terrain import Terrain
from splat.validation import CASES, TILE_BOX_M, ReliefCase

pytestmark = pytest.mark.splat_binary
N_TILE_LINKS = 200  # a case inside one tile (the four quadrants)
N_SEAM_LINKS = 120  # a case on a seam: paths between two tiles, SPLAT! parses both
N_PROFILES = 12
TOL_DB = 0.03
MIN_BLOS_FRACTION = 0.25


@dataclass(frozen=True)
class CaseRun:
    """One case run through the real SPLAT! and the itm backend."""

    case: ReliefCase
    terrain: Terrain  # the tiles SPLAT! read, read back
    links: Links
    ref: LinkLoss
    ours: LinkLoss
    profile_idx: list[int]
    profiles: list[np.ndarray]


def _crossing(case: ReliefCase, links: Links) -> np.ndarray:
    """Links whose two sites lie in different 1° tiles."""
    return (np.floor(links.tx_lat_deg) != np.floor(links.rx_lat_deg)) | (
        np.floor(links.tx_lonw_deg) != np.floor(links.rx_lonw_deg)
    )


@pytest.fixture(scope="module", params=list(CASES))
def run(request: pytest.FixtureRequest) -> CaseRun:
    require_splat()
    case = CASES[request.param]
    terrain = case.terrain()
    tx, rx = case.links(terrain, N_TILE_LINKS if case.box_m == TILE_BOX_M else N_SEAM_LINKS)
    sm = SplatModel(terrain, case.frame, workers=2)
    try:
        exported = load_terrain(str(sm.tile_dir()), None)  # the very tiles SPLAT! reads
        links = links_from_enu(exported, case.frame, tx, rx)
        ref = sm.evaluate_links(links)
        # profiles: beyond line of sight first, links between two tiles first among those
        key = (ref.mode == 1).astype(int) * 2 + (~_crossing(case, links)).astype(int)
        idx = [int(i) for i in np.argsort(key, kind="stable")[:N_PROFILES]]
        profiles = sm.terrain_profiles(links.subset(np.array(idx)))
    finally:
        sm.close()
    ours = ItmModel(exported, case.frame).evaluate_links(links)
    # the generated terrain itself (edges repeated beyond its data) gives the same losses
    direct = ItmModel(terrain, case.frame).evaluate_links(links)
    np.testing.assert_array_equal(direct.loss_db, ours.loss_db)
    return CaseRun(case, exported, links, ref, ours, idx, profiles)


def test_losses_agree_with_splat_in_and_beyond_line_of_sight(run: CaseRun) -> None:
    ref, ours, links = run.ref, run.ours, run.links
    excluded = (ref.warnings & (WARN_SHORT_LINK | WARN_SPLAT_UNLOADED_TILE)) != 0
    usable = ~excluded
    assert excluded.sum() <= 0.02 * links.size
    diff = np.abs(ours.loss_db - ref.loss_db)
    los = usable & (ref.mode == 1)  # SPLAT!'s own "Line-Of-Sight Mode"
    blos = usable & (ref.mode > 1)  # "Single Horizon" / "Double Horizon", diffraction or troposcatter
    kwx = {int(k): int((usable & (ref.error == k)).sum()) for k in np.unique(ref.error[usable])}
    crossing = _crossing(run.case, links) & usable
    print(
        f"\n{run.case.name}: {links.size} links, LOS {los.sum()} max |Δ| {diff[los].max():.4f} dB, "
        f"BLOS {blos.sum()} max |Δ| {diff[blos].max():.4f} dB; SPLAT! error numbers {kwx}; "
        f"{crossing.sum()} between tiles; {excluded.sum()} excluded"
    )
    assert blos.sum() >= MIN_BLOS_FRACTION * links.size
    assert diff[los].max() <= TOL_DB, f"LOS max |Δ| {diff[los].max():.3f} dB"
    assert diff[blos].max() <= TOL_DB, f"BLOS max |Δ| {diff[blos].max():.3f} dB"
    # links ITM flags (1.2.2 kwx 3: parameters out of range, 4: far out of range) are among them
    flagged = usable & (ref.error > 0)
    assert (flagged & los).any() and (flagged & blos).any()
    assert diff[flagged].max() <= TOL_DB
    if run.case.box_m != TILE_BOX_M:
        assert crossing.sum() >= 0.2 * links.size
    # SPLAT!'s reported ground elevation at each site is our nearest-lattice height
    assert np.allclose(ref.ground_tx_m[usable], ours.ground_tx_m[usable], atol=0.006, rtol=0)
    assert np.allclose(ref.ground_rx_m[usable], ours.ground_rx_m[usable], atol=0.006, rtol=0)


def test_profile_heights_are_the_ones_splat_writes(run: CaseRun) -> None:
    links = run.links.subset(np.array(run.profile_idx))
    ours = splat_profiles(
        run.terrain, links.tx_lat_deg, links.tx_lonw_deg, links.rx_lat_deg, links.rx_lonw_deg
    )
    assert (run.ref.mode[run.profile_idx] > 1).sum() >= N_PROFILES // 2
    for j, ref in enumerate(run.profiles):
        n = int(ours.n[j])
        # SPLAT!'s path has two more points than ITM gets: the last regular sample and the receiver
        assert ref.shape[0] == n + 3, (ref.shape, n)
        np.testing.assert_allclose(ref[: n + 1, 1], ours.heights_m[j, : n + 1], atol=2e-6, rtol=0)
        steps_m = 1000.0 * np.diff(ref[: n + 1, 0])
        np.testing.assert_allclose(steps_m, ours.step_m[j], atol=3e-3, rtol=0)
