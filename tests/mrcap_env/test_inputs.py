"""Input files are stat'ed before they are opened: a FIFO, a device, a folder or an oversized
file is refused in one line naming it, at once, with no read."""

from __future__ import annotations

import os
import time
import zipfile

import pytest

from mrcap_env import inputs
from mrcap_env.errors import UsageError
from mrcap_env.scenario.files import load_scenario


def _fifo(tmp_path, name: str):
    path = tmp_path / name
    os.mkfifo(path)
    return path


def _zero(tmp_path, name: str):
    path = tmp_path / name
    path.symlink_to("/dev/zero")
    return path


def _folder(tmp_path, name: str):
    path = tmp_path / name
    path.mkdir()
    return path


@pytest.mark.parametrize(
    "make, kind",
    [(_fifo, "a FIFO"), (_zero, "a character device"), (_folder, "a folder")],
    ids=["fifo", "dev-zero", "folder"],
)
def test_a_scenario_path_that_is_not_a_regular_file_is_refused_at_once(
    make, kind, tmp_path
) -> None:
    path = make(tmp_path, "s.yaml")
    began = time.monotonic()
    with pytest.raises(UsageError, match=f"s.yaml: the scenario file is {kind}"):
        load_scenario(path)
    assert time.monotonic() - began < 1.0


def test_an_oversized_scenario_file_is_refused_before_it_is_read(tmp_path) -> None:
    path = tmp_path / "big.yaml"
    with open(path, "wb") as f:  # sparse: no time or disk spent writing it
        f.truncate(inputs.MAX_SCENARIO_BYTES + 1)
    with pytest.raises(UsageError, match=r"big\.yaml: the scenario file is 1,048,577 bytes"):
        load_scenario(path)


def test_a_link_to_a_regular_file_is_read(tmp_path) -> None:
    target = tmp_path / "real.yaml"
    target.write_text("goal: [3, 0]\n")
    (tmp_path / "link.yaml").symlink_to(target)
    assert load_scenario(tmp_path / "link.yaml").goal == (3.0, 0.0, 0.0)


def test_read_input_bounds_what_it_reads(tmp_path) -> None:
    path = tmp_path / "f.bin"
    path.write_bytes(b"x" * 10)
    assert inputs.read_input(path, "file", 10) == b"x" * 10
    with pytest.raises(UsageError, match="10 bytes, above the 9 bytes"):
        inputs.read_input(path, "file", 9)


def test_space_files_are_checked_the_same_way(tmp_path) -> None:
    from training.experiments.sweep.space_file import load_space

    for path in (_fifo(tmp_path, "a.yaml"), _zero(tmp_path, "b.yaml")):
        with pytest.raises(UsageError, match="the space file is a"):
            load_space(path)


def _bomb(path, inflated: int) -> None:
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        with archive.open("data", "w", force_zip64=True) as member:
            block = b"\0" * (1 << 20)
            for _ in range(inflated >> 20):
                member.write(block)


def test_a_zip_whose_members_inflate_beyond_the_limit_is_refused(tmp_path) -> None:
    path = tmp_path / "model.zip"
    _bomb(path, 8 << 20)
    assert path.stat().st_size < 100_000
    assert inputs.check_zip(path, "model.zip", 8 << 20) == path
    with pytest.raises(UsageError, match=r"model\.zip's members inflate to 8,388,608 bytes"):
        inputs.check_zip(path, "model.zip", 4 << 20)


def test_a_truncated_zip_is_refused_naming_it(tmp_path) -> None:
    path = tmp_path / "model.zip"
    _bomb(path, 1 << 20)
    path.write_bytes(path.read_bytes()[:-30])
    with pytest.raises(UsageError, match=r"model\.zip: the model\.zip is not a readable zip"):
        inputs.check_zip(path, "model.zip")


def test_a_run_file_replaced_by_a_fifo_is_refused(tmp_path) -> None:
    from policies.learned.manifest import MANIFEST, Manifest, manifest_bytes

    (tmp_path / "policy.json").write_text("{}")
    (tmp_path / MANIFEST).write_bytes(manifest_bytes(tmp_path, ["policy.json"]))
    manifest = Manifest(tmp_path)
    assert manifest.read("policy.json") == b"{}"
    (tmp_path / "policy.json").unlink()
    os.mkfifo(tmp_path / "policy.json")
    with pytest.raises(UsageError, match="policy.json: the run file is a FIFO"):
        manifest.read("policy.json")
    (tmp_path / "policy.json").unlink()
    (tmp_path / "policy.json").write_text("{}  ")
    with pytest.raises(UsageError, match="SHA-256 differs"):
        manifest.read("policy.json")


def test_demonstrations_at_a_fifo_are_refused(tmp_path) -> None:
    from training.learning.demos import Demonstrations

    with pytest.raises(UsageError, match="the demonstrations file is a FIFO"):
        Demonstrations.load(_fifo(tmp_path, "demos.npz"))
