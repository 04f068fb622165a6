"""Run folders: a failed run does not block its corrected rerun; damaged files are one line."""

from __future__ import annotations

import json
import shutil

import pytest

from training.cli.main import main

HP = ["gradient_steps=40", "workers=1", "eval.episodes=1", "checkpoint_freq=20",
      "net_arch=[16,16]"]  # fmt: skip


@pytest.fixture(scope="module")
def small_run(tmp_path_factory, train_args):
    out = tmp_path_factory.mktemp("runs") / "bc"
    assert main(train_args("bc", out, 150, hp=HP)) == 0
    return out


def test_a_failed_run_leaves_nothing_that_blocks_the_rerun(
    small_run, train_args, tmp_path, monkeypatch, capsys
) -> None:
    out = tmp_path / "r"
    bad_demos = train_args("bc", out, 150, "--demos", str(small_run / "demos"), hp=HP)
    bad_demos[bad_demos.index("--action-mode") + 1] = "wheels"  # demos hold twist actions
    assert main(bad_demos) == 2
    assert "action_size" in capsys.readouterr().err and not out.exists()

    def broken(*args, **kwargs):
        raise ValueError("the learner refused its data")

    monkeypatch.setattr("training.learning.imitation_runs.run_bc", broken)
    assert main(train_args("bc", out, 150, hp=HP)) == 2
    assert (out / "config.json").exists()  # written, but the run never trained
    monkeypatch.undo()
    assert main(train_args("bc", out, 150, hp=HP)) == 0
    assert (out / "result.json").exists()
    assert main(train_args("bc", out, 150, hp=HP)) == 2  # a run that trained is kept
    assert "--resume" in capsys.readouterr().err


def _flip(path):
    data = bytearray(path.read_bytes())
    for i in range(64, len(data), 31):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


DAMAGE = [
    ("config.json", lambda p: p.write_text("{garbage")),
    ("config.json", lambda p: p.write_text("[1, 2]")),
    ("config.json", lambda p: p.write_bytes(b"\xff\xfe\x00")),
    ("config.json", lambda p: p.write_text('{"algo": "bc"}')),
    ("result.json", lambda p: p.write_text("")),
    ("result.json", lambda p: p.write_text('{"checkpoint": 5}')),
    (
        "checkpoints/latest.json",
        lambda p: (p.write_text("nul"), (p.parents[1] / "result.json").unlink()),
    ),
    ("MODEL", lambda p: p.write_bytes(b"PK\x03\x04 not a zip")),
    ("MODEL", _flip),
    ("MODEL", lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2])),
    ("MODEL", lambda p: p.write_bytes(b"")),
]


@pytest.mark.parametrize("name, damage", DAMAGE)
def test_damaged_run_files_are_one_line(name, damage, small_run, tiny_set, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(small_run, run)
    if name == "MODEL":
        folder = json.loads((run / "result.json").read_text())["checkpoint"]
        name = f"{folder}/policy.safetensors"
    damage(run / name)
    argv = ["evaluate", "--policy", f"bc:{run}", "--scenario", "open", *tiny_set,
            "--action-mode", "twist", "--quiet"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
