"""PPO and SAC (Stable-Baselines3) on the centralised env; parameter-shared PPO with one slot
per robot through `training.learning.shared_vec_env`.

`train_rl(run, config, resume)` builds the vectorised env (the batched world's
`BatchVecEnv`, or for `ppo-shared` its `SharedBatchVecEnv`; `batched: false` gives SB3's
`DummyVecEnv` of `Monitor`-wrapped `TransportEnv`s, or PettingZoo copies; `processes: P`
spreads P such batches over worker processes, `SubprocBatchVecEnv`), a `VecNormalize` if the
hyperparameters ask for one, and the SB3 model, then learns with one callback that draws the
progress bar, evaluates on the fixed seed list every `eval.freq` steps and writes
checkpoints every `checkpoint_freq` steps: the policy in safe files (safetensors weights, JSON
network config, `normalization.json` with the `VecNormalize` statistics), which every loader
reads, and, for `--resume` only, SB3's `model.zip` and SAC's `replay_buffer.pkl`. `--resume`
reloads the newest checkpoint (`model.zip` and the replay buffer hold pickles: they are read
only once the checkpoint's manifest matched them) and learns the remaining steps; the
interrupted stretch since that checkpoint is run again (with fresh episodes: the physics
world's state is not checkpointed).

For `ppo-shared`, SB3 counts one time step per robot slot: `--timesteps` and the steps/s are
agent steps; `result.json` also gives joint env steps/s (agent steps / robots).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import stable_baselines3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper, VecNormalize
from tqdm import tqdm

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.errors import UsageError
from mrcap_env.inputs import check_zip, memory_bytes
from mrcap_env.observation.layout import ObservationLayout
from mrcap_env.protocol import RL_SEED, run_seeds
from mrcap_env.scenario.config import Scenario
from policies.learned.checkpoint import NORMALIZATION, Checkpoint, normalization_file
from policies.learned.loaders import SB3_ALGOS, SharedActor, TorchActor, learner_view
from training.common.atomic import atomic_path
from training.learning.batch_vec_env import BatchVecEnv, SubprocBatchVecEnv
from training.learning.evaluation import evaluate_on_seeds
from training.learning.finetune import (
    ActorWarmup,
    LearnerViewVecEnv,
    imitation_policy,
    load_actor,
    policy_kwargs,
)
from training.learning.runs import RunFolder, run_scenario
from training.learning.shared_vec_env import SharedBatchVecEnv, make_shared_vec_env


class TimedVecEnv(VecEnvWrapper):
    """Counts the wall time spent stepping the envs themselves (for the env's steps/s)."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.env_time_s = 0.0
        self.env_steps = 0

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        started = time.perf_counter()
        out = self.venv.step_wait()
        self.env_time_s += time.perf_counter() - started
        self.env_steps += self.venv.num_envs
        return out


def make_vec_env(config: dict[str, Any]) -> tuple[VecEnv, TimedVecEnv]:
    """The training VecEnv (normalised if asked) and its timing layer."""
    hp = config["hyperparams"]
    scenario = run_scenario(config, training=True)
    mode = config["action_mode"]
    shared = config["algo"] == "ppo-shared"
    if shared and mode != "wheels":
        raise ValueError("ppo-shared drives each robot's wheels: use --action-mode wheels")
    processes = int(hp.get("processes", 1))
    if not hp.get("batched", True):
        if processes != 1:
            raise UsageError("processes > 1 needs the batched world (batched: true)")
        if shared:
            raw: VecEnv = make_shared_vec_env(scenario, n_envs=hp["n_envs"])
        else:
            raw = DummyVecEnv(
                [lambda: Monitor(TransportEnv(scenario, action_mode=mode))] * hp["n_envs"]
            )
    else:
        if shared:
            make = functools.partial(SharedBatchVecEnv, scenario, hp["n_envs"])
        else:
            make = functools.partial(BatchVecEnv, scenario, hp["n_envs"], action_mode=mode)
        raw = make() if processes == 1 else SubprocBatchVecEnv(make, processes)
    raw.seed(run_seeds(RL_SEED, config["seed"]).start)  # layouts no test seed draws
    if _init_run(config):
        raw = LearnerViewVecEnv(raw, learner_view(config, _layout(scenario)))
    timed = TimedVecEnv(raw)
    return timed, timed


MODEL = "model.zip"
"""SB3's own save of the model (pickled parts): read for `--resume` only."""
REPLAY_BUFFER = "replay_buffer.pkl"
"""SAC's replay buffer (a pickle): read for `--resume` only."""


def _normalized(venv: VecEnv, config: dict[str, Any], checkpoint: Checkpoint | None) -> VecEnv:
    normalize = config["hyperparams"]["normalize"]
    if not normalize:
        return venv
    record = checkpoint.normalization() if checkpoint is not None else None
    if record is None:
        return VecNormalize(venv, **normalize)
    return restore_normalization(venv, record, checkpoint.folder / NORMALIZATION)


def restore_normalization(venv: VecEnv, record: dict[str, Any], path: Path) -> VecNormalize:
    """A `VecNormalize` over `venv` with the settings and statistics of a checkpoint's
    `normalization.json` (`policies.learned.checkpoint.Checkpoint.normalization`)."""
    settings = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
    normalizer = VecNormalize(venv, **{key: record[key] for key in settings})
    for key in ("obs_rms", "ret_rms") if record["norm_obs"] else ("ret_rms",):
        stats, saved = getattr(normalizer, key), record[key]
        if saved["mean"].shape != np.shape(stats.mean):
            raise UsageError(f"{path}: {key} has shape {saved['mean'].shape}, the env needs "
                             f"{np.shape(stats.mean)}")  # fmt: skip
        stats.mean, stats.var, stats.count = saved["mean"], saved["var"], saved["count"]
    return normalizer


def eval_actor(model: BaseAlgorithm, config: dict[str, Any]) -> TorchActor:
    """The model as a deterministic `Policy` on the centralised env."""
    scenario = run_scenario(config)
    venv = model.get_env()
    normalizer = venv if isinstance(venv, VecNormalize) else None
    if config["algo"] == "ppo-shared":
        return SharedActor(model.policy, scenario, normalizer)
    return TorchActor(model.policy, normalizer, learner_view(config, _layout(scenario)))


def _layout(scenario: Scenario) -> ObservationLayout:
    return ObservationLayout(scenario.n_robots, scenario.n_obstacle_obs)


def _init_run(config: dict[str, Any]) -> str | None:
    """The imitation run PPO starts from (`--hp init.run`), or None."""
    return (config["hyperparams"].get("init") or {}).get("run")


class TrainingCallback(BaseCallback):
    """Progress bar, steps/s, periodic evaluation and checkpoints of an SB3 run."""

    def __init__(
        self, run: RunFolder, config: dict[str, Any], timed: TimedVecEnv, total: int, progress: bool
    ) -> None:
        super().__init__()
        self.run = run
        self.config = config
        self.timed = timed
        self.total = total
        self.progress = progress
        hp = config["hyperparams"]
        self.eval_freq = int(hp["eval"]["freq"])
        self.checkpoint_freq = int(hp["checkpoint_freq"])
        self.evaluations = run.read_evaluations()
        self.eval_time_s = 0.0
        self.checkpoint_time_s = 0.0
        self.bar: tqdm | None = None

    def _on_training_start(self) -> None:
        self.start_steps = self.num_timesteps
        self.started = time.perf_counter()
        self.next_eval = _next_multiple(self.num_timesteps, self.eval_freq)
        self.next_checkpoint = _next_multiple(self.num_timesteps, self.checkpoint_freq)
        self.bar = tqdm(
            total=self.total,
            initial=self.num_timesteps,
            unit="step",
            desc=f"{self.config['algo']} {self.config['scenario']}",
            disable=not self.progress,
            smoothing=0.05,
        )

    def _on_step(self) -> bool:
        assert self.bar is not None
        self.bar.update(self.num_timesteps - self.bar.n)
        if self.eval_freq and self.num_timesteps >= self.next_eval:
            self.evaluate()
            self.next_eval = _next_multiple(self.num_timesteps, self.eval_freq)
        if self.checkpoint_freq and self.num_timesteps >= self.next_checkpoint:
            self.checkpoint()
            self.next_checkpoint = _next_multiple(self.num_timesteps, self.checkpoint_freq)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def steps_per_s(self) -> dict[str, float]:
        wall = time.perf_counter() - self.started
        learn = wall - self.eval_time_s - self.checkpoint_time_s
        steps = self.num_timesteps - self.start_steps
        return {
            "steps": steps,
            "wall_time_s": wall,
            "train_steps_per_s": steps / max(learn, 1e-9),
            "env_only_steps_per_s": self.timed.env_steps / max(self.timed.env_time_s, 1e-9),
            "env_time_share": self.timed.env_time_s / max(learn, 1e-9),
            "eval_time_s": self.eval_time_s,
        }

    def evaluate(self) -> dict[str, Any]:
        started = time.perf_counter()
        hp = self.config["hyperparams"]["eval"]
        summary = evaluate_on_seeds(
            self.config, eval_actor(self.model, self.config), hp["seed"], hp["episodes"]
        )
        record = {"timesteps": int(self.num_timesteps), **summary, **self.steps_per_s()}
        self.evaluations.append(record)
        self.run.write_evaluations(self.evaluations)
        self.eval_time_s += time.perf_counter() - started
        assert self.bar is not None
        self.bar.set_postfix(
            success=f"{summary['success_rate']:.0%}",
            dist=f"{summary['distance_to_goal_m']:.2f}",
            sps=f"{record['train_steps_per_s']:.0f}",
        )
        return record

    def checkpoint(self) -> Path:
        started = time.perf_counter()
        folder = save_checkpoint(self.run, self.model, self.num_timesteps, self.config)
        self.checkpoint_time_s += time.perf_counter() - started
        return folder


def _next_multiple(value: int, every: int) -> int:
    return (value // every + 1) * every if every else np.iinfo(np.int64).max


def save_checkpoint(
    run: RunFolder, model: BaseAlgorithm, step: int, config: dict[str, Any]
) -> Path:
    """A new checkpoint folder: the policy's safe files and `normalization.json`, then, for
    `--resume`, `model.zip` and SAC's replay buffer; its manifest last."""
    folder = run.new_checkpoint(step)
    run.write_policy(folder, model.policy, config)
    venv = model.get_env()
    if isinstance(venv, VecNormalize):
        run.write_bytes(folder, NORMALIZATION, normalization_file(venv))
    with atomic_path(folder / MODEL) as temp:
        model.save(temp)
    if hasattr(model, "replay_buffer") and model.replay_buffer is not None:
        with atomic_path(folder / REPLAY_BUFFER) as temp:
            model.save_replay_buffer(temp)
    run.commit_checkpoint(folder, step)
    return folder


def build_model(config: dict[str, Any], venv: VecEnv, tensorboard: str | None) -> BaseAlgorithm:
    hp = config["hyperparams"]
    cls = getattr(stable_baselines3, SB3_ALGOS[config["algo"]])
    init = _init_run(config)
    source = imitation_policy(init) if init else None
    model = cls(
        "MlpPolicy",
        venv,
        seed=config["seed"],
        device="cpu",
        verbose=0,
        policy_kwargs=(
            policy_kwargs(init, source, hp["init"]["critic"]) if init else hp["policy_kwargs"]
        ),
        tensorboard_log=tensorboard,
        **hp["algo_kwargs"],
    )
    if source is not None:
        load_actor(model, source, hp["init"]["log_std"])
    return model


def train_rl(
    run: RunFolder,
    config: dict[str, Any],
    *,
    resume: bool,
    progress: bool = True,
    tensorboard: str | None = None,
    on_model: Callable[[BaseAlgorithm], None] | None = None,
) -> dict[str, Any]:
    """Train (or resume) an SB3 agent; returns the result record (also in `result.json`)."""
    total = int(config["timesteps"])
    venv, timed = make_vec_env(config)
    latest = run.latest_checkpoint() if resume else None
    checkpoint = run.checkpoint(latest[0]) if latest else None
    venv = _normalized(venv, config, checkpoint)
    cls = getattr(stable_baselines3, SB3_ALGOS[config["algo"]])
    if checkpoint is not None:
        # The pickled files, only once the manifest vouches for them.
        # model.zip's members are inflated into memory: their declared sizes are bounded first.
        model_path = check_zip(checkpoint.manifest.check(MODEL), "model.zip")
        buffer_path = checkpoint.manifest.check(REPLAY_BUFFER, memory_bytes() // 2) if (
            checkpoint.has(REPLAY_BUFFER)) else None  # fmt: skip
        try:
            model = cls.load(str(model_path), env=venv, device="cpu", tensorboard_log=tensorboard)
            if buffer_path is not None:
                model.load_replay_buffer(str(buffer_path))
        except (UsageError, OSError):
            raise
        except Exception as error:  # noqa: BLE001 - SB3's readers raise anything on a bad file
            raise UsageError(
                f"{checkpoint.folder}: cannot resume from its model.zip or replay "
                f"buffer (damaged?): {type(error).__name__}: {error}"
            ) from None
    else:
        model = build_model(config, venv, tensorboard)
    if on_model is not None:
        on_model(model)
    callback = TrainingCallback(run, config, timed, total, progress)
    warmup = int((config["hyperparams"].get("init") or {}).get("actor_warmup_steps") or 0)
    callbacks = CallbackList([callback, ActorWarmup(warmup)]) if warmup else callback
    remaining = max(0, total - model.num_timesteps)
    if remaining:
        model.learn(
            total_timesteps=remaining,
            callback=callbacks,
            reset_num_timesteps=False,
            tb_log_name="tb",
        )
    else:
        callback.init_callback(model)
        callback._on_training_start()
        callback._on_training_end()
    rates = callback.steps_per_s()
    final = save_checkpoint(run, model, model.num_timesteps, config)
    hp_eval = config["hyperparams"]["eval"]
    summary = evaluate_on_seeds(
        config, eval_actor(model, config), hp_eval["seed"], hp_eval["episodes"]
    )
    venv.close()
    result = {
        "checkpoint": str(final.relative_to(run.path)),
        "timesteps": int(model.num_timesteps),
        "final_eval": summary,
        **rates,
    }
    if config["algo"] == "ppo-shared":  # SB3 counts one step per robot slot
        robots = run_scenario(config).n_robots
        result["joint_env_steps_per_s"] = rates["train_steps_per_s"] / robots
        result["env_only_joint_steps_per_s"] = rates["env_only_steps_per_s"] / robots
    return result
