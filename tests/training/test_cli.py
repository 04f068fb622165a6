"""The `mrcap` command line."""

import argparse
import json

import pytest

from mrcap_env.errors import UsageError
from mrcap_env.metrics.episode import SUMMARY_KEYS
from training.cli.main import COMMANDS, build_parser, main
from training.cli.options import MODES, REFERENCES


@pytest.mark.slow
def test_evaluate_writes_json_png_gif(tmp_path, capsys) -> None:
    out = tmp_path / "out.json"
    code = main(
        [
            "evaluate",
            "--policy",
            "fg",
            "--scenario",
            "open",
            "--episodes",
            "2",
            "--mode",
            "continuous",
            "--json",
            str(out),
            "--png",
            str(tmp_path / "a.png"),
            "--gif",
            str(tmp_path / "a.gif"),
            "--quiet",
        ]
    )
    assert code == 0
    data = json.loads(out.read_text())
    assert len(data["episodes"]) == 2
    assert set(SUMMARY_KEYS) <= set(data["episodes"][0])
    assert data["summary"]["success"]["rate"] == 1.0
    assert (tmp_path / "a.png").stat().st_size > 0 and (tmp_path / "a.gif").stat().st_size > 0
    assert "dist. to goal" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["evaluate", "--scenario", "nope"], "unknown scenario"),
        (["evaluate", "--policy", "nope"], "unknown policy"),
    ],
)
def test_bad_arguments_exit_nonzero_with_one_line(argv, message, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_episodes_must_be_positive() -> None:
    with pytest.raises(SystemExit) as info:
        main(["evaluate", "--episodes", "0"])
    assert info.value.code == 2


def _fail_with(monkeypatch, error: Exception) -> None:
    """Make `evaluate` raise `error` from where it builds the policy."""

    def broken(*args, **kwargs):
        raise error

    monkeypatch.setattr("training.cli.evaluate.make_policy", broken)


@pytest.mark.parametrize(
    "error",
    [UsageError("--policy: not usable"), ValueError("episodes=-1: must be >= 1"),
     FileNotFoundError("runs/x: no such run")],
)  # fmt: skip
def test_user_errors_are_one_line_with_status_2(monkeypatch, capsys, error) -> None:
    _fail_with(monkeypatch, error)
    assert main(["evaluate", "--scenario", "open", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == f"mrcap: error: {error}\n"


@pytest.mark.parametrize(
    "error", [TypeError("f() got an unexpected keyword"), RuntimeError("bug"), AttributeError("x")]
)
def test_programming_errors_raise_with_their_traceback(monkeypatch, capsys, error) -> None:
    _fail_with(monkeypatch, error)
    with pytest.raises(type(error)) as info:
        main(["evaluate", "--scenario", "open", "--quiet"])
    assert info.value is error and "mrcap: error" not in capsys.readouterr().err


def test_debug_shows_the_traceback_of_a_user_error(monkeypatch) -> None:
    _fail_with(monkeypatch, UsageError("bad"))
    with pytest.raises(UsageError):
        main(["--debug", "evaluate", "--scenario", "open", "--quiet"])


def test_every_command_has_its_own_module() -> None:
    commands = build_parser()._subparsers._group_actions[0].choices
    assert sorted(commands) == sorted(m.rsplit(".", 1)[1] for m in COMMANDS)
    for name in ("evaluate", "demo", "simulate", "sweep", "collect", "train", "scoreboard"):
        assert commands[name].get_default("func").__module__ == f"training.cli.{name}"


def _options(parser: argparse.ArgumentParser, path: str = "mrcap") -> list[tuple]:
    """(command, option, dest, choices) of every option of every (sub)command."""
    rows = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                rows += _options(sub, f"{path} {name}")
        elif action.help != argparse.SUPPRESS:
            for option in action.option_strings:
                rows.append((path, option, action.dest, action.choices))
    return rows


def test_an_option_means_one_thing_in_every_command() -> None:
    """The same option name has the same destination and choices in every command."""
    meanings: dict[str, set] = {}
    for _, option, dest, choices in _options(build_parser()):
        meanings.setdefault(option, set()).add((dest, tuple(choices or ())))
    assert {k: v for k, v in meanings.items() if len(v) > 1} == {}
    assert meanings["--reference"] == {("reference", REFERENCES)}
    assert meanings["--mode"] == {("mode", MODES)}


def test_scoreboard_reference_is_a_deprecated_alias(capsys) -> None:
    parser = build_parser()
    old = parser.parse_args(["scoreboard", "--policies", "zero", "--reference", "zero"])
    assert "deprecated; use --reference-policy" in capsys.readouterr().err
    new = parser.parse_args(["scoreboard", "--policies", "zero", "--reference-policy", "zero"])
    assert old.reference_policy == new.reference_policy == "zero"
    assert (
        "--reference "
        not in parser._subparsers._group_actions[0].choices["scoreboard"].format_help()
    )
