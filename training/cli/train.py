"""`mrcap train`: train a learned agent into a run folder (layout: `training.learning.runs`).

```
mrcap train --algo bc|dagger|ppo|sac|ppo-shared|ppo-vec|mappo|ippo --scenario NAME \\
            --action-mode wheels|twist --timesteps T --seed S --out runs/NAME [--resume] \\
            [--demos FOLDER] [--hp KEY=VALUE]
```

`--timesteps` is the env-step budget: expert demonstration steps for `bc` (ignored with
`--demos`), expert plus learner rollout steps for `dagger`, interaction steps for the RL
agents (`ppo-vec`: PPO in plain torch on the batched world, `training.learning.vector_ppo`;
`mappo`, `ippo`: decentralised teams, one actor per robot, `training.learning.team_ppo`).
Hyperparameters come from `training.learning.hyperparams` (with `--hp` overrides) and are
recorded in `config.json` with the seed, git commit and package versions. A run is
deterministic given its seed (torch on one thread). Without `--resume` an existing run folder
is never overwritten; with it, training continues from the newest checkpoint (the config
must match, except a larger `--timesteps`). One `mrcap train` at a time writes a run folder:
it holds the folder's lock file (`.train.lock`) while it trains, and a second one on the same
`--out` is refused at once.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import time
import traceback
from typing import Any

import policies.baselines  # noqa: F401  (registers random, zero)
import policies.learned.loaders  # noqa: F401  (registers bc:, dagger:, ppo:, sac:, ppo-shared:)
from mrcap_env.envs.transport import TransportEnv
from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.scenario.presets import PRESETS
from mrcap_env.world.batch import MAX_TEAMS
from policies.learned.loaders import ALGOS, TEAM_ALGOS, TORCH_ALGOS
from training.cli import options
from training.common.folder_lock import folder_lock
from training.common.provenance import provenance, scenario_config
from training.learning.hyperparams import (
    hyperparams,
    parse_overrides,
)
from training.learning.runs import LOCK, VIEW_DEFAULTS, RunFolder

_MATCH = ("algo", "scenario", "overrides", "action_mode", "seed", "demos", "hyperparams")
"""Config entries a resumed run must share with the saved one."""


def algo_name(text: str) -> str:
    """An argparse type: one of `ALGOS` (an unknown name gets the closest known one)."""
    if text not in ALGOS:
        raise argparse.ArgumentTypeError(f"unknown algorithm {text!r}{did_you_mean(text, ALGOS)}")
    return text


def make_config(args: argparse.Namespace) -> dict[str, Any]:
    """The run's config from the command line (hyperparameters merged)."""
    hp_overrides = parse_overrides(args.hp or [])
    if getattr(args, "n_envs", None) is not None:
        hp_overrides["n_envs"] = args.n_envs
    if getattr(args, "processes", None) is not None:
        hp_overrides["processes"] = args.processes
    hp = hyperparams(args.algo, args.scenario, hp_overrides)
    if args.algo in TEAM_ALGOS and args.action_mode != "wheels":
        raise UsageError(
            f"--algo {args.algo}: each robot sends its own wheel speeds; use --action-mode wheels"
        )
    _check_values(hp, hyperparams(args.algo, args.scenario), "")
    overrides = options.parse_set(args.set)
    scenario = options.scenario_with_overrides(args.scenario, overrides)
    view = {key: hp.get(key, default) for key, default in VIEW_DEFAULTS.items()}
    if "init" in hp:
        view = _init_view(args, hp, scenario) or view
    return {
        "algo": args.algo,
        "scenario": args.scenario,
        "action_mode": args.action_mode,
        "timesteps": int(args.timesteps),
        "seed": int(args.seed),
        "overrides": overrides,
        "demos": args.demos,
        **view,
        "hyperparams": hp,
        "scenario_config": scenario_config(scenario),
        "tensorboard": importlib.util.find_spec("tensorboard") is not None,
        "torch_threads": args.threads,
        **provenance(),
    }


def _init_view(args: argparse.Namespace, hp: dict[str, Any], scenario: Any) -> dict | None:
    """With `--hp init.run=FOLDER`: the imitation run's input view (and no `VecNormalize` of
    observations, which the imitation network normalises itself)."""
    init = hp["init"]
    if not isinstance(init, dict):
        raise UsageError(f"--hp init={json.dumps(init)}: use --hp init.run=FOLDER")
    if not init.get("run"):
        return None
    if args.algo != "ppo":
        raise UsageError(f"--hp init.run: starts PPO from an imitation policy, not {args.algo}")
    from mrcap_env.observation.layout import ObservationLayout
    from training.learning.finetune import VIEW_KEYS, imitation_run

    layout = ObservationLayout(scenario.n_robots, scenario.n_obstacle_obs)
    source = imitation_run(str(init["run"]), args.action_mode, layout)
    if hp["normalize"]:
        hp["normalize"]["norm_obs"] = False
    return {key: source[key] for key in VIEW_KEYS}


