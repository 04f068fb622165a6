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
    # the page draws on its next animation frame
    clock = "document.querySelector('#clock').textContent === 't = 10.0 s'"
    page.wait_for_function(clock, timeout=WAIT_MS)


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


# --------------------------------------------------------------------------- the workbench

SMALL = {"planner": {"N": 6, "Ts": 4.0}, "time_limit": 300.0}
"""`exp2` with a short plan: an episode of a few hundred control periods."""
LANE = ([0x1F, 0x5F, 0xBF], [0xC2, 0x41, 0x0C])
"""Each lane's colour (robots, path, plot line)."""


def _pixels(locator) -> np.ndarray:
    """The RGB pixels of an element's screenshot, (H, W, 3)."""
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(locator.screenshot())).convert("RGB")).astype(int)


def _near(pixels: np.ndarray, colour, tolerance: int = 40) -> np.ndarray:
    return np.abs(pixels - np.asarray(colour)).sum(axis=-1) < tolerance


def _path_pixels(page, lane: int = 0) -> int:
    """Lane-coloured pixels around the middle of its executed path, away from the team."""
    rows = page.evaluate(f"window.viewer.series[{lane}].map((r) => [r.x, r.y])")
    x, y = rows[len(rows) // 2]
    box = page.locator(f"#world{lane}").bounding_box()
    px, py = page.evaluate(f"([x, y]) => window.viewer.screenPoint({lane}, x, y)", [x, y])
    pixels = _pixels(page.locator(f"#world{lane}"))
    i, j = round(py - box["y"]), round(px - box["x"])
    return int(_near(pixels[max(0, i - 4) : i + 5, max(0, j - 4) : j + 5], LANE[lane]).sum())


@pytest.fixture
def small_page(tmp_path):
    """A page on the short `exp2`, its server and its folder."""
    from training.viewer.server import ViewerServer, create_app
    from training.viewer.session import Session

    srv = ViewerServer(create_app(lambda: Session(make_scenario("exp2", **SMALL), tmp_path)))
    srv.start()
    with browser_page(1400, 1000) as p:
        errors: list[str] = []
        p.on("pageerror", lambda e: errors.append(str(e)))
        p.goto(srv.url)
        p.wait_for_function("window.viewer.lanes.length > 0", timeout=WAIT_MS)
        yield p
        assert errors == []
    srv.stop()


def test_a_result_opened_from_the_command_line_shows_its_path_and_plots(tmp_path) -> None:
    """`mrcap view out.json`: the page gets every row and draws the path; scrubbing works."""
    from training.cli.main import main
    from training.viewer.server import ViewerServer, create_app
    from training.viewer.session import Session

    scenario = make_scenario("exp2", **SMALL)
    Session(scenario, tmp_path).handle({"type": "save", "name": "small.yaml"})
    result = tmp_path / "out.json"
    assert main(["simulate", str(tmp_path / "small.yaml"), "--world", "physics",
                 "--json", str(result)]) == 0  # fmt: skip

    def make_session() -> Session:  # as `mrcap view out.json` makes it
        session = Session(scenario, tmp_path)
        assert session.handle({"type": "replay", "name": "out.json"})[-1]["same"]
        return session

    srv = ViewerServer(create_app(make_session)).start()
    try:
        with browser_page() as page:
            page.goto(srv.url)
            page.wait_for_function("window.viewer.lanes.length > 0", timeout=WAIT_MS)
            page.wait_for_timeout(300)
            count = page.evaluate("window.viewer.lanes[0].count")
            assert count > 100 and page.evaluate("window.viewer.series[0].length") == count
            assert page.evaluate("window.viewer.replayed.same")
            assert _path_pixels(page) > 5
            page.evaluate("(() => { const t = document.querySelector('#timeline'); t.value = 50;"
                          " t.dispatchEvent(new Event('input')); })()")  # fmt: skip
            page.wait_for_function("window.viewer.lanes[0].frame.i === 50", timeout=WAIT_MS)
            page.wait_for_timeout(200)
            shown = _pixels(page.locator("#world0"))
            assert _near(shown, LANE[0]).sum() > 50  # the team and the path so far
    finally:
        srv.stop()


def test_paced_updates_pause_at_once_and_the_plots_tell_the_policies_apart(small_page) -> None:
    page = small_page
    page.fill("#policy1", "mpc-c")
    episode = _episode(page)
    page.click("#apply-policies")
    _wait_new_episode(page, episode)
    page.click("#play")
    page.wait_for_function("window.viewer.lanes[0].frame.t > 5", timeout=WAIT_MS)
    assert page.evaluate("window.viewer.acked") >= page.evaluate("window.viewer.seq") - 2
    assert "real time" in page.text_content("#rtf")
    latency = page.evaluate("""() => new Promise((done) => {
        const started = performance.now();
        document.querySelector('#play').click();
        const check = () => document.querySelector('#play').textContent.includes('play')
            ? done(performance.now() - started) : requestAnimationFrame(check);
        check(); })""")
    assert latency < 1000, latency  # ms; benchmarks/bench_viewer.py measures it under load
    assert not page.evaluate("window.viewer.playing")
    t = page.evaluate("window.viewer.series.map((rows) => rows.map((r) => r.t))")
    assert t[0] == sorted(t[0]) and len(t[0]) == len(set(t[0]))  # every control period once
    assert len(t[0]) == page.evaluate("window.viewer.lanes[0].count")
    plot = _pixels(page.locator("#plot-distance"))
    assert _near(plot, LANE[0]).sum() > 30 and _near(plot, LANE[1]).sum() > 30
    assert page.evaluate("window.viewer.series[1].length") > 1
    page.click("#solver-details summary")
    rows = "document.querySelectorAll('#solver-log tbody tr').length >= 2"
    page.wait_for_function(rows, timeout=WAIT_MS)  # drawn on the next animation frame
    assert "mpc-c" in page.text_content("#solver-log")


def test_zoom_pan_keys_and_help(small_page) -> None:
    page = small_page
    span = "(() => { const v = window.viewer.view; return v.x1 - v.x0; })()"
    fitted = page.evaluate(span)
    box = page.locator("#world0").bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.wheel(0, -400)
    page.wait_for_function(f"{span} < {fitted * 0.9}", timeout=WAIT_MS)
    x0 = page.evaluate("window.viewer.view.x0")
    page.mouse.move(box["x"] + 20, box["y"] + 20)  # empty ground: a pan
    page.mouse.down()
    page.mouse.move(box["x"] + 120, box["y"] + 20, steps=4)
    page.mouse.up()
    assert page.evaluate("window.viewer.view.x0") < x0 - 0.1
    page.keyboard.press("0")
    assert page.evaluate(span) == pytest.approx(fitted)
    page.keyboard.press("-")
    assert page.evaluate(span) > fitted
    page.keyboard.press("?")
    assert page.is_visible("#help") and "play / pause" in page.text_content("#help")
    page.keyboard.press("Escape")
    assert not page.is_visible("#help")
    frames = page.evaluate("window.viewer.frames")
    page.keyboard.press(".")
    page.keyboard.press("ArrowRight")
    page.wait_for_function("window.viewer.lanes[0].frame.i === 2", timeout=WAIT_MS)
    page.keyboard.press("ArrowLeft")
    page.wait_for_function("window.viewer.lanes[0].frame.i === 1", timeout=WAIT_MS)
    page.wait_for_function(f"window.viewer.frames > {frames}", timeout=WAIT_MS)  # drawn
    episode = _episode(page)
    page.keyboard.press("r")
    _wait_new_episode(page, episode)
    assert page.evaluate("window.viewer.lanes[0].frame.i") == 0


def test_typed_poles_undo_and_a_refused_value_reverts(small_page) -> None:
    page = small_page
    episode = _episode(page)
    page.click("#add-pole")
    _wait_new_episode(page, episode)
    episode = _episode(page)
    for field, value in (("#pole0-x", "2.2"), ("#pole0-y", "1.5"), ("#start-x", "0.5")):
        done = _episode(page)
        page.fill(field, value)
        page.press(field, "Enter")
        _wait_new_episode(page, done)
    assert page.evaluate("window.viewer.scene.obstacles[0]")[:2] == [2.2, 1.5]
    assert page.evaluate("window.viewer.scene.start[0]") == 0.5
    page.keyboard.press("u")
    page.wait_for_function("window.viewer.scene.start[0] === 0", timeout=WAIT_MS)
    page.click("#undo")
    page.wait_for_function("window.viewer.scene.obstacles[0][1] !== 1.5", timeout=WAIT_MS)
    page.keyboard.press("Control+z")
    page.wait_for_function("window.viewer.scene.obstacles[0][0] !== 2.2", timeout=WAIT_MS)
    page.keyboard.press("Control+z")
    page.wait_for_function("window.viewer.scene.obstacles.length === 0", timeout=WAIT_MS)
    assert page.is_disabled("#undo")
    page.fill("#param-Ts", "-1")
    page.press("#param-Ts", "Enter")
    page.wait_for_function("document.querySelector('#error').textContent !== ''", timeout=WAIT_MS)
    assert "planner.Ts" in page.text_content("#error")
    assert page.input_value("#param-Ts") == "4"  # the value in use
    assert "bad" in page.get_attribute("#row-Ts", "class")
    assert episode < _episode(page)


def test_push_overlays_and_a_gif(small_page) -> None:
    import base64
    import io

    from PIL import Image

    page = small_page
    page.keyboard.press("g")
    page.click("#step")
    page.select_option("#speed", "5")
    page.click("#play")
    page.wait_for_function("window.viewer.lanes[0].frame.t > 3", timeout=WAIT_MS)
    page.click("#play")
    page.wait_for_function("!window.viewer.playing", timeout=WAIT_MS)
    page.keyboard.press("p")
    payload = page.evaluate("window.viewer.lanes[0].frame.payload")
    x0, y0 = page.evaluate("([x, y]) => window.viewer.screenPoint(0, x, y)", payload[:2])
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move(x0, y0 - 60, steps=4)
    page.mouse.up()
    page.wait_for_function("window.viewer.scene.events.length === 1", timeout=WAIT_MS)
    assert "push (+0.0, +" in page.evaluate("window.viewer.scene.events[0]")
    y = page.evaluate("window.viewer.lanes[0].frame.payload[1]")
    page.click("#step", click_count=1)
    page.keyboard.press("p")
    for _ in range(5):
        page.click("#step")
    page.wait_for_timeout(300)
    assert page.evaluate("window.viewer.lanes[0].frame.payload[1]") > y + 0.01  # pushed up
    page.keyboard.press("f")
    page.keyboard.press("w")
    moving = "Math.max(...window.viewer.lanes[0].frame.wheels.map(Math.abs)) > 2"  # rad/s
    for _ in range(100):
        if page.evaluate(moving):
            break
        page.click("#step")
        page.wait_for_timeout(50)
    assert page.evaluate(moving)
    page.wait_for_timeout(200)
    world = _pixels(page.locator("#world0"))
    assert _near(world, [0xDB, 0x27, 0x77]).sum() > 20  # the joint-force rings
    assert (_near(world, [0x15, 0x80, 0x3D]) | _near(world, [0xA1, 0x62, 0x07])).sum() > 5
    page.wait_for_timeout(300)
    with page.expect_download():
        page.keyboard.press("g")
    data = page.evaluate("""(() => { const b = window.viewer.gif; let s = "";
        for (let i = 0; i < b.length; i += 8192) {
            s += String.fromCharCode.apply(null, b.subarray(i, i + 8192)); }
        return btoa(s); })()""")
    gif = Image.open(io.BytesIO(base64.b64decode(data)))
    assert gif.format == "GIF" and gif.n_frames >= 3
    gif.seek(gif.n_frames - 1)
    last = np.asarray(gif.convert("RGB")).astype(int)
    assert _near(last, [51, 85, 204], 60).sum() > 20  # the lane's robots, in the palette


def test_the_page_fits_1400_px_and_a_bad_frame_leaves_it_connected(small_page) -> None:
    page = small_page
    assert page.evaluate("document.documentElement.scrollWidth <= window.innerWidth")
    right = page.evaluate("document.querySelector('aside').getBoundingClientRect().right")
    units = page.evaluate("[...document.querySelectorAll('#params td:last-child')]"
                          ".map((td) => td.getBoundingClientRect().right)")  # fmt: skip
    assert units and max(units) <= right + 0.5
    assert right <= page.evaluate("window.innerWidth")
    page.evaluate("window.viewer.ws.send(new Uint8Array([1, 2, 3]))")
    page.wait_for_function("window.viewer.errors.length === 1", timeout=WAIT_MS)
    page.evaluate("window.viewer.ws.send('x'.repeat(300000))")
    page.wait_for_function("window.viewer.errors.length === 2", timeout=WAIT_MS)
    assert "binary" in page.evaluate("window.viewer.errors[0]")
    assert "longer than" in page.evaluate("window.viewer.errors[1]")
    page.click("#step")
    page.wait_for_function("window.viewer.lanes[0].frame.i === 1", timeout=WAIT_MS)
    assert page.text_content("#connection") == "connected"
    s = page.evaluate("window.viewer.scene")
    v = page.evaluate("window.viewer.view")
    for x, y, r in s["obstacles"]:
        reach = r + s["safety_radius"]
        assert v["x0"] <= x - reach and x + reach <= v["x1"]
        assert v["y0"] <= y - reach and y + reach <= v["y1"]


def test_a_slider_sets_a_parameter_and_the_typed_field_follows(small_page) -> None:
    page = small_page
    assert page.get_attribute("#slider-sigma_obstacle", "title").endswith("(log scale)")
    assert page.locator("#slider-sigma_state").count() == 0  # no range: typed field only
    episode = _episode(page)
    page.focus("#slider-Ts")  # keyboard reachable
    page.keyboard.press("End")
    assert page.input_value("#param-Ts") == "20"  # the typed field follows at once
    _wait_new_episode(page, episode)
    page.wait_for_function(
        "window.viewer.scene.params.find((r) => r.key === 'Ts').value === 20", timeout=WAIT_MS
    )
    episode = _episode(page)
    page.focus("#slider-sigma_obstacle")
    page.keyboard.press("Home")
    for _ in range(3):
        page.keyboard.press("ArrowRight")  # three steps of a log slider: 1e-3 · 1e4^(3/1000)
    assert page.input_value("#param-sigma_obstacle") == "0.00103"
    page.wait_for_function(
        "window.viewer.scene.params.find((r) => r.key === 'sigma_obstacle').value === 0.00103",
        timeout=WAIT_MS,
    )
    assert page.evaluate("window.viewer.lanes[0].frame.i") == 0  # the arrows did not step
    assert _episode(page) > episode
    page.fill("#param-Ts", "5")  # the typed field moves the slider
    page.press("#param-Ts", "Enter")
    assert page.input_value("#slider-Ts") == str(round((5 - 0.5) / 19.5 * 1000))


def test_a_reference_shape_is_chosen_from_the_page(small_page) -> None:
    page = small_page
    options = page.evaluate(
        "[...document.querySelectorAll('#reference option')].map((o) => o.value)"
    )
    assert {"corridor", "straight", "sine", "circle"} <= set(options)
    episode = _episode(page)
    page.select_option("#reference", "circle")
    page.click("#apply-policies")
    _wait_new_episode(page, episode)
    page.wait_for_function("window.viewer.scene.reference === 'circle'", timeout=WAIT_MS)
