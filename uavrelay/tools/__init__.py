"""The tools above every process: launcher, command line, benchmarks, recorder, router, figures, diagnose.

Nothing in the shared contract (``uavrelay``'s own modules), ``agents``, ``world``,
``ground_station`` or ``splat`` imports from here (tests/test_layers.py).
"""
