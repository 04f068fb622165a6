"""Episode figures, animations and the atomic writes under them (`training.common.atomic`)."""

from __future__ import annotations

import importlib.util
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mrcap_env.scenario.presets import make_scenario
from training.common import plotting
from training.common.atomic import atomic_path, atomic_write
from training.common.plotting import plot_trajectory, write_animation

HAS_FFMPEG = importlib.util.find_spec("imageio_ffmpeg") is not None


class Boom(RuntimeError):
    """Raised on purpose halfway through a write."""


def episode(name: str = "hw-obstacles", steps: int = 60) -> dict:
    """Keyword arguments of `plot_trajectory` for a made-up slalom in a preset scenario."""
    sc = make_scenario(name)
    start, goal = np.asarray(sc.start), np.asarray(sc.goal)
    t = np.linspace(0.0, 1.0, steps)[:, None]
    centroid = start[:2] + t * (goal[:2] - start[:2]) + [0.0, 0.4] * np.sin(np.pi * t)
    robots = centroid[:, None, :] + sc.formation_offsets[None]
    robots[steps // 2 :, -1] = np.nan  # a robot detached halfway
    return {
        "obstacles": np.asarray(sc.obstacles).reshape(-1, 3),
        "start": start,
        "goal": goal,
        "centroid_xy": centroid,
        "robot_xy": robots,
        "planned_paths": [centroid[k : k + 15] for k in range(0, steps - 15, 15)],
        "safety_radius": sc.planner_system_radius,
        "title": f"{name}: test",
        "metrics": {"success": True, "time_to_goal": 12.345, "contacts": 0, "status": "ok"},
    }


def frames(n: int = 5, size: tuple[int, int] = (48, 64)) -> list[np.ndarray]:
    """`n` distinct (H, W, 3) uint8 frames (a moving bar)."""
    out = []
    for k in range(n):
        frame = np.full((*size, 3), 240, dtype=np.uint8)
        frame[:, 8 * k : 8 * k + 8] = (200, 40, 40)
        out.append(frame)
    return out


def names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def keep_old_file(folder: Path, name: str) -> Path:
    path = folder / name
    path.write_bytes(b"old contents")
    return path


# Figures ---------------------------------------------------------------------------------------


def test_plot_trajectory_writes_a_png(tmp_path: Path) -> None:
    path = plot_trajectory(tmp_path / "new" / "folder" / "run.png", **episode())
    assert path == tmp_path / "new" / "folder" / "run.png"
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert image.width > 400 and image.height > 200
        image.verify()
    assert names(path.parent) == ["run.png"]


def test_plot_trajectory_optional_parts(tmp_path: Path) -> None:
    kwargs = episode("open")
    for key in ("robot_xy", "planned_paths", "safety_radius", "metrics"):
        kwargs.pop(key)
    with Image.open(plot_trajectory(tmp_path / "bare.png", **kwargs)) as image:
        assert image.format == "PNG"


def test_plot_trajectory_failure_keeps_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    old = keep_old_file(tmp_path, "run.png")

    def half_save(self, f, **kwargs):
        f.write(b"\x89PNG half a figure")
        raise Boom

    monkeypatch.setattr(plotting.Figure, "savefig", half_save)
    with pytest.raises(Boom):
        plot_trajectory(old, **episode())
    assert old.read_bytes() == b"old contents"
    assert names(tmp_path) == ["run.png"]


def test_plotting_never_imports_pyplot(tmp_path: Path) -> None:
    """No pyplot means no global backend choice and no figures left open."""
    code = (
        "import sys, numpy as np; from training.common.plotting import plot_trajectory; "
        f"plot_trajectory({str(tmp_path / 'x.png')!r}, obstacles=np.zeros((0, 3)), "
        "start=np.zeros(3), goal=np.ones(3), centroid_xy=np.zeros((2, 2))); "
        "sys.exit('matplotlib.pyplot' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
    assert names(tmp_path) == ["x.png"]


# Animations ------------------------------------------------------------------------------------


def test_write_animation_gif_has_every_frame(tmp_path: Path) -> None:
    given = frames(7)
    path = write_animation(tmp_path / "clips" / "run.gif", given, fps=5)
    with Image.open(path) as image:
        assert image.format == "GIF"
        assert image.n_frames == len(given)
        assert image.size == (given[0].shape[1], given[0].shape[0])
        assert image.info["duration"] == pytest.approx(200, abs=10)
    import imageio.v3 as iio

    back = iio.imread(path, index=None)
    assert back.shape[0] == len(given)
    assert names(path.parent) == ["run.gif"]


def test_write_animation_replaces_an_existing_gif(tmp_path: Path) -> None:
    path = tmp_path / "run.gif"
    write_animation(path, frames(3), fps=10)
    write_animation(path, frames(5), fps=10)
    with Image.open(path) as image:
        assert image.n_frames == 5


def test_write_animation_failure_keeps_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import imageio.v3 as iio

    old = keep_old_file(tmp_path, "run.gif")

    def half_write(uri, *args, **kwargs):
        Path(uri).write_bytes(b"GIF89a half an animation")
        raise Boom

    monkeypatch.setattr(iio, "imwrite", half_write)
    with pytest.raises(Boom):
        write_animation(old, frames(), fps=10)
    assert old.read_bytes() == b"old contents"
    assert names(tmp_path) == ["run.gif"]


@pytest.mark.parametrize(
    ("name", "given", "fps", "match"),
    [
        ("run.avi", frames(), 10, "suffix"),
        ("run.gif", [], 10, "at least one"),
        ("run.gif", frames(), 0, "fps"),
        ("run.gif", [np.zeros((8, 8, 3), dtype=np.float32)], 10, "uint8"),
        ("run.gif", [np.zeros((8, 8), dtype=np.uint8)], 10, "uint8"),
        ("run.gif", [*frames(2), frames(1, (10, 10))[0]], 10, "differs"),
    ],
    ids=["suffix", "empty", "fps", "dtype", "grey", "sizes"],
)
def test_write_animation_rejects_bad_input(tmp_path: Path, name, given, fps, match) -> None:
    with pytest.raises(ValueError, match=match):
        write_animation(tmp_path / name, given, fps=fps)
    assert names(tmp_path) == []


@pytest.mark.skipif(HAS_FFMPEG, reason="imageio-ffmpeg is installed")
def test_write_animation_mp4_without_ffmpeg_says_what_to_install(tmp_path: Path) -> None:
    with pytest.raises(ImportError, match="imageio-ffmpeg"):
        write_animation(tmp_path / "run.mp4", frames(), fps=10)
    assert names(tmp_path) == []


@pytest.mark.skipif(not HAS_FFMPEG, reason="needs imageio-ffmpeg")
def test_write_animation_mp4(tmp_path: Path) -> None:
    path = write_animation(tmp_path / "run.mp4", frames(6), fps=10)
    assert path.stat().st_size > 0
    assert names(tmp_path) == ["run.mp4"]


# Atomic writes ---------------------------------------------------------------------------------


def test_atomic_write_replaces_on_success(tmp_path: Path) -> None:
    path = keep_old_file(tmp_path, "table.csv")
    with atomic_write(path, "w") as f:
        f.write("a,b\n")
        assert path.read_bytes() == b"old contents"  # not visible until the block ends
    assert path.read_text(encoding="utf-8") == "a,b\n"
    assert names(tmp_path) == ["table.csv"]


def test_atomic_write_failure_keeps_the_old_file(tmp_path: Path) -> None:
    path = keep_old_file(tmp_path, "data.bin")
    with pytest.raises(Boom), atomic_write(path) as f:
        f.write(b"half")
        raise Boom
    assert path.read_bytes() == b"old contents"
    assert names(tmp_path) == ["data.bin"]


def test_atomic_write_creates_folders_with_normal_permissions(tmp_path: Path) -> None:
    path = tmp_path / "a" / "b" / "out.txt"
    with atomic_write(path, "w") as f:
        f.write("x")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_atomic_write_rejects_non_write_modes(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="mode"), atomic_write(tmp_path / "x", "ab"):
        pass


def test_atomic_path_renames_on_success_and_cleans_up_on_failure(tmp_path: Path) -> None:
    path = keep_old_file(tmp_path, "clip.gif")
    with pytest.raises(Boom), atomic_path(path) as temp:
        assert temp.parent == tmp_path and temp.suffix == ".gif" and not temp.exists()
        temp.write_bytes(b"half")
        raise Boom
    assert path.read_bytes() == b"old contents"
    assert names(tmp_path) == ["clip.gif"]
    with atomic_path(path, suffix=".tmp.gif") as temp:
        assert temp.name.endswith(".tmp.gif")
        temp.write_bytes(b"new contents")
    assert path.read_bytes() == b"new contents"
    assert names(tmp_path) == ["clip.gif"]


def test_atomic_path_complains_when_nothing_was_written(tmp_path: Path) -> None:
    path = keep_old_file(tmp_path, "clip.gif")
    with pytest.raises(FileNotFoundError, match="nothing was written"), atomic_path(path):
        pass
    assert path.read_bytes() == b"old contents"
