"""Longley-Rice troposcatter attenuation (ITM 1.2.2): the H0 curves, F(θd) and the scatter loss.

Vectorised over a batch of links like ``itm_lr``, whose LongleyRice() combination calls it beyond the
diffraction region.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
SQRT2 = float(np.sqrt(2.0))


def _h0_curve(j: NDArray[np.int64], r: FloatArray) -> FloatArray:
    """Curve fit H_01(r, j) of the troposcatter frequency gain, dB."""
    a = np.array([25.0, 80.0, 177.0, 395.0, 705.0])[j]
    b = np.array([24.0, 45.0, 68.0, 80.0, 105.0])[j]
    return 10 * np.log10(1 + a * (1 / r) ** 4 + b * (1.0 / r) ** 2)


def h0_db(r: FloatArray, eta_s: FloatArray) -> FloatArray:
    """Troposcatter frequency gain function H_0(r, η_s), dB."""
    eta = np.minimum(np.maximum(np.nan_to_num(eta_s, nan=1.0), 1), 5)
    i = eta.astype(np.int64)
    q = eta - i
    res = _h0_curve(i - 1, r)
    nxt = _h0_curve(np.minimum(i, 4), r)
    return np.where(q != 0.0, (1.0 - q) * res + q * nxt, res)


def _f_function_db(td: FloatArray) -> FloatArray:
    """Attenuation function F(θ d) of troposcatter, dB."""
    i = np.where(td <= 10e3, 0, np.where(td <= 70e3, 1, 2))  # NaN → 2: harmless
    a = np.array([133.4, 104.6, 71.8])[i]
    b = np.array([0.332e-3, 0.212e-3, 0.157e-3])[i]
    c = np.array([-10, -2.5, 5])[i]
    return a + b * td + c * np.log10(td)


def troposcatter_db(
    d_m: FloatArray,
    theta_hzn: FloatArray,
    d_hzn_m: FloatArray,
    h_e_m: FloatArray,
    a_e_m: FloatArray,
    n_s: FloatArray,
    f_mhz: FloatArray,
    theta_los: FloatArray,
    h0_in: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Troposcatter loss at distance d, dB, and the H_0 carried to the next call (TroposcatterLoss)."""
    wn = f_mhz / 47.7
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ad = d_hzn_m[:, 0] - d_hzn_m[:, 1]
        rr = h_e_m[:, 1] / h_e_m[:, 0]
        flip = ad < 0.0
        ad = np.where(flip, -ad, ad)
        rr = np.where(flip, 1.0 / rr, rr)
        theta = theta_hzn[:, 0] + theta_hzn[:, 1] + d_m / a_e_m
        r1 = 2.0 * wn * theta * h_e_m[:, 0]
        r2 = 2.0 * wn * theta * h_e_m[:, 1]
        undefined = (r1 < 0.2) & (r2 < 0.2)
        s = (d_m - ad) / (d_m + ad)
        q = np.minimum(np.maximum(0.1, rr / s), 10.0)
        s = np.maximum(0.1, s)
        h_0 = (d_m - ad) * (d_m + ad) * theta * 0.25 / d_m
        eta_s = (h_0 / 1.7556e3) * (
            1.0 + (0.031 - n_s * 2.32e-3 + n_s**2 * 5.67e-6) * np.exp(-(np.minimum(1.7, h_0 / 8.0e3) ** 6))
        )
        h00 = (h0_db(r1, eta_s) + h0_db(r2, eta_s)) / 2
        dh0 = np.minimum(h00, 6.0 * (0.6 - np.log10(np.maximum(eta_s, 1.0))) * np.log10(s) * np.log10(q))
        hh = np.maximum(h00 + dh0, 0.0)
        special = 10 * np.log10(
            ((1.0 + SQRT2 / r1) * (1.0 + SQRT2 / r2)) ** 2 * (r1 + r2) / (r1 + r2 + 2 * SQRT2)
        )
        hh = np.where(eta_s < 1.0, eta_s * hh + (1.0 - eta_s) * special, hh)
        hh = np.where((hh > 15.0) & (h0_in >= 0.0), h0_in, hh)
        hh = np.where(h0_in > 15.0, h0_in, hh)
        th = d_m / a_e_m - theta_los
        loss = (
            _f_function_db(th * d_m)
            + 10 * np.log10(wn * 47.7 * th**4)
            - 0.1 * (n_s - 301.0) * np.exp(-th * d_m / 40e3)
            + hh
        )
    short_circuit = h0_in > 15.0
    loss = np.where(undefined & ~short_circuit, 1001.0, loss)
    h0_out = np.where(undefined & ~short_circuit, h0_in, hh)
    return loss, h0_out
