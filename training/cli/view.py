"""`mrcap view [PRESET | SCENARIO_FILE | RESULT_JSON]`: the web viewer and planner workbench.

Starts a local web server (`training.viewer.server`) and prints the page's address; every
page opened gets its own session (`training.viewer.session.Session`). Needs the `viewer`
extra (`pip install -e ".[viewer]"`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from mrcap_env.errors import UsageError
from mrcap_env.inputs import MAX_RUN_JSON_BYTES, read_input
from mrcap_env.scenario.presets import PRESETS
from training.cli import options
from training.experiments.simulate import WORLDS


def port(text: str) -> int:
    """A TCP port from the command line: an integer in [0, 65535] (0 picks a free one)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer port, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{value} is not a port: choose 0 to 65535")
    return value


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add `view` to the `mrcap` parser."""
    p = sub.add_parser("view", help="interactive web viewer and planner workbench")
    p.add_argument("source", nargs="?", default="exp1", metavar="PRESET|FILE|RESULT_JSON",
                   help="a preset, a scenario file, or a --json result of mrcap evaluate / "
                   "simulate to replay [exp1, the paper's slalom]")  # fmt: skip
    p.add_argument("--port", type=port, default=8765, help="port; 0 picks a free one [8765]")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind; other than loopback it warns [127.0.0.1]")  # fmt: skip
    p.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                   help="a further Host name the page may be opened under (e.g. the "
                   "machine's name when --host 0.0.0.0); repeatable")  # fmt: skip
    p.add_argument("--policy", default="fg", help="policy spec, as mrcap evaluate's [fg]")
    p.add_argument("--compare", help="a second policy run side by side on the same layout")
    p.add_argument(
        "--world",
        choices=WORLDS,
        default="physics",
        help="the physics world or the paper's pure kinematic simulation [physics]",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the episode [0]")
    options.add_mode(p)
    options.add_reference(p)
    p.add_argument("--folder", help="the folder the page saves to and replays from [the "
                   "source file's folder, else the current one]")  # fmt: skip
    p.set_defaults(func=view)


def _source(args: argparse.Namespace) -> tuple[Any, str | None, Path]:
    """(scenario, the result file's name to replay or None, folder)."""
    from training.common.scenarios import read_scenario

    path = Path(args.source)
    folder = Path(args.folder) if args.folder else (path.parent if path.is_file() else Path("."))
    if not folder.is_dir():
        raise UsageError(f"--folder {folder}: no such folder")
    if path.is_file() and path.suffix.lower() == ".json":
        try:
            data = json.loads(read_input(path, "result file", MAX_RUN_JSON_BYTES))
        except UsageError:
            raise
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as error:
            raise UsageError(f"{path}: cannot read ({error})") from None
        if isinstance(data, dict) and "policy" in data:
            if path.resolve().parent != folder.resolve():
                raise UsageError(f"{path}: a result to replay must be in --folder {folder}")
            name = data.get("scenario")
            scenario = read_scenario(name if isinstance(name, str) and name in PRESETS
                                     else "exp2")  # fmt: skip
            return scenario, path.name, folder
    return read_scenario(args.source), None, folder


def view(args: argparse.Namespace) -> None:
    """Serve the viewer until interrupted."""
    try:
        from training.viewer.server import ViewerServer, create_app, warn_if_public
        from training.viewer.session import Session, rebase_spec
    except ImportError as error:
        raise UsageError(f"mrcap view needs the viewer extra ({error.name} is missing): "
                         "pip install -e '.[viewer]'") from None  # fmt: skip
    scenario, replay, folder = _source(args)
    # a run folder is named from the current folder here, and must lie inside --folder
    specs = tuple(rebase_spec(s, Path.cwd(), folder) for s in (args.policy, args.compare) if s)

    def make_session() -> Session:
        session = Session(scenario, folder, policies=specs, seed=args.seed, world=args.world,
                          mode=args.mode, reference=args.reference)  # fmt: skip
        if replay is not None:
            for reply in session.handle({"type": "replay", "name": replay}):
                if reply["type"] == "error":
                    session.close()
                    raise UsageError(f"{replay}: {reply['message']}")
        return session

    make_session().close()  # a bad policy, planner value or result fails here, in one line
    warn_if_public(args.host)
    server = ViewerServer(create_app(make_session), host=args.host, port=args.port,
                          allow=args.allow_host).start()  # fmt: skip
    print(f"mrcap view: {server.url} (folder {folder.resolve()}; Ctrl-C stops)", flush=True)
    try:
        while server.thread.is_alive():
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("mrcap view: stopped", file=sys.stderr)
    finally:
        server.stop()
