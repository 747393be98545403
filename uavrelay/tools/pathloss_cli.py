"""`uavrelay pathloss`: path losses of the links in a CSV, by the itm or the splat backend."""

from __future__ import annotations

import argparse
import csv
import os
import sys
from pathlib import Path

import numpy as np

from splat.dem_io import load_terrain
from splat.errors import PropagationError, TerrainError
from splat.geo import EnuFrame
from splat.pathloss import ItmModel, LinkLoss, PathLossModel, RadioParams, links_from_enu, links_from_geodetic
from splat.splat_runner import SplatModel
from splat.synthetic import DEFAULT_ORIGIN

ENU_COLUMNS = ("tx_x_m", "tx_y_m", "tx_z_m", "rx_x_m", "rx_y_m", "rx_z_m")
GEO_COLUMNS = ("tx_lat_deg", "tx_lon_deg", "tx_agl_m", "rx_lat_deg", "rx_lon_deg", "rx_agl_m")
OUT_COLUMNS = ("loss_db", "mode", "warnings")


class InputError(ValueError):
    """A malformed links file or argument; the message names the file and line."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The pathloss command's flags (ITM defaults: design.md §6)."""
    d = RadioParams()
    p.add_argument(
        "--terrain", required=True, help=".hgt/.sdf file, a directory of tiles, or synthetic[:SEED]"
    )
    p.add_argument("--links", required=True, type=Path, help="input CSV (ENU or geodetic columns)")
    p.add_argument("--out", required=True, type=Path, help="output CSV: the input plus loss_db,mode,warnings")
    p.add_argument("--backend", choices=("itm", "splat"), default="itm")
    p.add_argument("--model", choices=("itm", "itwom"), default="itm", help="SPLAT!'s model (splat backend)")
    p.add_argument("--origin", help="LAT,LON of the ENU origin (required for ENU links on a file terrain)")
    p.add_argument(
        "--profile", choices=("splat", "full"), default="splat", help="itm backend's terrain profile"
    )
    p.add_argument("--freq-mhz", type=float, default=d.f_mhz)
    p.add_argument("--eps", type=float, default=d.eps, help="relative permittivity of the ground")
    p.add_argument("--sigma-s-per-m", type=float, default=d.sigma_s_per_m, help="ground conductivity, S/m")
    p.add_argument("--n0", type=float, default=d.n0, help="surface refractivity, N-units")
    p.add_argument("--climate", type=int, default=d.climate, choices=range(1, 8))
    p.add_argument("--pol", type=int, default=d.pol, choices=(0, 1), help="0 horizontal, 1 vertical")
    p.add_argument("--situation-frac", type=float, default=d.situation_frac)
    p.add_argument("--time-frac", type=float, default=d.time_frac)


def _origin(text: str | None) -> EnuFrame | None:
    """Parse LAT,LON."""
    if text is None:
        return None
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"--origin: expected LAT,LON in degrees, got {text!r}") from None
    return EnuFrame(lat, lon)


def read_links(path: Path) -> tuple[list[str], list[dict[str, str]], str, np.ndarray]:
    """Read the links CSV: (header, rows, 'enu' | 'geo', values (B, 6)); a bad row names its line."""
    try:
        fh = path.open(newline="")
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    with fh:
        reader = csv.DictReader(fh)
        header = list(reader.fieldnames or [])
        if all(c in header for c in ENU_COLUMNS):
            kind, cols = "enu", ENU_COLUMNS
        elif all(c in header for c in GEO_COLUMNS):
            kind, cols = "geo", GEO_COLUMNS
        else:
            raise InputError(
                f"{path}: line 1: expected columns {','.join(ENU_COLUMNS)} or {','.join(GEO_COLUMNS)}"
            )
        rows, values = [], []
        for row in reader:
            line = reader.line_num
            try:
                vals = [float(row[c]) for c in cols]
            except (TypeError, ValueError):
                bad = next(c for c in cols if not _is_float(row.get(c)))
                raise InputError(
                    f"{path}: line {line}: column {bad} is not a number: {row.get(bad)!r}"
                ) from None
            if not all(np.isfinite(vals)):
                raise InputError(f"{path}: line {line}: values must be finite")
            rows.append(row)
            values.append(vals)
    if not rows:
        raise InputError(f"{path}: no links")
    return header, rows, kind, np.array(values)


def _is_float(v: str | None) -> bool:
    """True if v parses as a float."""
    try:
        float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False
    return True


def write_results(path: Path, header: list[str], rows: list[dict[str, str]], res: LinkLoss) -> None:
    """Write the output CSV whole or not at all (temporary name, then rename)."""
    tmp = path.with_name(f".{path.name}.tmp")
    fields = header + [c for c in OUT_COLUMNS if c not in header]
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for i, row in enumerate(rows):
            w.writerow(
                {
                    **row,
                    "loss_db": f"{res.loss_db[i]:.4f}",
                    "mode": int(res.mode[i]),
                    "warnings": f"0x{int(res.warnings[i]):05x}",
                }
            )
    os.replace(tmp, path)


def run(args: argparse.Namespace) -> int:
    """Execute the pathloss command."""
    frame = _origin(args.origin)
    synthetic = args.terrain.startswith("synthetic")
    if frame is None and synthetic:
        frame = EnuFrame(*DEFAULT_ORIGIN)
    header, rows, kind, v = read_links(args.links)
    if kind == "enu" and frame is None:
        raise InputError(f"{args.links}: ENU columns on a file terrain need --origin LAT,LON")
    terrain = load_terrain(args.terrain, frame)
    params = RadioParams(
        eps=args.eps,
        sigma_s_per_m=args.sigma_s_per_m,
        n0=args.n0,
        f_mhz=args.freq_mhz,
        climate=args.climate,
        pol=args.pol,
        situation_frac=args.situation_frac,
        time_frac=args.time_frac,
    )
    model: PathLossModel
    if args.backend == "itm":
        model = ItmModel(terrain, frame, params, profile=args.profile)
    else:
        model = SplatModel(terrain, frame, params, model=args.model)
    if kind == "enu":
        assert frame is not None
        links = links_from_enu(terrain, frame, v[:, 0:3], v[:, 3:6])
    else:
        links = links_from_geodetic(terrain, v[:, 0], v[:, 1], v[:, 2], v[:, 3], v[:, 4], v[:, 5])
    try:
        res = model.evaluate_links(links)
    finally:
        if isinstance(model, SplatModel):
            model.close()
    write_results(args.out, header, rows, res)
    print(f"{len(rows)} links → {args.out} ({args.backend})", file=sys.stderr)
    return 0


def main(args: argparse.Namespace) -> int:
    """Run, turning bad input into one error line and exit status 2."""
    try:
        return run(args)
    except (InputError, TerrainError, PropagationError, ValueError) as exc:
        print(f"uavrelay pathloss: error: {exc}", file=sys.stderr)
        return 2
