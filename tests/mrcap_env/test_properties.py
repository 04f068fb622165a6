"""Property-based checks over generated scenarios and actions."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcap_env import make_scenario
from mrcap_env.envs.transport import TransportEnv
from policies.expert import PlannerExpert

SETTINGS = settings(max_examples=settings.default.max_examples // 2)  # physics episodes


@st.composite
def scenarios(draw):
    n = draw(st.integers(1, 8))
    heading = draw(st.floats(-np.pi, np.pi))
    goal = (draw(st.floats(-6, 6)), draw(st.floats(-6, 6)), 0.0)
    formation = draw(st.sampled_from(["square", "ring", "grid"]))
    return make_scenario(
        "open",
        n_robots=n,
        formation=formation,
        start=(0.0, 0.0, heading),
        goal=goal,
        time_limit=20.0,
    )


@SETTINGS
@given(
    scenario=scenarios(),
    seed=st.integers(0, 2**16),
    actions=st.lists(st.floats(-3, 3, allow_nan=False), min_size=8, max_size=8),
)
def test_valid_actions_never_raise_and_outputs_stay_finite(scenario, seed, actions) -> None:
    env = TransportEnv(scenario)
    obs, _ = env.reset(seed=seed)
    size = env.action_space.shape[0]
    for k in range(15):
        action = np.resize(np.asarray(actions, dtype=np.float32), size) * (k % 3 - 1)
        obs, reward, *_, info = env.step(action)
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        assert env.observation_space.contains(obs)


@SETTINGS
@given(seed=st.integers(0, 2**16), mode=st.sampled_from(["paper", "continuous"]))
def test_expert_never_raises_on_random_layouts(seed, mode) -> None:
    scenario = make_scenario("random", time_limit=20.0)
    env = TransportEnv(scenario)
    expert = PlannerExpert(scenario, mode=mode)
    obs, _ = env.reset(seed=seed)
    for _ in range(60):
        action = expert(obs)
        assert env.action_space.contains(action)
        obs, *_ = env.step(action)
