"""`make golden`: regenerate the golden CSVs of the real SPLAT! (needs splat).

Run as ``python -m splat.golden --out tests/golden``. The synthetic terrain of the scenarios (both
-olditm and ITWOM), and the relief validation cases west of Greenwich (NW) and south of the equator
(SE) of splat.validation (-olditm). Each CSV holds the links (ENU and as SPLAT! sites), and what the
SPLAT! report said: loss, mode, error number and the two ground elevations.
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
from pathlib import Path

import numpy as np

from splat.geo import EnuFrame
from splat.linkgen import uav_links
from splat.pathloss import LinkLoss, Links, links_from_enu
from splat.splat_runner import SplatModel
from splat.synthetic import DEFAULT_ORIGIN, synthetic_terrain
from splat.terrain import SiteTerrain, Terrain
from splat.validation import CASES

GOLDEN_SEED = 20240
GOLDEN_LINKS = 240
TERRAIN_SEED = 1
RELIEF_LINKS = 200
RELIEF_GOLDEN_CASES = ("NW", "SE")  # a tile west of Greenwich and one south of the equator
COLUMNS = [
    "tx_x_m",
    "tx_y_m",
    "tx_z_m",
    "rx_x_m",
    "rx_y_m",
    "rx_z_m",
    "tx_lat_deg",
    "tx_lonw_deg",
    "tx_agl_m",
    "rx_lat_deg",
    "rx_lonw_deg",
    "rx_agl_m",
    "loss_db",
    "mode",
    "error_number",
    "ground_tx_m",
    "ground_rx_m",
]


def splat_version() -> str:
    """The installed SPLAT! package version (dpkg), or 'unknown'."""
    try:
        out = subprocess.run(["dpkg-query", "-W", "-f=${Version}", "splat"], capture_output=True, text=True)
        return out.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def golden_path(out_dir: Path, model: str) -> Path:
    """File name of the golden CSV for a SPLAT! model ('itm' = -olditm, 'itwom')."""
    return out_dir / f"splat_{model}_synthetic{TERRAIN_SEED}.csv"


def _write_csv(path: Path, comment: str, tx: np.ndarray, rx: np.ndarray, links: Links, res: LinkLoss) -> Path:
    """Write a golden CSV: a comment line, the header, one row per link (temporary name, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        fh.write(f"# {comment}; made by `make golden`\n")
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for i in range(links.size):
            w.writerow(
                [
                    *(repr(float(v)) for v in tx[i]),
                    *(repr(float(v)) for v in rx[i]),
                    repr(float(links.tx_lat_deg[i])),
                    repr(float(links.tx_lonw_deg[i])),
                    repr(float(links.tx_agl_m[i])),
                    repr(float(links.rx_lat_deg[i])),
                    repr(float(links.rx_lonw_deg[i])),
                    repr(float(links.rx_agl_m[i])),
                    f"{res.loss_db[i]:.2f}",
                    int(res.mode[i]),
                    int(res.error[i]),
                    f"{res.ground_tx_m[i]:.2f}",
                    f"{res.ground_rx_m[i]:.2f}",
                ]
            )
    os.replace(tmp, path)
    return path


def _run_splat(terrain: Terrain, frame: EnuFrame, links: Links, model: str) -> LinkLoss:
    """The real SPLAT!'s results for the links (model 'itm' = -olditm, 'itwom')."""
    sm = SplatModel(terrain, frame, model=model)
    try:
        return sm.evaluate_links(links)
    finally:
        sm.close()


def write_golden(out_dir: Path, model: str) -> Path:
    """Run the real SPLAT! on the golden links of the synthetic terrain and write the CSV."""
    frame = EnuFrame(*DEFAULT_ORIGIN)
    terrain = synthetic_terrain(frame, TERRAIN_SEED)
    tx, rx = uav_links(SiteTerrain(terrain, frame), GOLDEN_LINKS, GOLDEN_SEED)
    links = links_from_enu(terrain, frame, tx, rx)
    res = _run_splat(terrain, frame, links, model)
    comment = (
        f"SPLAT! {splat_version()} -{'olditm' if model == 'itm' else 'itwom'}; synthetic terrain seed "
        f"{TERRAIN_SEED} at {DEFAULT_ORIGIN}; links seed {GOLDEN_SEED}"
    )
    return _write_csv(golden_path(out_dir, model), comment, tx, rx, links, res)


def relief_golden_path(out_dir: Path, case: str) -> Path:
    """File name of the golden CSV of a relief validation case (splat.validation.CASES)."""
    return out_dir / f"splat_itm_relief_{case}.csv"


def write_relief_golden(out_dir: Path, case_name: str) -> Path:
    """Run the real SPLAT! -olditm on RELIEF_LINKS links of a relief validation case; write the CSV."""
    case = CASES[case_name]
    terrain = case.terrain()
    tx, rx = case.links(terrain, RELIEF_LINKS)
    links = links_from_enu(terrain, case.frame, tx, rx)
    res = _run_splat(terrain, case.frame, links, "itm")
    comment = (
        f"SPLAT! {splat_version()} -olditm; relief terrain seed {case.terrain_seed} at "
        f"({case.lat0_deg}, {case.lon0_deg}); links seed {case.links_seed} "
        f"(splat.validation case {case.name})"
    )
    return _write_csv(relief_golden_path(out_dir, case.name), comment, tx, rx, links, res)


def read_golden(path: Path) -> dict[str, np.ndarray]:
    """Columns of a golden CSV as float arrays."""
    with path.open() as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    return {c: np.array([float(r[c]) for r in rows]) for c in COLUMNS}


def main(argv: list[str] | None = None) -> int:
    """Regenerate every golden CSV."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("tests/golden"))
    args = ap.parse_args(argv)
    for model in ("itm", "itwom"):
        print(write_golden(args.out, model))
    for case in RELIEF_GOLDEN_CASES:
        print(write_relief_golden(args.out, case))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
