"""Learned policies: SB3 networks, what they observe, and loaders for trained runs."""
