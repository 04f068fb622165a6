"""`mrcap collect --format minari`: Minari reads the dataset, recovers the env, BC trains on it;
the commands and the `DataCollector` recipe of docs/ecosystem.md as written."""

from __future__ import annotations

import json
import os

import minari
import numpy as np
import pytest

from mrcap_env import make_scenario
from mrcap_env.errors import UsageError
from training.cli.main import main
from training.learning.minari_export import read_minari

DATASET = "mrcap/open/fg-v0"
SHORT = ["--set", "n_robots=2", "--set", "goal=[1.0, 0.0, 0.0]", "--set", "time_limit=20.0",
         "--set", 'planner={"N": 5, "Ts": 2.0}']  # fmt: skip
"""`open` shrunk: the expert reaches the goal in about 10 s (100 steps)."""


@pytest.fixture
def datasets(tmp_path, monkeypatch):
    """A local Minari root of the test's own; nothing is fetched."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    return tmp_path / "minari"


def collect_to(dataset_id: str) -> int:
    argv = [
        "collect",
        "--policy",
        "fg",
        "--scenario",
        "open",
        "--episodes",
        "2",
        "--seed",
        "3",
        "--batch",
        "1",
    ]  # fmt: skip  (one env per episode: a single env replays it bit for bit)
    return main([*argv, *SHORT, "--format", "minari", "--out", dataset_id, "--quiet"])


def collect() -> int:
    return collect_to(DATASET)


def test_dataset_loads_recovers_the_env_and_replays(datasets, capsys) -> None:
    assert collect() == 0
    dataset = minari.load_dataset(DATASET)
    assert dataset.total_episodes == 2 and (datasets / DATASET).is_dir()
    env = dataset.recover_environment()
    expected = make_scenario(
        "open", n_robots=2, goal=(1.0, 0.0, 0.0), time_limit=20.0, planner={"N": 5, "Ts": 2.0}
    )
    assert env.unwrapped.scenario == expected
    demos = read_minari(DATASET)
    assert list(demos.episode_seeds) == [3, 4] and demos.episode_success.all()
    for e, episode in enumerate(dataset.iterate_episodes()):
        obs, _ = env.reset(seed=int(demos.episode_seeds[e]))
        assert obs.tobytes() == episode.observations[0].tobytes()
        for action in episode.actions:
            obs, *_ = env.step(action)
        assert obs.tobytes() == episode.observations[-1].tobytes()
        assert episode.infos["is_success"][-1] and episode.terminations[-1]
        np.testing.assert_array_equal(episode.infos["expert_action"][:-1], episode.actions)
    assert collect() == 2 and "exists" in capsys.readouterr().err  # before collecting
    assert collect_to("open-fg") == 2 and "malformed" in capsys.readouterr().err


def test_bc_trains_on_the_dataset(datasets, tmp_path) -> None:
    collect()
    out = tmp_path / "bc"
    main(["train", "--algo", "bc", "--scenario", "open", *SHORT, "--timesteps", "100",
          "--seed", "0", "--demos", f"minari:{DATASET}", "--out", str(out), "--quiet",
          "--hp", "gradient_steps=50", "--hp", "eval.episodes=1"])  # fmt: skip
    result = json.loads((out / "result.json").read_text())
    demos = read_minari(DATASET)
    assert result["demo_steps"] == demos.n_steps and result["demo_episodes"] == 2
    with pytest.raises(UsageError, match="minari:mrcap/none-v0"):
        read_minari("mrcap/none-v0")


def test_the_docs_commands_run_as_written_with_a_relative_datasets_path(
    tmp_path, doc_blocks, run_block
) -> None:
    """`mrcap collect --format minari` then BC on it, in well under a minute."""
    (commands,) = doc_blocks("Minari", "bash")
    run_block(commands, "bash", tmp_path, MINARI_DATASETS_PATH="datasets")
    assert (tmp_path / "datasets/mrcap/tiny/fg-v0/data/main_data.hdf5").is_file()
    result = json.loads((tmp_path / "runs/bc-minari/result.json").read_text())
    assert result["demo_episodes"] == 20
    load, collector = doc_blocks("Minari", "python")
    done = run_block(load + "\nprint(env.unwrapped.scenario.name, dataset.total_episodes)",
                     "python", tmp_path, MINARI_DATASETS_PATH="datasets")  # fmt: skip
    assert done.stdout.split() == ["tiny", "20"]
    # Minari's own writer needs an absolute root (a relative one fails inside Minari 0.5.4).
    root = str(tmp_path / "datasets")
    done = run_block(collector + "\nprint(dataset.total_episodes, dataset.total_steps)",
                     "python", tmp_path, MINARI_DATASETS_PATH=root)  # fmt: skip
    assert done.stdout.split() == ["3", "600"]  # 3 episodes of tiny's 200 steps


def test_a_relative_datasets_path_is_taken_from_the_working_directory(
    tmp_path, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", "rel")
    assert collect() == 0
    assert (tmp_path / "rel" / DATASET / "data/main_data.hdf5").is_file()
    assert read_minari(DATASET).n_episodes == 2
    assert collect() == 2  # it exists, found through the relative root too
    assert os.environ["MINARI_DATASETS_PATH"] == "rel"
