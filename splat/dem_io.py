"""DEM file I/O: SRTM .hgt and SPLAT! .sdf readers, SPLAT! .sdf tile export, and load_terrain(spec)."""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from splat.errors import TerrainError
from splat.families import is_family_spec, terrain_from_family_spec
from splat.geo import EnuFrame
from splat.synthetic import synthetic_terrain
from splat.terrain import Terrain

HGT_VOID = -32768
_HGT_SIZES = {1201: 1200, 3601: 3600}  # samples per side -> points per degree
_HGT_NAME = re.compile(r"^([NS])(\d{2})([EW])(\d{3})\.hgt$", re.IGNORECASE)
_SDF_NAME = re.compile(r"^(-?\d+):(-?\d+):(\d+):(\d+)(-hd)?\.sdf$")
_SDF_IPPD = {False: 1200, True: 3600}
_SDF_INT_RANGE = (-32768, 32767)  # SPLAT! stores heights as C short


def _lon_east_from_west(lon_west_deg: int) -> int:
    """East-positive longitude in [-180, 180) of a west-positive integer longitude."""
    return (360 - lon_west_deg + 180) % 360 - 180


def sdf_tile_name(lat_south_deg: int, lon_west_edge_east_deg: int, *, hd: bool = False) -> str:
    """SPLAT! name of the 1°×1° tile with south-west corner (lat, lon east), e.g. 63:64:349:350.sdf."""
    max_west = (360 - lon_west_edge_east_deg) % 360
    min_west = (max_west - 1) % 360
    return f"{lat_south_deg}:{lat_south_deg + 1}:{min_west}:{max_west}{'-hd' if hd else ''}.sdf"


def read_hgt(path: str | os.PathLike[str], *, void_fill_m: float | None = None) -> Terrain:
    """Read an SRTM .hgt tile (big-endian int16, 1201² or 3601², row 0 north) as a south→north Terrain."""
    p = Path(path)
    m = _HGT_NAME.match(p.name)
    if m is None:
        raise TerrainError(f"{p}: not an SRTM tile name; expected like N63E010.hgt or S05W071.hgt")
    lat_s = int(m.group(2)) * (1 if m.group(1).upper() == "N" else -1)
    lon_w = int(m.group(4)) * (1 if m.group(3).upper() == "E" else -1)
    if not (-90 <= lat_s < 90 and -180 <= lon_w < 180):
        raise TerrainError(f"{p}: tile corner lat {lat_s}, lon {lon_w} out of range")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise TerrainError(f"{p}: cannot read ({exc})") from exc
    n_side = next((n for n in _HGT_SIZES if len(raw) == 2 * n * n), None)
    if n_side is None:
        expected = " or ".join(f"{2 * n * n} bytes ({n}x{n} int16)" for n in _HGT_SIZES)
        raise TerrainError(f"{p}: size {len(raw)} bytes is not an SRTM tile; expected {expected}")
    data = np.frombuffer(raw, dtype=">i2").reshape(n_side, n_side)[::-1, :]
    heights = data.astype(np.float64)
    voids = data == HGT_VOID
    if np.any(voids):
        if void_fill_m is None:
            r, c = np.argwhere(voids)[0]
            raise TerrainError(
                f"{p}: {int(voids.sum())} void samples (-32768), first at "
                f"lat {lat_s + r / _HGT_SIZES[n_side]:.6f}, lon {lon_w + c / _HGT_SIZES[n_side]:.6f}; "
                "pass void_fill_m to fill them"
            )
        heights[voids] = float(void_fill_m)
    return Terrain(heights, float(lat_s), float(lon_w), _HGT_SIZES[n_side], p.name)


