"""`uavrelay bench propagation --json` prints the report of design.md §10 (plumbing only, no timing)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import require_splat

from uavrelay.tools.bench.service import with_seed
from uavrelay.tools.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_propagation_bench_json_schema(capsys: pytest.CaptureFixture[str]) -> None:
    require_splat()
    assert main(["bench", "propagation", "--json", "--quick", "--runs", "2"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["bench"] == "propagation" and rep["python"] and rep["cpu"] and rep["reference_s"] > 0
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


def test_planner_corpus_bench_json_schema(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Plumbing only (one small corpus scenario): first plan cold and warm, re-plans with p95."""
    monkeypatch.setenv("UAVRELAY_ROADMAP_CACHE", str(tmp_path / "cache"))
    assert main(["bench", "planner", "--corpus", "--json", "--quick", "--out", str(tmp_path / "p.json")]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["bench"] == "planner --corpus" and rep["cpu"]
    assert json.loads((tmp_path / "p.json").read_text()) == rep
    rows = {r["metric"]: r for r in rep["results"]}
    assert set(rows) == {"first_plan_cold_cache_s", "first_plan_warm_cache_s", "replan_s"}
    assert rows["first_plan_warm_cache_s"]["cache_hit"] is True  # the cold run filled the cache
    rp = rows["replan_s"]
    assert "p95" in rp and rp["replans"] >= 10 and rp["uavs"] == 4 and rp["targets"] == 2
    assert all(r <= (f or 0) + 1 for r, f in zip(rp["relays"], rp["fewest"], strict=True))


def test_service_corpus_bench_json_schema(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Plumbing only (one seed, 60 s of a small corpus scenario): one row with the per-target figures."""
    monkeypatch.setenv("UAVRELAY_ROADMAP_CACHE", str(tmp_path / "cache"))
    assert main(["bench", "service", "--corpus", "--json", "--quick", "--first-seed", "9"]) == 0
    rep = json.loads(capsys.readouterr().out)
    (row,) = rep["results"]
    assert row["case"] == "ridges_ne_m4/seed 9" and row["seed"] == 9 and row["targets"] == ["T1", "T2"]
    assert len(row["served_after_first"]) == 2 and len(row["first_over_straight"]) == 2
    assert row["planner_relays"] is not None and row["duration_s"] == 60.0
    # the same run in a worker process of its own (--jobs): the same row, but its wall time
    assert (
        main(["bench", "service", "--corpus", "--json", "--quick", "--first-seed", "9", "--jobs", "2"]) == 0
    )
    (again,) = json.loads(capsys.readouterr().out)["results"]
    assert {k: v for k, v in again.items() if k != "wall_s"} == {
        k: v for k, v in row.items() if k != "wall_s"
    }


def test_jobs_below_one_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "service", "--corpus", "--quick", "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err


def test_corpus_flag_is_refused_for_other_benches(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "mpc", "--corpus", "--quick"]) == 2
    assert "--corpus is for" in capsys.readouterr().err
    assert main(["bench", "topology", "--heldout", "--quick"]) == 2
    assert "--heldout is for" in capsys.readouterr().err


def test_service_heldout_bench_runs_a_heldout_scenario_with_its_bound(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`--heldout` runs scenarios/heldout/ (quick: 60 s of the smallest) with the held-out bound's k_l."""
    monkeypatch.setenv("UAVRELAY_ROADMAP_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "h.json"
    assert main(["bench", "service", "--heldout", "--json", "--quick", "--out", str(out)]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["bench"] == "service --heldout" and json.loads(out.read_text()) == rep
    (row,) = rep["results"]
    bound = json.loads((ROOT / "docs" / "results" / "bound_heldout.json").read_text())
    (brow,) = [r for r in bound["results"] if r["case"].startswith("canyon_sw_m8 @") and "targets" in r]
    assert row["case"] == "canyon_sw_m8/seed 1" and row["targets"] == ["T1", "T2", "T3"]
    assert row["bound_k"] == [t["k"] for t in brow["targets"]]
    assert row["fleet_short"] == brow["fleet_short"]["must_drop"]
    assert row["duration_s"] == 60.0 and row["planner_relays"] is not None


def test_acl_bench_times_round_trips_through_the_router_with_and_without(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["bench", "acl", "--json", "--quick"]) == 0
    rep = json.loads(capsys.readouterr().out)
    cases = {r["case"]: r for r in rep["results"]}
    assert set(cases) == {"round trip/acl", "round trip/no-acl", "access control overhead (block medians)"}
    for name in ("round trip/acl", "round trip/no-acl"):
        assert cases[name]["messages"] == 100 and 0 < cases[name]["min"] <= cases[name]["median"]
