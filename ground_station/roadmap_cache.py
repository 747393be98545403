"""On-disk cache of a roadmap's static losses (ground_station.roadmap), keyed by what determines them.

The key is a SHA-256 of a JSON description (terrain spec, origin, ppd, lattice, radio parameters,
ranges, loss backend); the file ``<dir>/roadmap-<key>.npz`` also stores that description, so a file
whose description differs (a collision, a hand-copied file) is not used. Files are written whole or
not at all (temporary name in the same folder, then a rename); an unreadable file is recomputed.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ground_station.roadmap import RoadmapLosses

_FIELDS = ("points", "pair_i", "pair_j", "pair_loss_db", "base_idx", "base_loss_db")


def cache_key(description: dict[str, Any]) -> str:
    """Hex SHA-256 (first 24 characters) of the description as canonical JSON."""
    text = json.dumps(description, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def cache_path(cache_dir: Path, description: dict[str, Any]) -> Path:
    """The cache file of a description."""
    return cache_dir / f"roadmap-{cache_key(description)}.npz"


def _read(path: Path, description: dict[str, Any]) -> RoadmapLosses | None:
    """The cached losses if the file exists, reads and holds the same description; else None."""
    try:
        with np.load(path, allow_pickle=False) as data:
            stored = json.loads(str(data["description"]))
            if stored != json.loads(json.dumps(description)):
                return None
            return RoadmapLosses(*(np.array(data[f]) for f in _FIELDS))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def _write(path: Path, description: dict[str, Any], losses: RoadmapLosses) -> None:
    """Write the losses and their description to path, whole or not at all."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".npz", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            arrays = {f: getattr(losses, f) for f in _FIELDS}
            np.savez(fh, description=np.array(json.dumps(description, sort_keys=True)), **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def cached_losses(
    cache_dir: Path | None, description: dict[str, Any], compute: Callable[[], RoadmapLosses]
) -> tuple[RoadmapLosses, bool]:
    """(losses, hit): read them from the cache, or compute and store them (no cache_dir: compute only)."""
    if cache_dir is None:
        return compute(), False
    path = cache_path(cache_dir, description)
    found = _read(path, description)
    if found is not None:
        return found, True
    losses = compute()
    _write(path, description, losses)
    return losses, False
