"""A copy (pickle or deepcopy) of a running `TransportEnv` continues bit-identically."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.scenario.presets import PRESETS

COPIERS = {"pickle": lambda env: pickle.loads(pickle.dumps(env)), "deepcopy": copy.deepcopy}
CASES = [(name, copier, steps) for name in sorted(PRESETS) for copier in COPIERS
         for steps in (0, 1, 37)]  # fmt: skip


@pytest.mark.parametrize("scenario, copier, steps", CASES)
def test_copy_of_a_running_env_continues_bit_identically(scenario, copier, steps) -> None:
    env = TransportEnv(scenario, action_mode="twist")
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps + 20, 3)).astype(np.float32)
    for action in actions[:steps]:
        env.step(action)
    twin = COPIERS[copier](env)
    for action in actions[steps:]:
        a, b = env.step(action), twin.step(action)
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
        assert a[4]["time"] == b[4]["time"]


def test_an_env_before_reset_copies_too() -> None:
    env = TransportEnv("open")
    twin = copy.deepcopy(env)
    assert np.array_equal(env.reset(seed=1)[0], twin.reset(seed=1)[0])
