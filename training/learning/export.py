"""Export a finished run's policy as a small baseline folder, the form shipped in `baselines/`.

```
python -m training.learning.export runs/bc-random-twist-s0 baselines/bc-random-twist-s0
```

The baseline keeps what evaluating the policy reads and nothing a resume needs: `config.json`,
`result.json`, `evaluations.json` and the final checkpoint's policy files (safetensors weights,
JSON network and normalisation), each checkpoint and the root under a fresh SHA-256 manifest.
Demonstrations, optimiser state and SB3's resume zip are left out (a few hundred KB remain).
`--policy KIND:baselines/NAME` then loads it as any run folder.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from mrcap_env.errors import UsageError
from policies.learned.loaders import open_checkpoint
from policies.learned.manifest import MANIFEST
from training.learning.runs import RunFolder

RUN_FILES = ("config.json", "result.json", "evaluations.json")
POLICY_FILES = ("policy.safetensors", "policy.json", "normalization.json", "model.safetensors",
                "network.json")  # fmt: skip
"""The files of a checkpoint that loading a policy reads (SB3/imitation runs; `ppo-vec`)."""


def export(run_path: str | Path, out: str | Path) -> Path:
    """Write the baseline folder of the finished run `run_path` to `out` (a new folder).

    Raises:
        UsageError: An unfinished or damaged run, or an existing `out`.
    """
    run, out = RunFolder(run_path), Path(out)
    final = run.final_checkpoint()
    if final is None:
        raise UsageError(f"{run.path}: not a finished run (no result.json)")
    open_checkpoint(run.path)  # the manifests verify the files copied
    if out.exists():
        raise UsageError(f"{out}: exists; choose a new folder")
    staging = out.with_name(f".{out.name}.partial")
    shutil.rmtree(staging, ignore_errors=True)
    target = staging / "checkpoints" / final.name
    target.mkdir(parents=True)
    for name in RUN_FILES:
        if (run.path / name).exists():
            shutil.copy2(run.path / name, staging / name)
    for name in POLICY_FILES:
        if (final / name).exists():
            shutil.copy2(final / name, target / name)
    baseline = RunFolder(staging)
    baseline.seal_checkpoint(target)
    baseline.seal()
    staging.rename(out)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a finished run folder of `mrcap train`")
    parser.add_argument("out", type=Path, help="the new baseline folder")
    args = parser.parse_args(argv)
    try:
        out = export(args.run, args.out)
    except (UsageError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    print(f"wrote {out} ({size / 1024:.0f} KiB; {MANIFEST} checked on load)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
