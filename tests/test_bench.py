"""`uavrelay bench propagation --json` prints the report of design.md §10 (plumbing only, no timing)."""

from __future__ import annotations

import json

import pytest
from conftest import require_splat

from uavrelay.tools.bench.service import with_seed
from uavrelay.tools.cli import main


def test_propagation_bench_json_schema(capsys: pytest.CaptureFixture[str]) -> None:
    require_splat()
    assert main(["bench", "propagation", "--json", "--quick", "--runs", "2"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["bench"] == "propagation" and rep["python"] and rep["cpu"]
    cases = {r["case"]: r for r in rep["results"]}
    assert {"itm/batch=1", "itm/batch=100", "splat", "itm/batch=10 vs splat", "itm/2000 links"} <= set(cases)
    for r in rep["results"]:
        assert {"metric", "unit", "median", "min", "max", "runs"} <= set(r)
        assert r["min"] <= r["median"] <= r["max"] and r["runs"] >= 1
    assert cases["itm/batch=10 vs splat"]["metric"] == "speedup"
    assert cases["itm/2000 links"]["median"] > 0


def test_mpc_bench_json_schema(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "mpc", "--json", "--quick"]) == 0
    rep = json.loads(capsys.readouterr().out)
    cases = {r["case"]: r for r in rep["results"]}
    assert {"step", "step/sampling", "step/pathloss", "step/lp", "step/qp", "P0", "P0 vs sum Pi"} <= set(
        cases
    )
    assert "p99" in cases["step"] and cases["step"]["kept_links"] == 3
    assert cases["P0 vs sum Pi"]["metric"] == "cost_gap_pct"
    for source in ("paper", "corpus"):  # recorded link states replayed on one agent
        step = cases[f"replay/{source}/step"]
        assert step["steps"] > 0 and step["identical_plans"] == step["steps"] and "p99" in step
        for part in ("cpu", "sampling", "pathloss", "lp", "qp"):
            assert cases[f"replay/{source}/step/{part}"]["median"] > 0
        assert cases[f"replay/{source}/profile"]["min"] >= 1
        assert cases[f"replay/{source}/terrain"]["min"] >= 4
        fits = cases[f"replay/{source}/fits"]
        assert sum(fits["link_planes"].values()) > 0 and sum(fits["terrain_planes"].values()) > 0


def test_service_bench_seeds_the_scenario_text() -> None:
    text = '# c\nname = "x"\nseed = 1  # fixed\n\n[clock]\nseed_like = 3\n'
    out = with_seed(text, 7)
    assert out.startswith("seed = 7\n") and out.count("seed = ") == 1
    assert "seed_like = 3" in out and "[clock]" in out
    assert "seed = 4\n" in with_seed("[a]\nb = 1\n", 4)
    assert with_seed("[a]\nseed = 2\n", 5) == "seed = 5\n[a]\nseed = 2\n"  # a table's own key is left alone


def test_service_bench_json_schema(capsys: pytest.CaptureFixture[str]) -> None:
    """Plumbing only (one seed, 40 s of scenario 1): the rows and their goal counts."""
    assert main(["bench", "service", "--json", "--quick", "--first-seed", "6"]) == 0
    rep = json.loads(capsys.readouterr().out)
    rows = [r for r in rep["results"] if r["metric"] == "served_fraction_since_first"]
    assert {r["case"] for r in rows} == {"paper_scenario1/T1", "paper_scenario1/T2"}
    for r in rows:
        assert 0.0 <= r["min"] <= r["median"] <= r["max"] <= 1.0 and r["seeds"] == [6]
        assert r["runs_meeting_goal"] == sum(f >= r["goal"] for f in r["per_seed"])


def test_planner_bench_json_schema(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "planner", "--json", "--quick"]) == 0
    rep = json.loads(capsys.readouterr().out)
    cases = {r["case"]: r for r in rep["results"]}
    assert set(cases) == {f"paper_scenario{i}/{c}" for i in (1, 2) for c in ("warm-up", "re-plan")}
    assert all(r["unit"] == "s" and 0 < r["min"] <= r["median"] <= r["max"] for r in cases.values())


def test_agreement_bench_rows_by_splat_mode(capsys: pytest.CaptureFixture[str]) -> None:
    """Plumbing (the NW case, 24 links): a row per SPLAT! mode group, |Δ| within the test's 0.03 dB."""
    require_splat()
    assert main(["bench", "agreement", "--json", "--quick"]) == 0
    rep = json.loads(capsys.readouterr().out)
    rows = {r["case"]: r for r in rep["results"]}
    assert set(rows) == {"NW/line of sight", "NW/beyond line of sight"}
    assert sum(r["links"] + r["excluded"] for r in rows.values()) == 24
    for r in rows.values():
        assert r["unit"] == "dB" and r["runs"] == max(r["links"], 1) and r["lon_deg"] < 0
        if r["links"]:
            assert 0.0 <= r["median"] <= r["max"] <= 0.03
