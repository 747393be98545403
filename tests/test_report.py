"""`uavrelay bench NAME --out FILE` and `uavrelay report`: results pages made from the benchmarks' JSON."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uavrelay.tools.cli import main


def test_a_bench_report_file_names_its_machine_and_becomes_a_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    results = tmp_path / "results"
    assert main(["bench", "mpc", "--json", "--quick", "--out", str(results / "mpc.json")]) == 0
    printed = json.loads(capsys.readouterr().out)
    rep = json.loads((results / "mpc.json").read_text())
    assert rep == printed
    assert rep["cpu"] and rep["date"] and rep["commit"]
    page = tmp_path / "results.md"
    assert main(["report", "--results", str(results), "--out", str(page)]) == 0
    text = page.read_text()
    assert rep["cpu"] in text and rep["commit"] in text and rep["date"] in text
    step = next(r for r in rep["results"] if r["case"] == "step")
    row = next(line for line in text.splitlines() if line.startswith("| step | "))
    assert f"{step['median']:.4g}" in row and f"{step['p99']:.4g}" in row


def test_a_bad_results_file_is_one_error_and_the_old_page_is_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    results = tmp_path / "results"
    results.mkdir()
    (results / "broken.json").write_text('{"bench": "x", "results": [')
    page = tmp_path / "results.md"
    page.write_text("old page\n")
    assert main(["report", "--results", str(results), "--out", str(page)]) == 2
    err = capsys.readouterr().err
    assert "broken.json" in err and err.count("\n") == 1
    assert page.read_text() == "old page\n"
    assert main(["report", "--results", str(tmp_path / "none"), "--out", str(page)]) == 2
    assert "make bench" in capsys.readouterr().err
