"""Every output option of `mrcap` writes regular files only, each its own; one `mrcap train`
at a time writes a run folder."""

from __future__ import annotations

import os

import pytest
from filelock import FileLock

from training.cli.main import main
from training.learning.runs import LOCK


def _main(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exit_:  # an argparse type refused the value
        return exit_.code


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--policy", "zero", "--json", "OUT"],
        ["evaluate", "--policy", "zero", "--png", "OUT"],
        ["evaluate", "--policy", "zero", "--gif", "OUT"],
        ["simulate", "exp1", "--json", "OUT"],
        ["bench", "report", "--markdown", "OUT"],
    ],
    ids=lambda argv: " ".join(argv[:3]),
)
@pytest.mark.parametrize("kind", ["fifo", "symlink"])
def test_a_fifo_or_a_link_at_an_output_is_refused(argv, kind, tmp_path, capsys) -> None:
    out = tmp_path / "out.gif"
    if kind == "fifo":
        os.mkfifo(out)
    else:
        (tmp_path / "target").write_text("kept")
        out.symlink_to(tmp_path / "target")
    before = os.lstat(out)
    assert _main([str(out) if a == "OUT" else a for a in argv]) == 2
    err = _one_line(capsys)
    assert ("FIFO" if kind == "fifo" else "symbolic link") in err
    assert (os.lstat(out).st_ino, os.lstat(out).st_mode) == (before.st_ino, before.st_mode)
    if kind == "symlink":
        assert (tmp_path / "target").read_text() == "kept"


def test_two_outputs_naming_one_file_are_refused(tmp_path, capsys) -> None:
    (tmp_path / "sub").mkdir()
    same = [str(tmp_path / "x.json"), str(tmp_path / "sub" / ".." / "x.json")]
    argv = ["evaluate", "--policy", "zero", "--json", same[0], "--png", same[1]]
    assert main(argv) == 2
    assert "--json and --png name the same file" in _one_line(capsys)
    assert not (tmp_path / "x.json").exists()
    assert main(["simulate", "exp1", "--json", same[0], "--png", same[0]]) == 2
    assert "name the same file" in _one_line(capsys)


def test_a_second_train_on_the_same_folder_is_refused(train_args, tmp_path, capsys) -> None:
    out = tmp_path / "run"
    out.mkdir()
    with FileLock(out / LOCK, timeout=0):  # as a running `mrcap train` holds it
        assert main(train_args("bc", out, 10, hp=["gradient_steps=1"])) == 2
    assert "in use by another mrcap train" in _one_line(capsys)
    assert not (out / "config.json").exists()