def read_sdf(path: str | os.PathLike[str]) -> Terrain:
    """Read a SPLAT! .sdf tile (4 header lines, ippd² heights, lat S→N outer, lon E→W inner) as a Terrain."""
    p = Path(path)
    m = _SDF_NAME.match(p.name)
    if m is None:
        raise TerrainError(
            f"{p}: not a SPLAT! tile name; expected <min_north>:<max_north>:<min_west>:<max_west>.sdf"
        )
    min_north, max_north, min_west, max_west = (int(m.group(i)) for i in range(1, 5))
    hd = m.group(5) is not None
    ippd = _SDF_IPPD[hd]
    if max_north != min_north + 1 or max_west != (min_west + 1) % 360 or not -90 <= min_north < 90:
        raise TerrainError(f"{p}: tile name does not describe a 1°×1° tile")
    try:
        tokens = p.read_bytes().split()
    except OSError as exc:
        raise TerrainError(f"{p}: cannot read ({exc})") from exc
    expected = 4 + ippd * ippd
    if len(tokens) != expected:
        what = "truncated" if len(tokens) < expected else "too long"
        raise TerrainError(
            f"{p}: {what}: found {len(tokens)} lines, expected {expected} "
            f"(4 header lines + {ippd}x{ippd} heights)"
        )
    try:
        values = np.array(tokens, dtype=np.int64)
    except ValueError as exc:
        raise TerrainError(f"{p}: non-integer value in tile ({exc})") from exc
    header = [int(v) for v in values[:4]]
    if header != [max_west, min_north, min_west, max_north]:
        raise TerrainError(
            f"{p}: header {header} does not match the name; expected "
            f"max_west, min_north, min_west, max_north = {[max_west, min_north, min_west, max_north]}"
        )
    # file (x, y): lat = min_north + x/ippd, lonW = max_west - (ippd-1-y)/ippd  ->  column c = ippd-1-y
    grid = values[4:].reshape(ippd, ippd)[:, ::-1].astype(np.float64)
    return Terrain(grid, float(min_north), float(_lon_east_from_west(max_west)), ippd, p.name)


def _tile_range(lo_deg: float, hi_deg: float, half_px_deg: float, what: str) -> range:
    """Integer tile corners covering [lo, hi] plus the half pixel SPLAT! reads from the next tile."""
    if not (math.isfinite(lo_deg) and math.isfinite(hi_deg)) or hi_deg < lo_deg:
        raise TerrainError(f"write_sdf_tiles: bad {what} range ({lo_deg}, {hi_deg})")
    return range(math.floor(lo_deg), math.floor(hi_deg + half_px_deg) + 1)


def write_sdf_tiles(
    terrain: Terrain,
    out_dir: str | os.PathLike[str],
    *,
    lat_range_deg: tuple[float, float],
    lon_range_deg: tuple[float, float],
    hd: bool = False,
) -> list[Path]:
    """Write every SPLAT! 1°×1° .sdf tile covering the lat/lon box (east-positive degrees); returns the paths.

    Each tile point takes the terrain's nearest lattice value; points beyond the data repeat the nearest
    edge value (indices clamped, never 0-filled). Heights must already be integers (m), since SPLAT! reads
    integers: a non-integer terrain raises TerrainError. Tiles within half a pixel of the box's north/east
    edge are included because SPLAT! reads those points from the neighbour tile. Each file is written to a
    temporary name and renamed. A box past 180° E (a terrain running on across the antimeridian)
    gives the tiles SPLAT! names there (lon West 179…180 and so on).
    """
    h = terrain.heights_m
    if not np.array_equal(h, np.rint(h)):
        r, c = np.argwhere(h != np.rint(h))[0]
        raise TerrainError(
            f"{terrain.source}: heights must be integer metres for an exact .sdf export; "
            f"row {r}, column {c} is {h[r, c]}"
        )
    if h.min() < _SDF_INT_RANGE[0] or h.max() > _SDF_INT_RANGE[1]:
        raise TerrainError(
            f"{terrain.source}: heights {h.min()}..{h.max()} do not fit SPLAT!'s 16-bit integers"
        )
    ippd = _SDF_IPPD[bool(hd)]
    half_px = 0.5 / ippd
    lat_tiles = _tile_range(lat_range_deg[0], lat_range_deg[1], half_px, "latitude")
    lon_tiles = _tile_range(lon_range_deg[0], lon_range_deg[1], half_px, "longitude")
    n_rows, n_cols = terrain.shape
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    k = np.arange(ippd, dtype=np.float64)
    written: list[Path] = []
    for lat_s in lat_tiles:
        if not -90 <= lat_s < 90:
            raise TerrainError(f"write_sdf_tiles: tile latitude {lat_s} out of range")
        rows = np.clip(np.rint((lat_s + k / ippd - terrain.lat0_deg) * terrain.ppd), 0, n_rows - 1).astype(
            np.intp
        )
        for lon_e in lon_tiles:
            # file column y holds lon_east = lon_e + (ippd-1-y)/ippd (east → west)
            lon_pts = lon_e + (ippd - 1 - k) / ippd
            cols = np.clip(np.rint((lon_pts - terrain.lon0_deg) * terrain.ppd), 0, n_cols - 1).astype(np.intp)
            block = h[np.ix_(rows, cols)].astype(np.int64)
            name = sdf_tile_name(lat_s, lon_e, hd=hd)
            max_west = (360 - lon_e) % 360
            header = [max_west, lat_s, (max_west - 1) % 360, lat_s + 1]
            text = "\n".join(map(str, header + block.ravel().tolist())) + "\n"
            final = out / name
            tmp = out / f".{name}.tmp"
            tmp.write_text(text, encoding="ascii")
            os.replace(tmp, final)
            written.append(final)
    return written


