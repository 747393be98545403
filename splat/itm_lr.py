"""Longley-Rice reference attenuation and its parts (ITM 1.2.2), vectorised over a batch of links.

Every function takes (B,) arrays (or (B, 2) for the two terminals) and follows NTIA's reference
ITM v1.4 (functionally ITM 1.2.2): diffraction (knife edge + Vogler smooth earth), line of sight
(two-ray), and the LongleyRice() combination that picks the region; troposcatter is in ``itm_tropo``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from splat.itm_tropo import troposcatter_db

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

A_0_M = 6370e3
THIRD = 1.0 / 3.0

MODE_LINE_OF_SIGHT = 1
MODE_DIFFRACTION = 2
MODE_TROPOSCATTER = 3

WARN_TX_HORIZON_ANGLE = 0x0080
WARN_RX_HORIZON_ANGLE = 0x0100
WARN_TX_HORIZON_DISTANCE_1 = 0x0200
WARN_RX_HORIZON_DISTANCE_1 = 0x0400
WARN_TX_HORIZON_DISTANCE_2 = 0x0800
WARN_RX_HORIZON_DISTANCE_2 = 0x1000
WARN_PATH_DISTANCE_TOO_BIG_1 = 0x0008
WARN_PATH_DISTANCE_TOO_BIG_2 = 0x0010
WARN_PATH_DISTANCE_TOO_SMALL_1 = 0x0020
WARN_PATH_DISTANCE_TOO_SMALL_2 = 0x0040
WARN_SURFACE_REFRACTIVITY = 0x4000

ERROR_SURFACE_REFRACTIVITY_SMALL = 6
ERROR_SURFACE_REFRACTIVITY_LARGE = 7
ERROR_EFFECTIVE_EARTH = 8
ERROR_GROUND_IMPEDANCE = 9


def terrain_roughness_m(d_m: FloatArray, delta_h_m: FloatArray) -> FloatArray:
    """Δh(d) = Δh (1 − 0.8 e^(−d/50 km)), metres."""
    return delta_h_m * (1.0 - 0.8 * np.exp(-d_m / 50e3))


def sigma_h_m(delta_h_m: FloatArray) -> FloatArray:
    """RMS terrain deviation within the first Fresnel zone, σ_h(Δh), metres."""
    return 0.78 * delta_h_m * np.exp(-0.5 * delta_h_m**0.25)


def fresnel_db(v2: FloatArray) -> FloatArray:
    """Ideal knife-edge loss A(v, 0) from v², dB."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(v2 < 5.76, 6.02 + 9.11 * np.sqrt(v2) - 1.27 * v2, 12.953 + 10 * np.log10(v2))


def knife_edge_db(
    d_m: FloatArray, f_mhz: FloatArray, a_e_m: FloatArray, theta_los: FloatArray, d_hzn_m: FloatArray
) -> FloatArray:
    """Double knife-edge diffraction loss at distance d, dB."""
    d_ml = d_hzn_m[:, 0] + d_hzn_m[:, 1]
    theta_nlos = d_m / a_e_m - theta_los
    d_nlos = d_m - d_ml
    base = 0.0795775 * (f_mhz / 47.7) * theta_nlos**2
    v1 = base * d_hzn_m[:, 0] * d_nlos / (d_nlos + d_hzn_m[:, 0])
    v2 = base * d_hzn_m[:, 1] * d_nlos / (d_nlos + d_hzn_m[:, 1])
    return fresnel_db(v1) + fresnel_db(v2)


def height_function_db(x_km: FloatArray, k: FloatArray) -> FloatArray:
    """Vogler's height-gain function F(x, K), dB."""
    with np.errstate(divide="ignore", invalid="ignore"):
        w = -np.log(k)
        far = (k < 1e-5) | (x_km * w**3 > 5495.0)
        near = np.where(x_km > 1.0, 17.372 * np.log(x_km) - 117.0, -117.0)
        low = np.where(far, near, 2.5e-5 * x_km**2 / k - 8.686 * w - 15.0)
        high = 0.05751 * x_km - 4.343 * np.log(x_km)
        w2 = 0.0134 * x_km * np.exp(-0.005 * x_km)
        high = np.where(x_km < 2000, (1.0 - w2) * high + w2 * (17.372 * np.log(x_km) - 117.0), high)
    return np.where(x_km < 200.0, low, high)


