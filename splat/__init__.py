"""Terrain and radio propagation: DEMs, Longley-Rice ITM in numpy, and the real SPLAT! as reference."""
