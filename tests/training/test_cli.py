"""The `mrcap` command line."""

import json

import pytest

from mrcap_env.metrics.episode import SUMMARY_KEYS
from training.cli.main import main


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
