"""A checkpoint's policy in files that cannot run code: safetensors weights, JSON config.

Every checkpoint folder of `mrcap train` holds

| file | what | read by |
|---|---|---|
| `policy.safetensors` | the policy network's tensors (its `state_dict`) | every loader |
| `policy.json` | what builds the network (SB3 policy class, spaces, constructor arguments, classes named from fixed tables) and the run's input view (`view`: algo, action mode, frame, inputs, goal scales, obstacle features) | every loader |
| `normalization.json` | SB3 agents with `VecNormalize`: its statistics and settings | every loader, `--resume` |
| `manifest.json` | SHA-256 of every other file of the folder, written last | every loader |

and, for `--resume` only, the trainer's state (`trainer.pt`, read with
`torch.load(weights_only=True)`, and `state.json` for BC/DAgger; SB3's `model.zip` and SAC's
`replay_buffer.pkl`, which hold pickles and are read only after the manifest matched them).
Loading a policy parses JSON and safetensors only: a planted pickle anywhere in a run folder
is never executed, whatever the manifest says.
"""  # noqa: E501

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrcap_env.errors import UsageError
from policies.learned.manifest import Manifest

WEIGHTS = "policy.safetensors"
NETWORK = "policy.json"
NORMALIZATION = "normalization.json"
FORMAT = "mrcap-policy/1"
VIEW_KEYS = ("algo", "action_mode", "frame", "inputs", "goal_scales", "obstacle_features")
"""What `policy.json`'s `view` holds: the run's algorithm, action mode and input view."""


def _tables() -> dict[str, dict[str, Any]]:
    """The classes a `policy.json` may name, by constructor argument (imports torch, SB3)."""
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import FlattenExtractor
    from stable_baselines3.sac.policies import SACPolicy

    from policies.learned.networks import ObservationNormalizer

    nn, optim = torch.nn, torch.optim
    return {
        "policy": {"ActorCriticPolicy": ActorCriticPolicy, "SACPolicy": SACPolicy},
        "activation_fn": {
            c.__name__: c for c in (nn.ReLU, nn.Tanh, nn.ELU, nn.LeakyReLU, nn.SiLU, nn.GELU)
        },  # fmt: skip
        "features_extractor_class": {
            "FlattenExtractor": FlattenExtractor,
            "ObservationNormalizer": ObservationNormalizer,
        },
        "optimizer_class": {
            c.__name__: c for c in (optim.Adam, optim.AdamW, optim.RMSprop, optim.SGD)
        },  # fmt: skip
    }


# Writing ---------------------------------------------------------------------------------------


def policy_files(policy: Any, view: dict[str, Any]) -> dict[str, bytes]:
    """`policy.safetensors` and `policy.json` of an SB3 policy, as bytes to write.

    Args:
        policy: An SB3 `ActorCriticPolicy` or `SACPolicy` of `Box` spaces.
        view: The run's `VIEW_KEYS`.
    """
    from safetensors.torch import save

    tables = _tables()
    name = _name_of(type(policy), tables["policy"], "policy class")
    arguments = {}
    for key, value in policy._get_constructor_parameters().items():
        if key == "lr_schedule":  # a function; the loaded policy is not trained further
            continue
        if key in ("observation_space", "action_space"):
            arguments[key] = _box_record(value)
        elif key in tables:
            arguments[key] = {"class": _name_of(value, tables[key], key)}
        else:
            arguments[key] = _plain(value, key)
    network = {"format": FORMAT, "policy": name, "arguments": arguments,
               "view": {key: _plain(view.get(key), key) for key in VIEW_KEYS}}  # fmt: skip
    # Clones: shared modules (one features extractor for actor and critic) alias tensors.
    tensors = {k: v.detach().cpu().clone().contiguous() for k, v in policy.state_dict().items()}
    text = json.dumps(network, indent=1, allow_nan=False) + "\n"
    return {WEIGHTS: save(tensors), NETWORK: text.encode()}


