"""The text tables `mrcap` commands print, and the metrics they show."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mrcap_env.metrics.spec import group_keys, table_rows

TABLE_KEYS = table_rows(group_keys("episode", "run"))
"""(key, label, format) of `mrcap evaluate`'s table: the text-table metrics of a physics
rollout, in the order of `mrcap_env.metrics.spec.METRICS`."""


def format_table(summary: dict[str, dict[str, float]]) -> str:
    """A two-column text table of the summary (means over episodes, success as a rate)."""
    lines = []
    for key, label, fmt in TABLE_KEYS:
        stats = summary.get(key)
        if stats is None:
            continue
        value = stats.get("rate", stats.get("mean"))
        text = "n/a" if value is None or not math.isfinite(value) else fmt.format(value)
        lines.append(f"  {label:<26} {text:>12}")
    return "\n".join(lines)


def format_record(record: dict[str, Any]) -> str:
    """A two-column text table of one episode's metrics."""
    lines = []
    for key, label, fmt in table_rows(record):
        value = record[key]
        finite = isinstance(value, bool | int) or (value is not None and np.isfinite(value))
        lines.append(f"  {label:<26} {fmt.format(value) if finite else 'n/a':>12}")
    return "\n".join(lines)


def shown_metrics(record: dict[str, Any]) -> dict[str, Any]:
    """The `TABLE_KEYS` metrics of one episode's record, by label (for a plot's legend)."""
    return {label: record[key] for key, label, _ in TABLE_KEYS if key in record}
