"""Learned policies as `--policy` specs: `bc:RUN`, `dagger:RUN`, `ppo:RUN`, `sac:RUN`,
`ppo-shared:RUN`, `ppo-vec:RUN`, `mappo:RUN`, `ippo:RUN`, where RUN is a run folder written by
`mrcap train`.

A run folder holds `config.json` (algorithm, scenario, action mode, observation frame, ...) and
checkpoint folders of safe files (`policies.learned.checkpoint`: safetensors weights, JSON network
config and normalisation, a SHA-256 manifest); the final one is named by `result.json`, the newest
by `checkpoints/latest.json` (used while a run is unfinished). A finished run's root `manifest.json`
covers `config.json`, `result.json` and each checkpoint's manifest. Loading reads JSON and
safetensors only, each file checked against its manifest first: no pickle of a run folder is ever
read here. `ppo-vec` checkpoints hold `model.safetensors` and `network.json`
(`policies.learned.gaussian`), read the same way. Importing this module is light: torch and SB3 load
only when a policy is built.

`ppo-shared`, `mappo` and `ippo` drive every robot with one network from its own local
observation (the PettingZoo env's); on the centralised env those are rebuilt from the global
observation (`AgentObservationLayout.from_global`: exact while every obstacle fits in the
observation's K slots and no robot is left attached unpowered, whose pose the global
observation zeroes).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from mrcap_env.errors import UsageError
from mrcap_env.inputs import MAX_RUN_JSON_BYTES, read_input
from mrcap_env.observation.agent import AgentObservationLayout
from mrcap_env.observation.layout import ObservationLayout
from mrcap_env.protocol import tier_of
from mrcap_env.scenario.config import Scenario
from policies.learned.checkpoint import Checkpoint
from policies.learned.manifest import MANIFEST, Manifest
from policies.learned.view import LearnerView
from policies.policy import Factory, Policy

IMITATION_ALGOS = ("bc", "dagger")
SB3_ALGOS = {"ppo": "PPO", "sac": "SAC", "ppo-shared": "PPO"}
TEAM_ALGOS = ("mappo", "ippo")
"""Decentralised teams: one actor per robot on its local observation (`policies.learned.team`)."""
TORCH_ALGOS = ("ppo-vec", *TEAM_ALGOS)
"""Learners in plain torch whose checkpoints are safetensors (`policies.learned.gaussian`,
`policies.learned.team`)."""
ALGOS = (*IMITATION_ALGOS, *SB3_ALGOS, *TORCH_ALGOS)
CONFIG_FILE = "config.json"


OLD_FORMAT = (
    " (a run folder of an older mrcap, whose model files are pickles, which can run code and "
    "are never loaded); train it again with `mrcap train`, or convert a run you trust with "
    "`python -m training.learning.convert RUN --trust`"
)
"""The end of the message for a checkpoint folder without a manifest."""


def _pointer(path: Path, key: str) -> str:
    data = read_input(path, "run file", MAX_RUN_JSON_BYTES)
    try:
        record = json.loads(data)
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise UsageError(f"{path}: not valid JSON (damaged?)") from None
    value = record.get(key) if isinstance(record, dict) else None
    if not isinstance(value, str):
        raise UsageError(f"{path}: has no {key!r}")
    return value


def _run_manifest(run: Path) -> Manifest | None:
    """The finished run's root manifest (None while the run is unfinished)."""
    return Manifest(run) if (run / MANIFEST).exists() else None


def checkpoint_folder(run: str | Path) -> Path:
    """The run's final checkpoint folder (`result.json`), else its newest (`latest.json`).

    The folder must be a checkpoint of this run (`checkpoints/NAME`); the pointer is checked
    against a finished run's root manifest first.
    """
    run = Path(run)
    root = _run_manifest(run)
    if (run / "result.json").exists():
        if root is not None:
            root.read("result.json")
        name = _pointer(run / "result.json", "checkpoint")
        parts = Path(name).parts
        if len(parts) != 2 or parts[0] != "checkpoints":
            raise UsageError(f"{run / 'result.json'}: checkpoint {name!r} is not checkpoints/NAME")
        name = parts[1]
    elif (run / "checkpoints" / "latest.json").exists():
        if root is not None and "checkpoints/latest.json" in root:
            root.read("checkpoints/latest.json")
        name = _pointer(run / "checkpoints" / "latest.json", "folder")
    else:
        raise FileNotFoundError(
            f"no model in {run}: result.json and checkpoints/latest.json not found (is it a "
            "run folder of `mrcap train`?)"
        )
    if name in ("", ".", "..") or "/" in name or "\\" in name:
        raise UsageError(f"{run}: checkpoint folder {name!r} is not a plain name")
    return run / "checkpoints" / name


