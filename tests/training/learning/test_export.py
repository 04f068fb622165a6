"""Baselines: a finished run exported small, and the shipped ones loading without training."""

from __future__ import annotations

from pathlib import Path

import pytest

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.errors import UsageError
from mrcap_env.scenario.presets import make_scenario
from policies.catalog import make_policy
from policies.learned.loaders import run_config
from training.learning.export import export

BASELINES = Path(__file__).parents[3] / "baselines"


@pytest.mark.slow
def test_an_exported_run_acts_as_the_run(bc_run, tiny, tmp_path) -> None:
    out = export(bc_run, tmp_path / "baseline")
    names = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert not {n for n in names if n.endswith((".pt", ".zip", ".npz"))}
    a = make_policy(f"bc:{bc_run}", tiny, action_mode="twist")
    b = make_policy(f"bc:{out}", tiny, action_mode="twist")
    first, _ = TransportEnv(tiny, action_mode="twist").reset(seed=0)
    assert (a(first) == b(first)).all()
    with pytest.raises(UsageError, match="exists"):
        export(bc_run, out)


def test_an_unfinished_run_is_not_exported(tmp_path) -> None:
    with pytest.raises(UsageError, match="not a finished run"):
        export(tmp_path, tmp_path / "out")


@pytest.mark.parametrize("folder", sorted(p.name for p in BASELINES.iterdir() if p.is_dir()))
def test_every_shipped_baseline_loads_through_its_manifests(folder: str) -> None:
    kind, mode = folder.split("-random")[0], run_config(BASELINES / folder)["action_mode"]
    policy = make_policy(f"{kind}:{BASELINES / folder}", make_scenario("random"), action_mode=mode)
    obs, _ = TransportEnv("random", action_mode=mode).reset(seed=0)
    action = policy(obs)
    assert action.shape == ((3,) if mode == "twist" else (8,)) and abs(action).max() <= 1.0
