"""The one "did you mean" hint, and the user-error type."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.scenario.files import ScenarioFileError
from mrcap_env.scenario.presets import make_scenario

ROOT = Path(__file__).resolve().parents[2]


def test_suggests_the_closest_name() -> None:
    assert did_you_mean("obstacle", ["start", "obstacles"]) == "; did you mean 'obstacles'?"


def test_ignores_case_and_keeps_the_known_spelling() -> None:
    assert did_you_mean("ts", ["N", "Ts", "sigma_state"]) == "; did you mean 'Ts'?"


def test_lists_the_known_names_when_none_is_close() -> None:
    assert did_you_mean("zzz", ["a", "b"]) == "; known: 'a', 'b'"


def test_lists_them_after_a_suggestion_on_request() -> None:
    hint = did_you_mean("exp3", ["exp1", "open"], list_known=True)
    assert hint == "; did you mean 'exp1'? (known: 'exp1', 'open')"


def test_user_errors_are_value_errors() -> None:
    assert issubclass(UsageError, ValueError) and issubclass(ScenarioFileError, UsageError)
    with pytest.raises(UsageError, match=r"unknown scenario 'exp3'; did you mean 'exp\d'\?"):
        make_scenario("exp3")


def test_every_unknown_name_message_uses_the_one_hint() -> None:
    """No module but `mrcap_env.errors` words a suggestion itself."""
    writers = [
        path.relative_to(ROOT).as_posix()
        for package in ("mrcap_env", "policies", "training")
        for path in (ROOT / package).rglob("*.py")
        if re.search(r"did you mean|get_close_matches", path.read_text(encoding="utf-8"))
    ]
    assert writers == ["mrcap_env/errors.py"]
