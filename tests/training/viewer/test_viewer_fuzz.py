"""The fuzzing tier over viewer messages: any message gets replies, errors in one line, and the
session keeps stepping."""

from __future__ import annotations

import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrcap_env.scenario.presets import make_scenario
from training.viewer.session import Session

TYPES = ["hello", "step", "play", "pause", "speed", "reset", "seek", "edit", "param",
         "policies", "world", "disturb", "fail", "save", "replay", "files", "undo", "ack",
         "impulse", "stpe", ""]  # fmt: skip
KEYS = ["count", "value", "key", "goal", "start", "robots", "formation", "obstacles", "specs",
        "name", "robot", "dx", "dy", "speed", "frame", "seq", "world", "i", "mode"]  # fmt: skip
LEAVES = (st.none() | st.booleans() | st.integers(-(10**30), 10**30)
          | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=30))  # fmt: skip
VALUES = st.recursive(
    LEAVES,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
MESSAGES = st.one_of(
    st.fixed_dictionaries(
        {"type": st.sampled_from(TYPES)}, optional={k: VALUES for k in KEYS}
    ),  # fmt: skip
    VALUES,
    st.text(max_size=200),
)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    s = Session(make_scenario("tiny"), tmp_path_factory.mktemp("viewer"))
    yield s
    s.close()


@settings(max_examples=settings.default.max_examples * 4)
@given(message=MESSAGES)
def test_any_message_gets_replies_and_the_session_lives_on(session, message) -> None:
    started = time.perf_counter()
    replies = session.handle(message)
    assert time.perf_counter() - started < 30.0
    assert isinstance(replies, list)
    for reply in replies:
        assert isinstance(reply, dict) and isinstance(reply.get("type"), str)
        if reply["type"] == "error":
            assert "\n" not in reply["message"] and reply["message"]
    session.handle({"type": "pause"})
    step = session.handle({"type": "step"})
    assert not [r for r in step if r["type"] == "error"], step
