"""Fixtures of the ecosystem tests: each third-party tool used as its own docs say."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from mrcap_env import RobotFailure


@pytest.fixture
def early_failure() -> dict:
    """Overrides of `hw-failure` that move its robot failure from 40 s to 1 s (10 steps), so
    that short rollouts see robot 3 leave."""
    return {"events": (RobotFailure(time=1.0, robot=3, mode="detach"),)}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark every test of this folder `ecosystem` (they need the ecosystem extra)."""
    here = Path(__file__).parent
    for item in items:
        if item.path.is_relative_to(here):
            item.add_marker(pytest.mark.ecosystem)


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Small networks on a shared machine: one thread is the fastest."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