def mosaic(tiles: Sequence[Terrain], source: str) -> Terrain:
    """Join tiles of one ppd, aligned to whole lattice steps, into one rectangular Terrain (no gaps).

    Tiles more than 180° apart in longitude are taken to straddle the antimeridian: the lattice then
    runs east past 180° E (longitudes up to 360), which every lookup of the Terrain and splat_path
    accepts.
    """
    if not tiles:
        raise TerrainError(f"{source}: no terrain tiles found")
    ppds = sorted({t.ppd for t in tiles})
    if len(ppds) != 1:
        raise TerrainError(f"{source}: tiles of different resolutions (ppd {ppds}); use one ppd")
    ppd = ppds[0]
    offsets = []
    for t in tiles:
        r0, c0 = t.lat0_deg * ppd, t.lon0_deg * ppd
        if abs(r0 - round(r0)) > 1e-6 or abs(c0 - round(c0)) > 1e-6:
            raise TerrainError(f"{source}: tile {t.source} is not aligned to the 1/{ppd} degree lattice")
        offsets.append((round(r0), round(c0)))
    if max(o[1] for o in offsets) - min(o[1] for o in offsets) > 180 * ppd:
        # tiles on both sides of the antimeridian: the western ones continue east of 180° E
        offsets = [(r0, c0 + 360 * ppd if c0 < 0 else c0) for r0, c0 in offsets]
    r_min = min(o[0] for o in offsets)
    c_min = min(o[1] for o in offsets)
    r_max = max(o[0] + t.shape[0] for o, t in zip(offsets, tiles, strict=True))
    c_max = max(o[1] + t.shape[1] for o, t in zip(offsets, tiles, strict=True))
    grid = np.full((r_max - r_min, c_max - c_min), np.nan)
    for (r0, c0), t in zip(offsets, tiles, strict=True):
        grid[r0 - r_min : r0 - r_min + t.shape[0], c0 - c_min : c0 - c_min + t.shape[1]] = t.heights_m
    if np.isnan(grid).any():
        r, c = np.argwhere(np.isnan(grid))[0]
        raise TerrainError(
            f"{source}: tiles do not cover a full rectangle; no data at lat {(r_min + r) / ppd:.6f}, "
            f"lon {(c_min + c) / ppd:.6f} (a tile is missing)"
        )
    return Terrain(grid, r_min / ppd, c_min / ppd, ppd, source)


def _read_any(path: Path) -> Terrain:
    """Read one .hgt or .sdf file by its suffix."""
    suffix = path.suffix.lower()
    if suffix == ".hgt":
        return read_hgt(path)
    if suffix == ".sdf":
        return read_sdf(path)
    raise TerrainError(f"{path}: unknown terrain file type; expected .hgt or .sdf")


