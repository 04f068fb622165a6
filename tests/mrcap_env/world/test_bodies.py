"""Body values read and written in NumPy gathers equal Pymunk's getters and setters."""

from __future__ import annotations

import numpy as np
import pymunk
import pytest

from mrcap_env.world import bodies
from mrcap_env.world.bodies import FIELDS, BodyMemory


def _space(n: int, seed: int = 0) -> tuple[pymunk.Space, list[pymunk.Body], list[pymunk.Body]]:
    """n dynamic boxes, each dragged by a kinematic body through a pivot joint."""
    rng = np.random.default_rng(seed)
    space = pymunk.Space()
    dynamic, kinematic = [], []
    for i in range(n):
        body = pymunk.Body(1.0, 0.1)
        body.position = (10.0 * i, 0.0)
        body.angle = float(rng.uniform(-3, 3))
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        control.position = body.position
        control.velocity = tuple(rng.normal(size=2))
        control.angular_velocity = float(rng.normal())
        joint = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
        space.add(body, pymunk.Poly.create_box(body, (0.3, 0.2)), control, joint)
        dynamic.append(body)
        kinematic.append(control)
    return space, dynamic, kinematic


def _getters(bodies_: list[pymunk.Body]) -> np.ndarray:
    return np.array(
        [(*b.position, b.angle, *b.velocity, b.angular_velocity) for b in bodies_]
    ).reshape(-1, len(FIELDS))


def test_reads_equal_the_getters_to_the_last_bit() -> None:
    space, dynamic, kinematic = _space(40)
    robots, controls = BodyMemory(dynamic), BodyMemory(kinematic, writable=True)
    assert bodies.OFFSETS is not None and robots.fast and controls.fast
    for _ in range(10):
        space.step(0.01)
        assert np.array_equal(robots.read(), _getters(dynamic))
        assert np.array_equal(robots.read_angle(), [b.angle for b in dynamic])
        assert np.array_equal(controls.read(), _getters(kinematic))
    assert robots.fast and controls.fast


def _set_velocity(body: pymunk.Body, vx: float, vy: float, omega: float) -> None:
    body.velocity, body.angular_velocity = (vx, vy), omega


def _add_force(body: pymunk.Body, fx: float, fy: float, torque: float) -> None:
    body.force = (body.force[0] + fx, body.force[1] + fy)
    body.torque = body.torque + torque


@pytest.mark.parametrize(
    ("writable", "kinematic", "setter"),
    [(True, True, _set_velocity), ("force", False, _add_force)],
)
def test_writes_equal_the_setters(writable, kinematic: bool, setter) -> None:
    """Five steps, each written through the accessor in one space and through Pymunk's setters
    in a twin space: the two spaces stay equal, bit for bit."""
    space, twin_space = _space(30), _space(30)
    written, twin = space[2 if kinematic else 1], twin_space[2 if kinematic else 1]
    memory = BodyMemory(written, writable=writable)
    values = np.random.default_rng(1).normal(size=(30, 3))
    write = memory.write_velocity if kinematic else memory.add_force
    for _ in range(5):
        write(values)
        for body, row in zip(twin, values.tolist(), strict=True):
            setter(body, *row)
        space[0].step(0.01)
        twin_space[0].step(0.01)
        assert np.array_equal(
            _getters(space[1] + space[2]), _getters(twin_space[1] + twin_space[2])
        )
    assert memory.fast


def test_only_kinematic_velocities_and_dynamic_forces_are_written() -> None:
    space, dynamic, kinematic = _space(2)
    with pytest.raises(ValueError, match="kinematic"):
        BodyMemory(dynamic, writable=True)
    with pytest.raises(ValueError, match="dynamic"):
        BodyMemory(kinematic, writable="force")
    space.sleep_time_threshold = 1.0
    with pytest.raises(ValueError, match="never sleeps"):
        BodyMemory(dynamic, writable="force")
    with pytest.raises(RuntimeError, match="does not write velocities"):
        BodyMemory(dynamic).write_velocity(np.zeros((2, 3)))
    with pytest.raises(RuntimeError, match="does not write forces"):
        BodyMemory(kinematic, writable=True).add_force(np.zeros((2, 3)))


def test_a_wrong_layout_falls_back_to_pymunk_before_any_write(monkeypatch) -> None:
    wrong = {name: offset + 8 for name, offset in bodies.OFFSETS.items()}
    monkeypatch.setattr(bodies, "OFFSETS", wrong)
    space, dynamic, kinematic = _space(5)
    space.step(0.01)
    with pytest.warns(RuntimeWarning, match="one body at a time"):
        robots = BodyMemory(dynamic)
    assert not robots.fast and np.array_equal(robots.read(), _getters(dynamic))
    before = [(b.force, b.torque) for b in kinematic]
    with pytest.warns(RuntimeWarning, match="one body at a time"):
        controls = BodyMemory(kinematic, writable=True)
    velocity = np.arange(15.0).reshape(5, 3)
    controls.write_velocity(velocity)
    assert not controls.fast and np.array_equal(_getters(kinematic)[:, 3:], velocity)
    assert [(b.force, b.torque) for b in kinematic] == before  # nothing written astray
    with pytest.warns(RuntimeWarning, match="one body at a time"):
        pushed = BodyMemory(dynamic, writable="force")
    pushed.add_force(velocity)
    assert [(*b.force, b.torque) for b in dynamic] == [tuple(row) for row in velocity]


def test_replaced_rows_read_the_new_bodies() -> None:
    space, dynamic, _ = _space(6)
    _, others, _ = _space(3, seed=2)
    reader = BodyMemory(dynamic)
    reader.replace([1, 4, 5], others)
    expected = [dynamic[0], others[0], dynamic[2], dynamic[3], others[1], others[2]]
    assert reader.fast and np.array_equal(reader.read(), _getters(expected))


def test_no_probe_means_pymunk_from_the_start(monkeypatch) -> None:
    monkeypatch.setattr(bodies, "OFFSETS", None)
    _, dynamic, _ = _space(3)
    reader = BodyMemory(dynamic)
    assert not reader.fast and np.array_equal(reader.read(), _getters(dynamic))
    assert BodyMemory([]).read().shape == (0, len(FIELDS))
