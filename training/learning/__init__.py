"""Learning from the env: expert demonstrations, BC, DAgger, RL, run folders."""
