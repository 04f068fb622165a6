"""A hostile run folder runs no code: a pickle payload planted in any of its files is never
unpickled by a loading path (CLI evaluate, the loader API, the viewer's lane, the scoreboard,
DAgger's learner rollouts, PPO's `--hp init.run=`); a damaged file is refused in one line."""

from __future__ import annotations

import json
import pickle
import shutil
from pathlib import Path

import pytest

from mrcap_env.envs.transport import TransportEnv
from policies.catalog import make_policy
from policies.learned.loaders import checkpoint_folder, open_checkpoint
from policies.learned.manifest import MANIFEST, manifest_bytes
from training.cli.main import main
from training.experiments.rollout import run_episode

HP = ["gradient_steps=40", "workers=1", "eval.episodes=1", "checkpoint_freq=20",
      "net_arch=[16,16]"]  # fmt: skip
PPO_HP = ["algo_kwargs.n_steps=32", "algo_kwargs.batch_size=32", "algo_kwargs.n_epochs=1",
          "n_envs=2", "eval.freq=100000", "eval.episodes=1", "checkpoint_freq=100000"]  # fmt: skip
PICKLED = ("model.pt", "vecnormalize.pkl", "replay_buffer.pkl", "model.zip", "trainer.pt")
"""Files an older or a hostile run folder may hold that a pickle reader would execute."""


class Payload:
    """Unpickling it creates the file `marker` (as any code could)."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return tmp_path_factory.mktemp("payload-runs")


@pytest.fixture(scope="module")
def bc(root, train_args):
    """A tiny BC run (in wheels mode, as the viewer drives)."""
    assert main(train_args("bc", root / "bc", 150, hp=HP, action_mode="wheels")) == 0
    return root / "bc"


@pytest.fixture(scope="module")
def ppo(root, train_args):
    """A tiny PPO run with `VecNormalize`."""
    assert main(train_args("ppo", root / "ppo", 64, hp=PPO_HP, action_mode="wheels")) == 0
    return root / "ppo"


def _reseal(run: Path) -> None:
    """Rewrite every manifest of `run` to match its files as they are now (a forger's move)."""
    for folder in (run / "checkpoints").iterdir():
        if folder.is_dir():
            names = [p.name for p in folder.iterdir() if p.name != MANIFEST]
            (folder / MANIFEST).write_bytes(manifest_bytes(folder, names))
    names = [p.relative_to(run).as_posix() for p in run.rglob("*")
             if p.is_file() and p.name != ".train.lock" and p != run / MANIFEST]  # fmt: skip
    (run / MANIFEST).write_bytes(manifest_bytes(run, names))


def _planted(source: Path, tmp_path: Path, names, marker: Path, *, reseal: bool) -> Path:
    """A copy of the run `source` whose files `names` (relative to the final checkpoint, or to
    the run with a leading "/") hold a pickle payload."""
    run = tmp_path / source.name
    shutil.copytree(source, run)
    folder = checkpoint_folder(run)
    payload = pickle.dumps(Payload(marker))
    for name in names:
        target = run / name[1:] if name.startswith("/") else folder / name
        target.write_bytes(payload)
    if reseal:
        _reseal(run)
    return run


def _every_file(run: Path) -> list[str]:
    folder = checkpoint_folder(run)
    inside = sorted(p.name for p in folder.iterdir())
    outside = sorted(
        "/" + p.relative_to(run).as_posix()
        for p in run.rglob("*")
        if p.is_file() and folder not in p.parents and p.name != ".train.lock"
    )
    return inside + outside


def _evaluate(spec: str, tiny_set: list[str]) -> list[str]:
    return ["evaluate", "--policy", spec, "--scenario", "open", *tiny_set,
            "--action-mode", "wheels", "--quiet", "--episodes", "1"]  # fmt: skip


def _one_line_or_ok(code: int, err: str) -> None:
    assert code in (0, 2), err
    if code == 2:
        assert err.count("\n") == 1 and "Traceback" not in err, err


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["bc", "ppo"])
@pytest.mark.parametrize("reseal", [True, False], ids=["manifest-rewritten", "manifest-kept"])
def test_a_payload_in_any_file_never_runs(algo, reseal, request, tiny, tiny_set, tmp_path, capsys):
    source = request.getfixturevalue(algo)
    marker = tmp_path / "marker"
    names = _every_file(source)
    names += [n for n in PICKLED if n not in names]
    for i, name in enumerate(names):
        run = _planted(source, tmp_path / str(i), [name], marker, reseal=reseal)
        code = main(_evaluate(f"{algo}:{run}", tiny_set))
        _one_line_or_ok(code, capsys.readouterr().err)
        try:
            make_policy(f"{algo}:{run}", tiny, action_mode="wheels")
        except ValueError as error:  # UsageError included
            assert "\n" not in str(error)
        assert not marker.exists(), name
        if not reseal and name in ("policy.safetensors", "policy.json", MANIFEST):
            assert code == 2  # a file the loader reads, no longer what its manifest says


