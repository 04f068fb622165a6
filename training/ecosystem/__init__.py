"""Glue for third-party RL tools that the envs cannot provide themselves (docs/ecosystem.md)."""
