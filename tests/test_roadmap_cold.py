"""A cold roadmap warm-up (static losses computed on a process pool) against the warm one (read back).

Through the bench's path, which is the ground station's (``first_plan``: build the world, a
``LossPool`` as the shell owns it, ``RoadmapMode.warm_up``, the first plan): the losses computed on
the pool are the numbers computed in-process, bit for bit; the cache read back gives the same hop
graph and the same first plan (chains, slots and owners).
"""

from __future__ import annotations

import os
import selectors
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from system_util import ROOT

from ground_station.roadmap import BatchMap, batched_losses
from ground_station.roadmap_mode import RoadmapFleet, RoadmapMode
from ground_station.roadmap_setup import static_losses
from uavrelay.loss_pool import LossPool
from uavrelay.runtime import build_world
from uavrelay.scenario import Scenario
from uavrelay.tools.bench.planner_corpus import first_plan, roadmap_scenario

SCENARIO = ROOT / "scenarios" / "corpus" / "ridges_ne_m4.toml"


def _scenario() -> Scenario:
    return roadmap_scenario(SCENARIO)


def _same_plan(a: RoadmapFleet, b: RoadmapFleet) -> None:
    assert a.plan.chains == b.plan.chains
    assert a.plan.fewest == b.plan.fewest
    assert a.plan.margins_db == b.plan.margins_db
    assert a.chains_uav == b.chains_uav and a.owner == b.owner and a.slots == b.slots


def test_a_cold_plan_on_the_pool_equals_the_warm_plan_from_the_cache(tmp_path: Path) -> None:
    scn = _scenario()
    _, cold, cold_plan, _ = first_plan(scn, tmp_path)
    assert not cold.cache_hit and cold.cached()
    _, warm, warm_plan, _ = first_plan(scn, tmp_path)
    assert warm.cache_hit
    assert cold.core is not None and warm.core is not None
    a, b = cold.core.graph, warm.core.graph
    assert a.n == b.n and a.n_edges == b.n_edges > 0
    assert (a.adj != b.adj).nnz == 0
    assert np.array_equal(a.base_idx, b.base_idx) and np.array_equal(a.base_margin_db, b.base_margin_db)
    assert any(cs for cs in cold_plan.plan.chains)  # a plan with chains, not an empty one
    _same_plan(cold_plan, warm_plan)


def test_the_pool_computes_the_same_losses_as_this_process() -> None:
    scn = _scenario()
    world = build_world(scn)
    mode = RoadmapMode(scn, world.model, None)
    spec = mode.spec

    def losses(batch_map: BatchMap | None) -> tuple[np.ndarray, np.ndarray]:
        got, hit = static_losses(
            scn, spec, world.model.loss_db, world.site.height_bilinear_enu, None, batch_map
        )
        assert not hit
        return got.pair_loss_db, got.base_loss_db

    serial = losses(None)
    with LossPool(world.model, workers=2, min_links=0) as pool:
        pooled = losses(pool.map)
        assert pool.started and not pool.broken
    assert serial[0].size > 2 * 40_000  # more than two batches: the pool shares them out
    assert np.array_equal(serial[0], pooled[0]) and np.array_equal(serial[1], pooled[1])


def test_a_pool_not_started_runs_in_this_process() -> None:
    """A shell with foreign threads builds its pool with autostart=False: a map then never forks."""
    scn = _scenario()
    world = build_world(scn)
    pool = LossPool(world.model, workers=2, autostart=False, min_links=0)
    tx = np.array([[0.0, 0.0, 600.0], [300.0, 0.0, 600.0], [0.0, 300.0, 600.0]])
    rx = tx[::-1] + np.array([150.0, 150.0, 0.0])
    got = batched_losses(world.model.loss_db, tx, rx, batch=1, batch_map=pool.map)  # three batches
    assert not pool.started
    ref = batched_losses(world.model.loss_db, tx, rx)
    assert np.array_equal(got, ref) and np.all(np.isfinite(got))


def _children(pid: int) -> list[int]:
    """Child process ids of pid (Linux /proc)."""
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(x) for x in path.read_text().split()] if path.exists() else []


def test_the_workers_die_with_a_killed_shell() -> None:
    """A shell killed outright (SIGKILL: no close) leaves no worker behind."""
    code = (
        "import sys\n"
        "from uavrelay.loss_pool import LossPool\n"
        "from uavrelay.runtime import build_world\n"
        "from uavrelay.tools.bench.planner_corpus import roadmap_scenario\n"
        f"pool = LossPool(build_world(roadmap_scenario({str(SCENARIO)!r})).model, workers=2)\n"
        "pool.start()\n"
        "print('started', flush=True)\n"
        "sys.stdin.read()\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "started"
        workers = _children(proc.pid)
        if not Path(f"/proc/{proc.pid}/task/{proc.pid}/children").exists():
            pytest.skip("no /proc/PID/task/PID/children on this kernel")
        assert len(workers) >= 2
        fds = [os.pidfd_open(w) for w in workers]  # each readable once its worker has ended
    finally:
        proc.kill()
        proc.wait(timeout=60)
    try:
        deadline = time.monotonic() + 60.0
        with selectors.DefaultSelector() as sel:
            for fd in fds:
                sel.register(fd, selectors.EVENT_READ)
            while sel.get_map() and (left := deadline - time.monotonic()) > 0:
                for key, _ in sel.select(left):
                    sel.unregister(key.fileobj)
            assert not sel.get_map(), "a worker outlived its shell"
    finally:
        for fd in fds:
            os.close(fd)


@pytest.mark.parametrize("orphan", [True, False])
def test_a_worker_whose_shell_is_gone_before_its_initializer_exits(orphan: bool) -> None:
    """The initializer of a worker whose parent is no longer the shell that forked it exits at once."""
    code = (
        "import os\n"
        "from uavrelay.loss_pool import _init\n"
        f"_init(None, {'-1' if orphan else 'os.getppid()'})\n"
        "print('alive', flush=True)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 0, out.stderr
    assert ("alive" in out.stdout) is not orphan
