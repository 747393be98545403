"""`uavrelay pathloss`: CSV in, CSV out, clear errors; ENU and geodetic inputs agree."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from conftest import require_splat

from splat.dem_io import write_sdf_tiles
from splat.geo import EnuFrame
from splat.terrain import Terrain
from uavrelay.tools.cli import main

ENU_ROWS = [
    "tx_x_m,tx_y_m,tx_z_m,rx_x_m,rx_y_m,rx_z_m,label",
    "6000,1000,150,5500,1500,300,base-uav1",
    "5500,1500,300,5000,6000,10,uav1-t2",
    "1000,2000,400,3000,2500,350,uav-uav",
]


def _write(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n")
    return path


def _read(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_enu_links_on_synthetic_terrain(tmp_path: Path) -> None:
    out = tmp_path / "out.csv"
    links = _write(tmp_path / "in.csv", ENU_ROWS)
    assert main(["pathloss", "--terrain", "synthetic:1", "--links", str(links), "--out", str(out)]) == 0
    rows = _read(out)
    assert [r["label"] for r in rows] == ["base-uav1", "uav1-t2", "uav-uav"]
    losses = [float(r["loss_db"]) for r in rows]
    assert all(60 < v < 260 for v in losses)
    assert losses[1] > losses[0] + 40  # a UAV behind the hills from the sea target
    assert {"mode", "warnings"} <= set(rows[0])


def test_geodetic_input_matches_enu(tmp_path: Path, frame: EnuFrame, terrain: Terrain) -> None:
    enu = np.array([[float(v) for v in line.split(",")[:6]] for line in ENU_ROWS[1:]])
    lat_tx, lon_tx = frame.to_geodetic(enu[:, 0], enu[:, 1])
    lat_rx, lon_rx = frame.to_geodetic(enu[:, 3], enu[:, 4])
    agl_tx = enu[:, 2] - terrain.height_nearest(lat_tx, lon_tx)
    agl_rx = enu[:, 5] - terrain.height_nearest(lat_rx, lon_rx)
    lines = ["tx_lat_deg,tx_lon_deg,tx_agl_m,rx_lat_deg,rx_lon_deg,rx_agl_m"] + [
        ",".join(repr(float(v[i])) for v in (lat_tx, lon_tx, agl_tx, lat_rx, lon_rx, agl_rx))
        for i in range(3)
    ]
    main(
        [
            "pathloss",
            "--terrain",
            "synthetic",
            "--links",
            str(_write(tmp_path / "g.csv", lines)),
            "--out",
            str(tmp_path / "g_out.csv"),
        ]
    )
    main(
        [
            "pathloss",
            "--terrain",
            "synthetic",
            "--links",
            str(_write(tmp_path / "e.csv", ENU_ROWS)),
            "--out",
            str(tmp_path / "e_out.csv"),
        ]
    )
    g = [float(r["loss_db"]) for r in _read(tmp_path / "g_out.csv")]
    e = [float(r["loss_db"]) for r in _read(tmp_path / "e_out.csv")]
    assert np.allclose(g, e, atol=1e-3)


def test_file_terrain_needs_an_origin_for_enu_links(tmp_path: Path, terrain: Terrain, capsys) -> None:
    tiles = tmp_path / "tiles"
    lat_min, lat_max, lon_min, lon_max = terrain.bounds
    write_sdf_tiles(terrain, tiles, lat_range_deg=(lat_min, lat_max), lon_range_deg=(lon_min, lon_max))
    links = _write(tmp_path / "in.csv", ENU_ROWS)
    out = tmp_path / "out.csv"
    assert main(["pathloss", "--terrain", str(tiles), "--links", str(links), "--out", str(out)]) == 2
    assert "--origin" in capsys.readouterr().err and not out.exists()
    assert (
        main(
            [
                "pathloss",
                "--terrain",
                str(tiles),
                "--links",
                str(links),
                "--out",
                str(out),
                "--origin",
                "63.40,10.40",
            ]
        )
        == 0
    )
    on_tiles = [float(r["loss_db"]) for r in _read(out)]
    main(["pathloss", "--terrain", "synthetic", "--links", str(links), "--out", str(tmp_path / "s.csv")])
    assert on_tiles == [float(r["loss_db"]) for r in _read(tmp_path / "s.csv")]


def test_a_bad_row_names_its_line_and_writes_nothing(tmp_path: Path, capsys) -> None:
    bad = _write(tmp_path / "bad.csv", [*ENU_ROWS, "100,200,x,300,400,500,oops"])
    out = tmp_path / "out.csv"
    assert main(["pathloss", "--terrain", "synthetic", "--links", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "line 5" in err and "tx_z_m" in err and str(bad) in err
    assert not out.exists() and not list(tmp_path.glob(".out.csv*"))


def test_unknown_columns_and_terrain_are_clear_errors(tmp_path: Path, capsys) -> None:
    links = _write(tmp_path / "cols.csv", ["a,b,c", "1,2,3"])
    assert (
        main(["pathloss", "--terrain", "synthetic", "--links", str(links), "--out", str(tmp_path / "o")]) == 2
    )
    assert "expected columns" in capsys.readouterr().err
    good = _write(tmp_path / "in.csv", ENU_ROWS)
    assert (
        main(
            [
                "pathloss",
                "--terrain",
                str(tmp_path / "nope.hgt"),
                "--links",
                str(good),
                "--out",
                str(tmp_path / "o"),
                "--origin",
                "63.4,10.4",
            ]
        )
        == 2
    )
    assert "nope.hgt" in capsys.readouterr().err


def test_splat_backend_from_the_cli(tmp_path: Path) -> None:
    require_splat()
    links = _write(tmp_path / "in.csv", ENU_ROWS)
    main(["pathloss", "--terrain", "synthetic", "--links", str(links), "--out", str(tmp_path / "itm.csv")])
    sp = tmp_path / "sp.csv"
    assert (
        main(
            [
                "pathloss",
                "--terrain",
                "synthetic",
                "--links",
                str(links),
                "--out",
                str(sp),
                "--backend",
                "splat",
            ]
        )
        == 0
    )
    a = np.array([float(r["loss_db"]) for r in _read(tmp_path / "itm.csv")])
    b = np.array([float(r["loss_db"]) for r in _read(tmp_path / "sp.csv")])
    assert np.abs(a - b).max() <= 0.03


def test_golden_links_on_a_hgt_tile_west_of_greenwich(tmp_path: Path) -> None:
    """`uavrelay pathloss --terrain N39W106.hgt` reproduces SPLAT!'s recorded losses there (no SPLAT!)."""
    from splat.golden import read_golden, relief_golden_path
    from splat.validation import CASES

    case = CASES["NW"]
    t = case.terrain()  # exported to SPLAT!'s tiles edge-filled: the .hgt holds the same lattice values
    k = np.arange(1201, dtype=np.float64)
    rows = np.clip(np.rint((40.0 - k / 1200 - t.lat0_deg) * 1200), 0, t.shape[0] - 1).astype(int)
    cols = np.clip(np.rint((-106.0 + k / 1200 - t.lon0_deg) * 1200), 0, t.shape[1] - 1).astype(int)
    hgt = tmp_path / "N39W106.hgt"
    hgt.write_bytes(t.heights_m[np.ix_(rows, cols)].astype(">i2").tobytes())
    g = read_golden(relief_golden_path(Path(__file__).parent / "golden", "NW"))
    lines = [",".join(ENU_ROWS[0].split(",")[:6])] + [
        ",".join(repr(float(g[c][i])) for c in ENU_ROWS[0].split(",")[:6]) for i in range(g["loss_db"].size)
    ]
    out = tmp_path / "out.csv"
    args = ["pathloss", "--terrain", str(hgt), "--links", str(_write(tmp_path / "in.csv", lines))]
    assert main([*args, "--out", str(out), "--origin", f"{case.lat0_deg},{case.lon0_deg}"]) == 0
    loss = np.array([float(r["loss_db"]) for r in _read(out)])
    diff = np.abs(loss - g["loss_db"])
    blos = g["mode"] > 1
    assert blos.sum() >= 50
    assert diff[~blos].max() <= 0.03 and diff[blos].max() <= 0.03, (diff[~blos].max(), diff[blos].max())
