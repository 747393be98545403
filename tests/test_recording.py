"""A real run leaves a complete recording.rrd (read back with rerun's reader) and figures from its data."""

from __future__ import annotations

import csv
import struct
from pathlib import Path

import pyarrow as pa
import pytest
import rerun.chunk as rrc

from uavrelay.tools import launcher
from uavrelay.tools.figures import DPI, FIG_SIZE_IN
from uavrelay.tools.recorder import TRAIL_EVERY

SCENARIO = Path("scenarios/paper_scenario1.toml")
FIGURES = ("trajectories", "heights", "speeds", "reconfigurations")


def run_once(out: Path, duration: float) -> Path:
    """One lockstep run of scenario 1 into out; asserts it succeeded."""
    assert launcher.run(SCENARIO, out, "lockstep", None, duration, quiet=True) == 0
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A 20 s and a 10 s run of scenario 1."""
    base = tmp_path_factory.mktemp("rec")
    return run_once(base / "r", 20.0), run_once(base / "short", 10.0)


def sim_times(rrd: Path) -> tuple[dict[str, set[float]], set[str]]:
    """Entity path → sim_time values (s) of its temporal rows; and the entities with static data."""
    times: dict[str, set[float]] = {}
    static: set[str] = set()
    for ch in rrc.RrdReader(rrd).stream():
        path = ch.entity_path.lstrip("/")
        if ch.is_static:
            static.add(path)
            continue
        batch = ch.to_record_batch()
        if "sim_time" in batch.schema.names:
            ns = batch.column("sim_time").cast(pa.int64()).to_pylist()
            times.setdefault(path, set()).update(round(x / 1e9, 6) for x in ns if x is not None)
    return times, static


def ticks_per_uav(run_dir: Path) -> dict[int, list[float]]:
    """The tick times at which each UAV was live, from trajectories.csv."""
    out: dict[int, list[float]] = {}
    with (run_dir / "trajectories.csv").open() as fh:
        for r in csv.DictReader(fh):
            out.setdefault(int(float(r["uav"])), []).append(float(r["t_s"]))
    return out


def test_recording_has_every_entity_over_the_whole_run(runs: tuple[Path, Path]) -> None:
    """Every UAV's entities carry data on sim_time at every tick it was live, from the first to the last."""
    run_dir = runs[0]
    times, static = sim_times(run_dir / "recording.rrd")
    assert {"world/terrain", "world/base"} <= static
    live = ticks_per_uav(run_dir)
    assert sorted(live) == [1, 2, 3, 4]
    all_ticks = sorted({t for ts in live.values() for t in ts})
    assert all_ticks[0] == 0.0 and all_ticks[-1] == 20.0
    for name in ("world/targets", "gs/topology/links", "world/loss/base/limit", "world/loss/uav/limit"):
        assert set(all_ticks) <= times.get(name, set()), name
    assert "gs/topology/reason" in times and "gs/topology/graph" in times
    for u, ts in live.items():
        for q in ("position", "height", "speed"):
            assert set(ts) <= times.get(f"world/uav/{u}/{q}", set()), (u, q)
        # the whole trail is re-logged every TRAIL_EVERY ticks and at the end
        trail = times.get(f"world/uav/{u}/trail", set())
        assert {ts[0], ts[-1]} <= trail and set(ts[::TRAIL_EVERY]) <= trail, (u, sorted(trail))
        assert set(ts) <= times.get(f"world/loss/base/uav{u}", set()), u
        for l in (0, 1):
            assert set(ts) <= times.get(f"world/loss/target{l}/uav{u}", set()), (u, l)
        # reports answer tick k with the state at t_{k+1}: the first at the second tick, the last at the end
        for q in ("plan", "cost", "solve_ms"):
            path = f"world/uav/{u}/plan" if q == "plan" else f"uav/{u}/{q}"
            got = times.get(path, set())
            assert got and min(got) == ts[1] and max(got) == ts[-1], (u, q, sorted(got)[:3])
        assert any(p.startswith(f"uav/{u}/slacks/") for p in times), u
    assert any(p.startswith("world/loss/uav/uav") for p in times)


def png_size(path: Path) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    w, h = struct.unpack(">II", data[16:24])
    return int(w), int(h)


def test_figures_exist_with_the_expected_size_and_follow_the_run(runs: tuple[Path, Path]) -> None:
    """Each figure is a non-empty PNG of FIG_SIZE_IN × DPI; a shorter run gives different heights/speeds."""
    long_run, short_run = runs
    want = (round(FIG_SIZE_IN[0] * DPI), round(FIG_SIZE_IN[1] * DPI))
    for run_dir in runs:
        for name in FIGURES:
            p = run_dir / "figures" / f"{name}.png"
            assert p.is_file() and p.stat().st_size > 5000, p
            assert png_size(p) == want, p
    for name in ("heights", "speeds", "trajectories"):
        a = (long_run / "figures" / f"{name}.png").read_bytes()
        b = (short_run / "figures" / f"{name}.png").read_bytes()
        assert a != b, name