def open_checkpoint(run: str | Path) -> Checkpoint:
    """The run's checkpoint (`checkpoint_folder`) with its manifest. A finished run's root
    manifest must list `config.json` and that checkpoint's manifest as they are.

    Raises:
        FileNotFoundError: No checkpoint.
        UsageError: A damaged pointer, config or manifest, or a run folder of the older format.
    """
    run = Path(run)
    folder = checkpoint_folder(run)
    root = _run_manifest(run)
    if root is not None:
        root.read(CONFIG_FILE)
        if (folder / MANIFEST).exists():
            root.read(f"checkpoints/{folder.name}/{MANIFEST}")
    return Checkpoint(folder, OLD_FORMAT)


def run_config(run: str | Path) -> dict[str, Any]:
    """The `config.json` of a run folder."""
    path = Path(run) / CONFIG_FILE
    if not path.exists():
        raise FileNotFoundError(f"{path} not found: is {run} a run folder of `mrcap train`?")
    data = read_input(path, "run config", MAX_RUN_JSON_BYTES)
    try:
        return json.loads(data)
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise UsageError(f"{path}: the run config is not valid JSON (damaged?)") from None


def spec_action_mode(spec: str) -> str | None:
    """The action mode a learned `spec` was trained in (None for other policies)."""
    name, _, arg = spec.partition(":")
    if name not in ALGOS or not arg:
        return None
    try:
        if name in TORCH_ALGOS:  # no policy.json: the run's config names the mode
            open_checkpoint(arg)
            return str(run_config(arg)["action_mode"])
        return str(open_checkpoint(arg).view()["action_mode"])
    except FileNotFoundError as error:
        raise UsageError(f"{spec}: {error}") from None


