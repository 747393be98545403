"""`make golden`: regenerate the golden CSVs of the real SPLAT! on the synthetic terrain (needs splat).

Run as ``python -m splat.golden --out tests/golden``. Each CSV holds the links (ENU and as SPLAT!
sites), and what the SPLAT! report said: loss, mode, error number and the two ground elevations.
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
from splat.pathloss import links_from_enu
from splat.splat_runner import SplatModel
from splat.synthetic import DEFAULT_ORIGIN, synthetic_terrain
from splat.terrain import SiteTerrain

GOLDEN_SEED = 20240
GOLDEN_LINKS = 240
TERRAIN_SEED = 1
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


def write_golden(out_dir: Path, model: str) -> Path:
    """Run the real SPLAT! on the golden links and write the CSV (temporary name, then rename)."""
    frame = EnuFrame(*DEFAULT_ORIGIN)
    terrain = synthetic_terrain(frame, TERRAIN_SEED)
    tx, rx = uav_links(SiteTerrain(terrain, frame), GOLDEN_LINKS, GOLDEN_SEED)
    links = links_from_enu(terrain, frame, tx, rx)
    sm = SplatModel(terrain, frame, model=model)
    try:
        res = sm.evaluate_links(links)
    finally:
        sm.close()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = golden_path(out_dir, model)
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        fh.write(
            f"# SPLAT! {splat_version()} -{'olditm' if model == 'itm' else 'itwom'}; synthetic terrain seed "
            f"{TERRAIN_SEED} at {DEFAULT_ORIGIN}; links seed {GOLDEN_SEED}; made by `make golden`\n"
        )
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
