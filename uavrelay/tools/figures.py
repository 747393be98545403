"""DIR/figures/*.png (matplotlib, Agg) of a finished run: from trajectories.csv, summary.json, the scenario.

The paper's checklist (design.md §8): trajectories over the terrain map, heights, speeds, the relay
paths at each reconfiguration, local costs, and the path loss of each routed hop against its limit
(``figure_losses``). The scenario (terrain, base, targets) is the one named by
DIR/scenario.toml when present, else the path given.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

FIG_SIZE_IN = (8.0, 6.0)
DPI = 100  # every figure is 800 × 600 pixels


def read_trajectories(path: Path) -> dict[int, np.ndarray]:
    """trajectories.csv as uav → array of rows (t, x, y, z, vx, vy, vz), in time order."""
    rows: dict[int, list[list[float]]] = {}
    with path.open() as fh:
        for r in csv.DictReader(fh):
            vals = [float(r[k]) for k in ("t_s", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps")]
            rows.setdefault(int(float(r["uav"])), []).append(vals)
    return {u: np.asarray(v, dtype=np.float64) for u, v in sorted(rows.items())}


def make_figures(run_dir: Path, scenario: Path | None = None) -> list[Path]:
    """Write DIR/figures/{trajectories,heights,speeds,reconfigurations,costs,losses}.png; returns them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uavrelay.runtime import build_world
    from uavrelay.scenario import load_scenario
    from uavrelay.tools.figure_losses import draw_routed_losses
    from uavrelay.tools.scene import scene_extent, terrain_grid

    run_dir = Path(run_dir)
    traj_path, summary_path = run_dir / "trajectories.csv", run_dir / "summary.json"
    for p in (traj_path, summary_path):
        if not p.is_file():
            raise FileNotFoundError(f"make_figures: {p} is missing (did the world finish?)")
    scn_path = scenario or _scenario_of(run_dir)
    scn = load_scenario(scn_path)
    traj = read_trajectories(traj_path)
    summary: dict[str, Any] = json.loads(summary_path.read_text())
    xs, ys, h = terrain_grid(build_world(scn), scene_extent(scn))
    out = run_dir / "figures"
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    base = scn.base.pos_enu_m
    t_end = float(summary.get("duration_s", scn.duration_s))
    targets = [
        (
            t.name,
            np.asarray(t.start_enu_m),
            np.asarray(t.start_enu_m) + t_end * np.asarray(t.velocity_enu_mps),
        )
        for t in scn.targets
    ]

    def terrain_axes(title: str) -> Any:
        fig, ax = plt.subplots(figsize=FIG_SIZE_IN, dpi=DPI)
        im = ax.imshow(h, origin="lower", extent=(xs[0], xs[-1], ys[0], ys[-1]), cmap="terrain", alpha=0.8)
        fig.colorbar(im, ax=ax, label="terrain height (m)")
        ax.plot(base[0], base[1], "k^", ms=10, label="base")
        for name, p0, p1 in targets:
            ax.plot([p0[0], p1[0]], [p0[1], p1[1]], "m--", lw=1)
            ax.plot(p1[0], p1[1], "ms", ms=8)
            ax.annotate(name, (p1[0], p1[1]), textcoords="offset points", xytext=(5, 5))
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        ax.set_title(title)
        return fig, ax

    def save(fig: Any, name: str) -> None:
        path = out / f"{name}.png"
        fig.savefig(path, dpi=DPI)
        plt.close(fig)
        written.append(path)

    fig, ax = terrain_axes(f"{scn.name}: UAV trajectories (top view)")
    for u, a in traj.items():
        ax.plot(a[:, 1], a[:, 2], lw=1.5, label=f"UAV {u}")
        ax.plot(a[-1, 1], a[-1, 2], "o", color=ax.lines[-1].get_color())
    ax.legend(loc="upper right", fontsize=8)
    save(fig, "trajectories")

    for name, label, fn in (
        ("heights", "height (m)", lambda a: a[:, 3]),
        ("speeds", "speed (m/s)", lambda a: np.linalg.norm(a[:, 4:7], axis=1)),
    ):
        fig, ax = plt.subplots(figsize=FIG_SIZE_IN, dpi=DPI)
        for u, a in traj.items():
            ax.plot(a[:, 0], fn(a), label=f"UAV {u}")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(label)
        ax.set_title(f"{scn.name}: {name}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, name)

    reconf = summary.get("reconfigurations", [])
    n = max(len(reconf), 1)
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=FIG_SIZE_IN, dpi=DPI, squeeze=False)
    for i, ax in enumerate(axes.ravel()):
        if i >= len(reconf):
            ax.axis("off")
            continue
        rc = reconf[i]
        t_r = float(rc["t"])
        ax.imshow(h, origin="lower", extent=(xs[0], xs[-1], ys[0], ys[-1]), cmap="terrain", alpha=0.6)
        at = {u: _at(a, t_r) for u, a in traj.items()}
        routed = [(p, "-") for p in rc.get("paths", [])]
        for path, style in routed + [(p, "--") for p in rc.get("pending", [])]:  # pending: held, not routed
            l, uavs = int(path[0]), [int(u) for u in path[1]]
            if l >= len(targets):
                continue
            pts = [np.asarray(base[:2])] + [at[u] for u in uavs if at.get(u) is not None]
            tgt = targets[l][1] + t_r * np.asarray(scn.targets[l].velocity_enu_mps)
            pts.append(tgt[:2])
            arr = np.asarray(pts)
            ax.plot(arr[:, 0], arr[:, 1], style, lw=1.5, color=f"C{l}")
        for u, xy in at.items():
            if xy is not None:
                ax.plot(xy[0], xy[1], "ko", ms=3)
                ax.annotate(str(u), (xy[0], xy[1]), fontsize=6)
        ax.plot(base[0], base[1], "k^", ms=5)
        ax.set_title(f"t={t_r:.0f} s v{rc.get('version')} {rc.get('reason', '')}"[:40], fontsize=7)
        ax.set_xticks([])
        ax.set_yticks([])
    if not reconf:
        axes[0, 0].axis("on")
        axes[0, 0].set_title("no reconfiguration")
    fig.suptitle(f"{scn.name}: relay paths at each reconfiguration (dashed: pending admission)")
    fig.tight_layout()
    save(fig, "reconfigurations")

    costs = _read_rows(run_dir / "costs.csv")
    fig, ax = plt.subplots(figsize=FIG_SIZE_IN, dpi=DPI)
    for u in sorted({int(r["uav"]) for r in costs}):
        rows_u = [r for r in costs if int(r["uav"]) == u and float(r["cost"]) >= 0]
        ax.plot(
            [float(r["t_s"]) for r in rows_u], [max(float(r["cost"]), 1e-6) for r in rows_u], label=f"UAV {u}"
        )
    ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("local MPC cost J_i (27)")
    ax.set_title(f"{scn.name}: local MPC costs")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, "costs")

    fig = draw_routed_losses(
        plt,
        _read_rows(run_dir / "losses.csv"),
        reconf,
        [t.name for t in scn.targets],
        scn.to_hop_limits(),
        t_end,
        f"{scn.name}: path loss of each routed hop against its limit",
        FIG_SIZE_IN,
        DPI,
    )
    save(fig, "losses")
    return written


def _read_rows(path: Path) -> list[dict[str, str]]:
    """Rows of a CSV the world wrote (a missing file is an error naming it)."""
    if not path.is_file():
        raise FileNotFoundError(f"make_figures: {path} is missing (did the world finish?)")
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _at(a: np.ndarray, t_s: float) -> np.ndarray | None:
    """A UAV's (x, y) at the last row at or before t_s, or None if it was not flying then."""
    i = int(np.searchsorted(a[:, 0], t_s + 1e-9)) - 1
    if i < 0 or (a[-1, 0] < t_s - 1e-9 and t_s - a[-1, 0] > 1.5):
        return None
    return np.asarray(a[i, 1:3])


def _scenario_of(run_dir: Path) -> Path:
    """The scenario file a run used (DIR/scenario.toml written by the launcher)."""
    p = run_dir / "scenario.toml"
    if not p.is_file():
        raise FileNotFoundError(f"make_figures: {p} is missing; pass the scenario path")
    return p
