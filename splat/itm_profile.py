"""ITM terrain-profile analysis (horizons, Δh, effective heights), vectorised over a batch of profiles.

A batch is a padded profile matrix: ``n`` (B,) intervals, ``step_m`` (B,) interval length and
``heights_m`` (B, P) with P ≥ max(n) + 1, row b valid in columns 0..n[b] (padding is ignored).
The arithmetic follows NTIA's reference ITM 1.2.2 / v1.4 (QuickPfl, FindHorizons, ComputeDeltaH,
LinearLeastSquaresFit) operation for operation wherever an ``int()`` truncation follows, so that
integer boundaries fall where the reference puts them (docs/propagation.md, "ITM details that bite").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class ProfileBatch:
    """A padded batch of ITM profiles: ``n`` (B,), ``step_m`` (B,), ``heights_m`` (B, P)."""

    n: IntArray
    step_m: FloatArray
    heights_m: FloatArray

    @property
    def size(self) -> int:
        """Number of profiles in the batch."""
        return int(self.n.shape[0])

    def end_height_m(self) -> FloatArray:
        """Ground height at the receiver end of each profile, (B,) metres."""
        return np.take_along_axis(self.heights_m, self.n[:, None], axis=1)[:, 0]

    @staticmethod
    def from_profiles(profiles: list[FloatArray] | list[list[float]]) -> ProfileBatch:
        """Build a batch from NTIA-format profiles ``[n, step_m, h_0 … h_n]`` of any lengths."""
        arrs = [np.asarray(p, dtype=np.float64) for p in profiles]
        if not arrs:
            raise ValueError("empty list of profiles")
        n = np.empty(len(arrs), dtype=np.int64)
        step = np.empty(len(arrs), dtype=np.float64)
        width = 0
        for b, a in enumerate(arrs):
            if a.ndim != 1 or a.size < 4:
                raise ValueError(f"profile {b}: expected [n, step_m, h_0 ... h_n] with n >= 1")
            n[b] = int(a[0])
            step[b] = a[1]
            if n[b] < 1 or a.size != n[b] + 3:
                raise ValueError(
                    f"profile {b}: pfl[0] = {a[0]} intervals needs {int(a[0]) + 3} values, got {a.size}"
                )
            width = max(width, n[b] + 1)
        heights = np.empty((len(arrs), width), dtype=np.float64)
        for b, a in enumerate(arrs):
            heights[b, : n[b] + 1] = a[2:]
            heights[b, n[b] + 1 :] = a[-1]
        return ProfileBatch(n=n, step_m=step, heights_m=heights)


@dataclass(frozen=True)
class ProfileParams:
    """What ITM extracts from a profile: all arrays (B,) or (B, 2) for [tx, rx]."""

    d_m: FloatArray
    theta_hzn: FloatArray
    d_hzn_m: FloatArray
    h_e_m: FloatArray
    delta_h_m: FloatArray


def _fdim(a: NDArray[np.floating], b: NDArray[np.floating] | float) -> FloatArray:
    """C ``fdim``: a − b where a > b, else 0."""
    return np.where(a > b, a - b, 0.0)


def mean_system_height_m(prof: ProfileBatch) -> FloatArray:
    """Average profile height ignoring the first and last 10 % of points (ITM_P2P_TLS), (B,) m."""
    n = prof.n
    p10 = (0.1 * n).astype(np.int64)
    cols = np.arange(prof.heights_m.shape[1])[None, :]
    mask = (cols >= p10[:, None]) & (cols <= (n - p10)[:, None])
    total = np.where(mask, prof.heights_m, 0.0).sum(axis=1)
    return total / (n - 2 * p10 + 1)


def find_horizons(prof: ProfileBatch, a_e_m: FloatArray, h_m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Terminal horizon angles (rad) and distances (m), each (B, 2); distances as running sums."""
    n, xi, hts = prof.n, prof.step_m, prof.heights_m
    B, P = hts.shape
    d = n * xi
    z_tx = hts[:, 0] + h_m[:, 0]
    z_rx = prof.end_height_m() + h_m[:, 1]
    theta = np.empty((B, 2))
    dh = np.empty((B, 2))
    theta[:, 0] = (z_rx - z_tx) / d - d / (2 * a_e_m)
    theta[:, 1] = -(z_rx - z_tx) / d - d / (2 * a_e_m)
    dh[:, 0] = d
    dh[:, 1] = d
    if P <= 2:
        return theta, dh
    # Running sums in the reference's order: d_tx += xi, d_rx -= xi (not k * xi).
    acc = np.empty((B, P - 1))
    acc[:, 0] = d
    acc[:, 1:] = xi[:, None]
    d_rx = np.subtract.accumulate(acc, axis=1)[:, 1:]
    acc[:, 0] = xi
    d_tx = np.add.accumulate(acc[:, :-1], axis=1)
    inner = hts[:, 1 : P - 1]
    invalid = np.arange(1, P - 1)[None, :] >= n[:, None]
    two_ae = (2 * a_e_m)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        th_tx = inner - z_tx[:, None]
        th_tx /= d_tx
        th_tx -= d_tx / two_ae
        th_rx = inner - z_rx[:, None]
        th_rx /= d_rx
        th_rx -= d_rx / two_ae
    th_tx[invalid] = -np.inf
    th_rx[invalid] = -np.inf
    rows = np.arange(B)
    k_tx = np.argmax(th_tx, axis=1)
    k_rx = np.argmax(th_rx, axis=1)
    best_tx = th_tx[rows, k_tx]
    best_rx = th_rx[rows, k_rx]
    up_tx = best_tx > theta[:, 0]
    up_rx = best_rx > theta[:, 1]
    theta[:, 0] = np.where(up_tx, best_tx, theta[:, 0])
    dh[:, 0] = np.where(up_tx, d_tx[rows, k_tx], dh[:, 0])
    theta[:, 1] = np.where(up_rx, best_rx, theta[:, 1])
    dh[:, 1] = np.where(up_rx, d_rx[rows, k_rx], dh[:, 1])
    return theta, dh


