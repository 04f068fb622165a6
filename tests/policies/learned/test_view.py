"""The path frame turns every world-axes 2-vector of the observation, and nothing else."""

from __future__ import annotations

import numpy as np
import pytest

from mrcap_env.observation.layout import OBSTACLE_XY, ObservationLayout
from policies.learned.view import observation_to_path_frame, path_angle


def _world_vectors(layout: ObservationLayout) -> list[tuple[int, int]]:
    """(x, y) columns of each world-axes vector, slice by slice."""
    sl = layout.slices
    pairs = [(sl[name].start, sl[name].start + 1) for name in
             ("payload_to_goal", "payload_heading", "start_to_goal", "start_heading")]  # fmt: skip
    pairs.append((sl["payload_twist"].start, sl["payload_twist"].start + 1))
    pairs += [(i, i + 1) for i in range(sl["robot_heading"].start, sl["robot_heading"].stop, 2)]
    block = sl["obstacles"]
    pairs += [(i + OBSTACLE_XY.start, i + OBSTACLE_XY.start + 1)
              for i in range(block.start, block.stop, 4)]  # fmt: skip
    return pairs


@pytest.mark.parametrize(("robots", "obstacles"), [(4, 0), (4, 6), (2, 1)])
def test_the_path_frame_turns_each_world_vector_by_minus_the_path_bearing(
    robots, obstacles
) -> None:
    layout = ObservationLayout(robots, obstacles)
    obs = np.random.default_rng(robots + obstacles).normal(size=(5, layout.size))
    obs = (3 * obs).astype(np.float32)
    out = observation_to_path_frame(obs, layout)
    assert out.dtype == np.float32 and out.shape == obs.shape
    theta = path_angle(obs, layout)
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    pairs = _world_vectors(layout)
    for x, y in pairs:  # turning the result back by +theta gives the observation
        assert np.allclose(c * out[:, [x]] - s * out[:, [y]], obs[:, [x]], atol=1e-5)
        assert np.allclose(s * out[:, [x]] + c * out[:, [y]], obs[:, [y]], atol=1e-5)
    still = np.setdiff1d(np.arange(layout.size), np.ravel(pairs))
    assert np.array_equal(out[:, still], obs[:, still])
    assert np.allclose(layout.get(out, "start_to_goal")[:, 1], 0.0, atol=1e-5)
    assert np.array_equal(observation_to_path_frame(obs[2], layout), out[2])
