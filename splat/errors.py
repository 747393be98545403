"""Exception types of the splat package: bad terrain input and propagation failures."""

from __future__ import annotations


class TerrainError(ValueError):
    """Bad terrain data or query: the message names the file or source and what is wrong."""


class PropagationError(RuntimeError):
    """A propagation computation (ITM or the SPLAT! program) failed or produced no result."""
