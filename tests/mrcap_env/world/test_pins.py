"""Pin impulses read in one gather equal Chipmunk's getter, and a wrong layout falls back."""

from __future__ import annotations

import numpy as np
import pymunk
import pytest
from pymunk._chipmunk_cffi import lib

from mrcap_env.world import pins
from mrcap_env.world.pins import PinImpulses


def _pinned_pairs(n: int, seed: int = 0) -> tuple[pymunk.Space, list[pymunk.PivotJoint]]:
    rng = np.random.default_rng(seed)
    space = pymunk.Space()
    joints = []
    for i in range(n):
        a, b = pymunk.Body(1.0, 1.0), pymunk.Body(2.0, 1.0)
        a.position, b.position = (10.0 * i, 0.0), (10.0 * i + 1.0, 0.0)
        a.velocity, b.velocity = tuple(rng.normal(size=2)), tuple(rng.normal(size=2))
        joint = pymunk.PivotJoint(a, b, (10.0 * i + 0.5, 0.0))
        space.add(a, b, joint)
        joints.append(joint)
    return space, joints


def _getter(joints: list[pymunk.PivotJoint]) -> np.ndarray:
    return np.array([lib.cpConstraintGetImpulse(j._constraint) for j in joints])


def test_the_gather_equals_the_getter_to_the_last_bit() -> None:
    space, joints = _pinned_pairs(50)
    reader = PinImpulses([j._constraint for j in joints])
    assert reader.fast and len(reader) == 50
    assert not reader.read().any()  # no step yet
    for _ in range(20):
        space.step(0.02)
        values = reader.read()
        assert values.any() and np.array_equal(values, _getter(joints))
    assert reader.fast


def test_a_wrong_layout_falls_back_to_the_getter(monkeypatch) -> None:
    monkeypatch.setattr(pins, "PIVOT_IMPULSE_OFFSET", pins.PIVOT_IMPULSE_OFFSET + 16)
    space, joints = _pinned_pairs(5)
    reader = PinImpulses([j._constraint for j in joints])
    space.step(0.02)
    with pytest.warns(RuntimeWarning, match="one call per joint"):
        values = reader.read()
    assert not reader.fast and np.array_equal(values, _getter(joints))
    space.step(0.02)
    assert np.array_equal(reader.read(), _getter(joints))


def test_no_pins_read_as_empty() -> None:
    reader = PinImpulses([])
    assert len(reader) == 0 and reader.read().shape == (0,)


def test_replaced_pins_are_read_and_checked() -> None:
    space, joints = _pinned_pairs(6)
    other_space, others = _pinned_pairs(2, seed=3)
    reader = PinImpulses([j._constraint for j in joints])
    reader.replace([2, 5], [j._constraint for j in others])
    expected = [*joints[:2], others[0], *joints[3:5], others[1]]
    for _ in range(5):
        space.step(0.02)
        other_space.step(0.02)
        assert np.array_equal(reader.read(), _getter(expected))
    assert reader.fast and not reader._unchecked.any()
