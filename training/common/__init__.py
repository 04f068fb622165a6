"""Shared by every command: atomic files, parallel backends, plotting, provenance."""
