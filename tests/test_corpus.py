"""The scenario corpus loads and keeps its rules; the family terrains; `uavrelay bound` through the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from splat.families import FAMILIES, family_terrain
from splat.geo import EnuFrame
from uavrelay.scenario import ScenarioError, load_scenario, parse_scenario
from uavrelay.tools.bound.corpus import (
    CORPUS_DIR,
    HELDOUT_DIR,
    corpus_files,
    describe,
    quadrant,
    rule_violations,
)

FILES = corpus_files()
HELDOUT = corpus_files(HELDOUT_DIR)
REPO = Path(__file__).resolve().parents[1]


def test_corpus_spans_families_quadrants_and_sizes() -> None:
    scns = [load_scenario(p) for p in FILES]
    assert len(scns) >= 12
    assert {describe(s)["family"] for s in scns} == set(FAMILIES)
    assert len({quadrant(s) for s in scns}) >= 3
    assert any(len(s.uavs) == 32 and len(s.targets) == 6 for s in scns)
    assert any(any(any(t.velocity_enu_mps) for t in s.targets) for s in scns)
    assert any(e.kind == "uav_lost" for s in scns for e in s.events)
    assert any(e.kind == "uav_joins" for s in scns for e in s.events)


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_every_corpus_scenario_loads_and_keeps_the_rules(path: Path) -> None:
    scn = load_scenario(path)
    assert rule_violations(scn) == []
    assert scn.name == path.stem and path.read_text().startswith("# Corpus scenario")


@pytest.mark.parametrize("path", HELDOUT, ids=[p.stem for p in HELDOUT])
def test_every_heldout_scenario_keeps_the_rules_on_a_terrain_the_corpus_has_not(path: Path) -> None:
    scn = load_scenario(path)
    assert rule_violations(scn) == []
    assert scn.name == path.stem and path.read_text().startswith("# Held-out scenario")
    corpus = [load_scenario(p) for p in FILES]
    assert scn.terrain.spec not in {c.terrain.spec for c in corpus}
    assert scn.name not in {c.name for c in corpus}
    places = {(c.origin.lat_deg, c.origin.lon_deg) for c in corpus}
    assert (scn.origin.lat_deg, scn.origin.lon_deg) not in places


def test_heldout_scenarios_span_families_and_quadrants() -> None:
    scns = [load_scenario(p) for p in HELDOUT]
    assert len(scns) >= 4 and {describe(s)["family"] for s in scns} == set(FAMILIES)
    assert len({quadrant(s) for s in scns}) >= 3
    assert any(any(any(t.velocity_enu_mps) for t in s.targets) for s in scns)


def test_paper_scenarios_are_not_corpus_scenarios() -> None:
    paper = load_scenario(REPO / "scenarios" / "paper_scenario1.toml")
    assert paper.terrain.spec == "synthetic:1" and rule_violations(paper)  # kept as they are, outside
    assert not list(CORPUS_DIR.glob("paper*"))


def test_family_terrain_is_seeded_with_hundreds_of_metres_of_relief() -> None:
    for fam in FAMILIES:
        a = family_terrain(EnuFrame(-33.0, 150.0), fam, 3).heights_m
        b = family_terrain(EnuFrame(-33.0, 150.0), fam, 3).heights_m
        c = family_terrain(EnuFrame(-33.0, 150.0), fam, 4).heights_m
        assert np.array_equal(a, b) and not np.array_equal(a, c)
        assert np.ptp(a) >= 300.0 and a.min() >= 0.0


def test_a_bad_family_spec_is_one_clear_error() -> None:
    data: dict[str, object] = {"name": "x", "terrain": {"spec": "family:dunes:1"}}
    data |= {"targets": [{"name": "T1", "start_enu_m": [0, 0, 0], "max_loss_db": 110.0}]}
    data |= {"uavs": [{"id": 1, "s_bar_mps": 20.0, "vz_bar_mps": 10.0, "start_enu_m": [0, 0, 300]}]}
    with pytest.raises(ScenarioError, match=r"terrain\.spec.*unknown terrain family 'dunes'"):
        parse_scenario(data, "x.toml")


def _bound(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavrelay.tools.cli", "bound", *args], capture_output=True, text=True, cwd=REPO
    )


def test_bound_command_on_a_corpus_scenario(tmp_path: Path) -> None:
    scn = str(CORPUS_DIR / "islands_sw_m4.toml")
    out = tmp_path / "bound.json"
    first = _bound(scn, "--step-m", "400", "--json", "--cache", str(tmp_path / "c"), "--out", str(out))
    assert first.returncode == 0, first.stderr
    rep = json.loads(first.stdout)
    assert rep["bench"] == "bound" and rep["cpu"] and rep["commit"] and rep["step_m"] == 400.0
    assert json.loads(out.read_text()) == rep
    for row in rep["results"]:
        assert "@ 400 m" in row["case"] and row["step_m"] == 400.0
        assert {"metric", "unit", "median", "min", "max", "runs"} <= set(row)
    tree = next(r for r in rep["results"] if r["metric"].startswith("relays"))
    ks = [t["k"] for t in tree["targets"]]
    assert all(k is not None for k in ks) and max(ks) <= tree["tree"]["lower"] <= sum(ks)
    # islands_sw_m4: 4 UAVs, a tree of at most 4 relays for both targets: the fleet need drop none
    assert tree["tree"]["upper"] <= tree["fleet_after_losses"] and tree["fleet_short"]["must_drop"] == 0
    assert not tree["cache_hit"]
    again = json.loads(_bound(scn, "--step-m", "400", "--json", "--cache", str(tmp_path / "c")).stdout)
    again_tree = next(r for r in again["results"] if r["metric"].startswith("relays"))
    assert again_tree["cache_hit"] and again_tree["targets"] == tree["targets"]
    assert again_tree["tree"] == tree["tree"]


def test_bound_command_bad_input_is_one_clear_error(tmp_path: Path) -> None:
    missing = _bound(str(tmp_path / "nope.toml"))
    assert missing.returncode == 2 and missing.stdout == ""
    assert missing.stderr.strip().count("\n") == 0 and "no such scenario file" in missing.stderr
    coarse = _bound(str(CORPUS_DIR / "islands_sw_m4.toml"), "--step-m", "500")
    assert coarse.returncode == 2 and "(0, 400]" in coarse.stderr
