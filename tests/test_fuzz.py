"""A short run of `benchmarks/fuzz.py`: hostile files and arguments end with exit 0 or 2."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

FUZZ = Path(__file__).parents[1] / "benchmarks" / "fuzz.py"


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_generated_hostile_cases_end_cleanly(seed, capsys) -> None:
    spec = importlib.util.spec_from_file_location("fuzz", FUZZ)
    fuzz = importlib.util.module_from_spec(spec)
    sys.modules["fuzz"] = fuzz  # its dataclasses look their module up
    spec.loader.exec_module(fuzz)
    failures = fuzz.main(["--cases", "24", "--seed", str(seed), "--workers", "2",
                          "--timeout", "120"])  # fmt: skip
    assert failures == 0, capsys.readouterr().out
