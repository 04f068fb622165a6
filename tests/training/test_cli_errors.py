"""Every subcommand's bad values: one line on stderr, exit status 2, before any work starts."""

from __future__ import annotations

import pytest

from training.cli.main import main

LONG = "x" * 250
"""A file name that fits the file system alone but not with its temporary sibling's extra."""


def _cases() -> list[tuple[str, list[str], str]]:
    """(id, argv with FILE/DIR placeholders, a part of the message)."""
    bad_values = [
        ("--seed", "-1", "must be an integer in [0, 2**63)"),
        ("--seed", "x", "expected an integer"),
        ("--episodes", "0", "must be >= 1"),
        ("--episodes", "-3", "must be >= 1"),
        ("--episodes", "1.5", "expected an integer"),
    ]
    out: list[tuple[str, list[str], str]] = []
    for command in (
        ["evaluate"],
        ["collect", "--out", "DIR/c"],
        ["scoreboard", "--policies", "fg"],
    ):
        for option, value, message in bad_values:
            out.append((f"{command[0]} {option} {value}", [*command, option, value], message))
    set_cases = [
        ("n_robots", "expected FIELD=VALUE"),
        ("=3", "expected FIELD=VALUE"),
        ("goal=5", "--set goal=5"),
        ("n_robots=abc", "n_robots"),
        ("n_robots=0", "n_robots"),
        ("nrobots=2", "did you mean 'n_robots'"),
        ("start=[0,0,1e17]", "start"),
    ]
    for command in (
        ["evaluate"],
        ["simulate", "exp1"],
        ["collect", "--out", "DIR/c"],
        ["scoreboard", "--policies", "fg"],
        ["train", "--algo", "bc", "--timesteps", "10", "--out", "DIR/r"],
    ):
        for item, message in set_cases:
            out.append((f"{command[0]} --set {item}", [*command, "--set", item], message))
    files = [
        (["evaluate", "--json", "DIR"], "is a folder"),
        (["evaluate", "--json", ""], "empty string"),
        (["evaluate", "--png", "DIR/"], "is a folder"),
        (["evaluate", "--gif", f"DIR/{LONG}.gif"], "too long to write atomically"),
        (["evaluate", "--json", "FILE/x.json"], "is a file, not a folder"),
        (["evaluate", "--scenario", "nope"], "unknown scenario"),
        (["evaluate", "--scenario", "DIR/missing.yaml"], "missing.yaml"),
        (["simulate", "exp1", "--json", "DIR"], "is a folder"),
        (["simulate", "exp1", "--png", ""], "empty string"),
        (["simulate", "exp1", "--seed", "-1"], "must be an integer"),
        (["simulate", "nope"], "unknown scenario"),
        (["demo", "--out", "FILE"], "is a file, not a folder"),
        (["demo", "--seed", "-2"], "must be an integer"),
        (["collect", "--out", "FILE"], "is a file, not a folder"),
        (["collect", "--out", "DIR/c", "--workers", "0"], "must be >= 1"),
        (["collect", "--out", f"DIR/{LONG}x{LONG}"], "longer than the file system"),
        (["train", "--algo", "bc", "--timesteps", "0", "--out", "DIR/r"], "must be >= 1"),
        (["train", "--algo", "bc", "--timesteps", "-5", "--out", "DIR/r"], "must be >= 1"),
        (["train", "--algo", "bc", "--timesteps", "10", "--out", "FILE"], "is a file"),
        (
            ["train", "--algo", "bc", "--timesteps", "10", "--out", "DIR/r", "--seed", "-1"],
            "must be an integer",
        ),
        (
            ["train", "--algo", "bc", "--timesteps", "10", "--out", "DIR/r", "--threads", "0"],
            "must be >= 1",
        ),
        (
            ["train", "--algo", "ppo", "--timesteps", "10", "--out", "DIR/r", "--n-envs", "0"],
            "must be >= 1",
        ),
        (
            ["train", "--algo", "ppo", "--timesteps", "10", "--out", "DIR/r", "--hp", "n_steps=0"],
            "n_steps",
        ),
        (
            [
                "train",
                "--algo",
                "ppo",
                "--timesteps",
                "10",
                "--out",
                "DIR/r",
                "--hp",
                "algo_kwargs.n_steps=0",
            ],
            "must be an integer > 0",
        ),
        (
            [
                "train",
                "--algo",
                "ppo",
                "--timesteps",
                "10",
                "--out",
                "DIR/r",
                "--hp",
                "algo_kwargs.learning_rate=-1",
            ],
            "must be a number > 0",
        ),
        (
            [
                "train",
                "--algo",
                "bc",
                "--timesteps",
                "10",
                "--out",
                "DIR/r",
                "--hp",
                'batch_size="x"',
            ],
            "must be an integer > 0",
        ),
        (
            ["train", "--algo", "ppo", "--timesteps", "10", "--out", "DIR/r", "--hp", "n_steps"],
            "expected KEY=VALUE",
        ),
        (
            ["train", "--algo", "bc", "--timesteps", "10", "--out", "DIR/r", "--demos", "DIR/none"],
            "none",
        ),
        (["sweep", "DIR/missing.yaml", "--out", "DIR/s"], "missing.yaml"),
        (["sweep", "FILE", "--out", "FILE"], "is a file"),
        (["sweep", "FILE", "--out", "DIR/s", "--limit", "0"], "must be >= 1"),
        (["sweep", "FILE", "--out", "DIR/s", "--workers", "0"], "must be >= 1"),
        (["scoreboard", "--policies", "fg", "--out", "FILE"], "is a file"),
        (["scoreboard", "--policies", "fg", "--bootstrap", "0"], "must be >= 1"),
        (["scoreboard", "--policies", "fg", "--gifs", "-1"], "must be >= 0"),
        (["scoreboard", "--policies", "fg", "--workers", "-1"], "must be >= 1"),
        (["bench", "table1", "--repeats", "0"], "must be >= 1"),
        (["bench", "table1", "--warmup", "-1"], "must be >= 0"),
        (["bench", "table1", "--robots", "0"], "must be >= 1"),
        (["bench", "table1", "--seed", "-1"], "must be an integer"),
        (["bench", "fig4", "--out", "FILE"], "is a file"),
        (["bench", "table3", "--goal-tolerance", "-1"], "must be finite and > 0"),
        (["bench", "table3", "--goal-tolerance", "nan"], "must be finite and > 0"),
        (["bench", "report", "--markdown", "DIR"], "is a folder"),
        (["scenario", "validate", "DIR/missing.yaml"], "missing.yaml"),
        (["scenario", "dump", "nope"], "unknown scenario"),
        (["scoreboard", "--policies", ""], "got none"),
        (["collect", "--episodes", "10000000000", "--out", "DIR/c"], "MAX_EPISODES"),
        (["scoreboard", "--policies", "zero", "--workers", "10000000000"], "MAX_WORKERS"),
        (["collect", "--batch", "10000000000", "--out", "DIR/c"], "MAX_TEAMS"),
        (
            [
                "train",
                "--algo",
                "ppo",
                "--timesteps",
                "10",
                "--out",
                "DIR/r",
                "--threads",
                "100000",
            ],
            "MAX_WORKERS",
        ),
        (["scoreboard", "--policies", "zero,,zero"], "an empty spec"),
        (["scoreboard", "--policies", "zero,zero"], "given twice"),
        (["scoreboard", "--policies", "zero", "--bootstrap", "1000000000"], "MAX_BOOTSTRAP"),
        (["collect", "--noise-std", "1", "2", "3", "--out", "DIR/c"], "LOW HIGH"),
        (["collect", "--noise-std", "inf", "--out", "DIR/c"], "finite"),
        (
            [
                "train",
                "--algo",
                "ppo",
                "--timesteps",
                "10",
                "--out",
                "DIR/r",
                "--hp",
                "policy_kwargs.net_arch=[-5]",
            ],
            "policy_kwargs.net_arch=[-5]: expected a list",
        ),
        (
            [
                "train",
                "--algo",
                "ppo",
                "--timesteps",
                "10",
                "--out",
                "DIR/r",
                "--n-envs",
                "1000000",
            ],
            "MAX_TEAMS",
        ),
        (
            [
                "train",
                "--algo",
                "ppo",
                "--timesteps",
                "10",
                "--out",
                "DIR/r",
                "--hp",
                "gamma=" + "[" * 50_000 + "]" * 50_000,
            ],
            "--hp gamma: nested deeper",
        ),
        (["evaluate", "--set", "n_robots=" + "7" * 5000], "--set n_robots: an integer of 5000"),
        (["evaluate", "--set", "goal=" + "[" * 50_000 + "]" * 50_000], "--set goal: nested"),
    ]
    for field in ("robot", "layout", "events", "planner"):
        files.append((["evaluate", "--set", f"{field}=5"], f"scenario.{field}=5: expected"))
    files.append((["evaluate", "--set", "start=null"], "scenario.start=None: expected"))
    files.append((["evaluate", "--set", "goal_tolerance=1e300"], "MAX_GOAL_TOLERANCE_M"))
    files.append((["evaluate", "--set", "length=1e-300"], "robot.length=1e-300"))
    files.append((["evaluate", "--set", "payload_mass=1e-300"], "payload_mass=1e-300"))
    out += [(" ".join(argv), argv, message) for argv, message in files]
    return out


