"""Data records of the topology core: the loss table (inputs, dB) and the topology (outputs) of Sec. 3.3."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

FloatArray = np.ndarray


def _finite_or_inf(name: str, a: np.ndarray, mask: np.ndarray | None = None) -> None:
    """Raise ValueError when a (where mask) holds NaN or -inf; +inf means "no radio link"."""
    v = a if mask is None else a[mask]
    if np.isnan(v).any():
        raise ValueError(f"{name} holds NaN")
    if np.isneginf(v).any():
        raise ValueError(f"{name} holds -inf")


def _as(name: str, a: ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
    """a as float64 broadcast to shape (a copy), or ValueError naming the array."""
    arr = np.asarray(a, dtype=np.float64)
    try:
        return np.array(np.broadcast_to(arr, shape), dtype=np.float64)
    except ValueError:
        raise ValueError(f"{name} has shape {arr.shape}, expected {shape} (or broadcastable)") from None


@dataclass(frozen=True, eq=False)
class LossTable:
    """Approximate path losses ĉ (dB) of every link a UAV can have, their limits, optional measured losses.

    base_db (M,): UAV i – base; uav_db (M, M): UAV i → UAV j (diagonal ignored); target_db (M, L):
    UAV i – target l. Limits: c̄_{i-0} (M,), c̄_{i-j} and the lower bound c_{i-j} (M, M), c̄_{i-(M+l)}
    (M, L). measured_* (same shapes, optional) are measured (faded) losses. +inf = no link; NaN raises.
    """

    base_db: FloatArray
    uav_db: FloatArray
    target_db: FloatArray
    base_limit_db: FloatArray
    uav_limit_db: FloatArray
    uav_min_db: FloatArray
    target_limit_db: FloatArray
    uav_ids: tuple[int, ...]
    measured_base_db: FloatArray | None = None
    measured_uav_db: FloatArray | None = None
    measured_target_db: FloatArray | None = None

    @property
    def m(self) -> int:
        """Number of UAVs M."""
        return int(self.base_db.shape[0])

    @property
    def n_targets(self) -> int:
        """Number of targets L."""
        return int(self.target_db.shape[1])

    def effective(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(base, uav, target) losses in dB used for capacities: max(approximate, measured) per link."""
        out = []
        for a, m in (
            (self.base_db, self.measured_base_db),
            (self.uav_db, self.measured_uav_db),
            (self.target_db, self.measured_target_db),
        ):
            out.append(a.copy() if m is None else np.maximum(a, m))
        return out[0], out[1], out[2]


def loss_table(
    base_db: ArrayLike,
    uav_db: ArrayLike,
    target_db: ArrayLike,
    *,
    base_limit_db: ArrayLike,
    uav_limit_db: ArrayLike,
    target_limit_db: ArrayLike,
    uav_min_db: ArrayLike = -np.inf,
    uav_ids: ArrayLike | None = None,
    measured_base_db: ArrayLike | None = None,
    measured_uav_db: ArrayLike | None = None,
    measured_target_db: ArrayLike | None = None,
) -> LossTable:
    """A validated LossTable (dB); limits broadcast (target limits (L,) per target); ValueError if bad."""
    base = np.asarray(base_db, dtype=np.float64)
    if base.ndim != 1:
        raise ValueError(f"base_db must be 1-D (M,), got shape {base.shape}")
    m = base.shape[0]
    tgt = np.asarray(target_db, dtype=np.float64)
    if tgt.ndim != 2 or tgt.shape[0] != m:
        raise ValueError(f"target_db must have shape (M, L) = ({m}, L), got {tgt.shape}")
    n_t = tgt.shape[1]
    uav = _as("uav_db", uav_db, (m, m)) if np.ndim(uav_db) == 2 else None
    if uav is None:
        raise ValueError(f"uav_db must have shape ({m}, {m}), got {np.shape(uav_db)}")
    off = ~np.eye(m, dtype=bool)
    tab_vals = {
        "base_limit_db": _as("base_limit_db", base_limit_db, (m,)),
        "uav_limit_db": _as("uav_limit_db", uav_limit_db, (m, m)),
        "uav_min_db": _as("uav_min_db", uav_min_db, (m, m)),
        "target_limit_db": _as("target_limit_db", target_limit_db, (m, n_t)),
    }
    for name, v in tab_vals.items():
        if np.isnan(v).any():
            raise ValueError(f"{name} holds NaN")
    if (tab_vals["uav_min_db"][off] > tab_vals["uav_limit_db"][off]).any():
        raise ValueError("uav_min_db exceeds uav_limit_db on some UAV pair")
    _finite_or_inf("base_db", base)
    _finite_or_inf("uav_db", uav, off)
    _finite_or_inf("target_db", tgt)
    measured: list[np.ndarray | None] = []
    for name, mv, shape in (
        ("measured_base_db", measured_base_db, (m,)),
        ("measured_uav_db", measured_uav_db, (m, m)),
        ("measured_target_db", measured_target_db, (m, n_t)),
    ):
        if mv is None:
            measured.append(None)
            continue
        arr = np.asarray(mv, dtype=np.float64)
        if arr.shape != shape:
            raise ValueError(f"{name} has shape {arr.shape}, expected {shape}")
        _finite_or_inf(name, arr, off if name == "measured_uav_db" else None)
        measured.append(arr.copy())
    ids = tuple(range(1, m + 1)) if uav_ids is None else tuple(int(i) for i in np.asarray(uav_ids).ravel())
    if len(ids) != m:
        raise ValueError(f"uav_ids has {len(ids)} entries, expected M = {m}")
    if len(set(ids)) != m:
        raise ValueError("uav_ids are not unique")
    return LossTable(
        base.copy(),
        uav,
        tgt.copy(),
        uav_ids=ids,
        measured_base_db=measured[0],
        measured_uav_db=measured[1],
        measured_target_db=measured[2],
        **tab_vals,
    )


@dataclass(frozen=True)
class Path:
    """One chain base → uavs[0] → … → uavs[-1] → target (UAV ids) and the flow assigned to it (dB margin)."""

    uavs: tuple[int, ...]
    flow: float
    shared: bool = False  # True when added by relaxing (35): it shares relays with another target


@dataclass(frozen=True, eq=False)
class Topology:
    """The reconfiguration's output: Ψ^l (L, M, M), φ (M,), ξ (M,) ∈ {0, M+l}, paths and flows per target.

    paths[l] are the chosen chains of target l (UAV ids); flow[l] their total; max_flow[l] is the step-4
    max-flow of target l (all UAVs); objective is (34) of the step-6 combination; unserved lists target
    indices (0-based) without a path; capacity (L, M+2, M+2) and max_flow_edges (L, M+2, M+2) are the
    graphs (31)–(33) (node 0 base, 1..M UAVs, M+1 target) and their step-4 flows.
    """

    uav_ids: tuple[int, ...]
    psi: np.ndarray
    phi: np.ndarray
    xi: np.ndarray
    paths: tuple[tuple[Path, ...], ...]
    flow: np.ndarray
    max_flow: np.ndarray
    objective: float
    unserved: tuple[int, ...]
    c_bar_db: float
    capacity: np.ndarray
    max_flow_edges: np.ndarray
    switched: tuple[bool, ...]
    relaxed: tuple[int, ...] = ()
    algorithm: str = "production"
    rule: str = "paper"
    version: int = 1
    reason: str = ""
    notes: tuple[str, ...] = field(default=())

    @property
    def n_targets(self) -> int:
        """Number of targets L."""
        return len(self.paths)
