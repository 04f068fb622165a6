"""The fuzzing tier of `make test-all`: Hypothesis draws scenario files, `--set` values and
command lines, and every one must end with exit 0 or 2, exactly one line on stderr for 2, no
traceback, within a bounded time.

The command line runs in-process (`training.cli.main.main`); an interval timer bounds each
example's wall time. The `ci` profile (tests/conftest.py) derandomizes, so every run draws the
same examples; `HYPOTHESIS_PROFILE=explore` draws new ones.
"""

from __future__ import annotations

import json
import math
import signal
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from mrcap_env.scenario.files import KEYS
from training.cli.main import main

pytestmark = pytest.mark.slow

SECONDS = 60.0
"""Most wall time of one command [s]."""

_NUMBERS = st.one_of(
    st.integers(-(10**30), 10**30),
    st.sampled_from(
        [
            0,
            1,
            -1,
            2,
            5,
            10**9,
            10**19,
            2**63,
            1e-300,
            -1e-300,
            1e300,
            5e-324,
            1e17,
            0.5,
            1.5,
            3.0,
            100.0,
            1000.0,
        ]
    ),  # fmt: skip
    st.floats(allow_nan=False, allow_infinity=False, width=64),
)
_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    _NUMBERS,
    st.sampled_from(["", "nan", "inf", "-inf", "square", "ring", "detach", "vicon", "x" * 300]),
    st.text(max_size=8),
)
VALUES = st.recursive(
    _SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(
            st.sampled_from(
                [*KEYS, "count", "time", "robot", "dx", "N", "Ts", "area", "mass", "x"]
            ),
            inner,
            max_size=4,
        ),  # fmt: skip
    ),
    max_leaves=12,
)
"""JSON-like values, hostile at every leaf."""

ROBOT_KEYS = ("count", "formation", "mass", "length", "width", "wheel_radius", "track",
              "max_wheel_speed", "max_wheel_accel")  # fmt: skip
SECTIONS = {
    "robots": st.dictionaries(st.sampled_from(ROBOT_KEYS), VALUES, max_size=3),
    "planner": st.dictionaries(
        st.sampled_from(["N", "Ts", "max_iterations", "mpc", "x"]), VALUES, max_size=2
    ),  # fmt: skip
    "layout": st.one_of(
        st.none(),
        st.dictionaries(
            st.sampled_from(["area", "min_distance", "n_obstacles", "obstacle_radius", "spread"]),
            VALUES,
            max_size=3,
        ),
    ),  # fmt: skip
    "disturbance": st.lists(
        st.dictionaries(
            st.sampled_from(["step", "time", "dx", "dy", "impulse"]), VALUES, max_size=3
        ),
        max_size=3,
    ),  # fmt: skip
}
SCENARIOS = st.fixed_dictionaries(
    {"goal": st.one_of(VALUES, st.just([3.0, 0.0]))},
    optional={
        **{key: VALUES for key in KEYS if key not in SECTIONS and key != "goal"},
        **SECTIONS,
        "checks": st.just("kinematic"),
    },
)
"""Scenario files: every key of the schema possible, each value hostile."""


class _Timeout(Exception):
    """The command ran past `SECONDS`."""


