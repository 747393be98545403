"""Seeded synthetic terrain families with hundreds of metres of relief, placed anywhere by an ENU origin.

A family terrain is named by a spec ``family:NAME:SEED`` (``FAMILIES`` lists the names). Heights are
integer metres MSL on the ppd lattice that covers the ENU box ``EXTENT_ENU_M`` around the scenario's
origin, so the same relief can be put on a tile in any lat/lon quadrant. The same spec and origin give
an identical array.

- ``ridges``: ridge-and-valley; parallel ridges 350–500 m above valleys at 250 m, their strike bent by
  low-frequency warping and their crests broken by saddles, so heights vary both E–W and N–S.
- ``canyon``: a plateau near 700 m cut by a meandering canyon 300–450 m deep with two tributaries.
- ``islands``: a coast: hilly mainland on one side, sea (exactly 0) beyond, with steep islands
  150–450 m high offshore.
- ``plateau``: lowland near 150 m and a plateau near 650–750 m bounded by escarpments, with mesas.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from splat.errors import TerrainError
from splat.geo import EnuFrame
from splat.synthetic import lattice_box
from splat.terrain import Terrain

FloatArray = npt.NDArray[np.float64]
Rng = np.random.Generator

FAMILIES = ("ridges", "canyon", "islands", "plateau")
SPEC_PREFIX = "family:"
EXTENT_ENU_M = (-16000.0, 16000.0, -16000.0, 16000.0)  # x_min, x_max, y_min, y_max around the origin


def parse_family_spec(spec: str) -> tuple[str, int]:
    """(family, seed) of a ``family:NAME:SEED`` spec; ValueError naming what is wrong otherwise."""
    parts = spec.split(":")
    if len(parts) != 3 or parts[0] != "family":
        raise ValueError(f"expected family:NAME:SEED, got {spec!r}")
    name, seed = parts[1], parts[2]
    if name not in FAMILIES:
        raise ValueError(f"unknown terrain family {name!r}; expected one of {', '.join(FAMILIES)}")
    if not seed.isdigit():
        raise ValueError(f"expected family:{name}:SEED with an integer SEED >= 0, got {spec!r}")
    return name, int(seed)


def is_family_spec(spec: str) -> bool:
    """Whether a terrain spec names a family terrain (valid or not)."""
    return spec.startswith(SPEC_PREFIX)


def _smoothstep(t: FloatArray) -> FloatArray:
    """Cubic smoothstep of t clipped to [0, 1]."""
    u = np.clip(t, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _waves(
    x: FloatArray, y: FloatArray, rng: Rng, n: int, lam_m: tuple[float, float], amp_m: float
) -> FloatArray:
    """Sum of n plane waves of random direction, wavelength in lam_m and phase; peak |sum| <= amp_m."""
    amps = rng.uniform(0.5, 1.0, n)
    amps *= amp_m / amps.sum()
    lams = rng.uniform(*lam_m, n)
    angles = rng.uniform(0.0, 2.0 * np.pi, n)
    phases = rng.uniform(0.0, 2.0 * np.pi, n)
    out = np.zeros_like(x)
    for a, lam, ang, ph in zip(amps, lams, angles, phases, strict=True):
        out += a * np.sin(2.0 * np.pi / lam * (np.cos(ang) * x + np.sin(ang) * y) + ph)
    return out


def _rough(x: FloatArray, y: FloatArray, rng: Rng, amp_m: float) -> FloatArray:
    """Fractal-like roughness: octaves of plane waves from 4 km down to 500 m, amplitude halving."""
    out = np.zeros_like(x)
    lam, amp = 4000.0, amp_m / 2.0
    for _ in range(4):
        out += _waves(x, y, rng, 5, (0.7 * lam, 1.3 * lam), amp)
        lam, amp = lam / 2.0, amp / 2.0
    return out


def _ridges(x: FloatArray, y: FloatArray, rng: Rng) -> FloatArray:
    """Ridge-and-valley relief (m)."""
    strike = rng.uniform(0.0, np.pi)
    u = -np.sin(strike) * x + np.cos(strike) * y  # across the strike
    v = np.cos(strike) * x + np.sin(strike) * y  # along it
    u = u + _waves(x, y, rng, 4, (5000.0, 9000.0), 900.0)  # bends in the ridges
    lam = rng.uniform(2600.0, 3600.0)
    crest = (0.5 + 0.5 * np.cos(2.0 * np.pi * u / lam)) ** 1.5
    saddles = 0.75 + 0.25 * np.sin(2.0 * np.pi * v / rng.uniform(3000.0, 5000.0) + rng.uniform(0, 6.3))
    amp = rng.uniform(350.0, 500.0)
    return 250.0 + amp * crest * saddles + _rough(x, y, rng, 60.0)


def _canyon_depth(x: FloatArray, y: FloatArray, rng: Rng, width_m: float) -> FloatArray:
    """0…1 depth of one meandering canyon (1 on its floor) through a random point near the origin."""
    ang = rng.uniform(0.0, np.pi)
    cx, cy = rng.uniform(-2000.0, 2000.0, 2)
    u = -np.sin(ang) * (x - cx) + np.cos(ang) * (y - cy)
    v = np.cos(ang) * (x - cx) + np.sin(ang) * (y - cy)
    meander = rng.uniform(500.0, 900.0) * np.sin(
        2.0 * np.pi * v / rng.uniform(4000.0, 7000.0) + rng.uniform(0, 6.3)
    )
    d = np.abs(u - meander) / width_m
    return 1.0 - _smoothstep((d - 0.35) / 0.65)  # flat floor, steep walls


def _canyon(x: FloatArray, y: FloatArray, rng: Rng) -> FloatArray:
    """Plateau cut by a main canyon and two tributaries (m)."""
    top = 700.0 + _waves(x, y, rng, 4, (6000.0, 12000.0), 60.0)
    main = _canyon_depth(x, y, rng, rng.uniform(700.0, 950.0))
    trib = np.maximum(_canyon_depth(x, y, rng, 500.0), _canyon_depth(x, y, rng, 450.0))
    depth = rng.uniform(300.0, 450.0)
    cut = np.maximum(main * depth, trib * 0.6 * depth)
    return top - cut + _rough(x, y, rng, 40.0)


def _islands(x: FloatArray, y: FloatArray, rng: Rng) -> FloatArray:
    """Mainland with hills on one side of a wavy coast, sea beyond with steep islands (m, sea 0)."""
    ang = rng.uniform(0.0, 2.0 * np.pi)  # direction of the sea from the origin
    off = rng.uniform(2500.0, 4000.0)  # the coast's distance from the origin
    s = np.cos(ang) * x + np.sin(ang) * y  # seaward coordinate
    coast = off + _waves(x, y, rng, 4, (4000.0, 9000.0), 1500.0)
    land = _smoothstep((coast - s) / 1500.0)
    hills = 120.0 + 300.0 * (0.5 + 0.5 * _waves(x, y, rng, 5, (2500.0, 5000.0), 1.0))
    h = land * (hills + _rough(x, y, rng, 50.0))
    for _ in range(int(rng.integers(8, 12))):
        d_sea = rng.uniform(1000.0, 9000.0)
        lateral = rng.uniform(-11000.0, 11000.0)
        ix = np.cos(ang) * (off + d_sea) - np.sin(ang) * lateral
        iy = np.sin(ang) * (off + d_sea) + np.cos(ang) * lateral
        r = np.hypot(x - ix, y - iy) / rng.uniform(600.0, 1300.0)
        h = np.maximum(h, rng.uniform(150.0, 450.0) * np.exp(-(r**2)) * (r < 2.2))
    h = h - 15.0  # below 15 m is sea
    return np.where(h > 0.0, h, 0.0)


def _plateau(x: FloatArray, y: FloatArray, rng: Rng) -> FloatArray:
    """Lowland and a plateau bounded by escarpments, with flat-topped mesas on the lowland (m)."""
    low = 150.0 + _waves(x, y, rng, 4, (4000.0, 9000.0), 40.0)
    high = rng.uniform(650.0, 750.0) + _waves(x, y, rng, 3, (6000.0, 12000.0), 40.0)
    ang = rng.uniform(0.0, 2.0 * np.pi)
    edge = rng.uniform(1000.0, 3000.0) + _waves(x, y, rng, 4, (3000.0, 8000.0), 1500.0)
    s = np.cos(ang) * x + np.sin(ang) * y - edge
    h = low + (high - low) * _smoothstep(s / rng.uniform(350.0, 550.0))
    for _ in range(int(rng.integers(3, 6))):
        mx, my = rng.uniform(-9000.0, 9000.0, 2)
        r = np.hypot(x - mx, y - my) / rng.uniform(500.0, 1000.0)
        h = np.maximum(h, low + rng.uniform(200.0, 400.0) * _smoothstep((1.3 - r) / 0.3))
    return h + _rough(x, y, rng, 40.0)


_MAKERS: dict[str, Callable[[FloatArray, FloatArray, Rng], FloatArray]] = {
    "ridges": _ridges,
    "canyon": _canyon,
    "islands": _islands,
    "plateau": _plateau,
}


def family_terrain(
    frame: EnuFrame,
    family: str,
    seed: int,
    *,
    ppd: int = 1200,
    extent_enu_m: tuple[float, float, float, float] = EXTENT_ENU_M,
) -> Terrain:
    """The seeded terrain of a family (integer m MSL, >= 0) on the lattice covering the ENU box."""
    if family not in _MAKERS:
        raise TerrainError(f"unknown terrain family {family!r}; expected one of {', '.join(FAMILIES)}")
    if isinstance(ppd, bool) or int(ppd) != ppd or ppd <= 0:
        raise TerrainError(f"family:{family}:{seed}: ppd must be a positive integer, got {ppd!r}")
    rng = np.random.default_rng([zlib.crc32(family.encode()), int(seed)])
    r_lo, r_hi, c_lo, c_hi = lattice_box(frame, ppd, extent_enu_m)
    lat = np.arange(r_lo, r_hi + 1, dtype=np.float64) / ppd
    lon = np.arange(c_lo, c_hi + 1, dtype=np.float64) / ppd
    x, y = frame.to_enu(lat[:, None], lon[None, :])
    heights = np.rint(np.maximum(_MAKERS[family](x, y, rng), 0.0))
    return Terrain(heights, r_lo / ppd, c_lo / ppd, ppd, f"family:{family}:{seed}")


def terrain_from_family_spec(spec: str, frame: EnuFrame, ppd: int = 1200) -> Terrain:
    """The terrain of a ``family:NAME:SEED`` spec around the frame's origin (TerrainError if bad)."""
    try:
        family, seed = parse_family_spec(spec)
    except ValueError as exc:
        raise TerrainError(str(exc)) from None
    return family_terrain(frame, family, seed, ppd=ppd)
