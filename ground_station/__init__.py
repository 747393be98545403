"""Ground station: relay topology by max-flow (Sec. 3.3) — pure core: model, capacity, flows, reference,
production, reconfigure (issue 4); the bus shell and policy arrive with issue 5."""
