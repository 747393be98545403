"""The `splat` backend: the real SPLAT! 1.4.2 program run on our terrain exported as .sdf tiles.

Each link runs in its own temporary directory (tiles are looked up in the cwd first, so they live in
one shared directory passed with ``-d``), under a timeout, with a ``.lrp`` beside the transmitter's
``.qth``. ``-olditm`` selects Longley-Rice (ITWOM 3.0 otherwise). The report's loss, mode, error
number and the two ground elevations are parsed; any failure raises PropagationError with the
program's output: never a silent number.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from splat.dem_io import write_sdf_tiles
from splat.errors import PropagationError
from splat.geo import EnuFrame
from splat.itm import free_space_loss_db
from splat.pathloss import MODE_FREE_SPACE, WARN_SHORT_LINK, LinkLoss, Links, PathLossModel, RadioParams
from splat.splat_path import DEG2RAD, FEET_PER_METER, MIN_SPLAT_INTERVALS, _sample_points, path_geometry
from splat.terrain import Terrain

SPLAT_BINARY = "splat"
T = TypeVar("T")
FloatArray = NDArray[np.float64]
_LOSS_RE = re.compile(r"(?:Longley-Rice|ITWOM Version [\d.]+) path loss: (-?[\d.]+) dB")
_GROUND_RE = re.compile(r"Ground elevation: (-?[\d.]+) meters AMSL")
_MODE_RE = re.compile(r"Mode of propagation: (.+)")
_ERR_RE = re.compile(r"Longley-Rice model error number: (\d+)")
WARN_SPLAT_UNLOADED_TILE = 0x40000  # SPLAT! read a point of a tile it had not loaded (as -5000 ft)


@dataclass(frozen=True)
class SplatReport:
    """What one SPLAT! point-to-point report says: loss (dB), mode text, error number, grounds (m)."""

    loss_db: float
    mode: str
    error_number: int
    ground_tx_m: float
    ground_rx_m: float


def splat_available(binary: str = SPLAT_BINARY) -> bool:
    """True when the SPLAT! program is on PATH."""
    return shutil.which(binary) is not None


def mode_code(mode: str) -> int:
    """Map SPLAT!'s mode text to 1 line of sight, 2 diffraction dominant, 3 troposcatter dominant."""
    if mode.startswith("Line-Of-Sight"):
        return 1
    return 3 if "Troposcatter" in mode else 2


def parse_report(text: str, where: str) -> SplatReport:
    """Parse a `<tx>-to-<rx>.txt` report; PropagationError naming `where` if a line is missing."""
    loss = _LOSS_RE.search(text)
    grounds = _GROUND_RE.findall(text)
    mode = _MODE_RE.search(text)
    err = _ERR_RE.search(text)
    if loss is None or len(grounds) < 2 or mode is None:
        raise PropagationError(
            f"{where}: SPLAT! report lacks a path-loss, ground or mode line:\n{text[-2000:]}"
        )
    return SplatReport(
        loss_db=float(loss.group(1)),
        mode=mode.group(1).strip(),
        error_number=int(err.group(1)) if err else -1,
        ground_tx_m=float(grounds[0]),
        ground_rx_m=float(grounds[1]),
    )


def reads_unloaded_tile(links: Links, ppd: int) -> NDArray[np.bool_]:
    """True for the links where SPLAT! reads a lattice point from a tile it has not loaded.

    SPLAT! loads the tiles of the floor(lat) × floor(lonW) box of the two sites only. A site or path
    point within half a pixel of that box's north or east edge rounds onto the first row or column
    of the next tile (GetElevation's x or y beyond ippd − 1), which is not loaded; GetElevation then
    returns −5000 ft (−1524 m) instead of the terrain. Our profiles read the true neighbour height, so
    on these links the two may differ; SplatModel flags them with WARN_SPLAT_UNLOADED_TILE.
    """
    geo = path_geometry(links.tx_lat_deg, links.tx_lonw_deg, links.rx_lat_deg, links.rx_lonw_deg, ppd)
    width = int(geo.n_loop.max(initial=1))
    c = np.minimum(np.arange(width, dtype=np.float64)[None, :], (geo.n_loop - 1)[:, None].astype(np.float64))
    lat, lonw = _sample_points(
        links.tx_lat_deg * DEG2RAD,
        links.tx_lonw_deg * DEG2RAD,
        geo.azimuth_rad,
        geo.miles_per_sample[:, None] * c,
    )
    lat = np.column_stack([lat, links.tx_lat_deg, links.rx_lat_deg])
    lonw = np.column_stack([lonw, links.tx_lonw_deg, links.rx_lonw_deg])
    south = np.floor(lat)
    lat_tile = south + (np.rint(ppd * (lat - south)) >= ppd)
    west = np.floor(lonw)
    lon_tile = west - (np.rint(ppd * (west + 1.0 - lonw)) >= ppd)
    site_lat = np.floor(np.column_stack([links.tx_lat_deg, links.rx_lat_deg]))
    site_lon = np.floor(np.column_stack([links.tx_lonw_deg, links.rx_lonw_deg]))
    # LoadTopoData: from the eastern site's floor(lonW) westwards over ReduceAngle(max − min) tiles
    d = np.mod(site_lon[:, 1] - site_lon[:, 0] + 180.0, 360.0) - 180.0
    lon_min = np.where(d < 0.0, site_lon[:, 1], site_lon[:, 0])
    span = np.abs(d)
    off_lat = (lat_tile < site_lat.min(axis=1)[:, None]) | (lat_tile > site_lat.max(axis=1)[:, None])
    off_lon = np.mod(lon_tile - lon_min[:, None], 360.0) > span[:, None]
    out: NDArray[np.bool_] = np.any(off_lat | off_lon, axis=1)
    return out


