"""The itm backend against golden data recorded from the real SPLAT! 1.4.2 (`make golden`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from splat.geo import EnuFrame
from splat.golden import (
    GOLDEN_LINKS,
    RELIEF_GOLDEN_CASES,
    RELIEF_LINKS,
    golden_path,
    read_golden,
    relief_golden_path,
)
from splat.pathloss import ItmModel, Links, links_from_enu
from splat.terrain import Terrain
from splat.validation import CASES

GOLDEN = Path(__file__).parent / "golden"
TOL_DB = 0.03


def _links(g: dict[str, np.ndarray]) -> Links:
    return Links(
        tx_lat_deg=g["tx_lat_deg"],
        tx_lonw_deg=g["tx_lonw_deg"],
        tx_agl_m=g["tx_agl_m"],
        rx_lat_deg=g["rx_lat_deg"],
        rx_lonw_deg=g["rx_lonw_deg"],
        rx_agl_m=g["rx_agl_m"],
        distance_m=np.hypot(g["rx_x_m"] - g["tx_x_m"], g["rx_y_m"] - g["tx_y_m"]),
        warnings=np.zeros(g["loss_db"].shape[0], dtype=np.int64),
        ground_tx_m=g["ground_tx_m"],
        ground_rx_m=g["ground_rx_m"],
    )


def test_golden_olditm_agrees_to_0_03_db(terrain: Terrain, frame: EnuFrame) -> None:
    g = read_golden(golden_path(GOLDEN, "itm"))
    assert g["loss_db"].shape[0] == GOLDEN_LINKS
    ours = ItmModel(terrain, frame).evaluate_links(_links(g))
    diff = np.abs(ours.loss_db - g["loss_db"])
    # SPLAT! prints two decimals: a perfect match is within 0.005 dB of the printed value.
    assert diff.max() <= TOL_DB, f"max |Δ| {diff.max():.3f} dB at link {int(diff.argmax())}"
    links = links_from_enu(
        terrain,
        frame,
        np.column_stack([g["tx_x_m"], g["tx_y_m"], g["tx_z_m"]]),
        np.column_stack([g["rx_x_m"], g["rx_y_m"], g["rx_z_m"]]),
    )
    assert np.array_equal(np.round(links.ground_tx_m, 2), g["ground_tx_m"])
    assert np.array_equal(np.round(links.ground_rx_m, 2), g["ground_rx_m"])


def test_golden_sites_are_what_links_from_enu_gives(terrain: Terrain, frame: EnuFrame) -> None:
    g = read_golden(golden_path(GOLDEN, "itm"))
    tx = np.column_stack([g["tx_x_m"], g["tx_y_m"], g["tx_z_m"]])
    rx = np.column_stack([g["rx_x_m"], g["rx_y_m"], g["rx_z_m"]])
    links = links_from_enu(terrain, frame, tx, rx)
    assert np.allclose(links.tx_lat_deg, g["tx_lat_deg"], atol=1e-10, rtol=0)
    assert np.allclose(links.rx_lonw_deg, g["rx_lonw_deg"], atol=1e-10, rtol=0)
    assert np.allclose(links.rx_agl_m, g["rx_agl_m"], atol=1e-9, rtol=0)


def test_itwom_differs_from_longley_rice(terrain: Terrain, frame: EnuFrame) -> None:
    """SPLAT!'s default ITWOM 3.0 is another model: the golden data show it (docs/propagation.md)."""
    itm = read_golden(golden_path(GOLDEN, "itm"))
    itwom = read_golden(golden_path(GOLDEN, "itwom"))
    assert np.array_equal(itm["tx_lat_deg"], itwom["tx_lat_deg"])
    delta = itwom["loss_db"] - itm["loss_db"]
    assert np.abs(delta).max() > 1.0


@pytest.mark.parametrize("case_name", RELIEF_GOLDEN_CASES)
def test_relief_golden_west_and_south_agree_in_and_beyond_line_of_sight(case_name: str) -> None:
    """Relief tiles west of Greenwich (NW) and south of the equator (SE): SPLAT!'s recorded losses."""
    case = CASES[case_name]
    g = read_golden(relief_golden_path(GOLDEN, case_name))
    assert g["loss_db"].shape[0] == RELIEF_LINKS
    terrain = case.terrain()
    tx = np.column_stack([g["tx_x_m"], g["tx_y_m"], g["tx_z_m"]])
    rx = np.column_stack([g["rx_x_m"], g["rx_y_m"], g["rx_z_m"]])
    links = links_from_enu(terrain, case.frame, tx, rx)
    assert np.allclose(links.tx_lat_deg, g["tx_lat_deg"], atol=1e-10, rtol=0)
    assert np.allclose(links.rx_lonw_deg, g["rx_lonw_deg"], atol=1e-10, rtol=0)
    assert np.array_equal(np.round(links.ground_tx_m, 2), g["ground_tx_m"])
    assert np.array_equal(np.round(links.ground_rx_m, 2), g["ground_rx_m"])
    ours = ItmModel(terrain, case.frame).evaluate_links(links)
    diff = np.abs(ours.loss_db - g["loss_db"])
    los, blos = g["mode"] == 1, g["mode"] > 1  # SPLAT!'s reported mode
    assert blos.sum() >= 50
    assert diff[los].max() <= TOL_DB, f"LOS max |Δ| {diff[los].max():.3f} dB"
    assert diff[blos].max() <= TOL_DB, f"BLOS max |Δ| {diff[blos].max():.3f} dB"
    assert set(np.unique(g["error_number"])) >= {3.0, 4.0}  # links ITM flagged are among them