CASES = _cases()


@pytest.mark.parametrize("argv, message", [c[1:] for c in CASES], ids=[c[0][:60] for c in CASES])
def test_bad_values_are_one_line_and_status_2(argv, message, tmp_path, capsys) -> None:
    file = tmp_path / "file.yaml"
    file.write_text("name: x\n")
    argv = [a.replace("DIR", str(tmp_path)).replace("FILE", str(file)) for a in argv]
    try:
        code = main([*argv, "--quiet"] if _takes_quiet(argv) else argv)
    except SystemExit as exit_:
        code = exit_.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.yaml"], "wrote before failing"


def _takes_quiet(argv: list[str]) -> bool:
    return argv[0] in ("evaluate", "collect", "train", "sweep", "scoreboard") or argv[:2] == [
        "bench",
        "table1",
    ]


TINY_FILE = ("name: tinyfile\nstart: [0, 0, 0]\ngoal: [1, 0, 0]\nrobots: {count: 2}\n"
             "time_limit: 20\nplanner: {N: 5, Ts: 2.0}\n")  # fmt: skip
SCENARIO_COMMANDS = [
    ["evaluate", "--scenario", "FILE", "--mode", "continuous", "--json", "DIR/e.json"],
    ["simulate", "FILE", "--json", "DIR/s.json"],
    ["collect", "--scenario", "FILE", "--episodes", "1", "--out", "DIR/c"],
    ["train", "--algo", "bc", "--scenario", "FILE", "--timesteps", "100", "--out", "DIR/t",
     "--action-mode", "twist", "--hp", "gradient_steps=20", "--hp", "eval.episodes=1",
     "--hp", "workers=1", "--hp", "checkpoint_freq=20"],
    ["scoreboard", "--policies", "zero", "--scenario", "FILE", "--episodes", "1",
     "--bootstrap", "10", "--out", "DIR/b"],
]  # fmt: skip


