"""UAV agent processes: each UAV plans with its own MPC sub-problem P_i (filled by issue 3 and 5)."""
