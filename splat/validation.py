"""Seeded validation cases against SPLAT!: relief terrains in every quadrant and across tile seams.

Each case places :func:`splat.synthetic.relief_terrain` (ridges and valleys of several hundred
metres, varying east–west and north–south) around an origin and draws UAV links in an ENU box about
it: in the four quadrants (N/S × E/W) within one 1° tile, and with the box straddling the prime
meridian, the equator or the antimeridian, so that many paths run between two tiles. Antennas 30–400 m
above ground and links 0.5–6 km long put about a third of the links beyond line of sight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from splat.geo import EnuFrame
from splat.linkgen import uav_links
from splat.synthetic import relief_terrain
from splat.terrain import SiteTerrain, Terrain

FloatArray = NDArray[np.float64]

AGL_M = (30.0, 400.0)
DISTANCE_M = (500.0, 6000.0)
TILE_BOX_M = (0.0, 8000.0, 0.0, 8000.0)  # inside the origin's tile
SEAM_BOX_M = (-4000.0, 4000.0, -4000.0, 4000.0)  # around an origin on a tile seam
MARGIN_M = 1000.0  # terrain beyond the link box


@dataclass(frozen=True)
class ReliefCase:
    """A validation case: ENU origin (deg, east-positive), link box (m), terrain and link seeds."""

    name: str
    lat0_deg: float
    lon0_deg: float
    box_m: tuple[float, float, float, float]
    terrain_seed: int
    links_seed: int

    @property
    def frame(self) -> EnuFrame:
        """The case's ENU frame."""
        return EnuFrame(self.lat0_deg, self.lon0_deg)

    def terrain(self) -> Terrain:
        """The case's relief terrain, covering the link box plus MARGIN_M."""
        x0, x1, y0, y1 = self.box_m
        box = (x0 - MARGIN_M, x1 + MARGIN_M, y0 - MARGIN_M, y1 + MARGIN_M)
        return relief_terrain(self.frame, self.terrain_seed, extent_enu_m=box)

    def links(self, terrain: Terrain, n: int) -> tuple[FloatArray, FloatArray]:
        """n seeded UAV links (tx, rx), each (n, 3) ENU m with z above MSL, over the terrain."""
        site = SiteTerrain(terrain, self.frame)
        return uav_links(site, n, self.links_seed, agl_m=AGL_M, distance_m=DISTANCE_M, box_enu_m=self.box_m)


CASES: dict[str, ReliefCase] = {
    c.name: c
    for c in (
        ReliefCase("NE", 45.30, 6.70, TILE_BOX_M, 11, 101),
        ReliefCase("NW", 39.40, -105.60, TILE_BOX_M, 12, 102),
        ReliefCase("SE", -33.80, 19.40, TILE_BOX_M, 13, 103),
        ReliefCase("SW", -33.40, -70.30, TILE_BOX_M, 14, 104),
        ReliefCase("prime_meridian", 42.70, 0.0, SEAM_BOX_M, 15, 105),
        ReliefCase("equator", 0.0, -77.6, SEAM_BOX_M, 16, 106),
        ReliefCase("antimeridian", -16.80, 180.0, SEAM_BOX_M, 17, 107),
    )
}
