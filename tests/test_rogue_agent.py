"""A rogue agent cannot move itself: the world integrates the commanded velocity within the UAV's limits.

Through the real processes: the world, the ground station and agents 1, 2 and 4 of paper scenario 1
in lockstep; UAV 3 is played by this test, a client that holds UAV 3's liveliness token and answers
every tick with a position 1 km away and a velocity of 100 m/s.
"""

from __future__ import annotations

import csv
import json
import math
import threading
from pathlib import Path

import numpy as np
from system_util import SystemRun

from uavrelay import keys
from uavrelay.messages import Tick, UavReport
from uavrelay.scenario import load_scenario

ROGUE = 3
DURATION_S = 30.0


def test_a_rogue_position_and_speed_move_the_uav_only_as_its_limits_allow(tmp_path: Path) -> None:
    with SystemRun(
        "paper_scenario1.toml", tmp_path, mode="lockstep", duration=DURATION_S, without=frozenset({ROGUE})
    ) as run:
        assert run.bus is not None
        bus, rid = run.bus, run.launch.run_id
        answered = threading.Event()

        def answer(tick: Tick, _key: str) -> None:
            own = tick.state_of(ROGUE)
            if own is None or tick.final:
                return
            far = np.asarray(own.pos_enu_m) + np.array([1000.0, 0.0, 0.0])
            bus.publish(
                keys.state(rid, ROGUE),
                UavReport(
                    uav=ROGUE, k=tick.k, t_s=tick.t_s + 1.0, pos_enu_m=far.tolist(),
                    vel_mps=[100.0, 0.0, 0.0], plan_enu_m=[far.tolist()], status="solved", cost=0.0,
                    slacks={}, solve_ms=0.0, step_ms=0.0, topology_version=tick.topology_version,
                ),
            )  # fmt: skip
            answered.set()

        bus.subscribe(keys.tick(rid), Tick, answer)
        token = bus.token(keys.alive(rid, ROGUE))
        run.obs.wait_for(lambda m: isinstance(m, Tick) and m.final, 240.0, "the final tick")
        assert answered.is_set()
        assert run.wait_exit("world", 60.0) == 0
        del token
    summary = json.loads((tmp_path / "summary.json").read_text())
    breaches = summary["command_breaches"]
    assert breaches["by_uav"].get(str(ROGUE), 0) >= DURATION_S - 2  # every answered tick, none of the others
    assert set(breaches["by_uav"]) == {str(ROGUE)}
    assert breaches["max_report_offset_m"] >= 999.0
    assert summary["hard_violations"]["speed_mps"] > 70.0  # the command's excess is reported
    lim = load_scenario(
        Path(__file__).resolve().parents[1] / "scenarios" / "paper_scenario1.toml"
    ).to_uav_limits(ROGUE)
    with (tmp_path / "trajectories.csv").open() as fh:
        rows = [r for r in csv.DictReader(fh) if int(float(r["uav"])) == ROGUE]
    xyz = np.array([[float(r[k]) for k in ("x_m", "y_m", "z_m")] for r in rows])
    vel = np.array([[float(r[k]) for k in ("vx_mps", "vy_mps", "vz_mps")] for r in rows])
    assert len(rows) >= DURATION_S - 2
    step = np.diff(xyz, axis=0)
    assert lim.speed_excess_mps(step) <= 1e-9  # moved within the speed set each second (T_S = 1 s)
    assert lim.speed_excess_mps(vel) <= 1e-9
    assert float(np.max(np.abs(np.diff(vel, axis=0)))) <= max(lim.accel_mps2) + 1e-9
    start = np.asarray(
        load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "paper_scenario1.toml")
        .uav(ROGUE)
        .start_enu_m
    )
    assert math.dist(xyz[-1], start) < DURATION_S * lim.s_bar_mps  # nowhere near 1 km per tick