@contextmanager
def _deadline(seconds: float) -> Iterator[None]:
    def expire(signum: int, frame: object) -> None:
        raise _Timeout(f"still running after {seconds:.0f} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _ends_cleanly(argv: list[str], capsys: pytest.CaptureFixture[str]) -> int:
    """Run `mrcap argv` in-process; assert exit 0 or 2, one line on 2, no traceback, in time."""
    began = time.monotonic()
    with _deadline(SECONDS):
        try:
            code = main(argv)
        except SystemExit as exit_:  # argparse's own errors
            code = exit_.code
    elapsed = time.monotonic() - began
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code in (0, 2), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    if code == 2:
        assert len(lines) == 1, (argv, err)
    assert elapsed < SECONDS, (argv, elapsed)
    return code


_SETTINGS = settings(
    max_examples=max(10, settings.default.max_examples * 2),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def _write(data: object, as_json: bool, path) -> None:
    text = json.dumps(data) if as_json else yaml.safe_dump(data)
    path.write_text(text)


@_SETTINGS
@given(data=SCENARIOS, as_json=st.booleans())
def test_generated_scenario_files_validate_cleanly(data, as_json, tmp_path, capsys) -> None:
    path = tmp_path / ("s.json" if as_json else "s.yaml")
    try:
        _write(data, as_json, path)
    except ValueError:  # a float JSON cannot hold: the file is never written
        return
    _ends_cleanly(["scenario", "validate", str(path)], capsys)


@_SETTINGS
@given(data=SCENARIOS)
def test_generated_scenario_files_simulate_cleanly(data, tmp_path, capsys) -> None:
    path = tmp_path / "s.yaml"
    data = {**data, "planner": {"N": 3, "Ts": 2.0}, "checks": "kinematic"}
    _write(data, False, path)
    _ends_cleanly(["simulate", str(path), "--world", "kinematic", "--json",
                   str(tmp_path / "r.json")], capsys)  # fmt: skip


SET_FIELDS = st.sampled_from([
    "start", "goal", "obstacles", "n_robots", "formation", "robot", "payload_size",
    "payload_mass", "friction", "dt", "control_period", "goal_tolerance", "start_jitter",
    "system_radius", "n_obstacle_obs", "events", "layout", "reward", "planner", "noise",
    "checks", "traction", "mass", "length", "wheel_radius", "name", "unknown_field",
])  # fmt: skip


def _set_value(value: object) -> str:
    try:
        return json.dumps(value, allow_nan=False)
    except ValueError:
        return str(value)


@_SETTINGS
@given(field=SET_FIELDS, value=VALUES)
def test_generated_set_overrides_end_cleanly(field, value, tmp_path, capsys) -> None:
    argv = ["evaluate", "--scenario", "tiny", "--policy", "zero", "--episodes", "1", "--quiet",
            "--set", f"{field}={_set_value(value)}", "--set", "time_limit=2",
            "--json", str(tmp_path / "e.json")]  # fmt: skip
    _ends_cleanly(argv, capsys)


TEXT_VALUES = st.one_of(
    st.sampled_from(
        [
            "",
            "0",
            "-1",
            "1",
            "2",
            "1e9",
            "10000000000",
            "nan",
            "inf",
            "1.5",
            "x",
            ",",
            "zero,,zero",
            "zero,zero",
            "fg",
            "[",
            "{}",
            "7" * 400,
        ]
    ),  # fmt: skip
    st.integers(-(10**12), 10**12).map(str),
    st.text(alphabet="0123456789.,-e[]{}:xz", max_size=10),
)
OPTIONS = {
    "scoreboard": ["--episodes", "--seed", "--bootstrap", "--policies", "--gifs", "--batch",
                   "--workers", "--set"],
    "collect": ["--episodes", "--seed", "--noise-std", "--noise-correlation", "--batch",
                "--set"],
    "evaluate": ["--episodes", "--seed", "--policy", "--set", "--mode"],
    "train": ["--timesteps", "--seed", "--n-envs", "--processes", "--hp", "--threads"],
}  # fmt: skip
BASE = {
    "scoreboard": ["--policies", "zero", "--scenario", "tiny", "--episodes", "1",
                   "--reference-policy", "zero", "--quiet"],
    "collect": ["--policy", "zero", "--scenario", "tiny", "--episodes", "1", "--quiet"],
    "evaluate": ["--policy", "zero", "--scenario", "tiny", "--episodes", "1", "--quiet"],
    "train": ["--algo", "bc", "--scenario", "tiny", "--timesteps", "1", "--quiet", "--hp",
              "gradient_steps=1", "--hp", "eval.episodes=1", "--hp", "demo_episodes=1"],
}  # fmt: skip
"""Each command at its smallest, so a valid draw runs in seconds."""


@st.composite
def command_lines(draw: st.DrawFn) -> tuple[str, list[str]]:
    command = draw(st.sampled_from(sorted(OPTIONS)))
    options = draw(st.lists(st.sampled_from(OPTIONS[command]), min_size=1, max_size=2))
    argv: list[str] = []
    for option in options:
        values = draw(st.lists(TEXT_VALUES, min_size=1, max_size=3 if "noise" in option else 1))
        if option in ("--set", "--hp"):
            key = draw(
                st.sampled_from(
                    [
                        "n_robots",
                        "goal",
                        "robot",
                        "gamma",
                        "policy_kwargs.net_arch",
                        "net_arch",
                        "batch_size",
                    ]
                )
            )
            values = [f"{key}={values[0]}"]
        argv += [option, *values]
    return command, argv


@_SETTINGS
@given(case=command_lines())
@example(case=("collect", ["--episodes", "10000000000"]))  # listed 80 GB of seeds
@example(case=("scoreboard", ["--workers", "10000000000"]))  # started that many processes
def test_generated_command_lines_end_cleanly(case, tmp_path, capsys) -> None:
    command, argv = case
    folder = tempfile.mkdtemp(dir=tmp_path)  # one per example: no run folder is reused
    out = ["--out", str(Path(folder) / "out")] if command != "evaluate" else []
    _ends_cleanly([command, *BASE[command], *argv, *out], capsys)


def test_the_deadline_interrupts_a_command() -> None:
    with pytest.raises(_Timeout), _deadline(0.05):
        while True:
            math.sqrt(2.0)
