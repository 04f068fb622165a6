"""The viewer measured in a real browser: its update rate, and the screenshot of the docs.

    python -m training.viewer.measure rate --robots 4 128 --seconds 5
    python -m training.viewer.measure screenshot docs/viewer.png

`rate` plays the `fg` expert on `exp1` with each team size (one control period per update)
and counts the ``frames`` updates the page receives per second of wall time, after a warm-up;
`screenshot` plays `fg` beside `mpc-c` on `exp1` and saves the page.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

from tqdm import tqdm

from mrcap_env.errors import UsageError
from mrcap_env.scenario.config import Scenario
from mrcap_env.scenario.presets import make_scenario
from training.common.atomic import atomic_path, regular_target
from training.viewer.browser import browser_page
from training.viewer.server import ViewerServer, create_app
from training.viewer.session import Session

WAIT_MS = 120_000


def team(n_robots: int) -> Scenario:
    """`exp1` with `n_robots` robots (its square formation for 4, a grid for more)."""
    if n_robots == make_scenario("exp1").n_robots:
        return make_scenario("exp1")
    return make_scenario("exp1", n_robots=n_robots, formation="grid")


def _serve(scenario: Scenario, folder: Path, **kwargs: Any) -> ViewerServer:
    return ViewerServer(create_app(lambda: Session(scenario, folder, **kwargs))).start()


def update_rate(n_robots: int, seconds: float = 5.0, warmup: float = 1.0) -> dict[str, Any]:
    """Updates per second the page receives while `fg` plays `exp1` with `n_robots` robots.

    Returns:
        ``robots``, ``updates_per_s`` (new states drawn per wall second), ``updates``,
        ``seconds`` and ``sim_time_s`` covered.
    """
    with tempfile.TemporaryDirectory() as folder:
        server = _serve(team(n_robots), Path(folder))
        try:
            with browser_page() as page:
                page.goto(server.url)
                page.wait_for_function("window.viewer.lanes.length > 0", timeout=WAIT_MS)
                page.click("#play")
                page.wait_for_timeout(1000 * warmup)
                first = page.evaluate("[window.viewer.updates, performance.now(), "
                                      "window.viewer.lanes[0].frame.t]")  # fmt: skip
                page.wait_for_timeout(1000 * seconds)
                last = page.evaluate("[window.viewer.updates, performance.now(), "
                                     "window.viewer.lanes[0].frame.t]")  # fmt: skip
        finally:
            server.stop()
    updates, wall = last[0] - first[0], (last[1] - first[1]) / 1e3
    return {"robots": n_robots, "updates_per_s": round(updates / wall, 1), "updates": updates,
            "seconds": round(wall, 2), "sim_time_s": round(last[2] - first[2], 2)}  # fmt: skip


def screenshot(path: str | Path) -> Path:
    """Play `fg` beside `mpc-c` on `exp1` part of the way and save the page as a PNG."""
    path = Path(path)
    with tempfile.TemporaryDirectory() as folder:
        server = _serve(make_scenario("exp1"), Path(folder), policies=("fg", "mpc-c"))
        try:
            with browser_page(1500, 1000) as page:
                page.goto(server.url)
                page.wait_for_function("window.viewer.lanes.length > 0", timeout=WAIT_MS)
                page.select_option("#speed", "10")
                page.click("#play")
                page.wait_for_function("window.viewer.lanes[0].frame.t > 100", timeout=WAIT_MS)
                page.click("#play")
                page.wait_for_function("!window.viewer.playing", timeout=WAIT_MS)
                with atomic_path(path) as temp:
                    page.screenshot(path=str(temp))
        finally:
            server.stop()
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.viewer.measure")
    sub = parser.add_subparsers(dest="what", required=True)
    rate = sub.add_parser("rate", help="updates per second the page receives")
    rate.add_argument("--robots", type=int, nargs="+", default=[4, 128])
    rate.add_argument("--seconds", type=float, default=5.0)
    rate.add_argument("--json", help="write the measurements here")
    shot = sub.add_parser("screenshot", help="save the page as a PNG")
    shot.add_argument("path")
    args = parser.parse_args(argv)
    target = args.path if args.what == "screenshot" else args.json
    try:  # a link, FIFO or device is refused before the measurement, not after it
        if target:
            regular_target(target)
    except UsageError as error:
        parser.error(str(error))
    if args.what == "screenshot":
        print(f"wrote {screenshot(args.path)}")
        return 0
    rows = [update_rate(n, args.seconds) for n in tqdm(args.robots, desc="teams", unit="team")]
    for row in rows:
        print(
            f"{row['robots']:4d} robots: {row['updates_per_s']:6.1f} updates/s "
            f"({row['updates']} in {row['seconds']} s, {row['sim_time_s']} s of sim time)"
        )
    if args.json:
        from training.common.jsonio import write_json

        write_json(args.json, {"rates": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["screenshot", "team", "update_rate"]
