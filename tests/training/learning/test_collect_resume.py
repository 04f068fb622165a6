"""`mrcap collect` keeps each finished episode: an interrupted collection resumes exactly."""

from __future__ import annotations

import numpy as np
import pytest

from training.cli.main import main
from training.learning import collection as collection_module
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
    record = collection_module.record_episode
    calls = []

    def interrupted(*args, **kwargs):
        if len(calls) == stop_after:
            raise KeyboardInterrupt
        calls.append(1)
        return record(*args, **kwargs)

    monkeypatch.setattr(collection_module, "record_episode", interrupted)
    out = tmp_path / "d"
    assert main(_argv(out, tiny_set)) == 130
    assert "interrupted" in capsys.readouterr().err
    assert len(list((out / "episodes").glob("*.npz"))) == stop_after
    assert main(_argv(out, tiny_set)) == 2  # never mixes two collections silently
    assert "--resume" in capsys.readouterr().err
    monkeypatch.setattr(collection_module, "record_episode", record)
    assert main(_argv(out, tiny_set, 4, "--resume")) == 0
    _same(Demonstrations.load(out), uninterrupted)
    assert not (out / "episodes").exists()


@pytest.mark.parametrize("stop_after", [0, 1])
def test_an_interrupted_batched_collection_resumes_to_the_same_dataset(
    stop_after, tiny_set, tmp_path, monkeypatch, capsys
) -> None:
    whole = tmp_path / "whole"
    assert main(_argv(whole, tiny_set, 5, batch=2)) == 0
    chunk = collection_module._chunk
    calls = []

    def interrupted(*args, **kwargs):
        if len(calls) == stop_after:
            raise KeyboardInterrupt
        calls.append(1)
        return chunk(*args, **kwargs)

    monkeypatch.setattr(collection_module, "_chunk", interrupted)
    out = tmp_path / "d"
    assert main(_argv(out, tiny_set, 5, batch=2)) == 130
    assert len(list((out / "episodes").glob("*.npz"))) == 2 * stop_after
    monkeypatch.setattr(collection_module, "_chunk", chunk)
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


def test_resume_appends_new_seeds_and_keeps_every_finished_episode(
    uninterrupted, tiny_set, tmp_path, capsys
) -> None:
    """The finished 7-9 and `--seed 10 --episodes 1` give 7-10, as `--episodes 4` does."""
    out = tmp_path / "d"
    assert main(_argv(out, tiny_set, 3)) == 0
    first = Demonstrations.load(out)
    argv = _argv(out, tiny_set, 1, "--resume")
    argv[argv.index("--seed") + 1] = "10"
    assert main(argv) == 0
    grown = Demonstrations.load(out)
    assert grown.episode_seeds.tolist() == grown.metadata["seeds"] == [7, 8, 9, 10]
    _same(grown, uninterrupted)
    for e, episode in enumerate(first.episodes()):
        _same(grown.episodes()[e], episode)
    argv[argv.index("--seed") + 1] = "8"  # seeds it has already: nothing is dropped
    assert main(argv) == 0
    assert Demonstrations.load(out).episode_seeds.tolist() == [7, 8, 9, 10]
    assert "4 episodes" in capsys.readouterr().out


@pytest.mark.parametrize(
    "change, field",
    [
        (["--action-mode", "wheels"], "action_mode"),
        (["--batch", "2"], "batch"),
        (["--noise-std", "0.1"], "noise"),
        (["--policy", "zero"], "policy"),
        (["--scenario", "exp1"], "scenario"),
    ],
)
def test_resume_refuses_another_spec_naming_the_field(
    change, field, tiny_set, tmp_path, capsys
) -> None:
    out = tmp_path / "d"
    assert main(_argv(out, tiny_set, 1)) == 0
    argv = _argv(out, tiny_set, 2, "--resume")
    for option, value in zip(change[::2], change[1::2], strict=True):
        if option in argv:
            argv[argv.index(option) + 1] = value
        else:
            argv += [option, value]
    if field == "scenario":  # exp1 with the tiny overrides would still be another scenario
        argv = [a for a in argv if a not in tiny_set] + ["--set", "n_robots=2"]
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"collection with {field} " in err, err
    assert Demonstrations.load(out).episode_seeds.tolist() == [7]
