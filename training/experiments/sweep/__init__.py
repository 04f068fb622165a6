"""Parameter sweeps on Ray: space files, trials, reports."""
