"""Convert a run folder of an older `mrcap train` to the safe format, for a run you trust.

```
python -m training.learning.convert runs/NAME --trust
```

Older run folders hold pickles: `model.pt` (BC, DAgger), `model.zip` with
`vecnormalize.pkl` (PPO, SAC, ppo-shared). Unpickling runs whatever code the file names, so
`mrcap` no longer reads them; this command does, once, and writes each checkpoint's policy as
safetensors weights and JSON (`policies.learned.checkpoint`), removes `model.pt` and
`vecnormalize.pkl`, and writes the manifests. Run it only on a folder you made yourself or
otherwise trust.
"""

from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path

from mrcap_env.errors import UsageError
from policies.learned.checkpoint import NORMALIZATION, normalization_file
from policies.learned.loaders import SB3_ALGOS
from policies.learned.manifest import MANIFEST
from training.learning.runs import VIEW_DEFAULTS, RunFolder


def convert(path: str | Path) -> list[Path]:
    """Convert the checkpoints of the run folder `path`; the folders converted.

    Raises:
        UsageError: Not a run folder, or one already in the safe format.
    """
    run = RunFolder(path)
    if not run.exists():
        raise UsageError(f"{run.path}: not a run folder of `mrcap train`")
    config = {**VIEW_DEFAULTS, **run.read_config()}  # older configs may lack the view keys
    folders = sorted(p for p in run.checkpoints.iterdir() if p.is_dir())
    old = [f for f in folders if not (f / MANIFEST).exists()]
    if not old:
        raise UsageError(f"{run.path}: every checkpoint has a {MANIFEST}; nothing to convert")
    for folder in old:
        policy, normalizer = _unpickle(folder, config["algo"])
        run.write_policy(folder, policy, config)
        if normalizer is not None:
            run.write_bytes(folder, NORMALIZATION, normalization_file(normalizer))
        for name in ("model.pt", "vecnormalize.pkl"):
            (folder / name).unlink(missing_ok=True)
        run.seal_checkpoint(folder)
    if run.final_checkpoint() is not None:
        run.seal()
    return old


def _unpickle(folder: Path, algo: str) -> tuple[object, object | None]:
    """The policy and `VecNormalize` of an older checkpoint (this runs the pickles)."""
    if (folder / "model.pt").exists():
        from stable_baselines3.common.policies import ActorCriticPolicy

        return ActorCriticPolicy.load(str(folder / "model.pt"), device="cpu"), None
    if not (folder / "model.zip").exists() or algo not in SB3_ALGOS:
        raise UsageError(f"{folder}: neither model.pt nor model.zip of a {algo!r} run")
    import stable_baselines3

    model = getattr(stable_baselines3, SB3_ALGOS[algo]).load(str(folder / "model.zip"),
                                                              device="cpu")  # fmt: skip
    normalizer = None
    if (folder / "vecnormalize.pkl").exists():
        with open(folder / "vecnormalize.pkl", "rb") as f:
            normalizer = pickle.load(f)
    return model.policy, normalizer


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.learning.convert",
                                     description=__doc__.splitlines()[0])  # fmt: skip
    parser.add_argument("run", help="the run folder (trusted: its pickles are loaded)")
    parser.add_argument("--trust", action="store_true",
                        help="required: you made this folder or trust who did, since loading its "
                        "pickles runs whatever code they name")  # fmt: skip
    args = parser.parse_args(argv)
    if not args.trust:
        print(f"convert: error: {args.run}: converting unpickles its files, which can run any "
              "code; pass --trust for a folder you made or trust", file=sys.stderr)  # fmt: skip
        return 2
    try:
        done = convert(args.run)
    except UsageError as error:
        print(f"convert: error: {error}", file=sys.stderr)
        return 2
    print(f"converted {len(done)} checkpoint(s) of {args.run}: "
          + ", ".join(p.name for p in done))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
