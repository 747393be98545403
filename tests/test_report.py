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


def _service_page(tmp_path: Path, row: dict[str, object]) -> str:
    """`uavrelay report` over one service --corpus row: the page's text."""
    results = tmp_path / "results"
    results.mkdir()
    rep = {"bench": "service --corpus", "cpu": "cpu", "date": "d", "commit": "c", "results": [row]}
    (results / "service_corpus.json").write_text(json.dumps(rep))
    page = tmp_path / "results.md"
    assert main(["report", "--results", str(results), "--out", str(page)]) == 0
    return page.read_text()


def test_the_service_corpus_section_counts_the_goals_over_servable_targets(tmp_path: Path) -> None:
    row = {
        "case": "x/seed 3",
        "seed": 3,
        "targets": ["T1", "T2", "T3"],
        "bound_k": [2, 4, None],  # T3: the bound says no chain reaches it
        "planner_relays": [3, 6, 0],
        "served_after_first": [0.95, 0.5, 0.0],
        "first_over_straight": [1.2, 1.7, None],
        "first_served_s": [100.0, 300.0, None],
        # T1 served before the loss at 200 s, back after 12 s; T2 first served after it: not counted
        "outage_after_events": [{"kind": "uav_lost", "t": 200.0, "uav": 1, "outage_s": [12.0, 100.0, 700.0]}],
    }
    text = _service_page(tmp_path, row)
    assert "| ≥ 90% of the ticks after first service | 1 / 2 |" in text
    assert "| first service ≤ 1.5× straight flight | 1 / 2 |" in text
    assert "| relays within one of the bound's k_l | 1 / 2 |" in text  # T2: 6 relays against k = 4
    assert "| served again ≤ 15 s after a UAV loss (targets served before it) | 1 / 1 |" in text
    assert "| x/seed 3 | T3 | — | 0 | ✗ | ✗ | 700 |" in text


def test_the_fleet_short_targets_the_bound_proves_are_set_aside_least_served_first(tmp_path: Path) -> None:
    """fleet_short = 1: of T1–T3 (all servable alone), the least served (T3, never served) is set aside;
    T2 (0.5) still counts against the rule's targets."""
    row = {
        "case": "y/seed 1",
        "seed": 1,
        "targets": ["T1", "T2", "T3"],
        "bound_k": [1, 2, 5],
        "fleet_short": 1,
        "planner_relays": [1, 2, 0],
        "served_after_first": [0.99, 0.5, 0.0],
        "first_over_straight": [1.0, 1.1, None],
        "first_served_s": [50.0, 80.0, None],
        "outage_after_events": [],
    }
    text = _service_page(tmp_path, row)
    over_all, over_rule = text.split("With the fleet-short targets aside (1 of 3")
    assert "| ≥ 90% of the ticks after first service | 1 / 3 |" in over_all
    assert "| ≥ 90% of the ticks after first service | 1 / 2 |" in over_rule
    assert "| first service ≤ 1.5× straight flight | 2 / 2 |" in over_rule