def smooth_earth_db(
    d_m: FloatArray,
    f_mhz: FloatArray,
    a_e_m: FloatArray,
    theta_los: FloatArray,
    d_hzn_m: FloatArray,
    h_e_m: FloatArray,
    z_g: ComplexArray,
) -> FloatArray:
    """Smooth-earth diffraction loss by Vogler's three-radii method, dB."""
    theta_nlos = d_m / a_e_m - theta_los
    d_ml = d_hzn_m[:, 0] + d_hzn_m[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        radii = [
            (d_m - d_ml) / (d_m / a_e_m - theta_los),
            0.5 * d_hzn_m[:, 0] ** 2 / h_e_m[:, 0],
            0.5 * d_hzn_m[:, 1] ** 2 / h_e_m[:, 1],
        ]
        dist_km = [(radii[0] * theta_nlos) / 1000.0, d_hzn_m[:, 0] / 1000.0, d_hzn_m[:, 1] / 1000.0]
        abs_zg = np.abs(z_g)
        c0 = [((4.0 / 3.0) * A_0_M / r) ** THIRD for r in radii]
        kk = [0.017778 * c * f_mhz ** (-THIRD) / abs_zg for c in c0]
        b0 = [1.607 - k for k in kk]
        f3 = f_mhz**THIRD
        x1 = b0[1] * c0[1] ** 2 * f3 * dist_km[1]
        x2 = b0[2] * c0[2] ** 2 * f3 * dist_km[2]
        x0 = b0[0] * c0[0] ** 2 * f3 * dist_km[0] + x1 + x2
        g_x = 0.05751 * x0 - 10.0 * np.log10(x0)
    return g_x - height_function_db(x1, kk[1]) - height_function_db(x2, kk[2]) - 20


def diffraction_db(
    d_m: FloatArray,
    d_hzn_m: FloatArray,
    h_e_m: FloatArray,
    z_g: ComplexArray,
    a_e_m: FloatArray,
    delta_h_m: FloatArray,
    h_m: FloatArray,
    theta_los: FloatArray,
    d_sml_m: FloatArray,
    f_mhz: FloatArray,
) -> FloatArray:
    """Diffraction loss at distance d (point-to-point mode): weighted knife edge and smooth earth, dB."""
    a_k = knife_edge_db(d_m, f_mhz, a_e_m, theta_los, d_hzn_m)
    a_se = smooth_earth_db(d_m, f_mhz, a_e_m, theta_los, d_hzn_m, h_e_m, z_g)
    sig = sigma_h_m(terrain_roughness_m(d_sml_m, delta_h_m))
    a_fo = np.minimum(15.0, 5 * np.log10(1.0 + 1e-5 * h_m[:, 0] * h_m[:, 1] * f_mhz * sig))
    dh_d = terrain_roughness_m(d_m, delta_h_m)
    q = h_m[:, 0] * h_m[:, 1]
    qk = h_e_m[:, 0] * h_e_m[:, 1] - q
    q = q + 10.0
    term1 = np.sqrt(1.0 + qk / q)
    d_ml = d_hzn_m[:, 0] + d_hzn_m[:, 1]
    q = (term1 + (-theta_los * a_e_m + d_ml) / d_m) * np.minimum(dh_d * f_mhz / 47.7, 6283.2)
    w = 25.1 / (25.1 + np.sqrt(q))
    return w * a_se + (1.0 - w) * a_k + a_fo


def line_of_sight_db(
    d_m: FloatArray,
    h_e_m: FloatArray,
    z_g: ComplexArray,
    delta_h_m: FloatArray,
    m_d: FloatArray,
    a_d0: FloatArray,
    d_sml_m: FloatArray,
    f_mhz: FloatArray,
) -> FloatArray:
    """Line-of-sight loss: two-ray with rough-ground reflection blended with extended diffraction, dB."""
    sig = sigma_h_m(terrain_roughness_m(d_m, delta_h_m))
    wn = f_mhz / 47.7
    hsum = h_e_m[:, 0] + h_e_m[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        sin_psi = hsum / np.sqrt(d_m**2 + hsum**2)
        r_e = (sin_psi - z_g) / (sin_psi + z_g) * np.exp(-np.minimum(10.0, wn * sig * sin_psi))
        q = r_e.real**2 + r_e.imag**2
        r_e = np.where((q < 0.25) | (q < sin_psi), r_e * np.sqrt(sin_psi / q), r_e)
        dphi = wn * 2.0 * h_e_m[:, 0] * h_e_m[:, 1] / d_m
        dphi = np.where(dphi > np.pi / 2.0, np.pi - (np.pi / 2.0) ** 2 / dphi, dphi)
        rr = (np.cos(dphi) - 1j * np.sin(dphi)) + r_e
        a_t = -10 * np.log10(rr.real**2 + rr.imag**2)
    a_d = m_d * d_m + a_d0
    w = 1 / (1 + f_mhz * delta_h_m / np.maximum(10e3, d_sml_m))
    return w * a_t + (1 - w) * a_d


def _two(*arrays: NDArray) -> list[NDArray]:
    """Each array stacked on itself along axis 0 (to evaluate two distances in one vectorised call)."""
    return [np.concatenate([x, x]) for x in arrays]


def _los_region(
    d_m: FloatArray,
    d_sml: FloatArray,
    d_ml: FloatArray,
    m_d: FloatArray,
    a_d0: FloatArray,
    h_e_m: FloatArray,
    z_g: ComplexArray,
    delta_h_m: FloatArray,
    f_mhz: FloatArray,
) -> FloatArray:
    """A_ref in the line-of-sight region (d < d_sML): two-ray and extended-diffraction fit (ERL 79-ITS 67)."""
    a_sml = d_sml * m_d + a_d0
    d0 = 0.04 * f_mhz * h_e_m[:, 0] * h_e_m[:, 1]
    pos = a_d0 >= 0.0
    d0 = np.where(pos, np.minimum(d0, 0.5 * d_ml), d0)
    d1 = np.where(pos, d0 + 0.25 * (d_ml - d0), np.maximum(-a_d0 / m_d, 0.25 * d_ml))
    B = d_m.shape[0]
    both = line_of_sight_db(np.concatenate([d1, d0]), *_two(h_e_m, z_g, delta_h_m, m_d, a_d0, d_sml, f_mhz))
    a1, a0 = both[:B], both[B:]
    use0 = d0 < d1
    q = np.log(d_sml / d0)
    k2 = np.maximum(
        0.0,
        ((d_sml - d0) * (a1 - a0) - (d1 - d0) * (a_sml - a0))
        / ((d_sml - d0) * np.log(d1 / d0) - (d1 - d0) * q),
    )
    flag = use0 & ((a_d0 > 0.0) | (k2 > 0.0))
    k1 = (a_sml - a0 - k2 * q) / (d_sml - d0)
    neg = k1 < 0.0
    k2_neg = np.where(a_sml > a0, a_sml - a0, 0.0) / q
    k1 = np.where(neg, np.where(k2_neg == 0.0, m_d, 0.0), k1)
    k2 = np.where(neg, k2_neg, k2)
    k1_nf = np.where(a_sml > a1, a_sml - a1, 0.0) / (d_sml - d1)
    k1_nf = np.where(k1_nf == 0.0, m_d, k1_nf)
    k1 = np.where(flag, k1, k1_nf)
    k2 = np.where(flag, k2, 0.0)
    a_o = a_sml - k1 * d_sml - k2 * np.log(d_sml)
    return a_o + k1 * d_m + k2 * np.log(d_m)


def _beyond_region(
    d_m: FloatArray,
    theta_hzn: FloatArray,
    d_hzn_m: FloatArray,
    h_e_m: FloatArray,
    a_e: FloatArray,
    n_s: FloatArray,
    f_mhz: FloatArray,
    theta_los: FloatArray,
    d_sml: FloatArray,
    d_ml: FloatArray,
    m_d: FloatArray,
    a_d0: FloatArray,
    cube: FloatArray,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """A_ref beyond the horizon: the diffraction line, or the troposcatter line past d_x (and which)."""
    d5 = d_ml + 200e3
    d6 = d_ml + 400e3
    args = (theta_hzn, d_hzn_m, h_e_m, a_e, n_s, f_mhz, theta_los)
    a6, h0 = troposcatter_db(d6, *args, np.full(d_m.shape[0], -1.0))
    a5, _ = troposcatter_db(d5, *args, h0)
    ok = a5 < 1000.0
    m_s = np.where(ok, (a6 - a5) / 200e3, m_d)
    d_x = np.maximum(
        np.maximum(d_sml, d_ml + 1.088 * cube * np.log(f_mhz)), (a5 - a_d0 - m_s * d5) / (m_d - m_s)
    )
    d_x = np.where(ok, d_x, 10e6)
    a_s0 = np.where(ok, (m_d - m_s) * d_x + a_d0, a_d0)
    tropo = d_m > d_x
    return np.where(tropo, m_s * d_m + a_s0, m_d * d_m + a_d0), tropo


def longley_rice(
    theta_hzn: FloatArray,
    f_mhz: FloatArray,
    z_g: ComplexArray,
    d_hzn_m: FloatArray,
    h_e_m: FloatArray,
    gamma_e: FloatArray,
    n_s: FloatArray,
    delta_h_m: FloatArray,
    h_m: FloatArray,
    d_m: FloatArray,
) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Reference attenuation A_ref (dB), propagation mode, warning flags and error code (0 = none).

    Only the region each link is in is evaluated (line of sight, or diffraction/troposcatter).
    """
    B = d_m.shape[0]
    warn = np.zeros(B, dtype=np.int64)
    err = np.zeros(B, dtype=np.int64)
    a_e = 1 / gamma_e
    d_hzn_s = np.sqrt(2.0 * h_e_m * a_e[:, None])
    d_sml = d_hzn_s[:, 0] + d_hzn_s[:, 1]
    d_ml = d_hzn_m[:, 0] + d_hzn_m[:, 1]
    theta_los = -np.maximum(theta_hzn[:, 0] + theta_hzn[:, 1], -d_ml / a_e)
    warn |= np.where(np.abs(theta_hzn[:, 0]) > 200e-3, WARN_TX_HORIZON_ANGLE, 0)
    warn |= np.where(np.abs(theta_hzn[:, 1]) > 200e-3, WARN_RX_HORIZON_ANGLE, 0)
    warn |= np.where(d_hzn_m[:, 0] < 0.1 * d_hzn_s[:, 0], WARN_TX_HORIZON_DISTANCE_1, 0)
    warn |= np.where(d_hzn_m[:, 1] < 0.1 * d_hzn_s[:, 1], WARN_RX_HORIZON_DISTANCE_1, 0)
    warn |= np.where(d_hzn_m[:, 0] > 3.0 * d_hzn_s[:, 0], WARN_TX_HORIZON_DISTANCE_2, 0)
    warn |= np.where(d_hzn_m[:, 1] > 3.0 * d_hzn_s[:, 1], WARN_RX_HORIZON_DISTANCE_2, 0)
    err = np.where(n_s < 150, ERROR_SURFACE_REFRACTIVITY_SMALL, err)
    err = np.where((err == 0) & (n_s > 400), ERROR_SURFACE_REFRACTIVITY_LARGE, err)
    warn |= np.where((n_s >= 150) & (n_s < 250), WARN_SURFACE_REFRACTIVITY, 0)
    err = np.where((err == 0) & ((a_e < 4000000) | (a_e > 13333333)), ERROR_EFFECTIVE_EARTH, err)
    err = np.where((err == 0) & (z_g.real <= np.abs(z_g.imag)), ERROR_GROUND_IMPEDANCE, err)

    cube = ((a_e**2) / f_mhz) ** THIRD
    d3 = np.maximum(d_sml, d_ml + 5.0 * cube)
    d4 = d3 + 10.0 * cube
    a34 = diffraction_db(
        np.concatenate([d3, d4]), *_two(d_hzn_m, h_e_m, z_g, a_e, delta_h_m, h_m, theta_los, d_sml, f_mhz)
    )
    a3, a4 = a34[:B], a34[B:]
    m_d = (a4 - a3) / (d4 - d3)
    a_d0 = a3 - m_d * d3

    d_min = np.abs(h_e_m[:, 0] - h_e_m[:, 1]) / 200e-3
    warn |= np.where(d_m < d_min, WARN_PATH_DISTANCE_TOO_SMALL_1, 0)
    warn |= np.where(d_m < 1e3, WARN_PATH_DISTANCE_TOO_SMALL_2, 0)
    warn |= np.where(d_m > 1000e3, WARN_PATH_DISTANCE_TOO_BIG_1, 0)
    warn |= np.where(d_m > 2000e3, WARN_PATH_DISTANCE_TOO_BIG_2, 0)

    in_los = d_m < d_sml
    a_ref = np.empty(B)
    mode = np.full(B, MODE_LINE_OF_SIGHT, dtype=np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        if in_los.all():
            a_ref[:] = _los_region(d_m, d_sml, d_ml, m_d, a_d0, h_e_m, z_g, delta_h_m, f_mhz)
        elif (~in_los).all():
            a_ref[:], tropo = _beyond_region(
                d_m, theta_hzn, d_hzn_m, h_e_m, a_e, n_s, f_mhz, theta_los, d_sml, d_ml, m_d, a_d0, cube
            )
            mode[:] = np.where(tropo, MODE_TROPOSCATTER, MODE_DIFFRACTION)
        else:
            i = np.flatnonzero(in_los)
            a_ref[i] = _los_region(
                d_m[i], d_sml[i], d_ml[i], m_d[i], a_d0[i], h_e_m[i], z_g[i], delta_h_m[i], f_mhz[i]
            )
            o = np.flatnonzero(~in_los)
            a_ref[o], tropo = _beyond_region(
                d_m[o],
                theta_hzn[o],
                d_hzn_m[o],
                h_e_m[o],
                a_e[o],
                n_s[o],
                f_mhz[o],
                theta_los[o],
                d_sml[o],
                d_ml[o],
                m_d[o],
                a_d0[o],
                cube[o],
            )
            mode[o] = np.where(tropo, MODE_TROPOSCATTER, MODE_DIFFRACTION)
    return np.maximum(a_ref, 0.0), mode, warn, err
