"""World process: simulation clock, targets, link fading and true path loss (filled by issue 5)."""
