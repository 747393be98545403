"""`uavrelay bench topology`: seconds per reconfiguration, production for M ∈ {4, 8, 16, 32}, L ∈ {2, 4}
and the paper's exhaustive reference for M ≤ 5, on seeded random loss tables (design.md §10)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ground_station.model import LossTable, Topology, loss_table
from ground_station.production import lp_bound
from ground_station.reconfigure import reconfigure
from uavrelay.tools.bench.common import summary, time_runs

SIZES = (4, 8, 16, 32)
TARGETS = (2, 4)
REFERENCE_SIZES = (4, 5)
BASE_ENU_M = (6000.0, 1000.0, 150.0)


def random_loss_table(rng: np.random.Generator, m: int, n_targets: int) -> LossTable:
    """A loss table (dB) of m UAVs in the paper's airspace and n_targets targets in the north: free-space
    loss at 2.4 GHz plus 4 dB log-normal shadowing; the paper's limits (Table 1)."""
    uav = rng.uniform((500.0, 1250.0, 200.0), (5800.0, 5500.0, 600.0), (m, 3))
    tgt = rng.uniform((100.0, 5500.0, 10.0), (6000.0, 7000.0, 10.0), (n_targets, 3))

    def fspl(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d = np.maximum(np.linalg.norm(a - b, axis=-1), 1.0)
        return 20.0 * np.log10(d) + 40.05 + rng.normal(0.0, 4.0, d.shape)

    base = fspl(uav, np.asarray(BASE_ENU_M))
    uu = fspl(uav[:, None], uav[None])
    uu = (uu + uu.T) / 2.0
    limits = np.resize(np.array([112.0, 108.0]), n_targets)
    return loss_table(
        base,
        uu,
        fspl(uav[:, None], tgt[None]),
        base_limit_db=110.0,
        uav_limit_db=105.0,
        uav_min_db=85.0,
        target_limit_db=limits,
    )


def run(runs: int = 5, quick: bool = False) -> list[dict[str, Any]]:
    """Time every topology case; quick=True shrinks sizes (for tests of the plumbing only)."""
    sizes = (3, 4) if quick else SIZES
    ref_sizes = (3,) if quick else REFERENCE_SIZES
    results = []
    for algorithm, ms in (("production", sizes), ("reference", ref_sizes)):
        for m in ms:
            for n_t in TARGETS:
                rng = np.random.default_rng(1000 * m + n_t)
                tables = [random_loss_table(rng, m, n_t) for _ in range(runs + 1)]
                it = iter(tables)
                proved: list[bool] = []
                topos: list[Topology] = []

                def work(
                    alg: str = algorithm, it: Any = it, proved: list[bool] = proved, topos: list = topos
                ) -> None:
                    topo = reconfigure(next(it), algorithm=alg)
                    proved.append(not any("not proved" in n for n in topo.notes))
                    topos.append(topo)

                secs = time_runs(work, runs, warmup=1)
                # quality, outside the timing: (34) over the LP relaxation's bound, where all are served
                ratios = [
                    t.objective / b
                    for t in topos[1:]
                    if not t.unserved and (b := lp_bound(t.capacity)) > 0 and algorithm == "production"
                ]
                results.append(
                    summary(
                        f"{algorithm}/M={m},L={n_t}",
                        "s",
                        "s",
                        secs,
                        percentiles=True,
                        rule="limits" if algorithm == "production" else "paper",
                        optimal_proved=int(sum(proved[1:])),
                        tables=runs,
                        objective_over_lp_bound_median=float(np.median(ratios)) if ratios else None,
                        objective_over_lp_bound_min=float(min(ratios)) if ratios else None,
                    )
                )
    return results
