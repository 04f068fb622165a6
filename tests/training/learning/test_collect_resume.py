"""`mrcap collect` keeps each finished episode: an interrupted collection resumes exactly."""

from __future__ import annotations

import numpy as np
import pytest

from training.cli.main import main
from training.learning import demos as demos_module
from training.learning.demos import Demonstrations


def _argv(out, tiny_set, episodes=4, *extra, batch=1):
    return ["collect", "--scenario", "open", *tiny_set, "--episodes", str(episodes), "--seed",
            "7", "--action-mode", "twist", "--out", str(out), "--quiet", "--batch", str(batch),
            *extra]  # fmt: skip


def _same(a: Demonstrations, b: Demonstrations) -> None:
    for name, array in a.arrays().items():
        assert np.array_equal(array, b.arrays()[name]), name


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, tiny_set):
    out = tmp_path_factory.mktemp("collect") / "whole"
    assert main(_argv(out, tiny_set)) == 0
    return Demonstrations.load(out)


@pytest.mark.parametrize("stop_after", [0, 1, 3])
def test_interrupted_collection_resumes_to_the_same_dataset(
    stop_after, uninterrupted, tiny_set, tmp_path, monkeypatch, capsys
) -> None:
    record = demos_module.record_episode
    calls = []

    def interrupted(*args, **kwargs):
        if len(calls) == stop_after:
            raise KeyboardInterrupt
        calls.append(1)
        return record(*args, **kwargs)

    monkeypatch.setattr(demos_module, "record_episode", interrupted)
    out = tmp_path / "d"
    assert main(_argv(out, tiny_set)) == 130
    assert "interrupted" in capsys.readouterr().err
    assert len(list((out / "episodes").glob("*.npz"))) == stop_after
    assert main(_argv(out, tiny_set)) == 2  # never mixes two collections silently
    assert "--resume" in capsys.readouterr().err
    monkeypatch.setattr(demos_module, "record_episode", record)
    assert main(_argv(out, tiny_set, 4, "--resume")) == 0
    _same(Demonstrations.load(out), uninterrupted)
    assert not (out / "episodes").exists()


@pytest.mark.parametrize("stop_after", [0, 1])
def test_an_interrupted_batched_collection_resumes_to_the_same_dataset(
    stop_after, tiny_set, tmp_path, monkeypatch, capsys
) -> None:
    whole = tmp_path / "whole"
    assert main(_argv(whole, tiny_set, 5, batch=2)) == 0
    chunk = demos_module._chunk
    calls = []

    def interrupted(*args, **kwargs):
        if len(calls) == stop_after:
            raise KeyboardInterrupt
        calls.append(1)
        return chunk(*args, **kwargs)

    monkeypatch.setattr(demos_module, "_chunk", interrupted)
    out = tmp_path / "d"
    assert main(_argv(out, tiny_set, 5, batch=2)) == 130
    assert len(list((out / "episodes").glob("*.npz"))) == 2 * stop_after
    monkeypatch.setattr(demos_module, "_chunk", chunk)
    assert main(_argv(out, tiny_set, 3, batch=2)) == 2  # never mixes two collections silently
    assert main(_argv(out, tiny_set, 5, "--resume", batch=2)) == 0
    _same(Demonstrations.load(out), Demonstrations.load(whole))


def test_a_batched_collection_grows_to_the_same_dataset(tiny_set, tmp_path) -> None:
    whole, out = tmp_path / "whole", tmp_path / "d"
    assert main(_argv(whole, tiny_set, 4, batch=4)) == 0
    assert main(_argv(out, tiny_set, 2, batch=4)) == 0
    assert main(_argv(out, tiny_set, 4, "--resume", batch=4)) == 0
    _same(Demonstrations.load(out), Demonstrations.load(whole))


def test_resume_adds_seeds_and_refuses_another_spec(uninterrupted, tiny_set, tmp_path) -> None:
    out = tmp_path / "d"
    assert main(_argv(out, tiny_set, 2)) == 0
    assert main(_argv(out, tiny_set, 4, "--resume")) == 0
    _same(Demonstrations.load(out), uninterrupted)
    assert main([*_argv(out, tiny_set, 4, "--resume"), "--mode", "paper"]) == 2
