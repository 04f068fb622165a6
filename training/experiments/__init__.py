"""Experiments: episode rollouts, mrcap simulate, the scoreboard, the paper's tables, sweeps."""