@dataclass(frozen=True)
class PrefixSums:
    """Row prefix sums of y and of k·y, (B, P + 1), for O(1) least-squares fits over any index range."""

    y: FloatArray
    cy: FloatArray
    cky: FloatArray

    @staticmethod
    def of(y: FloatArray) -> PrefixSums:
        """Prefix sums of a (B, P) array."""
        B, P = y.shape
        cy = np.zeros((B, P + 1))
        cky = np.zeros((B, P + 1))
        np.cumsum(y, axis=1, out=cy[:, 1:])
        np.cumsum(y * np.arange(P), axis=1, out=cky[:, 1:])
        return PrefixSums(y=y, cy=cy, cky=cky)


def least_squares_fit(
    n: IntArray, step: FloatArray, pre: PrefixSums, d_start: FloatArray, d_end: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Least-squares line over y[:, i_start..i_end] (LinearLeastSquaresFit): its values at 0 and n."""
    npf = n.astype(np.float64)
    i_start = _fdim(d_start / step, 0.0).astype(np.int64)
    i_end = n - _fdim(npf, d_end / step).astype(np.int64)
    bad = i_end <= i_start
    if np.any(bad):
        i_start = np.where(bad, _fdim(i_start.astype(np.float64), 1.0).astype(np.int64), i_start)
        i_end = np.where(bad, n - _fdim(npf, i_end + 1.0).astype(np.int64), i_end)
    x_len = (i_end - i_start).astype(np.float64)
    mid0 = -0.5 * x_len
    mid_end = i_end + mid0
    rows = np.arange(n.shape[0])
    y_s = pre.y[rows, i_start]
    y_e = pre.y[rows, i_end]
    s_int = pre.cy[rows, i_end] - pre.cy[rows, i_start + 1]
    sk_int = pre.cky[rows, i_end] - pre.cky[rows, i_start + 1]
    sum_y = 0.5 * (y_s + y_e) + s_int
    scaled = 0.5 * (y_s - y_e) * mid0 + sk_int + (mid0 - i_start) * s_int
    with np.errstate(divide="ignore", invalid="ignore"):
        sum_y = sum_y / x_len
        scaled = scaled * 12.0 / ((x_len * x_len + 2.0) * x_len)
    return sum_y - scaled * mid_end, sum_y + scaled * (npf - mid_end)


def delta_h_m(prof: ProfileBatch, d_start: FloatArray, d_end: FloatArray) -> FloatArray:
    """Terrain irregularity Δh between two distances (ComputeDeltaH: interdecile range), (B,) m."""
    n, xi, hts = prof.n, prof.step_m, prof.heights_m
    B = prof.size
    x_start = d_start / xi
    x_end = d_end / xi
    span = x_end - x_start
    short = span < 2.0
    p10 = (0.1 * (span + 8.0)).astype(np.int64)
    p10 = np.minimum(np.maximum(4, p10), 25)
    ns = 10 * p10 - 5
    p90 = ns - p10
    np_s = (ns - 1).astype(np.float64)
    stride = span / np_s
    i0 = x_start.astype(np.int64)
    x_rel0 = x_start - (i0 + 1.0)
    width = int(ns.max())
    j = np.arange(width, dtype=np.float64)[None, :]
    # Interpolation points of the reference's walk: offset t from pfl index i0 + 1, one step apart.
    t = x_rel0[:, None] + j * stride[:, None]
    k = np.ceil(np.maximum(t, 0.0))
    i = np.minimum(i0[:, None] + k.astype(np.int64), (n - 1)[:, None])
    frac = t - (i - i0[:, None])
    np.clip(i, 0, hts.shape[1] - 2, out=i)
    flat = hts.ravel()
    base = (np.arange(B) * hts.shape[1])[:, None] + i
    h_lo = flat[base]
    h_hi = flat[base + 1]
    s = h_hi + (h_hi - h_lo) * frac
    invalid = j >= ns[:, None]
    s[invalid] = 0.0
    # Least-squares line over all ns points (ends weighted 1/2), as LinearLeastSquaresFit on s.
    s0 = s[:, 0]
    se = s[np.arange(B), ns - 1]
    x_len = np_s
    mid0 = -0.5 * x_len
    tot = s.sum(axis=1)
    totk = s @ j[0]
    sum_y = (tot - 0.5 * (s0 + se)) / x_len
    interior = tot - s0 - se
    interior_k = totk - se * np_s
    scaled = 0.5 * (s0 - se) * mid0 + interior_k + mid0 * interior
    scaled = scaled * 12.0 / ((x_len * x_len + 2.0) * x_len)
    mid_end = np_s + mid0
    fit1 = sum_y - scaled * mid_end
    fit2 = sum_y + scaled * (np_s - mid_end)
    slope = (fit2 - fit1) / np_s
    diffs = j * slope[:, None]  # becomes fit − s = −(s − fit), exactly: sort ascending for the largest
    diffs += fit1[:, None]
    diffs -= s
    diffs[invalid] = np.inf
    diffs.sort(axis=1)
    rows = np.arange(B)
    q10 = -diffs[rows, p10 - 1]
    q90 = -diffs[rows, p90]
    dh = (q10 - q90) / (1.0 - 0.8 * np.exp(-(d_end - d_start) / 50e3))
    return np.where(short, 0.0, dh)


def quick_pfl(prof: ProfileBatch, gamma_e: FloatArray, h_m: FloatArray) -> ProfileParams:
    """Horizons, effective heights and Δh of each profile (QuickPfl); h_m (B, 2) antenna heights."""
    n, xi, hts = prof.n, prof.step_m, prof.heights_m
    d = n * xi
    a_e = 1 / gamma_e
    theta, d_hzn = find_horizons(prof, a_e, h_m)
    d_start = np.minimum(15.0 * h_m[:, 0], 0.1 * d_hzn[:, 0])
    d_end = d - np.minimum(15.0 * h_m[:, 1], 0.1 * d_hzn[:, 1])
    dh = delta_h_m(prof, d_start, d_end)
    los = d_hzn[:, 0] + d_hzn[:, 1] > 1.5 * d
    pre = PrefixSums.of(hts)
    fit_tx, _ = least_squares_fit(n, xi, pre, d_start, np.where(los, d_end, 0.9 * d_hzn[:, 0]))
    _, fit_rx = least_squares_fit(n, xi, pre, np.where(los, d_start, d - 0.9 * d_hzn[:, 1]), d_end)
    h_e = np.empty_like(h_m)
    h_e[:, 0] = h_m[:, 0] + _fdim(hts[:, 0], fit_tx)
    h_e[:, 1] = h_m[:, 1] + _fdim(prof.end_height_m(), fit_rx)
    if np.any(los):
        he = h_e[los]
        ae = a_e[los, None]
        dhl = dh[los, None]
        dl = d[los]
        dz = np.sqrt(2.0 * he * ae) * np.exp(-0.07 * np.sqrt(dhl / np.maximum(he, 5.0)))
        comb = dz[:, 0] + dz[:, 1]
        grow = comb <= dl
        q = np.where(grow, (dl / comb) ** 2, 1.0)
        he = np.where(grow[:, None], he * q[:, None], he)
        dz2 = np.sqrt(2.0 * he * ae) * np.exp(-0.07 * np.sqrt(dhl / np.maximum(he, 5.0)))
        dz = np.where(grow[:, None], dz2, dz)
        qq = np.sqrt(2.0 * he * ae)
        th = (0.65 * dhl * (qq / dz - 1.0) - 2.0 * he) / qq
        h_e[los] = he
        d_hzn[los] = dz
        theta[los] = th
    return ProfileParams(d_m=d, theta_hzn=theta, d_hzn_m=d_hzn, h_e_m=h_e, delta_h_m=dh)
