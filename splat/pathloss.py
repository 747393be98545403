"""Path loss between antenna positions: one interface, `itm` (in-process) and `splat` (real binary) backends.

``PathLossModel.loss_db(tx_enu_m, rx_enu_m)`` takes (B, 3) arrays of ENU positions (z above mean sea
level) and returns (B,) losses in dB. Positions become SPLAT! sites (latitude, longitude West,
antenna height above the nearest-lattice ground) exactly as a ``.qth`` file states them, so both
backends see the same links. Antennas below ``MIN_AGL_M`` are raised to it and flagged.
"""

from __future__ import annotations

import itertools
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from splat.geo import EnuFrame
from splat.itm import ProfileChunks, free_space_loss_db, point_to_point
from splat.splat_path import (
    METERS_PER_MILE,
    MIN_SPLAT_INTERVALS,
    canonical_sites,
    full_profiles,
    lattice_heights_m,
    path_geometry,
    splat_profiles,
)
from splat.terrain import Terrain

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

MIN_AGL_M = 0.5  # ITM's lowest antenna height
WARN_AGL_RAISED = 0x10000  # an antenna below MIN_AGL_M was raised to it
WARN_SHORT_LINK = 0x20000  # too short for a terrain profile: free-space loss at the true distance
MODE_FREE_SPACE = 0
CHUNK_FIXED_SAMPLES = 20000  # a profile chunk's fixed cost, in padded profile samples (2 ms / 0.11 µs)
CHUNK_MAX_LINKS = 4096  # links per chunk at most (memory)
CHUNK_GRID = 64  # chunk boundaries on a grid of at most this many steps over the batch (its cost ∝ grid²)


