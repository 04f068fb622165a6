"""`import mrcap_env` stays light and still registers the Gymnasium ids."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym

import mrcap_env

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("pymunk", "pettingzoo", "scipy", "yaml", "pygame")


def test_import_loads_no_physics_pettingzoo_scipy_or_yaml() -> None:
    probe = (
        "import json, sys; import mrcap_env; "
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], check=True, capture_output=True, text=True, cwd=ROOT
    )
    loaded = set(json.loads(out.stdout))
    assert "gymnasium" in loaded and "mrcap_env" in loaded
    assert not loaded & set(HEAVY), loaded & set(HEAVY)


def test_import_registers_every_id() -> None:
    assert {mrcap_env.ENV_ID, *mrcap_env.ENV_IDS} <= set(gym.registry)
    env = gym.make(mrcap_env.ENV_ID, scenario="open")
    assert env.reset(seed=0)[0].shape == env.observation_space.shape
    env.close()


def test_import_after_pettingzoo_registers_there_too() -> None:
    probe = (
        "import pettingzoo, mrcap_env, sys; "
        "assert 'mrcap_env.envs.parallel' not in sys.modules; "
        "print(pettingzoo.make('parallel', mrcap_env.ENV_ID, scenario='open').possible_agents)"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], check=True, capture_output=True, text=True, cwd=ROOT
    )
    assert out.stdout.strip() == str(["robot_0", "robot_1", "robot_2", "robot_3"])
