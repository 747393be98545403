"""NTIA's published ITM point-to-point vectors reproduced by splat.itm to their printed precision."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest

from splat.itm import ItmError, point_to_point
from splat.itm_profile import ProfileBatch

# NTIA's published vectors, copied unchanged into the repository (their source: the README there)
NTIA = Path(__file__).resolve().parent / "data" / "ntia_itm"


def _read_cases() -> list[tuple[dict[str, str], list[float]]]:
    rows = list(csv.DictReader((NTIA / "p2p.csv").open()))
    pfls = [[float(v) for v in line.split(",")] for line in (NTIA / "pfls.csv").open() if line.strip()]
    assert len(rows) == len(pfls) == 5
    return list(zip(rows, pfls, strict=True))


def _single_profile() -> list[float]:
    return [float(v) for v in (NTIA / "pfl.txt").read_text().split(",")]


def _kv(name: str) -> dict[str, str]:
    out = {}
    for line in (NTIA / name).read_text().splitlines():
        m = re.match(r"^(\S.*?)\s{2,}(\S+)", line)
        if m:
            out[m.group(1)] = m.group(2)
    return out


def test_p2p_csv_vectors_to_0_01_db() -> None:
    for row, pfl in _read_cases():
        res = point_to_point(
            pfl,
            float(row["h_tx__meter"]),
            float(row["h_rx__meter"]),
            climate=int(row["climate"]),
            n0=float(row["N_0"]),
            f_mhz=float(row["f__mhz"]),
            pol=int(row["pol"]),
            eps=float(row["epsilon"]),
            sigma=float(row["sigma"]),
            mdvar=int(row["mdvar"]),
            time_pct=float(row["time"]),
            location_pct=float(row["location"]),
            situation_pct=float(row["situation"]),
        )
        assert res.error[0] == ItmError.NONE
        assert abs(res.loss_db[0] - float(row["A__db"])) <= 0.005 + 1e-9, row


def test_p2p_csv_as_one_batch_equals_one_by_one() -> None:
    cases = _read_cases()
    kw = {
        k: np.array([float(r[c]) for r, _ in cases])
        for k, c in [
            ("n0", "N_0"),
            ("f_mhz", "f__mhz"),
            ("eps", "epsilon"),
            ("sigma", "sigma"),
            ("time_pct", "time"),
            ("location_pct", "location"),
            ("situation_pct", "situation"),
        ]
    }
    ints = {
        k: np.array([int(r[c]) for r, _ in cases])
        for k, c in [("climate", "climate"), ("pol", "pol"), ("mdvar", "mdvar")]
    }
    h_tx = np.array([float(r["h_tx__meter"]) for r, _ in cases])
    h_rx = np.array([float(r["h_rx__meter"]) for r, _ in cases])
    batch = point_to_point([p for _, p in cases], h_tx, h_rx, **kw, **ints)
    for i, (_, p) in enumerate(cases):
        one = point_to_point(p, h_tx[i], h_rx[i], **{k: v[i] for k, v in {**kw, **ints}.items()})
        assert batch.loss_db[i] == one.loss_db[0]


def test_intermediate_values_of_o_p2ptls() -> None:
    inp = {k: float(v) for k, v in (line.split(",") for line in (NTIA / "i_p2ptls.txt").read_text().split())}
    out = _kv("o_p2ptls.txt")
    res = point_to_point(
        _single_profile(),
        inp["h_tx__meter"],
        inp["h_rx__meter"],
        climate=int(inp["climate"]),
        n0=inp["N_0"],
        f_mhz=inp["f__mhz"],
        pol=int(inp["pol"]),
        eps=inp["epsilon"],
        sigma=inp["sigma"],
        mdvar=int(inp["mdvar"]),
        time_pct=inp["time"],
        location_pct=inp["location"],
        situation_pct=inp["situation"],
    )
    checks = {
        "d__km": (res.d_m[0] / 1000, 3),
        "theta_hzn_tx": (res.theta_hzn[0, 0] * 1000, 3),
        "theta_hzn_rx": (res.theta_hzn[0, 1] * 1000, 3),
        "d_hzn_tx__meter": (res.d_hzn_m[0, 0], 0),
        "d_hzn_rx__meter": (res.d_hzn_m[0, 1], 0),
        "h_e_tx__meter": (res.h_e_m[0, 0], 1),
        "h_e_rx__meter": (res.h_e_m[0, 1], 1),
        "N_s": (res.n_s[0], 1),
        "delta_h__meter": (res.delta_h_m[0], 1),
        "A_ref__db": (res.a_ref_db[0], 1),
        "Free Space": (res.a_fs_db[0], 1),
        "Basic Transmission Loss": (res.loss_db[0], 1),
    }
    for key, (value, digits) in checks.items():
        assert f"{value:.{digits}f}" == out[key], (key, value, out[key])
    assert int(out["Mode of Propagation"]) == res.mode[0]
    assert int(out["ITM Warning Flags"], 16) == res.warnings[0]


def test_confidence_reliability_table() -> None:
    """o_p2pcr_tbl.txt: ITM_P2P_CR = TLS(time=reliability, location=50, situation=confidence)."""
    text = (NTIA / "o_p2pcr_tbl.txt").read_text()
    rows = re.findall(r"^(10|65|90)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s*$", text, flags=re.M)
    assert len(rows) == 3
    pfl = _single_profile()
    for rel, *vals in rows:
        for conf, expected in zip((10.0, 60.0, 90.0), vals, strict=True):
            res = point_to_point(
                pfl,
                15,
                3,
                climate=5,
                n0=301,
                f_mhz=3500,
                pol=1,
                eps=15,
                sigma=0.005,
                mdvar=1,
                time_pct=float(rel),
                location_pct=50.0,
                situation_pct=conf,
            )
            assert f"{res.loss_db[0]:.1f}" == expected, (rel, conf, res.loss_db[0])


def test_invalid_inputs_give_nan_and_an_error_code() -> None:
    pfl = _single_profile()
    res = point_to_point(
        [pfl, pfl, pfl], np.array([15.0, 0.1, 15.0]), 3.0, f_mhz=np.array([3500.0, 3500.0, 5.0])
    )
    assert np.isfinite(res.loss_db[0]) and res.error[0] == 0
    assert np.isnan(res.loss_db[1]) and res.error[1] == ItmError.TX_TERMINAL_HEIGHT
    assert np.isnan(res.loss_db[2]) and res.error[2] == ItmError.FREQUENCY


def test_malformed_profile_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="intervals needs"):
        ProfileBatch.from_profiles([[5, 10.0, 1.0, 2.0]])
    with pytest.raises(ValueError, match="batch's length"):
        point_to_point([_single_profile()] * 2, np.array([1.0, 2.0, 3.0]), 3.0)
