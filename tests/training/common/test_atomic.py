"""Atomic writes replace regular files only: never a link, FIFO, device or folder."""

from __future__ import annotations

import os

import pytest

from mrcap_env.errors import UsageError
from training.common.atomic import atomic_path, atomic_write, regular_target


def test_a_regular_file_is_replaced_and_a_new_one_created(tmp_path) -> None:
    path = tmp_path / "a.txt"
    with atomic_write(path, "w") as f:
        f.write("one")
    with atomic_write(path, "w") as f:
        f.write("two")
    assert path.read_text() == "two" and os.listdir(tmp_path) == ["a.txt"]


def _fifo(path):
    os.mkfifo(path)
    return path


def _link(path):
    target = path.parent / "target.txt"
    target.write_text("kept")
    path.symlink_to(target)
    return path


def _dangling(path):
    path.symlink_to(path.parent / "nowhere.txt")
    return path


def _folder(path):
    path.mkdir()
    return path


SPECIAL = [(_fifo, "FIFO"), (_link, "symbolic link"), (_dangling, "symbolic link"),
           (_folder, "folder")]  # fmt: skip


@pytest.mark.parametrize("make, kind", SPECIAL)
@pytest.mark.parametrize("writer", ["atomic_write", "atomic_path"])
def test_special_targets_are_refused_and_left_as_they_are(make, kind, writer, tmp_path) -> None:
    path = make(tmp_path / "out.json")
    before = os.lstat(path)
    with pytest.raises(UsageError, match=kind):
        if writer == "atomic_write":
            with atomic_write(path, "w") as f:
                f.write("x")
        else:
            with atomic_path(path) as temp:
                temp.write_text("x")
    after = os.lstat(path)
    assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino)
    assert not (tmp_path / "nowhere.txt").exists()
    if (tmp_path / "target.txt").exists():
        assert (tmp_path / "target.txt").read_text() == "kept"
    assert not [p for p in os.listdir(tmp_path) if ".tmp" in p]  # no temporary left


def test_a_target_replaced_by_a_link_while_writing_is_refused(tmp_path) -> None:
    path = tmp_path / "out.json"
    with pytest.raises(UsageError, match="symbolic link"):
        with atomic_write(path, "w") as f:
            f.write("x")
            _link(path)
    assert (tmp_path / "target.txt").read_text() == "kept"


def test_devices_are_refused_without_writing() -> None:
    with pytest.raises(UsageError, match="character device"):
        regular_target(os.devnull)
