"""The mrcap command line: one module per command."""
