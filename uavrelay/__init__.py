"""Shared package: scenario schema, messages, bus helpers, launcher and the `uavrelay` CLI."""
