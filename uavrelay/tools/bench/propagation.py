"""`uavrelay bench propagation`: links/s of the itm backend by batch size, the real SPLAT! on the same
links in the same run, their ratio, and the peak memory of 100 000 links (design.md §10)."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import numpy as np

from splat.geo import EnuFrame
from splat.linkgen import uav_links
from splat.pathloss import ItmModel, links_from_enu
from splat.splat_runner import SplatModel, splat_available
from splat.synthetic import DEFAULT_ORIGIN, synthetic_terrain
from splat.terrain import SiteTerrain
from uavrelay.tools.bench.common import summary, time_runs

BATCHES = (1, 100, 1000, 10000)
LINKS_PER_RUN = 3000  # each run evaluates at least this many links (batch=10000: one batch)
SPLAT_LINKS = 60
MEMORY_LINKS = 100_000

_MEMORY_CHILD = """
import resource, sys
import numpy as np
from splat.geo import EnuFrame
from splat.pathloss import ItmModel, links_from_enu
from splat.synthetic import DEFAULT_ORIGIN, synthetic_terrain
from splat.terrain import SiteTerrain
from splat.linkgen import uav_links
n = int(sys.argv[1])
frame = EnuFrame(*DEFAULT_ORIGIN)
terrain = synthetic_terrain(frame, 1)
tx, rx = uav_links(SiteTerrain(terrain, frame), max(n, 1), seed=11)
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
if n:
    loss = ItmModel(terrain, frame).loss_db(tx, rx)
    assert np.isfinite(loss).all()
print(base / 1024.0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
"""


def _peak_rss_mb(n: int) -> tuple[float, float]:
    """(RSS before, peak RSS) in MB of a fresh process that evaluates n links."""
    out = subprocess.run(
        [sys.executable, "-c", _MEMORY_CHILD, str(n)], capture_output=True, text=True, check=True
    )
    before, peak = (float(v) for v in out.stdout.split())
    return before, peak


def run(runs: int = 5, quick: bool = False) -> list[dict[str, Any]]:
    """Measure every propagation case; quick=True shrinks sizes (for tests of the plumbing only)."""
    frame = EnuFrame(*DEFAULT_ORIGIN)
    terrain = synthetic_terrain(frame, 1)
    site = SiteTerrain(terrain, frame)
    model = ItmModel(terrain, frame)
    batches = (1, 10, 100) if quick else BATCHES
    per_run = 200 if quick else LINKS_PER_RUN
    results = []
    medians: dict[int, float] = {}
    for b in batches:
        n_batches = max(1, per_run // b)
        tx, rx = uav_links(site, b * n_batches, seed=100 + b)
        chunks = [(tx[i * b : (i + 1) * b], rx[i * b : (i + 1) * b]) for i in range(n_batches)]

        def work(chunks: list[tuple[np.ndarray, np.ndarray]] = chunks) -> None:
            for a, c in chunks:
                model.loss_db(a, c)

        secs = time_runs(work, runs, warmup=2)
        rate = [b * n_batches / s for s in secs]
        medians[b] = float(np.median(rate))
        results.append(summary(f"itm/batch={b}", "links_per_s", "1/s", rate, links=b * n_batches, cores=1))
    if splat_available():
        n = 8 if quick else SPLAT_LINKS
        ref_b = batches[-2] if quick else 1000
        tx, rx = uav_links(site, ref_b, seed=100 + ref_b)  # the itm/batch=1000 links, first n of them
        sm = SplatModel(terrain, frame)
        links = links_from_enu(terrain, frame, tx[:n], rx[:n])
        sm.tile_dir()
        secs = time_runs(lambda: sm.evaluate_links(links), max(2, runs // 2), warmup=0)
        sm.close()
        rate = [n / s for s in secs]
        results.append(summary("splat", "links_per_s", "1/s", rate, links=n, workers=sm.workers))
        ratio = [medians[ref_b] / r for r in rate]
        results.append(summary(f"itm/batch={ref_b} vs splat", "speedup", "x", ratio))
    else:
        print("splat: SPLAT! is not installed; its cases are left out", file=sys.stderr)
    mem_n = 2000 if quick else MEMORY_LINKS
    mem = [_peak_rss_mb(mem_n) for _ in range(1 if quick else 3)]
    results.append(
        summary(
            f"itm/{mem_n} links",
            "peak_rss_mb",
            "MB",
            [p for _, p in mem],
            baseline_rss_mb=float(np.median([b for b, _ in mem])),
        )
    )
    return results
