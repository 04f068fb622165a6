"""Fixtures of the learning tests: a tiny scenario (2 robots, 1 m, no obstacles, 20 s)."""

from __future__ import annotations

import json

import pytest
import torch

import policies.baselines  # noqa: F401  (registers random, zero)
import policies.learned  # noqa: F401  (registers bc:, dagger:, ppo:, sac:, ppo-shared:)
from mrcap_env.presets import make_scenario

TINY = {
    "n_robots": 2,
    "goal": [1.0, 0.0, 0.0],
    "time_limit": 20.0,
    "start_jitter": 0.1,
    "planner": {"N": 5, "Ts": 2.0},
}
"""`open` shrunk: the expert reaches the goal in about 10 s (100 steps)."""
TINY_SET = [arg for key, value in TINY.items() for arg in ("--set", f"{key}={json.dumps(value)}")]
"""The same as `mrcap ... --set` arguments."""


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread():
    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def tiny():
    return make_scenario("open", **TINY)


@pytest.fixture(scope="session")
def tiny_overrides():
    """The tiny scenario's overrides of `open`, as (field, value) pairs."""
    return tuple(TINY.items())


@pytest.fixture(scope="session")
def tiny_set():
    """The tiny scenario as `--set` arguments."""
    return list(TINY_SET)


@pytest.fixture(scope="session")
def bc_run(tmp_path_factory):
    """A BC agent (64 x 64) trained on 1500 expert steps of the tiny scenario (twist mode)."""
    from training.cli import main

    out = tmp_path_factory.mktemp("runs") / "bc"
    code = main(
        [
            "train",
            "--algo",
            "bc",
            "--scenario",
            "open",
            *TINY_SET,
            "--action-mode",
            "twist",
            "--timesteps",
            "1500",
            "--seed",
            "0",
            "--out",
            str(out),
            "--quiet",
            "--hp",
            "gradient_steps=1500",
            "--hp",
            "workers=1",
            "--hp",
            "eval.episodes=2",
            "--hp",
            "checkpoint_freq=500",
            "--hp",
            "net_arch=[64,64]",
            "--hp",
            "batch_size=64",
            "--hp",
            "learning_rate=3e-3",
        ]
    )
    assert code == 0
    return out
