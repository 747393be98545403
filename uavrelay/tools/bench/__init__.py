"""Benchmarks run by `uavrelay bench NAME --json` (format: design.md §10)."""
