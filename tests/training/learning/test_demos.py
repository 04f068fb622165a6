"""`mrcap collect`: the NPZ schema, its metadata, atomic writes, noise injection."""

from __future__ import annotations

import json

import numpy as np
import pytest

from training.cli.main import main
from training.learning import demos as demos_module
from training.learning.collection import CollectSpec, Noise, collect
from training.learning.demos import SCHEMA_VERSION, STATUS_NAMES, Demonstrations


@pytest.fixture(scope="module")
def collected(tmp_path_factory, tiny_set):
    out = tmp_path_factory.mktemp("demos") / "tiny"
    assert (
        main(
            [
                "collect",
                "--scenario",
                "open",
                *tiny_set,
                "--episodes",
                "3",
                "--seed",
                "7",
                "--action-mode",
                "twist",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    return out


def test_collect_writes_the_documented_schema(collected) -> None:
    data = Demonstrations.load(collected)
    t, e = data.n_steps, data.n_episodes
    assert e == 3 and t == int(data.episode_lengths.sum())
    shapes = {
        "observations": (t, data.metadata["observation_size"]),
        "actions": (t, 3),
        "executed_actions": (t, 3),
        "rewards": (t,),
        "terminated": (t,),
        "truncated": (t,),
        "status": (t,),
        "final_observations": (e, data.observations.shape[1]),
    }
    for name, shape in shapes.items():
        assert getattr(data, name).shape == shape, name
    assert data.observations.dtype == np.float32 and data.terminated.dtype == bool
    assert data.episode_seeds.tolist() == [7, 8, 9]
    assert data.episode_success.all()  # the expert solves the tiny scenario
    ends = data.episode_starts + data.episode_lengths - 1
    assert data.terminated[ends].all() and not data.terminated[np.delete(np.arange(t), ends)].any()
    assert np.array_equal(data.actions, data.executed_actions)  # no noise asked for
    # A plan is made at t = 0 and every Ts after; its solver status is recorded there.
    ok = [STATUS_NAMES.index(s) for s in ("ok", "early_exit", "not_converged")]
    assert np.isin(data.status[data.episode_starts], ok).all()
    assert (data.status == 0).mean() > 0.5


def test_metadata_records_provenance(collected, tiny) -> None:
    meta = json.loads((collected / "metadata.json").read_text())
    assert meta == Demonstrations.load(collected).metadata
    assert meta["schema_version"] == SCHEMA_VERSION and meta["policy"] == "fg"
    assert meta["scenario"] == "open" and meta["overrides"]["n_robots"] == tiny.n_robots
    assert meta["scenario_config"]["n_robots"] == tiny.n_robots
    assert meta["seeds"] == [7, 8, 9] and meta["action_mode"] == "twist"
    assert {"numpy", "gymnasium", "stable_baselines3", "torch"} <= set(meta["versions"])
    assert "commit" in meta["git"] and meta["status_names"] == list(STATUS_NAMES)
    assert meta["observation_slices"]["payload_to_goal"] == [0, 2]


def test_interrupted_collection_leaves_the_previous_files(collected, tmp_path, monkeypatch) -> None:
    folder = tmp_path / "d"
    first = Demonstrations.load(collected)
    first.save(folder)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}

    def interrupted(file, **arrays):
        file.write(b"PK\x03\x04 half an archive")
        raise KeyboardInterrupt

    monkeypatch.setattr(demos_module.np, "savez_compressed", interrupted)
    with pytest.raises(KeyboardInterrupt):
        first.save(folder)
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before  # no temp files left
    assert Demonstrations.load(folder).n_steps == first.n_steps


def test_a_truncated_file_never_loads(collected, tmp_path) -> None:
    raw = (collected / "demos.npz").read_bytes()
    (tmp_path / "demos.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(Exception):  # noqa: B017  (zipfile or numpy, but never a dataset)
        Demonstrations.load(tmp_path)


def test_noise_perturbs_the_executed_action_only(tiny_overrides) -> None:
    spec = CollectSpec(
        scenario="open",
        action_mode="twist",
        noise=Noise(std=(0.3, 0.3), correlation=(0.9,)),
        overrides=tiny_overrides,
    )
    a = collect(spec, [3], progress=False)
    b = collect(spec, [3], progress=False)
    assert np.array_equal(a.observations, b.observations)  # seeded, noise included
    assert not np.allclose(a.actions, a.executed_actions)
    assert np.abs(a.executed_actions).max() <= 1.0
    clean = collect(
        CollectSpec(scenario="open", action_mode="twist", overrides=tiny_overrides),
        [3],
        progress=False,
    )
    assert not np.array_equal(clean.observations, a.observations)


def test_workers_do_not_change_the_data(tiny_overrides) -> None:
    spec = CollectSpec(scenario="open", action_mode="wheels", overrides=tiny_overrides)
    serial = collect(spec, [1, 2, 3], progress=False, budget_steps=150)
    parallel = collect(spec, [1, 2, 3], progress=False, budget_steps=150, workers=2)
    assert serial.n_episodes == parallel.n_episodes == 2  # the budget stops after episode 2
    for name, array in serial.arrays().items():
        assert np.array_equal(array, getattr(parallel, name)), name


def test_noise_spec_is_validated() -> None:
    with pytest.raises(ValueError, match="std"):
        Noise(std=(0.5, 0.1))
    with pytest.raises(ValueError, match="correlation"):
        Noise(correlation=(1.0,))


@pytest.mark.parametrize("mode", ["continuous", "paper"])
def test_batched_collection_matches_the_single_env(tiny_overrides, mode) -> None:
    """Three seeds as the teams of one batched world, with noise: the single env's episodes
    (to float32 rounding), and the same data again whatever the worker count."""
    noise = Noise(std=(0.1, 0.3), correlation=(0.9,))
    kwargs = {"scenario": "open", "mode": mode, "overrides": tiny_overrides, "noise": noise}
    single = collect(CollectSpec(**kwargs), [4, 5, 6], progress=False)
    batched = collect(CollectSpec(**kwargs, batch=2), [4, 5, 6], progress=False)
    again = collect(CollectSpec(**kwargs, batch=2), [4, 5, 6], progress=False, workers=2)
    assert batched.metadata["batch"] == 2
    for name, array in batched.arrays().items():
        assert np.array_equal(array, getattr(again, name)), name
        if array.dtype.kind == "f":
            np.testing.assert_allclose(array, getattr(single, name), atol=1e-4, err_msg=name)
        else:
            assert np.array_equal(array, getattr(single, name)), name
    assert (batched.status > 0).any()  # the expert planned, and its statuses were recorded
