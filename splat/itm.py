"""Longley-Rice ITM 1.2.2 point-to-point mode (NTIA ITM_P2P_TLS), in numpy, vectorised over links.

Public entry: :func:`point_to_point`. Inputs are NTIA's: a profile ``[n_intervals, step_m, h_0 … h_n]``
(heights in metres above mean sea level), antenna heights above ground at the two ends, and the
radio parameters; the output is the basic transmission loss in dB with the propagation mode, the
warning flags and the intermediate values NTIA's driver prints.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from splat.itm_lr import longley_rice
from splat.itm_profile import ProfileBatch, ProfileParams, mean_system_height_m, quick_pfl
from splat.itm_variability import variability_db

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

WARN_TX_TERMINAL_HEIGHT = 0x0001
WARN_RX_TERMINAL_HEIGHT = 0x0002
WARN_FREQUENCY = 0x0004

GAMMA_A = 157e-9  # curvature of the actual earth, 1/m


class ItmError(IntEnum):
    """Why ITM gave no loss for a link (0: it did)."""

    NONE = 0
    TX_TERMINAL_HEIGHT = 1
    RX_TERMINAL_HEIGHT = 2
    RADIO_CLIMATE = 3
    REFRACTIVITY = 4
    FREQUENCY = 5
    SURFACE_REFRACTIVITY_SMALL = 6
    SURFACE_REFRACTIVITY_LARGE = 7
    EFFECTIVE_EARTH = 8
    GROUND_IMPEDANCE = 9
    POLARIZATION = 10
    EPSILON = 11
    SIGMA = 12
    MDVAR = 13
    SITUATION = 14
    TIME = 15
    LOCATION = 16
    PROFILE = 17


@dataclass(frozen=True)
class ItmResult:
    """Per-link ITM output; every array has the batch's length B (pairs are (B, 2): [tx, rx])."""

    loss_db: FloatArray
    mode: IntArray
    warnings: IntArray
    error: IntArray
    a_ref_db: FloatArray
    a_fs_db: FloatArray
    d_m: FloatArray
    theta_hzn: FloatArray
    d_hzn_m: FloatArray
    h_e_m: FloatArray
    n_s: FloatArray
    delta_h_m: FloatArray


@dataclass(frozen=True)
class ProfileChunks:
    """A batch split into padded chunks (e.g. sorted by length); links are numbered chunk after chunk."""

    chunks: tuple[ProfileBatch, ...]

    @property
    def size(self) -> int:
        """Number of links over all chunks."""
        return sum(c.size for c in self.chunks)


ProfileInput = (
    ProfileBatch | ProfileChunks | Sequence[float] | Sequence[Sequence[float]] | NDArray[np.float64]
)


def _as_chunks(pfl: ProfileInput) -> ProfileChunks:
    """Accept one NTIA profile, a list of them, a ProfileBatch or ProfileChunks."""
    if isinstance(pfl, ProfileChunks):
        return pfl
    if isinstance(pfl, ProfileBatch):
        return ProfileChunks((pfl,))
    arr = [np.asarray(p, dtype=np.float64) for p in pfl]
    if arr and arr[0].ndim == 0:
        return ProfileChunks((ProfileBatch.from_profiles([np.asarray(pfl, dtype=np.float64)]),))
    return ProfileChunks((ProfileBatch.from_profiles(arr),))


def _analyze(
    chunks: ProfileChunks, n0: FloatArray, h_m: FloatArray
) -> tuple[FloatArray, FloatArray, ProfileParams]:
    """Surface refractivity N_s, effective curvature γ_e and the profile parameters, chunk by chunk."""
    parts_ns: list[FloatArray] = []
    parts_ge: list[FloatArray] = []
    parts_pp: list[ProfileParams] = []
    start = 0
    for prof in chunks.chunks:
        sl = slice(start, start + prof.size)
        start += prof.size
        h_sys = mean_system_height_m(prof)
        n_s = np.where(h_sys == 0.0, n0[sl], n0[sl] * np.exp(-h_sys / 9460.0))
        gamma_e = GAMMA_A * (1.0 - 0.04665 * np.exp(n_s / 179.3))
        parts_ns.append(n_s)
        parts_ge.append(gamma_e)
        parts_pp.append(quick_pfl(prof, gamma_e, h_m[sl]))
    if len(parts_pp) == 1:
        return parts_ns[0], parts_ge[0], parts_pp[0]
    pp = ProfileParams(
        **{f: np.concatenate([getattr(q, f) for q in parts_pp]) for f in ProfileParams.__dataclass_fields__}
    )
    return np.concatenate(parts_ns), np.concatenate(parts_ge), pp


