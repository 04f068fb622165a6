"""Centroid planners: the MR.CAP factor graph and the MPC baselines, with their parameters."""
