"""`uavrelay bench propagation --json` prints the report of DESIGN.md §10 (plumbing only, no timing)."""

from __future__ import annotations

import json

import pytest
from conftest import require_splat

from uavrelay.cli import main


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