def _vec(x: ArrayLike, B: int, name: str, dtype: type = np.float64) -> NDArray[Any]:
    """Broadcast a scalar or a length-B array to shape (B,)."""
    a: NDArray[Any] = np.asarray(x, dtype=dtype)
    if a.ndim == 0:
        return np.full(B, a, dtype=dtype)
    if a.shape != (B,):
        raise ValueError(
            f"{name}: expected a scalar or an array of the batch's length {B}, got shape {a.shape}"
        )
    return a


def _validate(
    h_tx: FloatArray,
    h_rx: FloatArray,
    climate: IntArray,
    n0: FloatArray,
    f_mhz: FloatArray,
    pol: IntArray,
    eps: FloatArray,
    sigma: FloatArray,
    mdvar: IntArray,
    time_pct: FloatArray,
    location_pct: FloatArray,
    situation_pct: FloatArray,
) -> tuple[IntArray, IntArray]:
    """Input checks of NTIA's ValidateInputs, in its order: (error code, warning flags) per link."""
    warn = np.zeros(h_tx.shape, dtype=np.int64)
    warn |= np.where((h_tx < 1.0) | (h_tx > 1000.0), WARN_TX_TERMINAL_HEIGHT, 0)
    warn |= np.where((h_rx < 1.0) | (h_rx > 1000.0), WARN_RX_TERMINAL_HEIGHT, 0)
    warn |= np.where((f_mhz < 40.0) | (f_mhz > 10000.0), WARN_FREQUENCY, 0)
    m = mdvar
    checks = [
        ((h_tx < 0.5) | (h_tx > 3000.0), ItmError.TX_TERMINAL_HEIGHT),
        ((h_rx < 0.5) | (h_rx > 3000.0), ItmError.RX_TERMINAL_HEIGHT),
        ((climate < 1) | (climate > 7), ItmError.RADIO_CLIMATE),
        ((n0 < 250) | (n0 > 400), ItmError.REFRACTIVITY),
        ((f_mhz < 20) | (f_mhz > 20000), ItmError.FREQUENCY),
        ((pol != 0) & (pol != 1), ItmError.POLARIZATION),
        (eps < 1, ItmError.EPSILON),
        (sigma <= 0, ItmError.SIGMA),
        (
            (m < 0) | ((m > 3) & (m < 10)) | ((m > 13) & (m < 20)) | ((m > 23) & (m < 30)) | (m > 33),
            ItmError.MDVAR,
        ),
        ((situation_pct <= 0) | (situation_pct >= 100), ItmError.SITUATION),
        ((time_pct <= 0) | (time_pct >= 100), ItmError.TIME),
        ((location_pct <= 0) | (location_pct >= 100), ItmError.LOCATION),
    ]
    err = np.zeros(h_tx.shape, dtype=np.int64)
    for bad, code in reversed(checks):
        err = np.where(bad, int(code), err)
    return err, warn


def free_space_loss_db(d_m: ArrayLike, f_mhz: ArrayLike) -> FloatArray:
    """Free-space basic transmission loss, dB: 32.45 + 20 log10 f_MHz + 20 log10 d_km."""
    return (
        32.45
        + 20.0 * np.log10(np.asarray(f_mhz, dtype=np.float64))
        + 20.0 * np.log10(np.asarray(d_m, dtype=np.float64) / 1000.0)
    )


