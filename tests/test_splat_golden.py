"""The itm backend against golden data recorded from the real SPLAT! 1.4.2 (`make golden`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from splat.geo import EnuFrame
from splat.golden import GOLDEN_LINKS, golden_path, read_golden
from splat.pathloss import ItmModel, Links, links_from_enu
from splat.terrain import Terrain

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