MAX_LAYER_WIDTH = 4096
"""Widest hidden layer of `net_arch` [units]: a square layer of this width holds 16 million
weights (64 MiB with Adam's two moments on top); a wider one exhausts memory, not a model."""
MAX_LAYERS = 16
"""Most hidden layers of `net_arch`."""


def _check_layers(value: Any, where: str) -> None:
    """`net_arch`: a list of layer widths in [1, `MAX_LAYER_WIDTH`], at most `MAX_LAYERS`
    long, or a mapping (`pi`, `vf`, `qf`) of such lists, as SB3 takes it."""
    if isinstance(value, dict):
        for key, inner in value.items():
            if key not in ("pi", "vf", "qf"):
                raise UsageError(f"--hp {where}.{key}: unknown network; known: 'pi', 'vf', 'qf'")
            _check_layers(inner, f"{where}.{key}")
        return
    ok = (
        isinstance(value, list)
        and len(value) <= MAX_LAYERS
        and all(
            isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= MAX_LAYER_WIDTH
            for v in value
        )
    )
    if not ok:
        raise UsageError(f"--hp {where}={json.dumps(value)}: expected a list of at most "
                         f"{MAX_LAYERS} layer widths, integers in [1, {MAX_LAYER_WIDTH}] "
                         "(MAX_LAYERS, MAX_LAYER_WIDTH)")  # fmt: skip


def _check_values(merged: Any, base: Any, where: str) -> None:
    """Each hyperparameter whose preset value is a positive number must stay one (of the same
    kind): SB3 and the trainers would stop on an assertion or divide by zero otherwise; a
    `net_arch` must be layer widths (`_check_layers`)."""
    if where.rsplit(".", 1)[-1] == "net_arch":
        _check_layers(merged, where)
        return
    if isinstance(merged, dict) and isinstance(base, dict):
        for key, value in merged.items():
            if key in base:
                _check_values(value, base[key], f"{where}.{key}" if where else key)
            elif key == "net_arch":
                _check_layers(value, f"{where}.{key}" if where else key)
        return
    if isinstance(base, bool) or not isinstance(base, int | float) or base <= 0:
        return
    kind = "an integer" if isinstance(base, int) else "a number"
    ok = isinstance(merged, int if isinstance(base, int) else int | float)
    if isinstance(merged, bool) or not ok or not math.isfinite(merged) or merged <= 0:
        raise UsageError(f"--hp {where}={json.dumps(merged)}: must be {kind} > 0")


def _check_demos(config: dict[str, Any]) -> None:
    """`--demos` must be a dataset of this run's observation and action sizes."""
    from training.learning.imitation_runs import load_demonstrations
    from training.learning.runs import run_scenario

    demos = load_demonstrations(str(config["demos"]))
    env = TransportEnv(run_scenario(config), action_mode=config["action_mode"])
    meta = demos.metadata
    recorded = {"observation_size": demos.observations.shape[1],
                "action_size": demos.actions.shape[1]}  # fmt: skip
    wanted = {"observation_size": env.observation_space.shape[0],
              "action_size": env.action_space.shape[0]}  # fmt: skip
    for key, size in wanted.items():
        if recorded[key] != size:
            raise UsageError(
                f"--demos {config['demos']}: {key} {recorded[key]} (recorded on "
                f"{meta.get('scenario')!r} with {meta.get('scenario_config', {}).get('n_robots')} "
                f"robots, {meta.get('action_mode')} actions) but this run needs {size}"
            )


def _sb3_refusal(error: AssertionError) -> bool:
    """Whether `error` is Stable-Baselines3 refusing an argument (raised in its own code)."""
    frames = traceback.extract_tb(error.__traceback__)
    return bool(frames) and "stable_baselines3" in frames[-1].filename


def _check_resume(saved: dict[str, Any], config: dict[str, Any]) -> None:
    for key in _MATCH:
        if saved.get(key) != config.get(key):
            raise ValueError(
                f"--resume: {key} differs from the saved run "
                f"({saved.get(key)!r} != {config.get(key)!r})"
            )
    if config["timesteps"] < saved["timesteps"]:
        raise ValueError(
            f"--resume: --timesteps {config['timesteps']} is below the saved {saved['timesteps']}"
        )


def train(args: argparse.Namespace) -> dict[str, Any]:
    """Set up or reopen the run folder, train, write `result.json`, print a summary."""
    import torch

    torch.set_num_threads(args.threads)
    run = RunFolder(args.out)
    config = make_config(args)
    if args.algo == "dagger":  # a bad schedule fails before the run folder is written
        from training.learning.imitation_runs import dagger_schedule

        dagger_schedule(config["hyperparams"], config["timesteps"])
    if config["demos"]:
        _check_demos(config)
    with folder_lock(run.path, LOCK, "mrcap train"):
        return _train_locked(run, config, args)