@pytest.mark.parametrize("argv", SCENARIO_COMMANDS, ids=[a[0] for a in SCENARIO_COMMANDS])
def test_every_scenario_command_takes_a_file_and_set_overrides(argv, tmp_path) -> None:
    file = tmp_path / "tiny.yaml"
    file.write_text(TINY_FILE)
    argv = [a.replace("DIR", str(tmp_path)).replace("FILE", str(file)) for a in argv]
    argv += ["--set", "time_limit=15"]
    assert main([*argv, "--quiet"] if _takes_quiet(argv) else argv) == 0
    assert main([*argv, "--set", "goal=[1e17, 0, 0]"]) == 2


def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


INTERRUPTS = [
    (["evaluate", "--scenario", "open", "--quiet"], "training.cli.evaluate.run_episode"),
    (["simulate", "exp1"], "training.cli.simulate.run_kinematic"),
    (["simulate", "open", "--world", "physics"], "training.cli.simulate.run_physics"),
    (["collect", "--scenario", "open", "--episodes", "2", "--out", "DIR/c", "--quiet",
      "--batch", "1"],
     "training.learning.collection.record_episode"),
    (["collect", "--scenario", "open", "--episodes", "2", "--out", "DIR/c", "--quiet"],
     "training.learning.collection._chunk"),
    (["train", "--algo", "bc", "--scenario", "open", "--timesteps", "50", "--out", "DIR/t",
      "--quiet"], "training.learning.imitation_runs.bc_demonstrations"),
    (["scoreboard", "--policies", "zero", "--scenario", "open", "--episodes", "1", "--out",
      "DIR/b", "--quiet", "--batch", "1"], "training.experiments.scoreboard.run_episode"),
    (["scoreboard", "--policies", "zero", "--scenario", "open", "--episodes", "2", "--out",
      "DIR/b", "--quiet"], "training.experiments.scoreboard.run_batch_episodes"),
    (["demo", "--out", "DIR/d"], "training.cli.evaluate.run_episode"),
]  # fmt: skip


@pytest.mark.parametrize(
    "argv, target", INTERRUPTS, ids=[t.rsplit(".", 1)[1] for _, t in INTERRUPTS]
)
def test_ctrl_c_is_a_clean_interruption(argv, target, tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setattr(target, _interrupt)
    argv = [a.replace("DIR", str(tmp_path)) for a in argv]
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err


def test_input_files_that_are_not_regular_files_are_refused_at_once(tmp_path, capsys) -> None:
    import os
    import time

    os.mkfifo(tmp_path / "fifo.yaml")
    (tmp_path / "zero.yaml").symlink_to("/dev/zero")
    for argv in (["scenario", "validate", "fifo.yaml"], ["scenario", "validate", "zero.yaml"],
                 ["simulate", "fifo.yaml"], ["evaluate", "--scenario", "zero.yaml"],
                 ["sweep", "fifo.yaml", "--out", "s.out"]):  # fmt: skip
        began = time.monotonic()
        code = main([a if a.startswith("-") or "." not in a else str(tmp_path / a)
                     for a in argv])  # fmt: skip
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "is a " in err, err
        assert time.monotonic() - began < 5.0


def test_validate_draws_a_random_layout(tmp_path, capsys) -> None:
    file = tmp_path / "crowded.yaml"
    file.write_text("layout: {area: [0, 0, 7, 7], n_obstacles: [40, 40], "
                    "obstacle_radius: [0.4, 0.5]}\n")  # fmt: skip
    assert main(["scenario", "validate", str(file)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "crowded.yaml: layout: no feasible random layout" in err
