"""Shared fixtures: the synthetic terrain of the paper's scenarios, and the SPLAT! requirement."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from splat.geo import EnuFrame
from splat.splat_runner import splat_available
from splat.synthetic import DEFAULT_ORIGIN, synthetic_terrain
from splat.terrain import Terrain


def require_splat() -> None:
    """Skip without the SPLAT! binary on a developer machine; fail under CI (CI=true)."""
    if splat_available():
        return
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail("the SPLAT! program is required under CI (apt-get install splat), but it is not on PATH")
    pytest.skip("the SPLAT! program is not installed (apt-get install splat)")


@pytest.fixture(scope="session")
def frame() -> EnuFrame:
    """The scenarios' ENU origin (design.md §9)."""
    return EnuFrame(*DEFAULT_ORIGIN)


@pytest.fixture(scope="session")
def terrain(frame: EnuFrame) -> Terrain:
    """The default synthetic coastal terrain, seed 1."""
    return synthetic_terrain(frame, 1)


# Under CI the property tests draw the same examples every run (no flaky seeds); locally they explore.
settings.register_profile("ci", derandomize=True, deadline=None)
if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
    settings.load_profile("ci")