def _file_bounds(path: Path) -> tuple[float, float, float, float]:
    """Lattice bounds (lat_min, lat_max, lon_min, lon_max) of one tile from its name (and .hgt size)."""
    suffix = path.suffix.lower()
    if suffix == ".hgt":
        m = _HGT_NAME.match(path.name)
        n_side = next((n for n in _HGT_SIZES if path.stat().st_size == 2 * n * n), None)
        if m is None or n_side is None:
            return read_hgt(path).bounds  # raises the reader's own error
        lat_s = int(m.group(2)) * (1 if m.group(1).upper() == "N" else -1)
        lon_w = int(m.group(4)) * (1 if m.group(3).upper() == "E" else -1)
        span = (n_side - 1) / _HGT_SIZES[n_side]
        return (float(lat_s), lat_s + span, float(lon_w), lon_w + span)
    if suffix == ".sdf":
        m = _SDF_NAME.match(path.name)
        if m is None:
            return read_sdf(path).bounds
        ippd = _SDF_IPPD[m.group(5) is not None]
        lat_s, lon_e = int(m.group(1)), _lon_east_from_west(int(m.group(4)))
        span = (ippd - 1) / ippd
        return (float(lat_s), lat_s + span, float(lon_e), lon_e + span)
    raise TerrainError(f"{path}: unknown terrain file type; expected .hgt or .sdf")


def _tile_files(path: Path) -> list[Path]:
    """The .hgt/.sdf tiles of a directory, sorted by name; TerrainError if it holds none."""
    files = sorted(
        f
        for f in path.iterdir()
        if f.is_file() and not f.name.startswith(".") and f.suffix.lower() in (".hgt", ".sdf")
    )
    if not files:
        raise TerrainError(f"{path}: directory holds no .hgt or .sdf tiles")
    return files


def terrain_bounds(spec: str) -> tuple[float, float, float, float]:
    """(lat_min, lat_max, lon_min, lon_max) of what load_terrain(spec) gives, from names and sizes only.

    For a .hgt/.sdf file or a directory of tiles (their bounding box, continued past 180° E as in
    mosaic); it reads no heights, so a bad file may still fail at load. TerrainError if missing.
    """
    path = Path(spec)
    if path.is_dir():
        files = _tile_files(path)
        boxes = [_file_bounds(f) for f in files]
        if max(b[2] for b in boxes) - min(b[2] for b in boxes) > 180.0:
            boxes = [(a, b, c + 360.0, d + 360.0) if c < 0 else (a, b, c, d) for a, b, c, d in boxes]
        return (
            min(b[0] for b in boxes),
            max(b[1] for b in boxes),
            min(b[2] for b in boxes),
            max(b[3] for b in boxes),
        )
    if not path.exists():
        raise TerrainError(f"{spec}: no such terrain file or directory (or use synthetic[:SEED])")
    return _file_bounds(path)


def load_terrain(spec: str, frame: EnuFrame | None) -> Terrain:
    """Terrain from a spec: .hgt/.sdf file, tile directory (mosaic), synthetic[:SEED] or family:NAME:SEED."""
    if spec == "synthetic" or spec.startswith("synthetic:"):
        seed_text = spec.partition(":")[2] or "1"
        try:
            seed = int(seed_text)
        except ValueError:
            raise TerrainError(f"{spec}: synthetic seed must be an integer, got {seed_text!r}") from None
        if frame is None:
            raise TerrainError(f"{spec}: synthetic terrain needs an ENU frame (the scenario origin)")
        return synthetic_terrain(frame, seed)
    if is_family_spec(spec):
        if frame is None:
            raise TerrainError(f"{spec}: a family terrain needs an ENU frame (the scenario origin)")
        return terrain_from_family_spec(spec, frame)
    path = Path(spec)
    if path.is_dir():
        files = _tile_files(path)
        return mosaic([_read_any(f) for f in files], str(path))
    if not path.exists():
        raise TerrainError(f"{spec}: no such terrain file or directory (or use synthetic[:SEED])")
    return _read_any(path)


def terrain_from_array(
    heights_m: npt.ArrayLike, lat0_deg: float, lon0_deg: float, ppd: int, source: str = "array"
) -> Terrain:
    """Terrain from a plain (n_rows, n_cols) array of heights in metres, row 0 south, column 0 west."""
    return Terrain(np.asarray(heights_m, dtype=np.float64), lat0_deg, lon0_deg, ppd, source)
