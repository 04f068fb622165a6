"""The test tiers and the Hypothesis profiles.

`make test` runs the fast tier (`-m "not slow"`: units, properties, short episodes on the `tiny`
preset); `make test-all` adds the tests marked slow (`SLOW_MODULES` and single tests).

`ci` (the default) derandomizes: every run of `make test` draws the same examples, so a green
run stays green on a fresh clone. `HYPOTHESIS_PROFILE=explore make test` draws new examples,
twenty times as many, to hunt for counterexamples; a counterexample found that way becomes an
`@example` of its test. Tests size their budgets as a share of the profile's
`settings.default.max_examples`, so both profiles scale them.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

_COMMON = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow], "print_blob": True}
settings.register_profile("ci", derandomize=True, max_examples=25, **_COMMON)
settings.register_profile("explore", derandomize=False, max_examples=500, **_COMMON)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

SLOW_MODULES = {
    "ecosystem": "third-party RL tools",
    "training/viewer/test_viewer_server.py": "a served viewer",
    "training/viewer/test_viewer_browser.py": "a browser",
    "training/viewer/test_viewer_fuzz.py": "the fuzzing tier over viewer messages",
    "training/experiments/test_sweep_concurrency.py": "Ray and concurrent processes",
    "training/experiments/test_bench.py": "the paper's full experiments",
    "training/test_imports.py": "a subprocess per command",
    "training/learning/test_rl.py": "training runs",
    "training/learning/test_finetune.py": "training runs",
}
"""Test folders and modules of `make test-all` only, with what makes them slow; single slow
tests (full-preset episodes, training runs) carry `@pytest.mark.slow` themselves."""


def pytest_collection_modifyitems(config, items: list[pytest.Item]) -> None:
    """Mark the tests of `SLOW_MODULES` slow: `make test` leaves them out."""
    here = Path(__file__).parent
    slow = [here / name for name in SLOW_MODULES]
    for item in items:
        if any(item.path == path or item.path.is_relative_to(path) for path in slow):
            item.add_marker(pytest.mark.slow)
