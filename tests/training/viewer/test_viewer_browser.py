"""The viewer in a real browser: headless system Chromium driven by Playwright.

Skipped, with how to get one, where no browser is installed.
"""

from __future__ import annotations

import json
import urllib.request

import numpy as np
import pytest

from training.viewer.browser import browser_page, missing

pytestmark = pytest.mark.skipif(missing() is not None, reason=str(missing()))

from mrcap_env.scenario.presets import make_scenario  # noqa: E402

WAIT_MS = 120_000
"""Upper bound of any wait for the page [ms]."""


@pytest.fixture
def server(tmp_path):
    from training.viewer.server import ViewerServer, create_app
    from training.viewer.session import Session

    app = create_app(lambda: Session(make_scenario("exp2"), tmp_path))
    srv = ViewerServer(app).start()
    yield srv
    srv.stop()


@pytest.fixture
def page(server):
    with browser_page() as p:
        errors: list[str] = []
        p.on("pageerror", lambda e: errors.append(str(e)))
        p.goto(server.url)
        p.wait_for_function("window.viewer.lanes.length > 0", timeout=WAIT_MS)
        yield p
        assert errors == []


def _sessions(server) -> int:
    with urllib.request.urlopen(f"{server.url}status", timeout=10) as response:
        return json.loads(response.read())["sessions"]


def _plan(page) -> np.ndarray:
    return np.asarray(page.evaluate("window.viewer.lanes[0].frame.plan"))


def _drag(page, start: tuple[float, float], end: tuple[float, float]) -> None:
    x0, y0 = page.evaluate("([x, y]) => window.viewer.screenPoint(0, x, y)", list(start))
    x1, y1 = page.evaluate("([x, y]) => window.viewer.screenPoint(0, x, y)", list(end))
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move((x0 + x1) / 2, (y0 + y1) / 2, steps=5)
    page.mouse.move(x1, y1, steps=5)
    page.mouse.up()


def _episode(page) -> int:
    return page.evaluate("window.viewer.episode")


def _wait_new_episode(page, episode: int) -> None:
    """Wait until the page has the scene and the first frames of an episode after `episode`."""
    page.wait_for_function(
        f"window.viewer.episode > {episode} && window.viewer.lanes.length > 0", timeout=WAIT_MS
    )


def test_fg_reaches_the_goal_a_pole_changes_the_plan_a_bad_value_is_shown(
    page, server, tmp_path
) -> None:
    page.select_option("#speed", "50")
    page.click("#play")
    page.wait_for_function(
        "document.querySelector('#status0').textContent.startsWith('success')", timeout=WAIT_MS
    )
    assert page.evaluate("window.viewer.series[0].length") > 1000  # every control period plotted

    episode = _episode(page)
    page.click("#add-pole")
    _wait_new_episode(page, episode)
    before = _plan(page)
    pole = page.evaluate("window.viewer.scene.obstacles[0]")
    target = before[len(before) // 2]
    episode = _episode(page)
    _drag(page, (pole[0], pole[1]), (target[0], target[1]))
    _wait_new_episode(page, episode)
    moved = page.evaluate("window.viewer.scene.obstacles[0]")
    assert np.hypot(moved[0] - target[0], moved[1] - target[1]) < 0.1
    after = _plan(page)
    assert after.shape == before.shape and np.abs(after - before).max() > 0.3

    page.fill("#param-N", "-3")
    page.press("#param-N", "Enter")
    page.wait_for_function("document.querySelector('#error').textContent !== ''", timeout=WAIT_MS)
    assert page.text_content("#error") == "planner.N must be a positive int, got -3"
    assert "bad" in page.get_attribute("#row-N", "class")
    frames = page.evaluate("window.viewer.frames")
    page.click("#step")
    page.wait_for_function(f"window.viewer.frames > {frames}", timeout=WAIT_MS)
    assert page.evaluate("window.viewer.lanes[0].frame.i") == 1
    assert _sessions(server) == 1

    shot = tmp_path / "viewer.png"
    page.screenshot(path=str(shot))
    from PIL import Image

    pixels = np.asarray(Image.open(shot).convert("RGB")).reshape(-1, 3).astype(int)
    plan_purple = np.abs(pixels - [0x93, 0x33, 0xEA]).sum(axis=1) < 40
    lane_blue = np.abs(pixels - [0x1F, 0x5F, 0xBF]).sum(axis=1) < 40
    assert plan_purple.sum() > 50 and lane_blue.sum() > 50  # the plan and the robots drawn


def test_two_policies_run_side_by_side(page) -> None:
    page.fill("#policy1", "mpc-c")
    episode = _episode(page)
    page.click("#apply-policies")
    _wait_new_episode(page, episode)
    assert page.locator("canvas[id^=world]").count() == 2
    page.select_option("#speed", "50")
    page.click("#play")
    done = "window.viewer.lanes.every((l) => l.frame.status !== 'running')"
    page.wait_for_function(done, timeout=WAIT_MS)
    names = page.evaluate("window.viewer.lanes.map((l) => l.policy)")
    assert names == ["fg", "mpc-c"]
    assert page.text_content("#status0").startswith("success")
    # scrub back: the timeline shows an earlier frame of both lanes and its path
    page.evaluate("(() => { const t = document.querySelector('#timeline'); t.value = 100;"
                  " t.dispatchEvent(new Event('input')); })()")  # fmt: skip
    page.wait_for_function("window.viewer.lanes[0].frame.i === 100", timeout=WAIT_MS)
    assert page.evaluate("window.viewer.lanes[1].frame.i") == 100
    assert page.text_content("#clock") == "t = 10.0 s"


def test_save_then_replay_from_the_page(page, tmp_path) -> None:
    page.fill("#save-name", "from-page.yaml")
    page.click("#save")
    page.wait_for_function("document.querySelector('#notice').textContent.startsWith('saved')",
                           timeout=WAIT_MS)  # fmt: skip
    assert (tmp_path / "from-page.yaml").is_file()
    from training.cli.main import main

    result = tmp_path / "run.json"
    path = str(tmp_path / "from-page.yaml")
    assert main(["simulate", path, "--world", "kinematic", "--json", str(result)]) == 0
    page.click("#save")  # refreshes the file list
    page.wait_for_function("document.querySelector('#replay-name').options.length > 0",
                           timeout=WAIT_MS)  # fmt: skip
    page.select_option("#replay-name", "run.json")
    page.click("#replay")
    page.wait_for_function("window.viewer.replayed !== null", timeout=WAIT_MS)
    assert page.evaluate("window.viewer.replayed.same")
    assert "matches the record" in page.text_content("#replay-result")


def test_pages_get_their_own_sessions_and_closing_one_frees_it(server) -> None:
    with browser_page() as first:
        first.goto(server.url)
        first.wait_for_function("window.viewer.lanes.length > 0", timeout=WAIT_MS)
        second = first.context.browser.new_page()
        second.goto(server.url)
        second.wait_for_function("window.viewer.lanes.length > 0", timeout=WAIT_MS)
        second.click("#step")
        second.wait_for_function("window.viewer.lanes[0].frame.i === 1", timeout=WAIT_MS)
        assert first.evaluate("window.viewer.lanes[0].frame.i") == 0
        assert _sessions(server) == 2
        second.close()
        first.wait_for_timeout(200)
        for _ in range(100):
            if _sessions(server) == 1:
                break
            first.wait_for_timeout(100)
        assert _sessions(server) == 1
