"""Ground station: relay topology reconfiguration by max-flow (filled by issue 4 and 5)."""