def _train_locked(run: RunFolder, config: dict[str, Any], args: argparse.Namespace) -> dict:
    """`train` once the run folder's lock is held."""
    if run.exists():
        if not args.resume:
            raise ValueError(
                f"{run.path} already holds a run; pass --resume to continue it "
                "or choose another --out"
            )
        saved = run.read_config()
        _check_resume(saved, config)
        config["resumed_from"] = {k: saved.get(k) for k in ("created_utc", "timesteps")}
        run.unseal()  # the run changes again; a new root manifest follows its result
    run.write_config(config)
    try:
        result = _run(run, config, args)
    except AssertionError as error:
        if not _sb3_refusal(error):
            raise
        raise UsageError(f"--hp: stable-baselines3 refused the hyperparameters: {error}") from None
    final = result["final_eval"]
    rate = result.get("train_steps_per_s")
    print(
        f"{args.algo} on {args.scenario} ({args.action_mode}): final eval success "
        f"{final['success_rate']:.0%} over {final['episodes']} episodes (seeds "
        f"{final['first_seed']}+), distance to goal {final['distance_to_goal_m']:.3f} m; "
        f"{result['command_wall_time_s']:.0f} s"
        + (
            f"; {rate:.0f} env steps/s (env alone {result['env_only_steps_per_s']:.0f})"
            if rate
            else ""
        )
        + f"; wrote {run.path}"
    )
    return result


def _run(run: RunFolder, config: dict[str, Any], args: argparse.Namespace) -> dict[str, Any]:
    """Train the run's learner; the result record, also written to `result.json`."""
    tensorboard = str(run.path / "tb") if config["tensorboard"] else None
    started = time.perf_counter()
    progress = not args.quiet
    if args.algo == "bc":
        from training.learning.imitation_runs import run_bc

        result = run_bc(run, config, resume=args.resume, progress=progress)
    elif args.algo == "dagger":
        from training.learning.imitation_runs import run_dagger

        result = run_dagger(run, config, resume=args.resume, progress=progress)
    elif args.algo in TEAM_ALGOS:
        from training.learning.team_ppo import train_team_ppo

        result = train_team_ppo(run, config, resume=args.resume, progress=progress)
    elif args.algo in TORCH_ALGOS:
        from training.learning.vector_ppo import train_vector_ppo

        result = train_vector_ppo(run, config, resume=args.resume, progress=progress)
    else:
        from training.learning.rl import train_rl

        result = train_rl(
            run, config, resume=args.resume, progress=progress, tensorboard=tensorboard
        )
    result["command_wall_time_s"] = time.perf_counter() - started
    run.write_result(result)
    run.seal()
    return result


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add `train` to the `mrcap` parser."""
    p = sub.add_parser("train", help=f"train a learned agent ({', '.join(ALGOS)})")
    p.add_argument("--algo", type=algo_name, metavar="{" + ",".join(ALGOS) + "}", required=True)
    p.add_argument(
        "--scenario",
        default="random",
        help=f"a preset ({', '.join(sorted(PRESETS))}) or a scenario file [random]",
    )
    options.add_action_mode(p)
    p.add_argument("--timesteps", type=options.positive_int, required=True, help="env-step budget")
    p.add_argument("--seed", type=options.seed_value, default=0)
    p.add_argument(
        "--out", type=options.output_dir, required=True, help="run folder, e.g. runs/NAME"
    )
    p.add_argument("--resume", action="store_true", help="continue from the last checkpoint")
    options.add_set_option(p)
    p.add_argument(
        "--demos",
        help="bc: train on this demonstrations folder, or minari:DATASET_ID (mrcap collect)",
    )
    p.add_argument(
        "--hp",
        action="append",
        metavar="KEY=VALUE",
        help="hyperparameter override, JSON value, dotted keys (repeatable)",
    )
    p.add_argument(
        "--n-envs",
        type=options.bounded_int(MAX_TEAMS, "MAX_TEAMS"),
        help="teams in the batched world (PPO/SAC; same as --hp n_envs=N) [the algo's default]",
    )
    p.add_argument(
        "--processes",
        type=options.bounded_int(options.MAX_WORKERS, "MAX_WORKERS"),
        help="worker processes, each stepping --n-envs teams (PPO/SAC; same as --hp "
        "processes=P) [1]",
    )
    p.add_argument(
        "--threads",
        type=options.bounded_int(options.MAX_WORKERS, "MAX_WORKERS"),
        default=1,
        help="torch threads [1]",
    )
    options.add_quiet(p, help="no progress bars")
    p.set_defaults(func=train)
