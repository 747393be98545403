"""The MPC's sample design spec: 'grid:N', 'grid:NX,NY,NZ' (each ≥ 2) or 'halton:N' (N ≥ 1).

Parsed here, in the shared contract, so that a scenario is validated at load with the same rule the
agents' plane fits (agents/planes.unit_samples) use to build the samples.
"""

from __future__ import annotations


def parse_sample_design(design: str) -> tuple[str, tuple[int, ...]]:
    """("grid", (nx, ny, nz)) or ("halton", (n,)) for a design string; ValueError for anything else."""
    kind, _, arg = design.partition(":")
    try:
        if kind == "grid":
            counts = [int(v) for v in arg.split(",")] if arg else [3]
            if len(counts) == 1:
                counts *= 3
            if len(counts) == 3 and min(counts) >= 2:
                return "grid", tuple(counts)
        elif kind == "halton":
            n = int(arg)
            if n >= 0:
                return "halton", (n,)
    except ValueError:
        pass
    raise ValueError(f"sample design {design!r}: expected grid:N, grid:NX,NY,NZ (each ≥ 2) or halton:N")