@pytest.mark.slow
def test_pickled_files_are_never_read_by_any_loading_path(
    bc, ppo, tiny, tiny_set, tiny_overrides, train_args, tmp_path, capsys
) -> None:
    """Every pickle a run folder can hold is a payload, the manifests rewritten to match: each
    loading path still works, from the safe files alone, and the payload never runs."""
    marker = tmp_path / "marker"
    bc = _planted(bc, tmp_path / "a", [*PICKLED, "/demos/demos.npz"], marker, reseal=True)
    ppo = _planted(ppo, tmp_path / "b", PICKLED, marker, reseal=True)
    for spec in (f"bc:{bc}", f"ppo:{ppo}"):
        assert main(_evaluate(spec, tiny_set)) == 0
        make_policy(spec, tiny, action_mode="wheels")
    from training.viewer.lanes import PhysicsLane

    PhysicsLane(tiny, f"bc:{bc}", seed=0)
    out = tmp_path / "scoreboard"
    argv = [
        "scoreboard",
        "--policies",
        f"bc:{bc},ppo:{ppo}",
        "--scenario",
        "open",
        *tiny_set,
        "--episodes",
        "1",
        "--batch",
        "1",
        "--bootstrap",
        "10",
        "--out",
        str(out),
        "--quiet",
    ]
    assert main(argv) == 0, capsys.readouterr().err
    from training.learning import imitation

    view = open_checkpoint(bc).view()
    inputs = view["inputs"] if isinstance(view["inputs"], str) else tuple(view["inputs"])
    spec = imitation.RolloutSpec("open", "wheels", view["frame"], inputs,
                                 tuple(view["goal_scales"]), view["obstacle_features"],
                                 overrides=tiny_overrides)  # fmt: skip
    imitation._DAGGER.clear()
    learner = imitation.gather(spec, str(checkpoint_folder(bc)), [3], 20, max_steps=20,
                               workers=1, progress=False)  # fmt: skip
    assert learner.n_episodes == 1
    init = [*PPO_HP, f"init.run={bc}"]
    assert main(train_args("ppo", tmp_path / "ft", 64, hp=init, action_mode="wheels")) == 0
    assert not marker.exists()


def test_the_payload_runs_when_unpickled(tmp_path) -> None:
    pickle.loads(pickle.dumps(Payload(tmp_path / "marker")))
    assert (tmp_path / "marker").exists()


