"""A viewer session: one layout, one or two policies side by side, and the page's messages.

The page sends JSON messages (`handle`); every one is validated here and answered with a
list of replies, an ``error`` reply for anything malformed, unknown or invalid, so that
no message can end the session. Layout and planner edits go through the scenario-file code
(`scenario_from_dict`, `check_planner`), so the page accepts exactly what a scenario file
accepts, with the same one-line messages. Files are read and written only inside the
session's folder, by plain file names.

| message `type` | fields | does |
|---|---|---|
| `hello` | | replies `scene` and `frames` (with the whole history: every row and the path) |
| `step` | `count` (1..1000) | advances every lane `count` control periods |
| `play` / `pause` | | starts / stops `advance` (the server calls it while playing) |
| `undo` | | back to the layout, team, parameters, policies and world before the latest change |
| `speed` | `value` (1..100) | control periods per update while playing |
| `reset` | `seed` (optional) | restarts the episode |
| `seek` | `index` | replies the frames at `index` with the paths up to it |
| `edit` | any of `start`, `goal` ([x, y] [m]), `obstacles` ([[x, y, r], ...] [m]), `robots` (count), `formation` (name) | a new layout |
| `param` | `key` (e.g. `N`, `mpc.w_state`), `value` (a number, list, text, or null for the default) | a new planner parameter |
| `policies` | `specs` (one or two `--policy` names) | which policies run side by side |
| `world` | `value` (`physics` or `kinematic`), optional `mode`, `reference` | which world runs |
| `disturb` | `dx`, `dy` [m], `impulse` ([N s, N s]) | shifts / pushes the team now (a push: physics world only) |
| `fail` | `robot` (index), `mode` (`detach` or `unpowered`) | fails a robot now |
| `save` | `name` (a file name ending .yaml, .yml or .json) | writes the layout as a scenario file |
| `replay` | `name` (a `--json` result of `mrcap evaluate` or `mrcap simulate`), `episode` | re-runs that episode |
| `files` | | lists the folder's scenario and result files |
| `ack` | `seq` | the page drew the ``frames`` update `seq` (read by the server's pacing) |
"""  # noqa: E501

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.scenario import formations
from mrcap_env.scenario.config import Disturbance, RobotFailure, Scenario
from mrcap_env.scenario.files import (
    SUFFIXES,
    StepDisturbance,
    dump_scenario,
    plan_step_time,
    scenario_from_dict,
    scenario_to_dict,
)
from mrcap_env.scenario.presets import PRESETS, make_scenario
from policies.catalog import names as policy_names
from policies.expert import REFERENCES
from policies.planning.factory import PLANNERS
from policies.planning.params import MPC_SECTION
from training.common.atomic import atomic_write
from training.common.scenarios import read_scenario
from training.viewer import params as parameters
from training.viewer.lanes import LANES, path_of

MAX_LANES = 2
MAX_STEP = 1000
MAX_SPEED = 100
MAX_OBSTACLES = 200
MAX_ROBOTS = 256
REPLAY_STEPS = 100_000
"""Bound on the control periods a replay runs (the episode's own time limit ends it first)."""
PLOT_KEYS = ("t", "distance", "formation_error", "peak_force", "solve_ms")
"""Frame keys of the plots, the first columns of a ``frames`` update's `rows`."""
ROW_KEYS = (*PLOT_KEYS, "x", "y", "iterations", "cost", "solver_status")
"""Columns of a ``frames`` update's `rows`, one row per frame (since the last update, or
from the first with `history`): the plots' keys, the payload's x, y [m] (the executed path)
and a replan's solver record (null where no replan ran)."""
UNDOABLE = ("edit", "param", "policies", "world", "reset", "replay")
"""Messages whose change `undo` takes back."""
MAX_UNDO = 50
_FILE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,120}$")


class MessageError(UsageError):
    """A message the session cannot accept; its text is the one-line reply."""


def spec_path(spec: str) -> str | None:
    """The path in a `--policy` spec (``bc:runs/NAME`` -> ``runs/NAME``), or None.

    A planner's argument is its variant (``mpc-c:gf``); any other policy's argument is taken
    as a path (a run folder), so a policy added later cannot open files unchecked.
    """
    name, _, arg = spec.partition(":")
    return None if not arg or name in PLANNERS else arg


