"""`uavrelay bench agreement`: the real SPLAT! against the itm backend on relief tiles in every quadrant.

The cases of ``splat.validation`` (NE, NW, SE, SW tiles; paths across the prime meridian, the
equator and the antimeridian), each through the real SPLAT! 1.4.2 ``-olditm`` and our itm on the
very tiles SPLAT! read. Per case and per SPLAT! mode (line of sight, beyond it) one row of |Δ| (dB)
over the links: median, max, and the counts of ITM's error numbers among them. Short links and links
SPLAT! reads on an unloaded tile (its defect, docs/terrain.md) are counted and left out. The same
comparison, with its floors, is the test tests/test_splat_quadrants.py.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from splat.dem_io import load_terrain
from splat.pathloss import WARN_SHORT_LINK, ItmModel, links_from_enu
from splat.splat_runner import WARN_SPLAT_UNLOADED_TILE, SplatModel
from splat.validation import CASES, TILE_BOX_M
from uavrelay.tools.bench.common import summary

N_TILE_LINKS = 200
N_SEAM_LINKS = 120


def _case_rows(name: str, n_links: int) -> list[dict[str, Any]]:
    """The two rows (line of sight, beyond it) of one validation case."""
    case = CASES[name]
    terrain = case.terrain()
    tx, rx = case.links(terrain, n_links)
    sm = SplatModel(terrain, case.frame, workers=2)
    try:
        exported = load_terrain(str(sm.tile_dir()), None)
        links = links_from_enu(exported, case.frame, tx, rx)
        ref = sm.evaluate_links(links)
    finally:
        sm.close()
    ours = ItmModel(exported, case.frame).evaluate_links(links)
    excluded = (ref.warnings & (WARN_SHORT_LINK | WARN_SPLAT_UNLOADED_TILE)) != 0
    diff = np.abs(ours.loss_db - ref.loss_db)
    rows = []
    for group, sel in (("line of sight", ref.mode == 1), ("beyond line of sight", ref.mode > 1)):
        use = sel & ~excluded
        errors = {str(int(k)): int((use & (ref.error == k)).sum()) for k in np.unique(ref.error[use])}
        rows.append(
            summary(
                f"{name}/{group}",
                "abs_diff_db",
                "dB",
                diff[use] if use.any() else [float("nan")],
                links=int(use.sum()),
                excluded=int((sel & excluded).sum()),
                itm_error_numbers=errors,
                lat_deg=case.lat0_deg,
                lon_deg=case.lon0_deg,
            )
        )
    return rows


def run(runs: int = 1, quick: bool = False) -> list[dict[str, Any]]:
    """Rows of every case (quick: the NW case with 24 links). `runs` is unused: the figures are exact."""
    del runs
    names = ["NW"] if quick else list(CASES)
    out: list[dict[str, Any]] = []
    for name in names:
        n = 24 if quick else N_TILE_LINKS if CASES[name].box_m == TILE_BOX_M else N_SEAM_LINKS
        out += _case_rows(name, n)
    return out