def point_to_point(
    pfl: ProfileInput,
    h_tx_m: ArrayLike,
    h_rx_m: ArrayLike,
    *,
    climate: ArrayLike = 5,
    n0: ArrayLike = 301.0,
    f_mhz: ArrayLike = 2400.0,
    pol: ArrayLike = 1,
    eps: ArrayLike = 15.0,
    sigma: ArrayLike = 0.005,
    mdvar: ArrayLike = 12,
    time_pct: ArrayLike = 50.0,
    location_pct: ArrayLike = 50.0,
    situation_pct: ArrayLike = 50.0,
) -> ItmResult:
    """Longley-Rice point-to-point loss (ITM_P2P_TLS) of one profile or a batch, dB.

    ``pfl``: one profile ``[n, step_m, h_0 … h_n]``, a list of them, a :class:`ProfileBatch`, or
    :class:`ProfileChunks` (the profile analysis runs per chunk, the rest on the whole batch).
    Antenna heights are metres above ground; every scalar may be an array of the batch's length.
    Links with invalid inputs get ``loss_db = nan`` and a non-zero ``error`` (:class:`ItmError`).
    """
    chunks = _as_chunks(pfl)
    B = chunks.size
    h_tx = _vec(h_tx_m, B, "h_tx_m")
    h_rx = _vec(h_rx_m, B, "h_rx_m")
    clim = _vec(climate, B, "climate", np.int64)
    n0v = _vec(n0, B, "n0")
    fv = _vec(f_mhz, B, "f_mhz")
    polv = _vec(pol, B, "pol", np.int64)
    epsv = _vec(eps, B, "eps")
    sigv = _vec(sigma, B, "sigma")
    mdv = _vec(mdvar, B, "mdvar", np.int64)
    t_pct = _vec(time_pct, B, "time_pct")
    l_pct = _vec(location_pct, B, "location_pct")
    s_pct = _vec(situation_pct, B, "situation_pct")
    err, warn = _validate(h_tx, h_rx, clim, n0v, fv, polv, epsv, sigv, mdv, t_pct, l_pct, s_pct)
    step = np.concatenate([c.step_m for c in chunks.chunks])
    err = np.where((err == 0) & ~(step > 0.0), int(ItmError.PROFILE), err)
    # Keep invalid links numerically harmless; their results are masked at the end.
    bad = err != 0
    if np.any(bad):
        clim = np.where(bad, 5, clim)
        fv = np.where(bad, 1000.0, fv)
        t_pct, l_pct, s_pct = (np.where(bad, 50.0, v) for v in (t_pct, l_pct, s_pct))
        mdv = np.where(bad, 0, mdv)

    with np.errstate(all="ignore"):
        h_m = np.stack([h_tx, h_rx], axis=1)
        n_s, gamma_e, pp = _analyze(chunks, n0v, h_m)
        ep_r = epsv + 1j * (18000 * sigv / fv)
        z_g = np.sqrt(ep_r - 1.0)
        z_g = np.where(polv == 1, z_g / ep_r, z_g)
        a_ref, mode, warn_lr, err_lr = longley_rice(
            pp.theta_hzn, fv, z_g, pp.d_hzn_m, pp.h_e_m, gamma_e, n_s, pp.delta_h_m, h_m, pp.d_m
        )
        a_fs = free_space_loss_db(pp.d_m, fv)
        var, warn_v = variability_db(
            t_pct, l_pct, s_pct, pp.h_e_m, pp.delta_h_m, fv, pp.d_m, a_ref, clim, mdv
        )
    err = np.where(err == 0, err_lr, err)
    warn = warn | warn_lr | warn_v
    loss = np.where(err == 0, var + a_fs, np.nan)
    return ItmResult(
        loss_db=loss,
        mode=np.where(err == 0, mode, 0),
        warnings=warn,
        error=err,
        a_ref_db=a_ref,
        a_fs_db=a_fs,
        d_m=pp.d_m,
        theta_hzn=pp.theta_hzn,
        d_hzn_m=pp.d_hzn_m,
        h_e_m=pp.h_e_m,
        n_s=n_s,
        delta_h_m=pp.delta_h_m,
    )
