"""Benchmarks run by `uavrelay bench NAME --json` (format: DESIGN.md §10)."""
