"""world.outage: each tick without service classed by its best chain (fade, placement, none)."""

from __future__ import annotations

import numpy as np

from uavrelay.limits import HopLimits
from world.outage import LossFn, classify_tick, outage_causes

LIMITS = HopLimits(110.0, 105.0, (108.0,))
POS = {
    "base": np.array([0.0, 0.0, 0.0]),
    "uav1": np.array([1000.0, 0.0, 0.0]),
    "uav2": np.array([2000.0, 0.0, 0.0]),
    "target0": np.array([3000.0, 0.0, 0.0]),
}


def model(db: float) -> LossFn:
    """A model loss function giving db on every link."""
    return lambda tx, rx: np.full(len(tx), db)


def test_served_fade_placement_and_none() -> None:
    one = [[0, [1], 40.0]]
    ok = {"base|uav1": 100.0, "target0|uav1": 100.0}
    assert classify_tick(one, 0, POS, ok, LIMITS, model(100.0)) == "served"
    faded = {"base|uav1": 100.0, "target0|uav1": 109.0}  # 1 dB over T's limit
    assert classify_tick(one, 0, POS, faded, LIMITS, model(100.0)) == "fade/1relay"  # model within
    assert classify_tick(one, 0, POS, faded, LIMITS, model(109.0)) == "placement/1relay"
    assert classify_tick([], 0, POS, ok, LIMITS, model(100.0)) == "none"
    two = [[0, [1, 2], 30.0], [0, [1], 10.0]]
    both = {"base|uav1": 100.0, "uav1|uav2": 106.0, "target0|uav2": 100.0, "target0|uav1": 112.0}
    # the best chain by true worst margin is [1, 2] (−1 dB) rather than [1] (−4 dB)
    assert classify_tick(two, 0, POS, both, LIMITS, model(110.0)) == "placement/2relay"


def test_counts_start_at_first_service() -> None:
    one = [[0, [1], 40.0]]
    bad = {"base|uav1": 100.0, "target0|uav1": 120.0}
    good = {"base|uav1": 100.0, "target0|uav1": 100.0}
    ticks = [(0.0, one, POS, bad), (1.0, [], POS, good), (2.0, one, POS, good), (3.0, one, POS, bad)]
    assert outage_causes(ticks, 1, LIMITS, model(100.0)) == [{"fade/1relay": 1, "served": 1}]


def test_diagnose_names_a_missing_run_in_one_line(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from uavrelay.tools.cli import main

    assert main(["diagnose", str(tmp_path), "--scenario", "scenarios/paper_scenario1.toml"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("uavrelay diagnose: error:") and "summary.json" in err and "\n" not in err