def write_site(path: Path, name: str, lat_deg: float, lonw_deg: float, agl_m: float) -> None:
    """Write a .qth: name, latitude, longitude West, antenna height above ground in feet."""
    path.write_text(
        f"{name}\n{lat_deg:.10f}\n{lonw_deg:.10f}\n{agl_m * FEET_PER_METER:.6f}\n", encoding="ascii"
    )


def write_lrp(path: Path, p: RadioParams) -> None:
    """Write the transmitter's .lrp in SPLAT!'s order (fractions 0–1)."""
    lines = [p.eps, p.sigma_s_per_m, p.n0, p.f_mhz, p.climate, p.pol, p.situation_frac, p.time_frac]
    path.write_text("\n".join(repr(v) for v in lines) + "\n", encoding="ascii")


class SplatModel(PathLossModel):
    """Run the real SPLAT! on exported tiles of the terrain, in parallel, one link per process."""

    def __init__(
        self,
        terrain: Terrain,
        frame: EnuFrame | None,
        params: RadioParams | None = None,
        *,
        model: str = "itm",
        workers: int | None = None,
        timeout_s: float = 60.0,
        binary: str = SPLAT_BINARY,
    ) -> None:
        super().__init__(terrain, frame, params)
        if model not in ("itm", "itwom"):
            raise ValueError(f"model must be 'itm' or 'itwom', got {model!r}")
        if terrain.ppd not in (1200, 3600):
            raise ValueError(f"SPLAT! reads 1200 or 3600 points per degree, not {terrain.ppd}")
        self.model = model
        self.workers = workers or os.cpu_count() or 1
        self.timeout_s = timeout_s
        self.binary = "splat-hd" if terrain.ppd == 3600 and binary == SPLAT_BINARY else binary
        self._tiles: tempfile.TemporaryDirectory[str] | None = None
        self._tiles_lock = threading.Lock()

    def tile_dir(self) -> Path:
        """The directory of exported .sdf tiles (written on first use, kept for the model's life)."""
        with self._tiles_lock:
            if self._tiles is None:
                tiles = tempfile.TemporaryDirectory(prefix="uavrelay-sdf-")
                lat_min, lat_max, lon_min, lon_max = self.terrain.bounds
                write_sdf_tiles(
                    self.terrain,
                    tiles.name,
                    lat_range_deg=(lat_min, lat_max),
                    lon_range_deg=(lon_min, lon_max),
                    hd=self.terrain.ppd == 3600,
                )
                self._tiles = tiles
            return Path(self._tiles.name)

    def close(self) -> None:
        """Remove the exported tiles."""
        if self._tiles is not None:
            self._tiles.cleanup()
            self._tiles = None

    def _run(
        self,
        tx: tuple[float, float, float],
        rx: tuple[float, float, float],
        read: Callable[[Path, str], T],
        *,
        profile: bool = False,
    ) -> T:
        """Run SPLAT! for one link in a fresh directory and return read(directory, where).

        With ``profile`` the sites are given swapped (``-t rx -r tx``) and ``-p profile.dumb -gpsav``
        keeps the terrain profile SPLAT! plots, which runs from the ``-r`` site to the ``-t`` site:
        the tx → rx path that ITM gets in the unswapped run.
        """
        if not splat_available(self.binary):
            raise PropagationError(
                f"the SPLAT! program '{self.binary}' is not installed (apt-get install splat)"
            )
        tiles = self.tile_dir()
        with tempfile.TemporaryDirectory(prefix="uavrelay-splat-") as work:
            wd = Path(work)
            write_site(wd / "tx.qth", "tx", *tx)
            write_site(wd / "rx.qth", "rx", *rx)
            write_lrp(wd / "tx.lrp", self.params)
            sites = ["-t", "tx.qth", "-r", "rx.qth"]
            if profile:
                write_lrp(wd / "rx.lrp", self.params)
                sites = ["-t", "rx.qth", "-r", "tx.qth", "-p", "profile.dumb", "-gpsav"]
            cmd = [self.binary, *sites, "-d", str(tiles), "-metric"]
            if self.model == "itm":
                cmd.append("-olditm")
            where = f"SPLAT! link tx={tx} rx={rx}"
            try:
                proc = subprocess.run(
                    cmd,
                    cwd=wd,
                    capture_output=True,
                    text=True,
                    timeout=self.timeout_s,
                    stdin=subprocess.DEVNULL,
                    check=False,
                )
            except subprocess.TimeoutExpired as exc:
                raise PropagationError(
                    f"{where}: timed out after {self.timeout_s} s; output:\n{exc.stdout!r}"
                ) from exc
            if proc.returncode != 0:
                output = proc.stdout[-2000:] + proc.stderr[-2000:]
                raise PropagationError(f"{where}: exit {proc.returncode}; output:\n{output}")
            return read(wd, where)

    def run_one(self, tx: tuple[float, float, float], rx: tuple[float, float, float]) -> SplatReport:
        """Run SPLAT! for one link (lat, lon West, AGL m per end) and parse its report."""

        def read(wd: Path, where: str) -> SplatReport:
            report = wd / "tx-to-rx.txt"
            if not report.exists():
                raise PropagationError(f"{where}: exit 0, no report; files: {sorted(os.listdir(wd))}")
            return parse_report(report.read_text(errors="replace"), where)

        return self._run(tx, rx, read)

    def terrain_profile(self, tx: tuple[float, float, float], rx: tuple[float, float, float]) -> FloatArray:
        """SPLAT!'s terrain profile of the tx → rx path: (n, 2) distance from tx (km), ground (m AMSL).

        All n points of SPLAT!'s ReadPath: the regular samples and the exact receiver point, as
        written to gnuplot's ``profile.gp`` (``%f``: 1e-6 km, 1e-6 m).
        """

        def read(wd: Path, where: str) -> FloatArray:
            data = wd / "profile.gp"
            if not data.exists():
                raise PropagationError(f"{where}: no profile.gp written; files: {sorted(os.listdir(wd))}")
            rows = np.loadtxt(data, dtype=np.float64, ndmin=2)
            if rows.shape[1] != 2:
                raise PropagationError(f"{where}: profile.gp has {rows.shape[1]} columns, expected 2")
            return rows

        return self._run(tx, rx, read, profile=True)

    def terrain_profiles(self, links: Links) -> list[FloatArray]:
        """SPLAT!'s tx → rx terrain profile of every link (see terrain_profile), in parallel."""
        self.tile_dir()

        def job(i: int) -> FloatArray:
            return self.terrain_profile(
                (float(links.tx_lat_deg[i]), float(links.tx_lonw_deg[i]), float(links.tx_agl_m[i])),
                (float(links.rx_lat_deg[i]), float(links.rx_lonw_deg[i]), float(links.rx_agl_m[i])),
            )

        with ThreadPoolExecutor(max_workers=self.workers) as pool:
            return list(pool.map(job, range(links.size)))

    def evaluate_links(self, links: Links) -> LinkLoss:
        """Run every link that SPLAT! can handle; shorter ones get free space at the true distance."""
        geo = path_geometry(
            links.tx_lat_deg, links.tx_lonw_deg, links.rx_lat_deg, links.rx_lonw_deg, self.terrain.ppd
        )
        short = geo.n_loop - 2 < MIN_SPLAT_INTERVALS
        B = links.size
        loss = free_space_loss_db(np.maximum(links.distance_m, 1.0), self.params.f_mhz)
        mode = np.full(B, MODE_FREE_SPACE, dtype=np.int64)
        err = np.zeros(B, dtype=np.int64)
        g_tx = np.full(B, np.nan)
        g_rx = np.full(B, np.nan)
        todo = [int(i) for i in np.flatnonzero(~short)]
        self.tile_dir()  # export once, before the workers start

        def job(i: int) -> SplatReport:
            return self.run_one(
                (float(links.tx_lat_deg[i]), float(links.tx_lonw_deg[i]), float(links.tx_agl_m[i])),
                (float(links.rx_lat_deg[i]), float(links.rx_lonw_deg[i]), float(links.rx_agl_m[i])),
            )

        with ThreadPoolExecutor(max_workers=self.workers) as pool:
            for i, rep in zip(todo, pool.map(job, todo), strict=True):
                loss[i] = rep.loss_db
                mode[i] = mode_code(rep.mode)
                err[i] = rep.error_number
                g_tx[i] = rep.ground_tx_m
                g_rx[i] = rep.ground_rx_m
        warn = links.warnings | np.where(short, WARN_SHORT_LINK, 0)
        warn |= np.where(~short & reads_unloaded_tile(links, self.terrain.ppd), WARN_SPLAT_UNLOADED_TILE, 0)
        return LinkLoss(loss_db=loss, mode=mode, warnings=warn, ground_tx_m=g_tx, ground_rx_m=g_rx, error=err)