def chunk_bounds(
    n_sorted: IntArray,
    fixed_samples: float = CHUNK_FIXED_SAMPLES,
    max_links: int = CHUNK_MAX_LINKS,
    grid: int = CHUNK_GRID,
) -> list[int]:
    """Chunk boundaries [0, …, B] over links sorted by profile length `n_sorted` (B,), ascending.

    A chunk's profiles are padded to its longest, so it costs about `fixed_samples` (its NumPy calls)
    plus its links × its longest profile, in profile samples; the boundaries minimise the sum over
    chunks (a shortest path over boundary points every min(ceil(B / grid), max_links) links), each
    chunk at most `max_links` links. Measured on a 2-core AMD EPYC (a least-squares fit over chunks of equal
    profiles): about 2 ms a call, 1.6 µs a link and 0.11 µs a padded sample.
    Every chunk holds at least one link; B = 0 gives [0].
    """
    size = int(n_sorted.shape[0])
    if size == 0:
        return [0]
    if size * float(n_sorted[-1]) <= fixed_samples and size <= max_links:
        return [0, size]  # padding it all costs less than one more chunk
    step = max(1, min(-(-size // grid), max_links))  # a finer grid where max_links is below a step
    pts = np.unique(np.r_[np.arange(0, size, step), size])  # boundary candidates, 0 … B
    longest = np.asarray(n_sorted, dtype=np.float64)[pts[1:] - 1]  # a chunk ending at pts[j]: its longest
    span = max_links // step  # a chunk spans at most this many grid steps (≥ 1)
    best = np.full(len(pts), np.inf)
    best[0] = 0.0
    prev = np.zeros(len(pts), dtype=np.int64)
    for j in range(1, len(pts)):
        i = np.arange(max(0, j - span), j)
        cost = best[i] + fixed_samples + (pts[j] - pts[i]) * longest[j - 1]
        k = int(np.argmin(cost))
        best[j], prev[j] = cost[k], i[k]
    out = [len(pts) - 1]
    while out[-1] != 0:
        out.append(int(prev[out[-1]]))
    return [int(pts[j]) for j in reversed(out)]


@dataclass(frozen=True)
class RadioParams:
    """Longley-Rice parameters (design.md §6 defaults, SPLAT!'s .lrp order); fractions are 0–1."""

    eps: float = 15.0
    sigma_s_per_m: float = 0.005
    n0: float = 301.0
    f_mhz: float = 2400.0
    climate: int = 5
    pol: int = 1
    situation_frac: float = 0.5
    time_frac: float = 0.5


@dataclass(frozen=True)
class Links:
    """B links as SPLAT! sites: latitude (deg N), longitude (deg West), antenna height above ground (m)."""

    tx_lat_deg: FloatArray
    tx_lonw_deg: FloatArray
    tx_agl_m: FloatArray
    rx_lat_deg: FloatArray
    rx_lonw_deg: FloatArray
    rx_agl_m: FloatArray
    distance_m: FloatArray  # straight-line antenna-to-antenna distance, for free-space fallbacks
    warnings: IntArray
    ground_tx_m: FloatArray  # SPLAT!'s ground elevation at each site (nearest lattice), m
    ground_rx_m: FloatArray

    @property
    def size(self) -> int:
        """Number of links."""
        return int(self.tx_lat_deg.shape[0])

    def subset(self, idx: IntArray) -> Links:
        """The links at the given indices."""
        return Links(**{f: getattr(self, f)[idx] for f in self.__dataclass_fields__})


@dataclass(frozen=True)
class LinkLoss:
    """Per-link result: loss (dB), mode (0 = free space), warnings, error code, site ground heights (m).

    ``error`` is the ItmError code for the `itm` backend and SPLAT!'s "model error number" for `splat`.
    """

    loss_db: FloatArray
    mode: IntArray
    warnings: IntArray
    ground_tx_m: FloatArray
    ground_rx_m: FloatArray
    error: IntArray


def _rows(a: ArrayLike, name: str) -> FloatArray:
    """Check a (B, 3) position array."""
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 1 and arr.shape == (3,):
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: expected positions of shape (B, 3) in ENU metres, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: positions must be finite")
    return arr


def _stacked_links(
    lat_c: FloatArray, lonw_c: FloatArray, agl_m: FloatArray, distance_m: FloatArray, ground_m: FloatArray
) -> Links:
    """Links from stacked [tx; rx] canonical sites (2B,), AGL and ground heights, raising low antennas."""
    B = lat_c.shape[0] // 2
    raised = agl_m < MIN_AGL_M
    agl = np.maximum(agl_m, MIN_AGL_M)
    return Links(
        tx_lat_deg=lat_c[:B],
        tx_lonw_deg=lonw_c[:B],
        tx_agl_m=agl[:B],
        rx_lat_deg=lat_c[B:],
        rx_lonw_deg=lonw_c[B:],
        rx_agl_m=agl[B:],
        distance_m=distance_m,
        warnings=np.where(raised[:B] | raised[B:], WARN_AGL_RAISED, 0).astype(np.int64),
        ground_tx_m=ground_m[:B],
        ground_rx_m=ground_m[B:],
    )


def links_from_enu(terrain: Terrain, frame: EnuFrame, tx_enu_m: ArrayLike, rx_enu_m: ArrayLike) -> Links:
    """Convert ENU antenna positions (B, 3), z above MSL, to SPLAT! sites over the terrain."""
    tx = _rows(tx_enu_m, "tx_enu_m")
    rx = _rows(rx_enu_m, "rx_enu_m")
    if tx.shape != rx.shape:
        raise ValueError(f"tx and rx batches differ: {tx.shape} vs {rx.shape}")
    lat, lon = frame.to_geodetic(np.concatenate([tx[:, 0], rx[:, 0]]), np.concatenate([tx[:, 1], rx[:, 1]]))
    terrain.nearest_index(lat, lon)  # raises TerrainError for a site off the data
    lat_c, lonw_c = canonical_sites(lat, lon)
    ground = lattice_heights_m(terrain, lat_c, lonw_c)
    agl = np.concatenate([tx[:, 2], rx[:, 2]]) - ground
    return _stacked_links(lat_c, lonw_c, agl, np.linalg.norm(rx - tx, axis=1), ground)


def links_from_geodetic(
    terrain: Terrain,
    tx_lat_deg: ArrayLike,
    tx_lon_deg: ArrayLike,
    tx_agl_m: ArrayLike,
    rx_lat_deg: ArrayLike,
    rx_lon_deg: ArrayLike,
    rx_agl_m: ArrayLike,
) -> Links:
    """Links from geodetic sites (east-positive longitude, antenna height above ground in metres)."""
    lat = np.concatenate([np.atleast_1d(np.asarray(v, float)) for v in (tx_lat_deg, rx_lat_deg)])
    lon = np.concatenate([np.atleast_1d(np.asarray(v, float)) for v in (tx_lon_deg, rx_lon_deg)])
    B = lat.shape[0] // 2
    terrain.nearest_index(lat, lon)
    lat_c, lonw_c = canonical_sites(lat, lon)
    agl = np.concatenate([np.broadcast_to(np.asarray(v, float), (B,)) for v in (tx_agl_m, rx_agl_m)])
    ground = lattice_heights_m(terrain, lat_c, lonw_c)
    geo = path_geometry(lat_c[:B], lonw_c[:B], lat_c[B:], lonw_c[B:], terrain.ppd)
    amsl = ground + np.maximum(agl, MIN_AGL_M)
    dist = np.hypot(geo.total_mi * METERS_PER_MILE, amsl[B:] - amsl[:B])
    return _stacked_links(lat_c, lonw_c, agl, dist, ground)


class PathLossModel(ABC):
    """A propagation backend over one terrain: losses for batches of links."""

    def __init__(self, terrain: Terrain, frame: EnuFrame | None, params: RadioParams | None = None) -> None:
        self.terrain = terrain
        self.frame = frame
        self.params = params or RadioParams()

    @abstractmethod
    def evaluate_links(self, links: Links) -> LinkLoss:
        """Losses of links already expressed as SPLAT! sites."""

    def evaluate(self, tx_enu_m: ArrayLike, rx_enu_m: ArrayLike) -> LinkLoss:
        """Losses from ENU positions (B, 3), transmitter first (the profile runs tx → rx)."""
        if self.frame is None:
            raise ValueError("this model has no ENU frame: give the scenario origin")
        return self.evaluate_links(links_from_enu(self.terrain, self.frame, tx_enu_m, rx_enu_m))

    def loss_db(self, tx_enu_m: ArrayLike, rx_enu_m: ArrayLike) -> FloatArray:
        """Path loss (B,) in dB from ENU positions (B, 3)."""
        return self.evaluate(tx_enu_m, rx_enu_m).loss_db


class ItmModel(PathLossModel):
    """In-process Longley-Rice on SPLAT!-compatible (default) or full terrain profiles."""

    def __init__(
        self,
        terrain: Terrain,
        frame: EnuFrame | None,
        params: RadioParams | None = None,
        *,
        profile: str = "splat",
    ) -> None:
        super().__init__(terrain, frame, params)
        if profile not in ("splat", "full"):
            raise ValueError(f"profile must be 'splat' or 'full', got {profile!r}")
        self.profile = profile

    def evaluate_links(self, links: Links) -> LinkLoss:
        """ITM point-to-point (mdvar 12, as SPLAT! -olditm) on each link's profile.

        Links are sorted by profile length and their profiles built and analysed in chunks, so the
        padded profile matrices stay close to the real work; the rest runs on the whole batch.
        """
        t = self.terrain
        geo = path_geometry(links.tx_lat_deg, links.tx_lonw_deg, links.rx_lat_deg, links.rx_lonw_deg, t.ppd)
        B = links.size
        order = np.argsort(geo.n_loop, kind="stable")
        bounds = chunk_bounds(geo.n_loop[order])
        sorted_links = links.subset(order)
        sorted_geo = geo.take(order)
        build = splat_profiles if self.profile == "splat" else full_profiles
        chunks = []
        whole = len(bounds) == 2
        for lo, hi in itertools.pairwise(bounds):
            idx = np.arange(lo, hi)
            sub = sorted_links if whole else sorted_links.subset(idx)
            sub_geo = sorted_geo if whole else sorted_geo.take(idx)
            chunks.append(build(t, sub.tx_lat_deg, sub.tx_lonw_deg, sub.rx_lat_deg, sub.rx_lonw_deg, sub_geo))
        p = self.params
        res = point_to_point(
            ProfileChunks(tuple(chunks)),
            sorted_links.tx_agl_m,
            sorted_links.rx_agl_m,
            climate=p.climate,
            n0=p.n0,
            f_mhz=p.f_mhz,
            pol=p.pol,
            eps=p.eps,
            sigma=p.sigma_s_per_m,
            mdvar=12,
            time_pct=100.0 * p.time_frac,
            location_pct=50.0,
            situation_pct=100.0 * p.situation_frac,
        )
        n_itm = np.concatenate([c.n for c in chunks])
        short = n_itm < MIN_SPLAT_INTERVALS
        fs = free_space_loss_db(np.maximum(sorted_links.distance_m, 1.0), p.f_mhz)
        inv = np.empty(B, dtype=np.int64)
        inv[order] = np.arange(B)
        return LinkLoss(
            loss_db=np.where(short, fs, res.loss_db)[inv],
            mode=np.where(short, MODE_FREE_SPACE, res.mode)[inv],
            warnings=links.warnings | np.where(short, WARN_SHORT_LINK, res.warnings)[inv],
            ground_tx_m=links.ground_tx_m,
            ground_rx_m=links.ground_rx_m,
            error=np.where(short, 0, res.error)[inv],
        )


__all__ = [
    "ItmModel",
    "LinkLoss",
    "Links",
    "PathLossModel",
    "RadioParams",
    "links_from_enu",
    "links_from_geodetic",
]