def normalization_file(vecnormalize: Any) -> bytes:
    """`normalization.json` of an SB3 `VecNormalize`: its settings and running statistics."""

    def rms(stats: Any) -> dict[str, Any]:
        return {"mean": np.asarray(stats.mean, dtype=np.float64).tolist(),
                "var": np.asarray(stats.var, dtype=np.float64).tolist(),
                "count": float(stats.count)}  # fmt: skip

    record = {
        "format": FORMAT,
        **{key: bool(getattr(vecnormalize, key)) for key in ("norm_obs", "norm_reward")},
        **{
            key: float(getattr(vecnormalize, key))
            for key in ("clip_obs", "clip_reward", "gamma", "epsilon")
        },  # fmt: skip
        # SB3 keeps no observation statistics without norm_obs.
        "obs_rms": rms(vecnormalize.obs_rms) if vecnormalize.norm_obs else None,
        "ret_rms": rms(vecnormalize.ret_rms),
    }
    return (json.dumps(record, allow_nan=False) + "\n").encode()


def _name_of(value: Any, table: dict[str, Any], what: str) -> str:
    for name, cls in table.items():
        if value is cls:
            return name
    raise TypeError(f"{what} {value!r} has no name in the safe policy format")


def _plain(value: Any, key: str) -> Any:
    """`value` as JSON data, or TypeError (a constructor argument the format cannot hold)."""
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise TypeError(f"{key}={value!r}: not a finite number")
        return value
    if isinstance(value, list | tuple):
        return [_plain(v, key) for v in value]
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        return {k: _plain(v, f"{key}.{k}") for k, v in value.items()}
    raise TypeError(f"{key}={value!r}: not JSON data, cannot be saved in the safe policy format")


def _box_record(space: Any) -> dict[str, Any]:
    import gymnasium as gym

    if not isinstance(space, gym.spaces.Box):
        raise TypeError(f"{space!r}: only Box spaces are saved")

    def bounds(a: np.ndarray) -> Any:
        values = [v if math.isfinite(v) else ("inf" if v > 0 else "-inf")
                  for v in a.ravel().tolist()]  # fmt: skip
        return values[0] if values and values.count(values[0]) == len(values) else values

    return {"shape": list(space.shape), "dtype": str(space.dtype),
            "low": bounds(space.low), "high": bounds(space.high)}  # fmt: skip


