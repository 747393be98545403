"""Scenario schema: the paper's files, defaults, round trip, one-line errors, relative terrain paths."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import pytest

from agents.problem import MpcSettings, mpc_settings
from splat.pathloss import RadioParams
from uavrelay.limits import Airspace
from uavrelay.scenario import (
    AirspaceSpec,
    ClockSpec,
    FadingSpec,
    LinksSpec,
    MpcSpec,
    PropagationSpec,
    ReconfigurationSpec,
    Scenario,
    ScenarioError,
    load_scenario,
    parse_scenario,
)

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
SRC = "some/dir/scn.toml"


def minimal() -> dict[str, Any]:
    """The smallest valid scenario: one target, two UAVs, everything else defaulted."""
    return {
        "name": "mini",
        "targets": [{"name": "T1", "start_enu_m": [100, 6000, 10], "max_loss_db": 112}],
        "uavs": [
            {"id": 1, "s_bar_mps": 20.4, "vz_bar_mps": 14.4, "start_enu_m": [5500, 1500, 300]},
            {"id": 2, "s_bar_mps": 26.9, "vz_bar_mps": 19.1, "start_enu_m": [5750, 1500, 300]},
        ],
    }


def error_of(data: dict[str, Any], source: str = SRC) -> str:
    """The message of the ScenarioError that parsing `data` raises; it must be one line naming the file."""
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, source)
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith(f"{source}: ")
    return text


def test_paper_scenario1_has_the_papers_values() -> None:
    sc = load_scenario(SCENARIOS / "paper_scenario1.toml")
    assert sc.name == "paper_scenario1" and sc.duration_s == 300.0
    assert sc.clock.mode == "lockstep" and sc.clock.tick_s == 1.0
    assert (sc.origin.lat_deg, sc.origin.lon_deg) == (63.40, 10.40)
    assert sc.base.pos_enu_m == (6000.0, 1000.0, 150.0) and sc.base.max_loss_db == 110.0
    t1, t2 = sc.targets
    assert (t1.name, t1.start_enu_m, t1.velocity_enu_mps) == ("T1", (100.0, 6000.0, 10.0), (8.0, 0.0, 0.0))
    assert (t1.report_period_s, t1.max_loss_db) == (30.0, 112.0)
    assert (t2.name, t2.start_enu_m, t2.velocity_enu_mps) == ("T2", (5000.0, 6000.0, 10.0), (0.0, 0.0, 0.0))
    assert t2.max_loss_db == 108.0
    assert [u.id for u in sc.uavs] == [1, 2, 3, 4]
    assert [u.s_bar_mps for u in sc.uavs] == [20.4, 20.4, 26.9, 26.9]
    assert [u.vz_bar_mps for u in sc.uavs] == [14.4, 14.4, 19.1, 19.1]
    assert [u.start_enu_m for u in sc.uavs] == [
        (5500.0, 1500.0, 300.0),
        (5750.0, 1500.0, 300.0),
        (5500.0, 1750.0, 300.0),
        (5750.0, 1750.0, 300.0),
    ]
    assert all(u.accel_mps2 == (1.0, 1.0, 1.0) and u.start_t_s == 0.0 for u in sc.uavs)
    # v_max = 25, 25, 33, 33 m/s (Table 1) follows from S̄ and v̄_z, so α = 0.1 / v_max² by default
    v_max = [sc.to_uav_limits(u.id).v_max_mps for u in sc.uavs]
    assert v_max == pytest.approx([25, 25, 33, 33], abs=0.05)
    mpc = mpc_settings(sc)
    assert mpc.alpha_for(sc.to_uav_limits(sc.uavs[2].id)) == pytest.approx(0.1 / 33**2, rel=2e-3)
    assert (mpc.horizon, mpc.ts_s, mpc.lower_slack_max_db) == (10, 1.0, 20.0)
    assert sc.to_airspace() == Airspace(500, 5800, 1250, 5500, 600, 100)
    assert (sc.links.uav_min_loss_db, sc.links.uav_max_loss_db) == (85.0, 105.0)
    assert sc.reconfiguration.period_s == 60.0
    assert sc.radio_params() == RadioParams()
    assert sc.fading.shadowing_sigma_db == 1.5 and sc.fading.deep_fades == ()
    assert [(e.kind, e.t_s, e.uav) for e in sc.events] == [("uav_lost", 120.0, 4)]
    assert sc.source == str(SCENARIOS / "paper_scenario1.toml")


def test_paper_scenario2_starts_with_three_and_uav4_joins_at_120() -> None:
    sc = load_scenario(SCENARIOS / "paper_scenario2.toml")
    assert [u.id for u in sc.initial_uavs()] == [1, 2, 3]
    u4 = sc.uav(4)
    assert (u4.start_t_s, u4.start_enu_m) == (120.0, (5750.0, 1750.0, 300.0))
    assert (u4.s_bar_mps, u4.vz_bar_mps) == (26.9, 19.1)
    assert [(e.kind, e.t_s, e.uav) for e in sc.events] == [("uav_joins", 120.0, 4)]
    one = load_scenario(SCENARIOS / "paper_scenario1.toml")
    assert (sc.base, sc.targets, sc.airspace, sc.links, sc.mpc) == (
        one.base,
        one.targets,
        one.airspace,
        one.links,
        one.mpc,
    )
    assert sc.clock.mode == "lockstep" and sc.fading.deep_fades == ()


def test_fade_demo_has_one_deep_fade_on_a_known_link() -> None:
    sc = load_scenario(SCENARIOS / "fade_demo.toml")
    assert sc.duration_s == 180.0 and len(sc.fading.deep_fades) == 1
    fade = sc.fading.deep_fades[0]
    assert set(fade.link) <= set(sc.node_names()) and 0 <= fade.t_s < sc.duration_s
    assert fade.depth_db > 0 and sc.reconfiguration.fade_trigger


def test_defaults_are_the_design_values() -> None:
    sc = parse_scenario(minimal(), SRC)
    assert sc.clock == ClockSpec() == ClockSpec("lockstep", 1.0, 1.0, 5.0)
    assert sc.propagation == PropagationSpec()
    assert sc.radio_params() == RadioParams()
    assert sc.airspace == AirspaceSpec() and sc.to_airspace() == Airspace()
    assert sc.links == LinksSpec(85.0, 105.0)
    assert sc.mpc == MpcSpec() and sc.mpc.alpha is None
    assert sc.reconfiguration == ReconfigurationSpec(60.0, 1.0, 1.0, True)
    assert sc.fading == FadingSpec()
    assert (sc.seed, sc.duration_s, sc.terrain.spec, sc.terrain.ppd) == (0, 300.0, "synthetic:1", 1200)
    assert sc.base.pos_enu_m == (6000.0, 1000.0, 150.0) and sc.base.max_loss_db == 110.0
    assert sc.liveliness.lease_s == 1.0 and sc.events == ()
    d = MpcSettings()
    m = mpc_settings(sc)
    assert (m.horizon, m.samples, m.min_loss_plane, m.lower_slack_max_db) == (
        d.horizon,
        d.samples,
        d.min_loss_plane,
        d.lower_slack_max_db,
    )
    assert isinstance(sc.uavs[0].start_enu_m[0], float)  # TOML integers become floats


@pytest.mark.parametrize("name", ["paper_scenario1", "paper_scenario2", "fade_demo"])
def test_round_trip(name: str) -> None:
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    again = parse_scenario(sc.to_dict(), "elsewhere/x.toml")
    assert again == sc


def test_round_trip_of_defaults_written_out() -> None:
    sc = parse_scenario(minimal(), SRC)
    full = sc.to_dict()
    assert full["clock"] == {"mode": "lockstep", "speed": 1.0, "tick_s": 1.0, "lockstep_deadline_s": 5.0}
    assert "alpha" not in full["mpc"] and "source" not in full
    assert parse_scenario(full, SRC) == sc


def _set(data: dict[str, Any], path: str, value: Any) -> None:
    """Set a dotted/indexed key like 'uavs[1].s_bar_mps' in nested TOML data."""
    *parents, last = path.replace("[", ".").replace("]", "").split(".")
    node: Any = data
    for p in parents:
        node = node[int(p)] if p.isdigit() else node.setdefault(p, {})
    node[last] = value


BAD = [
    # (dotted key set, value, key named in the message, what the message must say)
    ("uavs[1].s_bar", 20.0, "uavs[1].s_bar", "unknown key (did you mean 's_bar_mps'?)"),
    ("duraton_s", 100.0, "duraton_s", "did you mean 'duration_s'?"),
    ("clock.tick", 1.0, "clock.tick", "did you mean 'tick_s'?"),
    ("colour", "red", "colour", "unknown key"),
    ("uavs[1].s_bar_mps", -3, "uavs[1].s_bar_mps", "expected a number > 0, got -3"),
    ("uavs[1].s_bar_mps", "fast", "uavs[1].s_bar_mps", 'expected a number > 0, got "fast"'),
    ("uavs[0].vz_bar_mps", True, "uavs[0].vz_bar_mps", "expected a number > 0, got true"),
    ("uavs[0].vz_bar_mps", math.nan, "uavs[0].vz_bar_mps", "expected a number > 0"),
    ("seed", "abc", "seed", 'expected an integer >= 0, got "abc"'),
    ("seed", 1.5, "seed", "expected an integer >= 0, got 1.5"),
    ("mpc.horizon", 0, "mpc.horizon", "expected an integer >= 1, got 0"),
    ("uavs[0].start_enu_m", [1, 2], "uavs[0].start_enu_m", "expected a list of 3 numbers"),
    ("uavs[0].start_enu_m", [1, 2, "x"], "uavs[0].start_enu_m[2]", "expected a number"),
    ("uavs[0].accel_mps2", [1, 0, 1], "uavs[0].accel_mps2[1]", "expected a number > 0, got 0"),
    ("clock", 3, "clock", "expected a table, got 3"),
    ("clock.mode", "fast", "clock.mode", 'expected one of "lockstep", "realtime", got "fast"'),
    ("mpc.min_loss_plane", "middle", "mpc.min_loss_plane", 'one of "lower", "upper"'),
    ("propagation.climate", 9, "propagation.climate", "expected an integer in [1, 7], got 9"),
    ("propagation.pol", 2, "propagation.pol", "expected one of 0, 1, got 2"),
    ("propagation.situation_frac", 1.5, "propagation.situation_frac", "expected a number in (0, 1), got 1.5"),
    ("terrain.ppd", 600, "terrain.ppd", "expected one of 1200, 3600, got 600"),
    ("terrain.spec", "synthetic:abc", "terrain.spec", "synthetic:SEED"),
    ("mpc.samples", "grid:1", "mpc.samples", "expected grid:N"),
    ("mpc.alpha", -0.1, "mpc.alpha", "expected a number > 0"),
    ("clock.speed", -1, "clock.speed", "expected a number >= 0, got -1"),
    ("duration_s", 0, "duration_s", "expected a number > 0, got 0"),
    ("uavs[1].id", 1, "uavs[1].id", "duplicate UAV id 1"),
    ("uavs[0].id", 0, "uavs[0].id", "expected an integer >= 1, got 0"),
    ("uavs[1].start_enu_m", [0, 0, 700], "uavs[1].start_enu_m", "expected z <= airspace.z_max_m = 600"),
    ("uavs", [], "uavs", "at least 1"),
    ("targets[0].name", "base", "targets[0].name", "other than 'base'"),
    ("airspace.x_max_m", 400, "airspace.x_max_m", "expected a number > airspace.x_min_m = 500, got 400"),
    ("links.uav_min_loss_db", 110, "links.uav_max_loss_db", "> links.uav_min_loss_db = 110, got 105"),
    ("events", [{"kind": "uav_lost", "t_s": 50, "uav": 9}], "events[0].uav", "expected the id of a UAV"),
    ("events", [{"kind": "explode", "t_s": 5, "uav": 1}], "events[0].kind", 'one of "uav_lost", "uav_joins"'),
    ("events", [{"kind": "uav_lost", "t_s": 400, "uav": 1}], "events[0].t_s", "duration_s = 300"),
    ("events", [{"kind": "uav_lost", "t_s": 5}], "events[0].uav", "missing key; expected an integer >= 1"),
    ("events", [{"kind": "uav_joins", "t_s": 0, "uav": 2}], "events[0].t_s", "expected a time > 0"),
    (
        "fading.deep_fades",
        [{"t_s": 10, "duration_s": 5, "link": ["uav1", "uav7"], "depth_db": 20}],
        "fading.deep_fades[0].link",
        "expected two different nodes of base, uav1, uav2, T1",
    ),
    (
        "fading.deep_fades",
        [{"t_s": 10, "duration_s": 5, "link": ["uav1"], "depth_db": 20}],
        "fading.deep_fades[0].link",
        "expected a list of 2 strings",
    ),
    ("liveliness.lease_s", 0, "liveliness.lease_s", "expected a number > 0, got 0"),
]


@pytest.mark.parametrize(("path", "value", "key", "says"), BAD, ids=[f"{b[0]}={b[1]!r}" for b in BAD])
def test_each_error_is_one_line_naming_file_and_key(path: str, value: Any, key: str, says: str) -> None:
    data = minimal()
    _set(data, path, value)
    text = error_of(data)
    assert f"{SRC}: {key}: " in text
    assert says in text


def test_missing_required_key_and_missing_uavs() -> None:
    data = minimal()
    del data["uavs"][1]["s_bar_mps"]
    assert "uavs[1].s_bar_mps: missing key; expected a number > 0" in error_of(data)
    data = minimal()
    del data["uavs"]
    assert f"{SRC}: uavs: missing key; expected an array of tables" in error_of(data)


def test_unknown_key_lists_the_allowed_keys() -> None:
    data = minimal()
    data["clock"] = {"mdoe": "realtime"}
    text = error_of(data)
    assert "clock.mdoe: unknown key (did you mean 'mode'?)" in text
    assert "expected one of: mode, speed, tick_s, lockstep_deadline_s" in text


def test_duplicate_target_names() -> None:
    data = minimal()
    data["targets"].append({"name": "T1", "start_enu_m": [0, 0, 0], "max_loss_db": 100})
    assert "targets[1].name: duplicate target name 'T1' (also targets[0])" in error_of(data)


def test_lost_uav_must_exist_and_be_flying() -> None:
    data = minimal()
    data["events"] = [{"kind": "uav_lost", "t_s": 120, "uav": 4}]
    assert "events[0].uav: expected the id of a UAV in uavs (1, 2), got 4" in error_of(data)
    data = minimal()
    data["uavs"][1]["start_t_s"] = 100.0
    data["events"] = [{"kind": "uav_lost", "t_s": 50, "uav": 2}]
    assert "events[0].t_s: expected a time > 100 (UAV 2's start), got 50" in error_of(data)


def test_join_time_must_match_start_time() -> None:
    data = minimal()
    data["uavs"][1]["start_t_s"] = 100.0
    data["events"] = [{"kind": "uav_joins", "t_s": 120, "uav": 2}]
    text = error_of(data)
    assert "events[0].t_s: expected uavs[1].start_t_s = 100 (UAV 2 joins then), got 120" in text


def test_join_sets_an_absent_start_time_and_a_late_start_implies_a_join() -> None:
    data = minimal()
    data["events"] = [
        {"kind": "uav_lost", "t_s": 200, "uav": 1},
        {"kind": "uav_joins", "t_s": 120, "uav": 2},
    ]
    sc = parse_scenario(data, SRC)
    assert sc.uav(2).start_t_s == 120.0
    assert [(e.kind, e.t_s) for e in sc.events] == [("uav_joins", 120.0), ("uav_lost", 200.0)]
    data = minimal()
    data["uavs"][1]["start_t_s"] = 90.0
    sc = parse_scenario(data, SRC)
    assert [(e.kind, e.t_s, e.uav) for e in sc.events] == [("uav_joins", 90.0, 2)]
    data = minimal()
    for u in data["uavs"]:
        u["start_t_s"] = 10.0
    assert f"{SRC}: uavs: expected at least one UAV with start_t_s = 0" in error_of(data)


def test_duplicate_events_for_one_uav() -> None:
    data = minimal()
    data["events"] = [{"kind": "uav_lost", "t_s": 100, "uav": 1}, {"kind": "uav_lost", "t_s": 150, "uav": 1}]
    assert "events[1]: duplicate uav_lost event for UAV 1 (also events[0])" in error_of(data)


def test_file_not_found_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: no such scenario file"


def test_toml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\nseed = 1\nduration_s 300\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    text = str(info.value)
    assert "\n" not in text and text.startswith(f"{path}: TOML syntax error: ")
    assert "line 3" in text


def test_error_in_a_file_names_the_file_and_key(tmp_path: Path) -> None:
    text = (SCENARIOS / "paper_scenario1.toml").read_text()
    path = tmp_path / "edited.toml"
    path.write_text(text.replace("s_bar_mps = 26.9", "s_bar_mps = -3", 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: uavs[2].s_bar_mps: expected a number > 0, got -3"
    assert info.value.key == "uavs[2].s_bar_mps" and isinstance(info.value, ValueError)


def test_relative_terrain_paths_resolve_against_the_scenario_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = tmp_path / "runs" / "here"
    folder.mkdir(parents=True)
    path = folder / "s.toml"
    path.write_text(
        'name = "t"\n[terrain]\nspec = "../tiles/N63E010.hgt"\n'
        '[[targets]]\nname = "T1"\nstart_enu_m = [0, 0, 0]\nmax_loss_db = 100\n'
        "[[uavs]]\nid = 1\ns_bar_mps = 20\nvz_bar_mps = 10\nstart_enu_m = [0, 0, 300]\n"
    )
    (tmp_path / "runs" / "tiles").mkdir()
    (tmp_path / "runs" / "tiles" / "N63E010.hgt").write_bytes(bytes(2 * 1201 * 1201))  # load checks cover
    monkeypatch.chdir(tmp_path)
    sc = load_scenario(Path("runs/here/s.toml"))
    assert Path(sc.terrain.spec) == (tmp_path / "runs" / "tiles" / "N63E010.hgt").absolute()
    assert Path(sc.terrain.spec).is_absolute()
    data = minimal()
    data["terrain"] = {"spec": "/data/dem"}
    assert parse_scenario(data, SRC).terrain.spec == "/data/dem"
    data["terrain"] = {"spec": "synthetic:3", "ppd": 3600}
    assert parse_scenario(data, SRC).terrain.spec == "synthetic:3"


def test_node_names_and_target_index() -> None:
    sc = load_scenario(SCENARIOS / "paper_scenario1.toml")
    assert sc.node_names() == ["base", "uav1", "uav2", "uav3", "uav4", "T1", "T2"]
    assert sc.target_index("T1") == 0 and sc.target_index("T2") == 1
    with pytest.raises(KeyError):
        sc.target_index("T3")
    with pytest.raises(KeyError):
        sc.uav(9)


def test_scenario_is_frozen_and_parse_does_not_change_its_input() -> None:
    data = minimal()
    data["events"] = [{"kind": "uav_joins", "t_s": 120, "uav": 2}]
    before = copy.deepcopy(data)
    sc = parse_scenario(data, SRC)
    assert data == before
    with pytest.raises(AttributeError):
        sc.seed = 3  # type: ignore[misc]
    assert isinstance(sc, Scenario)
