"""Time of `import mrcap_env` beside `import gymnasium`, each in a fresh interpreter.

`import mrcap_env` registers the Gymnasium ids and loads the scenario config and presets, but
neither the physics (Pymunk), PettingZoo, SciPy nor YAML: those load on first use. Gymnasium's
own import is the model, so the ratio of the two is the cost of the package on top of it.

Usage: `python benchmarks/bench_import.py [--repeats 7]`.
"""

from __future__ import annotations

import argparse
import subprocess
import sys

HEAVY = ("pymunk", "pettingzoo", "scipy", "yaml", "pygame", "torch")
"""Packages that `import mrcap_env` leaves unloaded."""

_PROBE = (
    "import sys, time; t = time.perf_counter(); import {module}; "
    "print(time.perf_counter() - t); print(' '.join(sorted({{m.split('.')[0] for m in "
    "sys.modules}} & set({heavy!r}))))"
)


def import_time(module: str) -> tuple[float, list[str]]:
    """Seconds to import `module` in a fresh interpreter, and the `HEAVY` packages it loaded."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE.format(module=module, heavy=HEAVY)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.splitlines()
    return float(out[0]), out[1].split() if len(out) > 1 else []


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="fresh imports of each (best)")
    args = parser.parse_args()
    ours, theirs, loaded = [], [], set()
    for _ in range(args.repeats):  # alternating, so both see the same machine load
        seconds, heavy = import_time("mrcap_env")
        ours.append(seconds)
        loaded.update(heavy)
        theirs.append(import_time("gymnasium")[0])
    best, model = min(ours), min(theirs)
    print(
        f"import mrcap_env: {best * 1e3:.0f} ms, import gymnasium: {model * 1e3:.0f} ms, "
        f"ratio {best / model:.2f} (best of {args.repeats}); "
        f"heavy packages loaded: {', '.join(sorted(loaded)) or 'none'}"
    )


if __name__ == "__main__":
    main()