@pytest.mark.parametrize("name", ["policy.safetensors", "policy.json", "/config.json"])
def test_a_flipped_byte_is_refused_naming_the_file(name, bc, tiny_set, tmp_path, capsys) -> None:
    run = tmp_path / "bc"
    shutil.copytree(bc, run)
    weights = run / name[1:] if name.startswith("/") else checkpoint_folder(run) / name
    data = bytearray(weights.read_bytes())
    data[len(data) // 2] ^= 0x01
    weights.write_bytes(bytes(data))
    assert main(_evaluate(f"bc:{run}", tiny_set)) == 2
    err = capsys.readouterr().err
    assert (
        err == f"mrcap: error: {weights}: its SHA-256 differs from manifest.json's (damaged, "
        "truncated or edited since it was written); restore the file or train the run again\n"
    )


def test_a_run_folder_without_a_manifest_is_refused(bc, tiny_set, tmp_path, capsys) -> None:
    run = tmp_path / "bc"
    shutil.copytree(bc, run)
    for manifest in run.rglob(MANIFEST):
        manifest.unlink()
    (checkpoint_folder(run) / "model.pt").write_bytes(pickle.dumps(Payload(tmp_path / "m")))
    assert main(_evaluate(f"bc:{run}", tiny_set)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "older mrcap" in err and "mrcap train" in err, err
    assert not (tmp_path / "m").exists()


def test_resume_refuses_a_planted_trainer_state(bc, train_args, tmp_path, capsys) -> None:
    """`--resume` reads the trainer's state only once the manifest matches, and then with
    `weights_only=True`: a payload is refused in one line either way."""
    marker = tmp_path / "marker"
    for reseal in (False, True):
        run = _planted(bc, tmp_path / str(reseal), ["trainer.pt"], marker, reseal=reseal)
        (run / "result.json").unlink()  # resume from latest.json, the final checkpoint
        assert main(train_args("bc", run, 150, "--resume", hp=HP, action_mode="wheels")) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "trainer.pt" in err, err
        assert not marker.exists()


def _old_format(run: Path) -> None:
    """Turn a run folder into the older format: pickled policies, no manifests."""
    import stable_baselines3
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from policies.learned.checkpoint import Checkpoint

    algo = json.loads((run / "config.json").read_text())["algo"]
    for folder in [p for p in (run / "checkpoints").iterdir() if p.is_dir()]:
        checkpoint = Checkpoint(folder)
        if algo == "bc":
            checkpoint.policy().save(str(folder / "model.pt"))
        else:
            record = checkpoint.normalization()
            model = stable_baselines3.PPO.load(str(folder / "model.zip"), device="cpu")
            spaces = (model.observation_space, model.action_space)
            env = DummyVecEnv([lambda spaces=spaces: _SpaceEnv(*spaces)])
            normalizer = VecNormalize(env, norm_obs=record["norm_obs"])
            normalizer.obs_rms.mean = record["obs_rms"]["mean"]
            normalizer.obs_rms.var = record["obs_rms"]["var"]
            with open(folder / "vecnormalize.pkl", "wb") as f:
                pickle.dump(normalizer, f)
        for name in ("policy.safetensors", "policy.json", "normalization.json"):
            (folder / name).unlink(missing_ok=True)
    for manifest in run.rglob(MANIFEST):
        manifest.unlink()


class _SpaceEnv:
    """A stand-in env with the given spaces (for `VecNormalize`'s constructor only)."""

    def __new__(cls, observation_space, action_space):
        import gymnasium as gym

        env = gym.make("Pendulum-v1")
        env.observation_space, env.action_space = observation_space, action_space
        return env


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["bc", "ppo"])
def test_convert_makes_an_older_run_folder_loadable(algo, request, tiny, tmp_path, capsys):
    from training.learning.convert import main as convert

    source = request.getfixturevalue(algo)
    env = TransportEnv(tiny)
    before = run_episode(env, make_policy(f"{algo}:{source}", tiny), seed=2).metrics
    run = tmp_path / algo
    shutil.copytree(source, run)
    _old_format(run)
    with pytest.raises(ValueError, match="older mrcap"):
        make_policy(f"{algo}:{run}", tiny)
    assert convert([str(run)]) == 2  # not without --trust: nothing read
    assert "pass --trust" in capsys.readouterr().err
    with pytest.raises(ValueError, match="older mrcap"):  # still the older format
        make_policy(f"{algo}:{run}", tiny)
    assert convert([str(run), "--trust"]) == 0
    assert not list(run.rglob("model.pt")) and not list(run.rglob("vecnormalize.pkl"))
    after = run_episode(env, make_policy(f"{algo}:{run}", tiny), seed=2).metrics
    untimed = [{k: v for k, v in m.items() if "time" not in k} for m in (before, after)]
    assert untimed[0] == untimed[1]
    assert convert([str(run), "--trust"]) == 2  # nothing left to convert
    assert "nothing to convert" in capsys.readouterr().err