class TorchActor:
    """An SB3 policy as a `Policy`: deterministic actions, clipped to the action space.

    Args:
        policy: An SB3 `BasePolicy`.
        normalizer: What normalises observations first (`normalize_obs`): an SB3
            `VecNormalize` while training, its saved `ObservationStatistics` once loaded.
        view: What the policy reads and how its outputs become env actions
            (`policies.learned.view.LearnerView`; default: the observation as it is).
    """

    def __init__(
        self, policy: Any, normalizer: Any = None, view: LearnerView | None = None
    ) -> None:
        self.policy = policy
        self.normalizer = normalizer
        self.view = view
        self.last_info: dict[str, Any] = {}

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, inputs: np.ndarray) -> np.ndarray:
        """Raw outputs for a batch of policy inputs (B, D) -> (B, A)."""
        inputs = np.asarray(inputs, dtype=np.float32)
        if self.normalizer is not None:
            inputs = self.normalizer.normalize_obs(inputs).astype(np.float32)
        action, _ = self.policy.predict(inputs, deterministic=True)
        return np.asarray(action, dtype=np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if self.view is None:
            return self.act(obs[None])[0]
        return self.view.action(self.act(self.view.observe(obs)[None])[0], obs)


class SharedActor(TorchActor):
    """A parameter-shared per-robot policy on the centralised env (wheel actions)."""

    def __init__(self, policy: Any, scenario: Scenario, normalizer: Any = None) -> None:
        super().__init__(policy, normalizer)
        self.scenario = scenario
        self.layout = ObservationLayout(scenario.n_robots, scenario.n_obstacle_obs)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        local = local_observations(obs, self.scenario)
        wheels = self.act(local)
        wheels[~self.layout.flag(obs, "robot_alive")] = 0.0
        return wheels.reshape(-1)


def local_observations(obs: np.ndarray, scenario: Scenario) -> np.ndarray:
    """Every robot's PettingZoo observation (I, D_local) from the centralised one (D,)
    (`AgentObservationLayout.from_global` of a batch of one)."""
    layout = AgentObservationLayout(scenario.n_robots, scenario.n_obstacle_obs)
    return layout.from_global(
        np.asarray(obs)[None], scenario.robot.max_wheel_speed, scenario.time_limit
    )[0]


def learner_view(config: dict[str, Any], layout: ObservationLayout) -> LearnerView:
    """What the policy of a run (its `config.json`) reads and how its outputs become actions."""
    return LearnerView(
        layout,
        config["action_mode"],
        config.get("frame", "world"),
        config.get("inputs", "all"),
        tuple(config.get("goal_scales", ())),
        config.get("obstacle_features", False),
    )


def _check_tier(algo: str, run: str | Path, scenario: Scenario) -> None:
    """Refuse to score a run of one task tier on another (`mrcap_env.protocol`): a tier's
    variants are its own; scenarios outside the tiers are not checked."""
    trained = run_config(run).get("scenario")
    ours, theirs = tier_of(scenario.name), tier_of(trained) if isinstance(trained, str) else None
    if ours is not None and theirs is not None and ours != theirs:
        raise ValueError(
            f"{algo}:{run} was trained on tier {theirs!r} ({trained}); this scenario "
            f"({scenario.name}) is of tier {ours!r}: score it on {theirs} or its variants"
        )


def load_policy(algo: str, run: str | Path, scenario: Scenario, action_mode: str) -> Policy:
    """The learned policy of a run folder, checked against the env it will drive."""
    checkpoint = open_checkpoint(run)
    config = run_config(run) if algo in TORCH_ALGOS else checkpoint.view()
    if config["algo"] != algo:
        raise ValueError(
            f"{run} holds a {config['algo']!r} run, not {algo!r}; "
            f"use --policy {config['algo']}:{run}"
        )
    trained = config["action_mode"]
    if trained != action_mode:
        raise ValueError(
            f"{algo}:{run} was trained with action mode {trained!r}; pass --action-mode {trained}"
        )
    _check_tier(algo, run, scenario)
    if algo in TEAM_ALGOS:
        from policies.learned.team import load_team_policy

        return load_team_policy(checkpoint, algo, run, scenario)
    if algo in TORCH_ALGOS:
        from policies.learned.gaussian import load_run_policy

        return load_run_policy(checkpoint, algo, run, scenario, action_mode)
    policy = checkpoint.policy()
    normalizer = checkpoint.normalizer()
    policy.set_training_mode(False)
    layout = ObservationLayout(scenario.n_robots, scenario.n_obstacle_obs)
    if algo == "ppo-shared":
        actor: TorchActor = SharedActor(policy, scenario, normalizer)
        expected = AgentObservationLayout(scenario.n_robots, scenario.n_obstacle_obs).size
    else:
        view = learner_view(config, layout)
        actor = TorchActor(policy, normalizer, view)
        expected = view.size
    got = int(np.prod(policy.observation_space.shape))
    if got != expected:
        raise ValueError(
            f"{algo}:{run} takes observations of size {got}, this scenario gives "
            f"{expected} (n_robots={scenario.n_robots}, "
            f"n_obstacle_obs={scenario.n_obstacle_obs})"
        )
    return actor


def _factory(algo: str) -> Factory:
    def make(scenario: Scenario, action_mode: str, mode: str, arg: str | None, **_: Any) -> Policy:
        if not arg:
            raise ValueError(f"policy {algo!r} needs a run folder: --policy {algo}:runs/NAME")
        try:
            return load_policy(algo, arg, scenario, action_mode)
        except FileNotFoundError as error:
            raise UsageError(f"{algo}:{arg}: {error}") from None

    make.__doc__ = f"`{algo}:RUN`: the {algo} agent of a `mrcap train` run folder."
    return make


POLICIES: dict[str, Factory] = {algo: _factory(algo) for algo in ALGOS}
"""`--policy` names of this module (read by `policies.catalog`)."""
