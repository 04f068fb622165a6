"""Feed generated hostile input to every `mrcap` subcommand; each must end cleanly.

Three kinds of case, drawn from one seed:

* ``scenario``: a valid scenario file with one value replaced by a hostile one (huge, tiny,
  negative, NaN text, a wrong type, deep nesting, an alias bomb, binary garbage, ...), given to
  `mrcap scenario validate` and `mrcap simulate --world kinematic`;
* ``space``: a small sweep space file mutated the same way, given to `mrcap sweep --backend
  local --limit 1`;
* ``argv``: a subcommand with one or two of its options set to hostile values (negative or
  absurd numbers, empty text, a folder where a file is wanted, a file where a folder is, a name
  longer than the file system allows, ...).

Each case runs `python -m training.cli.main` in its own process with a wall-clock timeout and
an address-space limit. A case passes when the process exits with 0 or 2, stderr holds no
traceback and, on exit 2, exactly one line. Failures are printed with their arguments; the exit
status is the number of failures (capped at 100).

Usage: ``python benchmarks/fuzz.py [--cases 200] [--seed 0] [--timeout 120] [--memory-gib 4]
[--kinds scenario,space,argv] [--workers 2]``.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import resource
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import yaml
from tqdm import tqdm

ROOT = Path(__file__).resolve().parents[1]

SCENARIO = {
    "name": "fuzz",
    "start": [0.0, 0.0, 0.0],
    "goal": [6.0, 0.0, 0.0],
    "obstacles": [[3.0, 1.5, 0.1]],
    "robots": {"count": 4, "formation": "square"},
    "planner": {"N": 8, "Ts": 4.0},
    "time_limit": 60.0,
}
"""A valid scenario the mutations start from (plans in well under a second)."""

SPACE = {
    "name": "fuzz",
    "method": "fg",
    "scenarios": ["paper-exp1"],
    "seeds": 1,
    "parameters": {"planner": {"N": 10, "sigma_obstacle": [0.03, 0.1]}},
    "accept": {"distance_to_goal_m": "< 0.06", "collision": "== false"},
    "objective": {"metric": "avg_deviation_m", "mode": "min"},
}
"""A valid two-trial space the mutations start from."""

VALUES = [
    1e17,
    -1e17,
    1e308,
    -1e308,
    0,
    -1,
    0.0,
    1e-300,
    10**30,
    100000,
    2**63,
    True,
    False,
    None,
    "",
    "nan",
    "inf",
    "-inf",
    "x" * 10_000,
    "1e17",
    [],
    {},
    [1e17, 1e17, 1e17],
    [0, 0],
    [[1e9, 0.0]] * 4,
    [[0.0, 0.0, -1.0]],
    [[0, 0, 0]] * 3,
    {"a": 1},
    [None],
    "\x00",
    "é" * 40,
    [[float(i), 0.0, 0.1] for i in range(5000)],
    {"N": 100000},
    {"count": 10**6},
]
"""Hostile leaf values of a file."""

DEEP = "DEEP-NESTING-"
"""A leaf that `_write` replaces by that many nested lists."""

ARG_VALUES = ["-1", "0", "", "-0", "nan", "inf", "-inf", "1e309", "1e17", "x", "9" * 40,
              "/", "..", "--", "é", "1.5", "FILE", "DIR", "LONG", "FILE/child"]  # fmt: skip
"""Hostile option values; FILE, DIR and LONG stand for an existing file, an existing folder
and a name too long for the file system."""

COMMANDS = {
    "evaluate": ["--episodes", "--seed", "--json", "--png", "--gif", "--scenario", "--set",
                 "--policy", "--mode", "--action-mode"],
    "demo": ["--seed", "--out", "--scenario", "--mode"],
    "simulate": ["--seed", "--json", "--png", "--set", "--policy", "--world"],
    "scenario dump": ["NAME"],
    "scenario validate": ["FILES"],
    "sweep": ["--out", "--limit", "--workers", "--backend", "SPACE"],
    "collect": ["--episodes", "--seed", "--out", "--workers", "--set", "--noise-std",
                "--noise-correlation", "--policy"],
    "train": ["--timesteps", "--seed", "--out", "--threads", "--n-envs", "--hp", "--set",
              "--demos", "--algo"],
    "scoreboard": ["--episodes", "--seed", "--out", "--bootstrap", "--gifs", "--workers",
                   "--policies", "--set"],
    "bench table1": ["--repeats", "--warmup", "--seed", "--robots", "--out", "--methods"],
    "bench fig4": ["--robots", "--obstacles", "--base-robots", "--out"],
    "bench report": ["--out", "--markdown"],
}  # fmt: skip
"""Each subcommand and the options the fuzzer sets (upper case: a positional)."""

BASE = {
    "evaluate": ["--scenario", "open", "--episodes", "1", "--quiet"],
    "demo": [],
    "simulate": ["exp1"],
    "scenario dump": [],
    "scenario validate": [],
    "sweep": ["--backend", "local", "--limit", "1", "--quiet"],
    "collect": ["--scenario", "open", "--episodes", "1", "--quiet"],
    "train": ["--algo", "bc", "--timesteps", "200", "--quiet"],
    "scoreboard": ["--policies", "zero", "--episodes", "1", "--quiet"],
    "bench table1": ["--repeats", "1", "--warmup", "0", "--methods", "fg", "--quiet"],
    "bench fig4": ["--repeats", "1", "--warmup", "0", "--methods", "fg", "--quiet"],
    "bench report": [],
}
"""Arguments that keep a valid case short; the fuzzed options come after and override them."""


@dataclass
class Case:
    kind: str
    argv: list[str]
    note: str


@dataclass
class Outcome:
    case: Case
    code: int | None
    err: str
    problem: str | None


def _mutate(data: object, rng: random.Random) -> object:
    """`data` (nested dicts and lists) with one leaf, key or branch made hostile."""
    data = json.loads(json.dumps(data))
    paths: list[tuple[list, object]] = []

    def walk(node: object, trail: list) -> None:
        paths.append((trail, node))
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, [*trail, k])
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, [*trail, i])

    walk(data, [])
    trail, _ = rng.choice(paths[1:])
    parent = data
    for step in trail[:-1]:
        parent = parent[step]  # type: ignore[index]
    choice = rng.random()
    if choice < 0.75:
        parent[trail[-1]] = rng.choice(VALUES)  # type: ignore[index]
    elif choice < 0.85 and isinstance(parent, dict):
        parent[rng.choice(["nmae", "N", "robots", "", "1", "planner"]) + "x"] = 1
    elif choice < 0.95:  # written out as text by `_write` (the dumpers recurse)
        parent[trail[-1]] = f"{DEEP}{rng.choice([70, 500, 5000])}"  # type: ignore[index]
    elif isinstance(parent, dict):
        del parent[trail[-1]]
    return data


def _garbage(rng: random.Random) -> str:
    """Text that is hostile as a whole file."""
    bomb = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 9):
        bomb.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    options = [
        "\n".join(bomb) + "\nname: *a8\n",
        "name: &a [*a]\n",
        "\t\tname: [\n",
        "{" * 100000,
        "name: fuzz\n" * 3,
        "".join(chr(rng.randrange(0, 0x2FF)) for _ in range(500)),
        "!!python/object/apply:os.system ['true']\n",
        "",
        "---\n---\n",
    ]
    return rng.choice(options)


def _write(folder: Path, name: str, data: object, rng: random.Random, garbage: float) -> Path:
    path = folder / name
    if rng.random() < garbage:
        path.write_text(_garbage(rng), encoding="utf-8", errors="surrogatepass")
    else:
        if path.suffix == ".json":
            text = json.dumps(data)
        else:
            text = yaml.safe_dump(data, allow_unicode=True, width=2**16)
        text = re.sub(rf"['\"]?{DEEP}(\d+)['\"]?",
                      lambda m: "[" * int(m[1]) + "1" + "]" * int(m[1]), text)  # fmt: skip
        path.write_text(text, encoding="utf-8")
    return path


def _arg(value: str, folder: Path) -> str:
    return {
        "FILE": str(folder / "a-file.txt"),
        "DIR": str(folder),
        "LONG": str(folder / ("n" * 300)),
        "FILE/child": str(folder / "a-file.txt" / "child"),
    }.get(value, value)


def cases(n: int, seed: int, kinds: list[str], folder: Path) -> list[Case]:
    """`n` cases of `kinds`, drawn from `seed`; their files are written under `folder`."""
    rng = random.Random(seed)
    (folder / "a-file.txt").write_text("not a scenario\n")
    out: list[Case] = []
    for k in range(n):
        kind = kinds[k % len(kinds)]
        case_dir = folder / f"case{k:04d}"
        case_dir.mkdir()
        if kind == "scenario":
            suffix = rng.choice([".yaml", ".json"])
            path = _write(case_dir, f"s{suffix}", _mutate(SCENARIO, rng), rng, 0.15)
            command = rng.choice([["scenario", "validate", str(path)],
                                  ["simulate", str(path), "--world", "kinematic"]])  # fmt: skip
            out.append(Case(kind, command, path.read_text(errors="replace")[:200]))
        elif kind == "space":
            suffix = rng.choice([".yaml", ".json"])
            path = _write(case_dir, f"space{suffix}", _mutate(SPACE, rng), rng, 0.15)
            argv = ["sweep", str(path), "--out", str(case_dir / "out"), *BASE["sweep"]]
            out.append(Case(kind, argv, path.read_text(errors="replace")[:200]))
        else:
            name = rng.choice(sorted(COMMANDS))
            argv = [*name.split(), *BASE[name]]
            for option in rng.sample(COMMANDS[name], k=min(2, len(COMMANDS[name]))):
                value = _arg(rng.choice(ARG_VALUES), case_dir)
                if option.isupper():
                    argv.append(value)
                elif option == "--set":
                    argv += ["--set", rng.choice(["n_robots", "goal=", "n_robots=" + value,
                                                  "start=[0,0,1e17]", f"{value}=1"])]  # fmt: skip
                elif option == "--hp":
                    argv += ["--hp", rng.choice(["n_steps", "batch_size=" + value,
                                                 "algo_kwargs.n_steps=0", "=1"])]  # fmt: skip
                else:
                    argv += [option, value]
            if name in ("demo", "collect", "train", "scoreboard") and "--out" not in argv:
                argv += ["--out", str(case_dir / "out")]
            if name == "sweep" and not any(a.endswith((".yaml", ".json")) for a in argv):
                argv.insert(1, str(_write(case_dir, "space.yaml", SPACE, rng, 0.0)))
            if name == "scenario validate" and len(argv) == 2:
                argv.append(str(folder / "a-file.txt"))
            if name == "scenario dump" and len(argv) == 2:
                argv.append("nope")
            out.append(Case(kind, argv, ""))
    return out


def _limits(memory_bytes: int) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))


def run_case(case: Case, timeout: float, memory_bytes: int, cwd: Path) -> Outcome:
    """Run one case in a fresh process; its outcome and what is wrong with it, if anything."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg", "RAY_DISABLE": "1"}
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "training.cli.main", *case.argv],
            cwd=cwd, env=env, capture_output=True, text=True, errors="replace",
            timeout=timeout, preexec_fn=lambda: _limits(memory_bytes),
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        return Outcome(case, None, "", f"no result within {timeout:.0f} s")
    err = proc.stderr
    lines = [line for line in err.splitlines() if line.strip()]
    errors = [line for line in lines if "error:" in line]
    problem = None
    if "Traceback" in err or "MemoryError" in err:
        problem = "traceback"
    elif proc.returncode not in (0, 2):
        problem = f"exit status {proc.returncode}"
    elif proc.returncode == 2 and len(errors) != 1:
        problem = f"{len(errors)} error lines"
    return Outcome(case, proc.returncode, err, problem)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=120.0, help="per case [s]")
    parser.add_argument("--memory-gib", type=float, default=4.0, help="address space per case")
    parser.add_argument("--kinds", default="scenario,space,argv")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    kinds = args.kinds.split(",")
    with tempfile.TemporaryDirectory(prefix="mrcap-fuzz-") as tmp:
        folder = Path(tmp)
        todo = cases(args.cases, args.seed, kinds, folder)
        memory = int(args.memory_gib * 2**30)
        with ThreadPoolExecutor(args.workers) as pool:
            futures = [pool.submit(run_case, c, args.timeout, memory, folder) for c in todo]
            outcomes = [f.result() for f in tqdm(futures, desc="fuzz", unit="case")]
    failed = [o for o in outcomes if o.problem]
    by_code: dict[str, int] = {}
    for o in outcomes:
        by_code[str(o.code)] = by_code.get(str(o.code), 0) + 1
    print(f"{len(outcomes)} cases ({', '.join(kinds)}), seed {args.seed}: exit statuses "
          f"{dict(sorted(by_code.items()))}; {len(failed)} failed")  # fmt: skip
    for o in failed:
        print(f"\nFAILED ({o.problem}): mrcap {' '.join(o.case.argv)[:300]}")
        if o.case.note:
            print(f"  file: {o.case.note[:200]!r}")
        print("  " + "\n  ".join(o.err.strip().splitlines()[-6:]))
    return min(len(failed), 100)


if __name__ == "__main__":
    sys.exit(main())
