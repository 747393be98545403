"""The timeline of planned chains (uavrelay diagnose DIR --timeline) on a hand-made run directory."""

from __future__ import annotations

import json
from pathlib import Path

from system_util import ROOT

from uavrelay.scenario import load_scenario
from uavrelay.tools.chain_timeline import timeline

SCENARIO = ROOT / "scenarios" / "corpus" / "ridges_ne_m4.toml"


def test_the_timeline_shows_each_planned_hop_against_its_limit_and_each_uav_off_its_slot(
    tmp_path: Path,
) -> None:
    scn = load_scenario(SCENARIO)
    (tmp_path / "logs").mkdir()
    planned = [[[1, 2]], [[3]]]
    (tmp_path / "logs" / "ground_station.log").write_text(
        f"x INFO t=0 s topology v1 (initial; roadmap: relays [2, 1], planned {planned}) unserved=[]\n"
        'x INFO t=0 s slots {"1": [0, 0, 700], "2": [1000, 0, 700], "3": [0, 500, 700]}\n'
    )
    paths = [[1, [3], 1.0]]
    targets = {t.name: {"served_fraction_since_first": 0.5, "served_timeline": "01"} for t in scn.targets}
    recs = [{"t": 0.0, "version": 1, "reason": "", "paths": paths, "pending": [], "unserved": []}]
    (tmp_path / "summary.json").write_text(json.dumps({"targets": targets, "reconfigurations": recs}))
    rows = ["t_s,uav,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps"]
    rows += [f"1.0,{u},{x},0,700,0,0,0" for u, x in ((1, 30.0), (2, 1000.0), (3, 0.0))]
    (tmp_path / "trajectories.csv").write_text("\n".join(rows) + "\n")
    lim = scn.to_hop_limits()
    loss = {"base|uav1": lim.of("base", 0) - 4, "uav1|uav2": lim.of("uav", 0) + 2, "uav2|target0": 90.0}
    loss |= {"base|uav3": 80.0, "uav3|target1": lim.of("target", 1) - 1}
    (tmp_path / "losses.csv").write_text(
        "t_s,link,loss_db\n" + "".join(f"1.0,{k},{v}\n" for k, v in loss.items())
    )
    out = timeline(tmp_path, scn, 1.0)
    t1 = out[out.index(next(x for x in out if x.startswith(scn.targets[0].name))) + 1]
    assert "[1, 2]p" in t1 and "hops[-4 +2 " in t1 and "to-slot[30 0]" in t1  # waiting, one hop over
    t2 = out[out.index(next(x for x in out if x.startswith(scn.targets[1].name))) + 1]
    assert "[3]R" in t2 and t2.rstrip().endswith("to-slot[500]")  # routed, 500 m off its slot
