"""The path-loss figure: each routed hop's true loss against its limit, while it is routed.

A hop is *routed* from the reconfiguration that put it in a chain of the topology in force until the
next reconfiguration (summary.json's ``reconfigurations``); pending chains carry no traffic and are
left out. One panel per target: every hop of its chains as loss − limit (dB; ≤ 0 is within the
limit), so hops of different limits share one axis and the links that matter are the only ones drawn.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from uavrelay.limits import HopLimits, chain_hops, link_name


def routed_hops(
    reconfigurations: Sequence[Mapping[str, Any]], t_end_s: float, n_targets: int
) -> dict[int, dict[str, tuple[str, list[tuple[float, float]]]]]:
    """Per target index: link name → (hop kind "base" | "uav" | "target", [(t_from, t_to) s while routed])."""
    out: dict[int, dict[str, tuple[str, list[tuple[float, float]]]]] = {l: {} for l in range(n_targets)}
    rcs = sorted(reconfigurations, key=lambda r: float(r["t"]))
    for i, rc in enumerate(rcs):
        t0 = float(rc["t"])
        t1 = float(rcs[i + 1]["t"]) if i + 1 < len(rcs) else t_end_s
        if t1 <= t0:
            continue
        for entry in rc.get("paths", []):
            l, uavs = int(entry[0]), [int(u) for u in entry[1]]
            if not uavs or not 0 <= l < n_targets:
                continue
            for a, b, kind in chain_hops(uavs, l):
                name = link_name(a, b)
                _, spans = out[l].setdefault(name, (kind, []))
                if spans and math.isclose(spans[-1][1], t0):
                    spans[-1] = (spans[-1][0], t1)
                else:
                    spans.append((t0, t1))
    return out


def draw_routed_losses(
    plt: Any,
    losses: Sequence[Mapping[str, str]],
    reconfigurations: Sequence[Mapping[str, Any]],
    target_names: Sequence[str],
    limits: HopLimits,
    t_end_s: float,
    title: str,
    fig_size_in: tuple[float, float],
    dpi: int,
) -> Any:
    """The figure (matplotlib): per target, loss − limit (dB) of each hop of its chains while routed."""
    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    by_link: dict[str, list[tuple[float, float]]] = {}
    for r in losses:
        by_link.setdefault(r["link"], []).append((float(r["t_s"]), float(r["loss_db"])))
    for name, rows in by_link.items():
        a = np.asarray(sorted(rows), dtype=np.float64)
        series[name] = (a[:, 0], a[:, 1])
    hops = routed_hops(reconfigurations, t_end_s, len(target_names))
    n = max(len(target_names), 1)
    cols = 1 if n == 1 else 2
    rows_n = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows_n, cols, figsize=fig_size_in, dpi=dpi, squeeze=False, sharex=True)
    for l, ax in enumerate(axes.ravel()):
        if l >= len(target_names):
            ax.axis("off")
            continue
        drawn = 0
        for name, (kind, spans) in sorted(hops[l].items()):
            if name not in series:
                continue
            limit = limits.of(kind, l)
            ts, vs = series[name]
            inside = np.zeros(ts.shape, dtype=bool)
            for t0, t1 in spans:
                inside |= (ts > t0) & (ts <= t1 + 1e-9)
            if not inside.any():
                continue
            y = np.where(inside, vs - limit, np.nan)
            ax.plot(ts, y, lw=1, label=f"{name} ({limit:.0f} dB)")
            drawn += 1
        ax.axhline(0.0, color="k", ls="--", lw=1)
        ax.set_title(f"{target_names[l]}: hops of its routed chains", fontsize=8)
        ax.set_ylabel("loss − limit (dB)", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
        if drawn:
            ax.legend(fontsize=5, ncol=2)
        else:
            ax.text(0.5, 0.5, "never routed", ha="center", va="center", transform=ax.transAxes)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)", fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