# Reading ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ObservationStatistics:
    """`VecNormalize`'s observation normalisation, from its saved statistics: clip((obs -
    mean) / sqrt(var + epsilon), +-clip), as `VecNormalize.normalize_obs` computes it."""

    mean: np.ndarray
    var: np.ndarray
    epsilon: float
    clip: float

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """Normalised observations (float32, as SB3 returns them)."""
        scaled = (obs - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(scaled, -self.clip, self.clip).astype(np.float32)


class Checkpoint:
    """A checkpoint folder, its files read through its manifest.

    Args:
        folder: The checkpoint folder.
        missing: The message's end for a folder without a manifest (an older run folder).

    Raises:
        UsageError: No manifest, or a damaged one.
    """

    def __init__(self, folder: str | Path, missing: str = "") -> None:
        self.folder = Path(folder)
        self.manifest = Manifest(self.folder, missing)

    def read(self, name: str) -> bytes:
        """The bytes of file `name` of the checkpoint, checked against the manifest."""
        return self.manifest.read(name)

    def has(self, name: str) -> bool:
        return name in self.manifest

    def _json(self, name: str) -> dict[str, Any]:
        data = self.read(name)
        try:
            record = json.loads(data)
        except (UnicodeDecodeError, ValueError, RecursionError):
            raise UsageError(f"{self.folder / name}: not valid JSON") from None
        if not isinstance(record, dict) or record.get("format") != FORMAT:
            raise UsageError(f"{self.folder / name}: not a file of format {FORMAT!r}")
        return record

    def network(self) -> dict[str, Any]:
        """`policy.json`: the policy class, its constructor arguments and the run's view."""
        record = self._json(NETWORK)
        if not isinstance(record.get("arguments"), dict) or not isinstance(
            record.get("view"), dict
        ):
            raise UsageError(f"{self.folder / NETWORK}: no 'arguments' or 'view'")
        return record

    def view(self) -> dict[str, Any]:
        """The run's algorithm, action mode and input view (`VIEW_KEYS`)."""
        view = self.network()["view"]
        missing = [key for key in VIEW_KEYS if key not in view]
        if missing:
            raise UsageError(f"{self.folder / NETWORK}: the view has no {missing[0]!r}")
        return view

    def weights(self) -> dict[str, Any]:
        """The policy's tensors (name -> torch tensor)."""
        from safetensors import SafetensorError
        from safetensors.torch import load

        data = self.read(WEIGHTS)
        try:
            return load(data)
        except (SafetensorError, ValueError) as error:
            raise UsageError(f"{self.folder / WEIGHTS}: not a safetensors file: {error}") from None

    def policy(self) -> Any:
        """The SB3 policy, built from `policy.json` and loaded with the weights (eval mode)."""
        network, tables = self.network(), _tables()
        path = self.folder / NETWORK
        cls = tables["policy"].get(network.get("policy"))
        if cls is None:
            raise UsageError(f"{path}: policy class {network.get('policy')!r} is not one of "
                             f"{sorted(tables['policy'])}")  # fmt: skip
        arguments: dict[str, Any] = {}
        for key, value in network["arguments"].items():
            if key in ("observation_space", "action_space"):
                arguments[key] = _box(value, f"{path}: {key}")
            elif key in tables:
                name = value.get("class") if isinstance(value, dict) else None
                if name not in tables[key]:
                    raise UsageError(f"{path}: {key} {name!r} is not one of {sorted(tables[key])}")
                arguments[key] = tables[key][name]
            else:
                arguments[key] = value
        try:
            policy = cls(lr_schedule=lambda _: 0.0, **arguments)
        except (TypeError, ValueError, KeyError, AssertionError) as error:
            raise UsageError(f"{path}: cannot build the policy: {error}") from None
        try:
            policy.load_state_dict(self.weights(), strict=True)
        except RuntimeError as error:
            text = " ".join(str(error).split())[:200]
            raise UsageError(f"{self.folder / WEIGHTS}: does not fit {path}: {text}") from None
        policy.set_training_mode(False)
        return policy

    def normalization(self) -> dict[str, Any] | None:
        """`normalization.json` (None if the agent normalises nothing), its arrays checked."""
        if not self.has(NORMALIZATION):
            return None
        record = self._json(NORMALIZATION)
        path = self.folder / NORMALIZATION
        try:
            if record["norm_obs"] and record["obs_rms"] is None:
                raise ValueError("norm_obs without obs_rms")
            for key in ("obs_rms", "ret_rms"):
                stats = record[key]
                if stats is None and key == "obs_rms":
                    continue
                stats["mean"] = np.asarray(stats["mean"], dtype=np.float64)
                stats["var"] = np.asarray(stats["var"], dtype=np.float64)
                stats["count"] = float(stats["count"])
                if stats["mean"].shape != stats["var"].shape:
                    raise ValueError(f"{key}: mean and var differ in shape")
            for key in ("clip_obs", "clip_reward", "gamma", "epsilon"):
                record[key] = float(record[key])
            for key in ("norm_obs", "norm_reward"):
                if not isinstance(record[key], bool):
                    raise ValueError(f"{key}: not true or false")
        except (KeyError, TypeError, ValueError) as error:
            raise UsageError(f"{path}: not a normalisation record: {error}") from None
        return record

    def normalizer(self) -> ObservationStatistics | None:
        """The observation normalisation to apply before the policy, or None."""
        record = self.normalization()
        if record is None or not record["norm_obs"]:
            return None
        obs = record["obs_rms"]
        return ObservationStatistics(obs["mean"], obs["var"], record["epsilon"], record["clip_obs"])


def _bound(value: Any, shape: tuple[int, ...], dtype: Any) -> np.ndarray:
    """A Box bound: one value for every entry, or a list of one per entry."""
    if isinstance(value, list):
        return np.array([float(v) for v in value], dtype=dtype).reshape(shape)
    return np.full(shape, float(value), dtype=dtype)


def _box(record: Any, where: str) -> Any:
    import gymnasium as gym

    try:
        shape = tuple(int(n) for n in record["shape"])
        dtype = {"float32": np.float32, "float64": np.float64}[record["dtype"]]
        low, high = (_bound(record[k], shape, dtype) for k in ("low", "high"))
        return gym.spaces.Box(low, high, shape, dtype)
    except (KeyError, TypeError, ValueError) as error:
        raise UsageError(f"{where}: not a Box space record ({error})") from None
