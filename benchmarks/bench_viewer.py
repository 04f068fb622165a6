"""The viewer under host load: updates drawn per second and the time a pause takes to show.

Serves `exp1` with two policies side by side (`fg` and `mpc-c`, one control period per
update), loads the machine with `--load` busy processes (each stops by itself after the
run's length, and is ended at exit), and drives the page in headless Chromium through
Playwright: it plays for `--seconds`, counting the updates the page draws per wall second
and the sim time per wall second, then clicks pause `--pauses` times and measures, in the
page, the time from the click to the button showing "play" (the server's reply drawn).

Usage: `python benchmarks/bench_viewer.py [--load 2] [--seconds 10] [--pauses 5] [--speed 1]
[--throttle 1] [--json F]`.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from mrcap_env.scenario.presets import make_scenario
from training.viewer.browser import browser_page
from training.viewer.server import ViewerServer, create_app
from training.viewer.session import Session

WAIT_MS = 120_000
BUSY = "import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end:\n    pass\n"
"""A busy process that stops by itself after `seconds`."""

_PAUSE = """() => new Promise((done) => {
    const button = document.querySelector('#play');
    const started = performance.now();
    button.click();
    const check = () => button.textContent.includes('play')
        ? done(performance.now() - started) : requestAnimationFrame(check);
    check(); })"""
_SAMPLE = "[window.viewer.updates, performance.now(), window.viewer.lanes[0].frame.t, " \
    "window.viewer.lanes[0].frame.i]"  # fmt: skip


def busy(n: int, seconds: float) -> list[subprocess.Popen]:
    """`n` processes that each keep one core busy for `seconds`, then exit."""
    code = BUSY.format(seconds=seconds)
    return [subprocess.Popen([sys.executable, "-c", code]) for _ in range(n)]


def measure(load: int, seconds: float, pauses: int, policies: tuple[str, ...],
            speed: int = 1, throttle: float = 1.0) -> dict[str, Any]:  # fmt: skip
    """Play `policies` on `exp1` under `load` busy processes, `speed` control periods per
    update, the page's CPU slowed `throttle` times; the rates and pause times."""
    scenario = make_scenario("exp1")
    with tempfile.TemporaryDirectory() as folder:
        server = ViewerServer(create_app(lambda: Session(scenario, Path(folder),
                                                         policies=policies))).start()  # fmt: skip
        workers = busy(load, seconds + 4.0 * pauses + 30.0)
        try:
            with browser_page() as page:
                if throttle > 1:  # a page starved of CPU, as on a loaded machine
                    cdp = page.context.new_cdp_session(page)
                    cdp.send("Emulation.setCPUThrottlingRate", {"rate": throttle})
                page.goto(server.url)
                page.wait_for_function("window.viewer.lanes.length > 0", timeout=WAIT_MS)
                if speed != 1:
                    page.select_option("#speed", str(speed))
                page.click("#play")
                page.wait_for_timeout(1500)  # warm-up
                first = page.evaluate(_SAMPLE)
                page.wait_for_timeout(1000 * seconds)
                last = page.evaluate(_SAMPLE)
                pause_ms = [page.evaluate(_PAUSE)]
                for _ in range(pauses - 1):
                    page.click("#play")
                    page.wait_for_timeout(1500)
                    pause_ms.append(page.evaluate(_PAUSE))
                connected = page.text_content("#connection") == "connected"
        finally:
            for worker in workers:
                worker.kill()
                worker.wait()
            server.stop()
    updates, wall = last[0] - first[0], (last[1] - first[1]) / 1e3
    frames = last[3] - first[3]
    return {
        "load": load, "policies": list(policies), "speed": speed, "throttle": throttle,
        "seconds": round(wall, 2),
        "updates_per_s": round(updates / wall, 1),
        "sim_s_per_s": round((last[2] - first[2]) / wall, 2),
        "control_periods_per_update": round(frames / max(updates, 1), 2),
        "pause_ms": [round(p) for p in pause_ms], "pause_ms_max": round(max(pause_ms)),
        "connected": connected,
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--load", type=int, default=2, help="busy processes [2]")
    parser.add_argument("--seconds", type=float, default=10.0, help="playing time measured [10]")
    parser.add_argument("--pauses", type=int, default=5, help="pauses timed [5]")
    parser.add_argument("--policies", nargs="+", default=["fg", "mpc-c"])
    parser.add_argument("--speed", type=int, default=1, choices=(1, 2, 5, 10, 20, 50),
                        help="control periods per update [1]")  # fmt: skip
    parser.add_argument("--throttle", type=float, default=1.0,
                        help="slow the page's CPU this many times [1]")  # fmt: skip
    parser.add_argument("--json", help="write the measurement here")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    row = measure(args.load, args.seconds, args.pauses, tuple(args.policies), args.speed,
                  args.throttle)  # fmt: skip
    print(f"{' + '.join(row['policies'])} at x{row['speed']} on exp1, {row['load']} busy "
          f"processes, page CPU /{row['throttle']:g}: "
          f"{row['updates_per_s']} updates/s drawn ({row['control_periods_per_update']} "
          f"control periods each, {row['sim_s_per_s']} sim s per s); pause shown in "
          f"{row['pause_ms']} ms (max {row['pause_ms_max']}); socket "
          f"{'open' if row['connected'] else 'CLOSED'}; "
          f"{time.perf_counter() - started:.0f} s in all")  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(row, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
