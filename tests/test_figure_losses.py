"""The loss figure draws only routed hops, each only while it is routed (pending chains excluded)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from uavrelay.limits import HopLimits
from uavrelay.tools.figure_losses import draw_routed_losses, routed_hops

RECONF = [
    {"t": 0.0, "paths": [], "pending": [[0, [1, 2]]]},
    {"t": 10.0, "paths": [[0, [1, 2]], [1, [3]]], "pending": []},
    {"t": 20.0, "paths": [[0, [1, 2]]], "pending": [[1, [3, 4]]]},
    {"t": 30.0, "paths": [[0, [2]], [1, [3]]], "pending": []},
]


def test_hops_are_routed_between_reconfigurations_and_contiguous_spans_merge() -> None:
    hops = routed_hops(RECONF, 40.0, 2)
    assert hops[0] == {
        "base|uav1": ("base", [(10.0, 30.0)]),
        "uav1|uav2": ("uav", [(10.0, 30.0)]),
        "target0|uav2": ("target", [(10.0, 40.0)]),  # [1, 2] then [2]: still routed
        "base|uav2": ("base", [(30.0, 40.0)]),
    }
    assert hops[1] == {
        "base|uav3": ("base", [(10.0, 20.0), (30.0, 40.0)]),
        "target1|uav3": ("target", [(10.0, 20.0), (30.0, 40.0)]),
    }
    assert "uav3|uav4" not in hops[1]  # pending only


def test_the_figure_plots_loss_minus_limit_only_while_routed() -> None:
    limits = HopLimits(110.0, 105.0, (112.0, 108.0))
    ts = np.arange(0.0, 41.0)
    links = ["base|uav1", "uav1|uav2", "target0|uav2", "base|uav2", "base|uav3", "target1|uav3", "uav3|uav4"]
    losses = [{"t_s": str(t), "link": n, "loss_db": str(100.0 + k)} for t in ts for k, n in enumerate(links)]
    fig = draw_routed_losses(plt, losses, RECONF, ["T1", "T2"], limits, 40.0, "x", (8.0, 6.0), 100)
    ax1, ax2 = fig.axes[:2]
    lines = {ln.get_label().split(" ")[0]: ln for ln in ax2.get_lines() if not ln.get_label().startswith("_")}
    assert set(lines) == {"base|uav3", "target1|uav3"}
    x, y = (np.asarray(v, dtype=float) for v in lines["target1|uav3"].get_data())
    routed = ((x > 10) & (x <= 20)) | ((x > 30) & (x <= 40))
    assert np.all(np.isnan(y[~routed])) and np.allclose(y[routed], 105.0 - 108.0)
    assert {ln.get_label().split(" ")[0] for ln in ax1.get_lines() if not ln.get_label().startswith("_")} == {
        "base|uav1",
        "uav1|uav2",
        "target0|uav2",
        "base|uav2",
    }
    plt.close(fig)