def rebase_spec(spec: str, base: str | Path, folder: str | Path) -> str:
    """`spec` with its path (`spec_path`), named from `base`, named from `folder` instead
    (absolute when it lies outside `folder`, which a session then refuses)."""
    arg = spec_path(spec)
    if arg is None:
        return spec
    path = (Path(base) / arg).resolve()
    try:
        path = path.relative_to(Path(folder).resolve())
    except ValueError:
        pass
    return f"{spec.partition(':')[0]}:{path}"


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MessageError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _integer(value: Any, where: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise MessageError(f"{where}: expected an integer in [{low}, {high}], got {value!r}")
    return value


def _point(value: Any, where: str) -> list[float]:
    if not isinstance(value, list) or len(value) not in (2, 3):
        raise MessageError(f"{where}: expected [x, y] [m], got {value!r}")
    return [_number(v, f"{where}[{i}]") for i, v in enumerate(value)]


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str) or not 0 < len(value) <= 200:
        raise MessageError(f"{where}: expected text of 1 to 200 characters, got {value!r}")
    return value


class Session:
    """One page's workbench: a scenario, the policies that run it and their lanes.

    Args:
        scenario: The layout to start from.
        folder: The only folder `save`, `replay` and `files` touch.
        policies: One or two `--policy` names, run side by side on the same layout and seed.
        seed: Seed of the episode.
        world: ``physics`` or ``kinematic``.
        mode: The expert's controller (`paper` or `continuous`), physics world.
        reference: The expert's reference path (`corridor`, `straight`, `sine` or `circle`),
            physics world.

    Raises:
        ValueError: The first lanes cannot be built (a bad policy or planner value).
    """

    def __init__(
        self, scenario: Scenario, folder: str | Path = ".", *, policies: tuple[str, ...] = ("fg",),
        seed: int = 0, world: str = "physics", mode: str = "paper", reference: str = "corridor",
    ) -> None:  # fmt: skip
        self.folder = Path(folder).resolve()
        self.scenario = scenario
        self.specs = tuple(policies)
        self.seed = seed
        self.world = world
        self.mode = mode
        self.reference = reference
        self.playing = False
        self.speed = 1
        self.episode = 0
        """Counts the episodes started (each rebuild of the lanes); the page restarts its
        plots when it changes."""
        self.interrupted = False
        """Set by `interrupt` (another thread) to end a running `advance` early."""
        self.undo_stack: list[tuple[Any, ...]] = []
        """The states before each undoable change, the newest last."""
        self.last_replay: dict[str, Any] | None = None
        """The ``replayed`` reply of the latest replay, repeated to a page's `hello`."""
        self.lanes: list[Any] = []
        self.lanes = self._build(scenario, self.specs, world)

    # ----------------------------------------------------------------------------- the model

    def _build(self, scenario: Scenario, specs: tuple[str, ...], world: str) -> list[Any]:
        """New lanes; the old ones are freed only when every new one was built."""
        lanes: list[Any] = []
        opened = [self.policy_spec(spec) for spec in specs]
        try:
            for spec, spec_opened in zip(specs, opened, strict=True):
                lane = LANES[world](scenario, spec_opened, self.seed, mode=self.mode,
                                    reference=self.reference)  # fmt: skip
                lane.spec = spec
                lanes.append(lane)
        except BaseException:
            for lane in lanes:
                lane.close()
            raise
        for lane in self.lanes:
            lane.close()
        return lanes

    def _rebuild(self, scenario: Scenario | None = None, specs: tuple[str, ...] | None = None,
                 world: str | None = None) -> None:  # fmt: skip
        scenario = self.scenario if scenario is None else scenario
        specs = self.specs if specs is None else specs
        world = self.world if world is None else world
        self.lanes = self._build(scenario, specs, world)
        self.scenario, self.specs, self.world = scenario, specs, world
        self.playing = False
        self.episode += 1

    @property
    def done(self) -> bool:
        """True when every lane's episode has ended."""
        return all(lane.done for lane in self.lanes)

    def advance(self) -> list[dict[str, Any]]:
        """One update while playing: `advance_lanes`, then the ``frames`` reply."""
        self.advance_lanes()
        return [self.frames_message()]

    def advance_lanes(self) -> None:
        """Every lane `speed` control periods (fewer once `interrupt` was called from another
        thread, or when every episode ended); playing stops when every episode has ended."""
        for _ in range(self.speed):
            if self.done or self.interrupted:
                break
            for lane in self.lanes:
                lane.step()
        if self.done:
            self.playing = False

    def interrupt(self) -> None:
        """Stop playing now, from any thread: a running `advance` ends after its current
        control period (the ``pause`` message that follows clears the flag)."""
        self.playing = False
        self.interrupted = True

    def frames_message(self, index: int | None = None, *, history: bool = False
                       ) -> dict[str, Any]:  # fmt: skip
        """The ``frames`` reply: each lane's frame at `index` (default: its newest) and its
        frame count; with an `index` the executed path up to it, without one the `rows`
        (`ROW_KEYS`) of every frame since the previous update, or of every frame with
        `history` (the page then replaces its plots and paths)."""
        out = []
        for lane in self.lanes:
            i = len(lane.frames) - 1 if index is None else min(index, len(lane.frames) - 1)
            entry = {"frame": lane.frames[i], "count": len(lane.frames), "policy": lane.spec}
            if index is not None:
                entry["path"] = path_of(lane.frames, i)
            else:  # the rows of every frame since the last update
                sent = -1 if history else getattr(lane, "sent", -1)
                entry["rows"] = [row_of(f) for f in lane.frames[sent + 1 :]]
                lane.sent = len(lane.frames) - 1
            out.append(entry)
        return {"type": "frames", "lanes": out, "playing": self.playing, "seek": index is not None,
                "history": history and index is None}  # fmt: skip

    def scene_message(self) -> dict[str, Any]:
        """The ``scene`` reply: what the page draws and edits beside the frames."""
        lane = self.lanes[0]
        sc = self.scenario
        return {
            "type": "scene", "episode": self.episode, "name": sc.name, "world": self.world,
            "seed": self.seed,
            "mode": self.mode, "reference": self.reference, "references": list(REFERENCES),
            "policies": list(self.specs),
            "start": [float(v) for v in lane.start], "goal": [float(v) for v in lane.goal],
            "obstacles": [[float(v) for v in o] for o in lane.obstacles],
            "n_robots": sc.n_robots,
            "formation": sc.formation if isinstance(sc.formation, str) else "custom",
            "formations": list(formations.NAMES), "payload": list(sc.payload_extent),
            "robot": [sc.robot.length, sc.robot.width],
            "team_mass": sc.payload_mass + sc.n_robots * sc.robot.mass,
            "max_wheel_speed": sc.robot.max_wheel_speed, "undo": len(self.undo_stack),
            "safety_radius": float(parameters.effective_params(sc, self.world).factor_radius),
            "goal_tolerance": sc.goal_tolerance, "control_period": sc.control_period,
            "params": parameters.schema(sc, self.world), "planner": sc.planner,
            "known_policies": policy_names(), "events": _events(sc), "speed": self.speed,
            "folder": str(self.folder),
        }  # fmt: skip

    # ----------------------------------------------------------------------------- messages

    def handle(self, message: Any) -> list[dict[str, Any]]:
        """Answer one message from the page (a parsed JSON value or its text).

        Never raises for what the message holds: anything invalid is an ``error`` reply whose
        `message` is one line, and the session stays as it was.
        """
        kind = message.get("type") if isinstance(message, dict) else None
        try:
            if isinstance(message, str | bytes):
                try:
                    message = json.loads(message)
                except ValueError:
                    raise MessageError("not a JSON message") from None
                kind = message.get("type") if isinstance(message, dict) else None
            if not isinstance(message, dict) or not isinstance(kind, str):
                raise MessageError("expected a JSON object with a text `type`")
            handler = self._handlers().get(kind)
            if handler is None:
                raise MessageError(f"unknown message type {kind!r}"
                                   f"{did_you_mean(kind, self._handlers())}")  # fmt: skip
            before = self._state() if kind in UNDOABLE else None
            replies = handler(message)
            if before is not None:
                self.undo_stack = [*self.undo_stack, before][-MAX_UNDO:]
            for reply in replies:
                if reply["type"] == "scene":
                    reply["undo"] = len(self.undo_stack)
            return replies
        except (ValueError, TypeError, KeyError, OSError) as error:
            text = " ".join(str(error).split()) or type(error).__name__
            return [{"type": "error", "request": kind if isinstance(kind, str) else None,
                     "message": text}]  # fmt: skip

    def _handlers(self) -> dict[str, Callable[[dict[str, Any]], list[dict[str, Any]]]]:
        return {
            "hello": self._hello, "step": self._step, "play": self._play, "pause": self._pause,
            "speed": self._speed, "reset": self._reset, "seek": self._seek, "edit": self._edit,
            "param": self._param, "policies": self._policies, "world": self._world,
            "disturb": self._disturb, "fail": self._fail, "save": self._save,
            "replay": self._replay, "files": self._files, "undo": self._undo, "ack": self._ack,
        }  # fmt: skip

    def _state(self) -> tuple[Any, ...]:
        return (self.scenario, self.specs, self.world, self.mode, self.reference, self.seed)

    def _undo(self, _: dict[str, Any]) -> list[dict[str, Any]]:
        if not self.undo_stack:
            raise MessageError("nothing to undo")
        scenario, specs, world, mode, reference, seed = self.undo_stack[-1]
        now = (self.mode, self.reference, self.seed)
        self.mode, self.reference, self.seed = mode, reference, seed
        try:
            self._rebuild(scenario, specs, world)
        except BaseException:
            self.mode, self.reference, self.seed = now
            raise
        self.undo_stack = self.undo_stack[:-1]
        return [*self._both(), {"type": "event", "message": "undone"}]

    def _ack(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        _integer(m.get("seq"), "seq", 0, 2**53)
        return []  # the server's pacing reads acks; a session alone has nothing to do

    def _both(self) -> list[dict[str, Any]]:
        return [self.scene_message(), self.frames_message(history=True)]

    def _hello(self, _: dict[str, Any]) -> list[dict[str, Any]]:
        return self._both() + ([self.last_replay] if self.last_replay else [])

    def _step(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        count = _integer(m.get("count", 1), "count", 1, MAX_STEP)
        self.playing = False
        for _ in range(count):
            for lane in self.lanes:
                lane.step()
        return [self.frames_message()]

    def _play(self, _: dict[str, Any]) -> list[dict[str, Any]]:
        self.interrupted = False
        self.playing = not self.done
        return [self.frames_message()]

    def _pause(self, _: dict[str, Any]) -> list[dict[str, Any]]:
        self.interrupted = False
        self.playing = False
        return [self.frames_message()]

    def _speed(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        self.speed = _integer(m.get("value"), "speed", 1, MAX_SPEED)
        return [{"type": "speed", "value": self.speed}]

    def _reset(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        seed = _integer(m.get("seed", self.seed), "seed", 0, 2**32 - 1)
        old, self.seed = self.seed, seed
        try:
            self._rebuild()
        except BaseException:
            self.seed = old
            raise
        return self._both()

    def _seek(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        index = _integer(m.get("index"), "index", 0, 10**9)
        self.playing = False
        return [self.frames_message(index)]

    def _file_data(self) -> dict[str, Any]:
        """The scenario as scenario-file data, its drawn layout fixed (a random layout's
        start, goal and obstacles become the file's)."""
        data = scenario_to_dict(self.scenario)
        if self.scenario.layout is not None:
            lane = self.lanes[0]
            data.pop("layout")
            data["start"] = [float(v) for v in lane.start]
            data["goal"] = [float(v) for v in lane.goal]
            data["obstacles"] = [[float(v) for v in o] for o in lane.obstacles]
        return data

    def _from_data(self, data: dict[str, Any]) -> Scenario:
        scenario = scenario_from_dict(data, origin="page")
        return scenario

    def _edit(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        known = ("type", "start", "goal", "obstacles", "robots", "formation")
        for key in m:
            if key not in known:
                raise MessageError(f"edit: unknown field {key!r}{did_you_mean(key, known[1:])}")
        data = self._file_data()
        for key in ("start", "goal"):
            if key in m:
                x, y, *_ = _point(m[key], key)
                data[key] = [x, y, data[key][2] if len(data[key]) > 2 else 0.0]
        if "obstacles" in m:
            rows = m["obstacles"]
            if not isinstance(rows, list) or len(rows) > MAX_OBSTACLES:
                raise MessageError(f"obstacles: expected a list of at most {MAX_OBSTACLES} "
                                   "[x, y, radius]")  # fmt: skip
            data["obstacles"] = [_point(r, f"obstacles[{i}]") for i, r in enumerate(rows)]
        if "robots" in m:
            data["robots"]["count"] = _integer(m["robots"], "robots", 1, MAX_ROBOTS)
        if "formation" in m:
            data["robots"]["formation"] = _text(m["formation"], "formation")
        self._rebuild(self._from_data(data))
        return self._both()

    def _param(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        key = _text(m.get("key"), "key")
        known = parameters.parameter_keys()
        if key not in known:
            raise MessageError(f"planner.{key}: unknown planner parameter"
                               f"{did_you_mean(key, known)}")  # fmt: skip
        value = m.get("value")
        data = self._file_data()
        planner = json.loads(json.dumps(data["planner"]))
        section, _, name = key.rpartition(".")
        target = planner.setdefault(MPC_SECTION, {}) if section else planner
        if value is None:
            target.pop(name, None)
        else:
            target[name] = value
        if section and not target:
            planner.pop(MPC_SECTION)
        data["planner"] = planner
        scenario = self._from_data(data)
        if section:
            parameters.mpc_params(scenario)  # the MPC's own checks, before any MPC runs
        self._rebuild(scenario)
        return self._both()

    def _policies(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        specs = m.get("specs")
        if not isinstance(specs, list) or not 1 <= len(specs) <= MAX_LANES:
            raise MessageError(f"specs: expected a list of 1 to {MAX_LANES} policy names")
        self._rebuild(specs=tuple(_text(s, "specs[]") for s in specs))
        return self._both()

    def _world(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        world = m.get("value", self.world)
        if world not in LANES:
            raise MessageError(f"world: {world!r}; choose one of {', '.join(LANES)}")
        mode = m.get("mode", self.mode)
        reference = m.get("reference", self.reference)
        if mode not in ("paper", "continuous"):
            raise MessageError(f"mode: {mode!r}; choose paper or continuous")
        if reference not in REFERENCES:
            hint = did_you_mean(reference, REFERENCES, list_known=True)
            raise MessageError(f"reference: {reference!r} unknown{hint}")
        old = (self.mode, self.reference)
        self.mode, self.reference = mode, reference
        try:
            self._rebuild(world=world)
        except BaseException:
            self.mode, self.reference = old
            raise
        return self._both()

    def _disturb(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        dx = _number(m.get("dx", 0.0), "dx")
        dy = _number(m.get("dy", 0.0), "dy")
        impulse = m.get("impulse", [0.0, 0.0])
        if not isinstance(impulse, list) or len(impulse) != 2:
            raise MessageError(f"impulse: expected [Jx, Jy] [N s], got {impulse!r}")
        jx, jy = (_number(v, "impulse") for v in impulse)
        if self.world == "kinematic" and (jx or jy):
            raise MessageError("the kinematic world has no forces to push with; shift the "
                               "team (dx, dy) or switch to the physics world")  # fmt: skip
        if self.world == "kinematic":
            lane = self.lanes[0]
            step = min(max(len(lane.frames) - 1, 0), lane.run.params.N - 1)
            Ts = lane.run.params.Ts
            event = StepDisturbance(step=step, time=plan_step_time(step, Ts), dx=dx, dy=dy)
            # The pure simulation models one shift: the new one replaces any other.
            others = tuple(e for e in self.scenario.events if not isinstance(e, Disturbance))
            scenario = dataclasses.replace(self.scenario, events=(*others, event))
            shown = len(lane.frames)
            self._rebuild(scenario)
            for _ in range(shown - 1):
                for lane in self.lanes:
                    lane.step()
            return self._both()
        events = [lane.disturb(dx, dy, (jx, jy)) for lane in self.lanes if not lane.done]
        if events:
            self.scenario = dataclasses.replace(
                self.scenario, events=(*self.scenario.events, events[0])
            )
        return [{"type": "event", "message": f"disturbance at t = {events[0].time:.1f} s"
                 if events else "the episode has ended"}, self.scene_message()]  # fmt: skip

    def _fail(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        robot = _integer(m.get("robot"), "robot", 0, self.scenario.n_robots - 1)
        mode = m.get("mode", "detach")
        if mode not in ("detach", "unpowered"):
            raise MessageError(f"mode: {mode!r}; choose detach or unpowered")
        if self.world == "kinematic":
            raise MessageError("the kinematic world does not model robot failures; "
                               "switch to the physics world")  # fmt: skip
        times = [lane.fail(robot, mode) for lane in self.lanes if not lane.done]
        if times:
            event = RobotFailure(time=round(times[0], 9), robot=robot, mode=mode)
            self.scenario = dataclasses.replace(
                self.scenario, events=(*self.scenario.events, event)
            )
        return [{"type": "event", "message": f"robot {robot} {mode} at t = {times[0]:.1f} s"
                 if times else "the episode has ended"}, self.frames_message(),
                self.scene_message()]  # fmt: skip

    # ----------------------------------------------------------------------------- files

    def inside(self, path: str | Path, what: str) -> Path:
        """`path` (relative to the folder, or absolute) resolved, symlinks followed; a
        MessageError unless it lies inside the folder."""
        resolved = (self.folder / path).resolve()
        if resolved != self.folder and self.folder not in resolved.parents:
            raise MessageError(f"{what} {str(path)!r}: outside the folder {self.folder}")
        return resolved

    def policy_spec(self, spec: str) -> str:
        """`spec` as the lanes build it: its run folder (`spec_path`) resolved inside the
        session's folder, else a MessageError."""
        arg = spec_path(spec)
        if arg is None:
            return spec
        return f"{spec.partition(':')[0]}:{self.inside(arg, 'run folder')}"

    def path(self, name: Any, suffixes: tuple[str, ...] = SUFFIXES) -> Path:
        """`name` as a file of the session's folder, or a MessageError.

        Only a plain file name (letters, digits, ``.``, ``_``, ``-``) ending in one of
        `suffixes` is accepted; the path must resolve inside the folder.
        """
        if not isinstance(name, str) or not _FILE_NAME.match(name) or ".." in name:
            raise MessageError(f"name: {name!r}: a plain file name (letters, digits, . _ -) "
                               "is needed")  # fmt: skip
        if not name.lower().endswith(suffixes):
            raise MessageError(f"name: {name!r}: must end with {', '.join(suffixes)}")
        path = self.inside(name, "name:")
        if path.parent != self.folder:
            raise MessageError(f"name: {name!r}: outside the folder {self.folder}")
        return path

    def _save(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        path = self.path(m.get("name"))
        data = self._file_data()
        data["name"] = path.stem
        scenario = self._from_data(data)
        text = json.dumps(scenario_to_dict(scenario), indent=2) + "\n" \
            if path.suffix.lower() == ".json" else dump_scenario(scenario)  # fmt: skip
        with atomic_write(path, "w") as handle:
            handle.write(text)
        return [{"type": "saved", "path": str(path), "name": path.name}]

    def _files(self, _: dict[str, Any]) -> list[dict[str, Any]]:
        names = sorted(p.name for p in self.folder.iterdir()
                       if p.is_file() and p.suffix.lower() in SUFFIXES
                       and p.resolve().parent == self.folder)  # fmt: skip
        return [{"type": "files", "names": names[:500]}]

    def _replay(self, m: dict[str, Any]) -> list[dict[str, Any]]:
        path = self.path(m.get("name"), (".json",))
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as error:
            raise MessageError(f"{path.name}: cannot read the result ({error})") from None
        replay = replay_plan(record, self, episode=m.get("episode", 0))
        old = (self.seed, self.mode, self.reference)
        self.seed, self.mode, self.reference = replay["seed"], replay["mode"], replay["reference"]
        try:
            self._rebuild(replay["scenario"], (replay["policy"],), replay["world"])
        except BaseException:
            self.seed, self.mode, self.reference = old
            raise
        self.run_to_end()
        self.last_replay = compare_record(self, replay["expected"], path.name)
        return [*self._both(), self.last_replay]

    def run_to_end(self, progress: Callable[[int], None] | None = None) -> None:
        """Step every lane until its episode ends (bounded by `REPLAY_STEPS`)."""
        for n in range(REPLAY_STEPS):
            if self.done:
                break
            for lane in self.lanes:
                lane.step()
            if progress is not None:
                progress(n)

    def close(self) -> None:
        """Free every lane."""
        for lane in self.lanes:
            lane.close()
        self.lanes = []


# --------------------------------------------------------------------------- replays


def replay_plan(record: Any, session: Session, *, episode: Any = 0) -> dict[str, Any]:
    """What to re-run for a `--json` result: scenario, policy, seed, world, mode, reference
    and the recorded metrics to compare with.

    A `mrcap simulate` record names its scenario file (looked up in the session's folder)
    or preset; a `mrcap evaluate` result its preset and its episodes' seeds.
    """
    if not isinstance(record, dict) or not isinstance(record.get("policy"), str):
        raise MessageError("not a result of mrcap evaluate or mrcap simulate (no `policy`)")
    if "episodes" in record:
        episodes = record["episodes"]
        if not isinstance(episodes, list) or not episodes:
            raise MessageError("episodes: the result holds no episode")
        index = _integer(episode, "episode", 0, len(episodes) - 1)
        expected = episodes[index]
        if not isinstance(expected, dict):
            raise MessageError(f"episodes[{index}]: expected a record")
        scenario = _record_scenario(_text(record.get("scenario"), "scenario"), session)
        seed = expected.get("seed", record.get("seed", 0))
        world = "physics"
    else:
        expected = record
        scenario = _record_scenario(_text(record.get("file", record.get("scenario")), "file"),
                                    session)  # fmt: skip
        seed = record.get("seed", 0)
        world = record.get("world", "kinematic")
        if world not in LANES:
            raise MessageError(f"world: {world!r}; choose one of {', '.join(LANES)}")
    seed = _integer(seed, "seed", 0, 2**32 - 1)
    mode = record.get("mode") or "paper"
    reference = record.get("reference") or "corridor"
    return {"scenario": scenario, "policy": record["policy"], "seed": seed, "world": world,
            "mode": mode, "reference": reference, "expected": expected}  # fmt: skip


def _record_scenario(source: str, session: Session) -> Scenario:
    """The scenario a result names: a file of the session's folder (by its name, or a path
    that resolves inside the folder), else a preset."""
    for candidate in ((session.folder / source).resolve(),
                      (session.folder / Path(source).name).resolve()):  # fmt: skip
        if candidate.is_file() and session.folder in candidate.parents:
            return read_scenario(str(candidate))
    if source in PRESETS:
        return make_scenario(source)
    raise MessageError(f"scenario {source!r}: neither a file in {session.folder} nor a preset")


COMPARED = ("success", "steps", "sim_time_s")
"""Recorded keys a replay checks, where the record has them."""


def compare_record(session: Session, expected: dict[str, Any], name: str) -> dict[str, Any]:
    """The ``replayed`` reply: the recorded and the replayed value of each compared key."""
    lane = session.lanes[0]
    frame = lane.frames[-1]
    now = {"success": frame["status"] == "success", "steps": lane.steps,
           "sim_time_s": frame["t"]}  # fmt: skip
    rows = []
    for key in COMPARED:
        if key in expected:
            was, got = expected[key], now[key]
            same = (
                was == got
                if isinstance(was, bool | int) and not isinstance(was, float)
                else isinstance(was, int | float) and abs(float(was) - float(got)) < 1e-6
            )
            rows.append({"key": key, "recorded": was, "replayed": got, "same": bool(same)})
    return {"type": "replayed", "name": name, "rows": rows,
            "same": all(r["same"] for r in rows)}  # fmt: skip


def row_of(frame: dict[str, Any]) -> list[Any]:
    """A frame's row of a ``frames`` update (`ROW_KEYS`)."""
    solver = frame.get("solver") or {}
    return [*(frame[k] for k in PLOT_KEYS), *frame["payload"][:2], solver.get("iterations"),
            solver.get("cost"), solver.get("status")]  # fmt: skip


def _events(scenario: Scenario) -> list[str]:
    out = []
    for e in scenario.events:
        if isinstance(e, RobotFailure):
            out.append(f"t = {e.time:.1f} s: robot {e.robot} {e.mode}")
        else:
            impulse = getattr(e, "impulse", (0.0, 0.0))
            push = f", push ({impulse[0]:+.1f}, {impulse[1]:+.1f}) N s" if any(impulse) else ""
            out.append(f"t = {e.time:.1f} s: shift ({e.dx:+.2f}, {e.dy:+.2f}) m{push}")
    return out


__all__ = [
    "MessageError",
    "ROW_KEYS",
    "Session",
    "row_of",
    "compare_record",
    "rebase_spec",
    "replay_plan",
    "spec_path",
]
