"""The one JSON writer: plain data, strict JSON, atomic."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from training.common.jsonio import plain, write_json


def test_plain_makes_python_types() -> None:
    data = {"a": (1, np.float32(0.5)), "b": [np.int64(3), np.bool_(True)], np.int64(7): "k"}
    out = plain(data)
    assert out == {"a": [1, 0.5], "b": [3, True], 7: "k"}
    assert type(out["a"][1]) is float and type(out["b"][0]) is int and type(out["b"][1]) is bool
    assert math.isnan(plain(float("nan"))) and plain(np.inf) == math.inf


def test_strict_turns_non_finite_numbers_into_null() -> None:
    assert plain([np.nan, math.inf, np.float64(-np.inf), 1.0], strict=True) == [None] * 3 + [1.0]


def test_write_json_is_strict_and_leaves_no_temporary(tmp_path) -> None:
    path = tmp_path / "sub" / "r.json"
    write_json(path, {"x": np.float64(np.nan), "y": (np.int32(2),)})

    def refuse(name: str) -> None:
        raise AssertionError(f"non-strict JSON: {name}")

    assert json.loads(path.read_text(), parse_constant=refuse) == {"x": None, "y": [2]}
    assert [p.name for p in path.parent.iterdir()] == ["r.json"]


def test_a_failed_write_keeps_the_old_file(tmp_path) -> None:
    path = tmp_path / "r.json"
    write_json(path, {"old": 1})
    with pytest.raises(TypeError):
        write_json(path, {"new": object()})
    assert json.loads(path.read_text()) == {"old": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]
