"""`uavrelay bench topology --json` prints the report of design.md §10 (plumbing only, quick sizes)."""

from __future__ import annotations

import json

import pytest

from uavrelay.tools.cli import main


def test_topology_bench_json_schema(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "topology", "--json", "--quick", "--runs", "2"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["bench"] == "topology" and rep["python"] and rep["cpu"]
    cases = {r["case"]: r for r in rep["results"]}
    assert {"production/M=3,L=2", "production/M=4,L=4", "reference/M=3,L=2", "reference/M=3,L=4"} <= set(
        cases
    )
    for r in rep["results"]:
        assert (
            r["metric"] == "s"
            and r["unit"] == "s"
            and {"median", "min", "max", "runs", "p95", "p99"} <= set(r)
        )
        assert 0 < r["min"] <= r["median"] <= r["max"] and r["runs"] == 2
