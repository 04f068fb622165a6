"""The metrics of an episode."""
