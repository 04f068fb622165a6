"""Fixtures of the learning tests on the `tiny` preset (2 robots, 1 m, no obstacles, 20 s)."""

from __future__ import annotations

import json

import pytest
import torch

import policies.baselines  # noqa: F401  (registers random, zero)
import policies.learned.loaders  # noqa: F401  (registers bc:, dagger:, ppo:, sac:, ppo-shared:)
from mrcap_env.scenario.presets import PRESETS, make_scenario

TINY_FIELDS = ("n_robots", "goal", "time_limit", "start_jitter", "planner")

TINY = {key: getattr(PRESETS["tiny"], key) for key in TINY_FIELDS}
"""The `tiny` preset as overrides of `open`: the expert reaches the goal in about 10 s."""
TINY_SET = [arg for key, value in TINY.items() for arg in ("--set", f"{key}={json.dumps(value)}")]
"""The same as `mrcap ... --set` arguments."""


def train_argv(algo, out, timesteps, *extra, hp=(), action_mode="twist", seed=0):
    """`mrcap train` arguments for a quiet run on the tiny scenario; `hp`: KEY=VALUE items."""
    argv = ["train", "--algo", algo, "--scenario", "open", *TINY_SET, "--action-mode"]
    argv += [action_mode, "--timesteps", str(timesteps), "--seed", str(seed), "--out", str(out)]
    return [*argv, "--quiet", *(arg for item in hp for arg in ("--hp", item)), *extra]


@pytest.fixture(scope="session")
def train_args():
    """`train_argv`, for the test modules."""
    return train_argv


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread():
    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def tiny():
    return make_scenario("tiny")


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
    from training.cli.main import main

    out = tmp_path_factory.mktemp("runs") / "bc"
    hp = ["gradient_steps=1500", "workers=1", "eval.episodes=2", "checkpoint_freq=500"]
    hp += ["net_arch=[64,64]", "batch_size=64", "learning_rate=3e-3"]
    code = main(train_argv("bc", out, 1500, hp=hp))
    assert code == 0
    return out
