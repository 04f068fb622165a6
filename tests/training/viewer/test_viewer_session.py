"""The viewer's session model: lanes, validated messages, layout and parameter edits, files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.scenario.files import load_scenario
from mrcap_env.scenario.presets import make_scenario
from policies.catalog import make_policy
from training.cli.main import main
from training.common.scenarios import read_scenario
from training.experiments.rollout import run_episode
from training.viewer.lanes import PhysicsLane
from training.viewer.params import SLIDER_RANGES, parameter_keys, schema, unit_of
from training.viewer.session import ROW_KEYS, Session

SMALL = {"planner": {"N": 6, "Ts": 4.0}, "time_limit": 300.0}
"""`exp2` with a short plan, so an episode takes a few hundred control periods."""


def _small() -> object:
    return make_scenario("exp2", **SMALL)


@pytest.fixture
def session(tmp_path):
    s = Session(_small(), tmp_path)
    yield s
    s.close()


def _one(replies: list[dict], kind: str) -> dict:
    found = [r for r in replies if r["type"] == kind]
    assert len(found) == 1, replies
    return found[0]


def _plan(session: Session) -> np.ndarray:
    return np.asarray(session.lanes[0].frames[-1]["plan"])


def test_physics_lane_runs_the_episode_of_run_episode() -> None:
    """Same seed, same order of policy and env: the lane's episode is `run_episode`'s."""
    scenario = _small()
    env = TransportEnv(scenario)
    episode = run_episode(env, make_policy("fg", scenario), seed=3)
    env.close()
    lane = PhysicsLane(scenario, "fg", 3)
    while not lane.done:
        lane.step()
    lane.close()
    assert lane.status == "success"
    assert lane.steps == episode.metrics["steps"]
    assert lane.frames[-1]["t"] == pytest.approx(episode.metrics["sim_time_s"])
    assert lane.frames[-1]["payload"][:2] == pytest.approx(episode.trace.centroid_xy[-1], abs=1e-4)


def test_hello_describes_the_scene_and_the_first_plan(session) -> None:
    replies = session.handle({"type": "hello"})
    scene, frames = _one(replies, "scene"), _one(replies, "frames")
    assert scene["goal"][:2] == [5.0, 3.0] and scene["n_robots"] == 4
    keys = {row["key"] for row in scene["params"]}
    assert {"N", "Ts", "sigma_state", "mpc.w_state"} <= keys
    lane = frames["lanes"][0]
    assert lane["policy"] == "fg" and lane["count"] == 1
    assert len(lane["frame"]["plan"]) == 7  # N + 1 poses from the start
    assert len(lane["frame"]["robots"]) == 3 * 4


def test_parameter_rows_carry_units_and_the_scenarios_values(session) -> None:
    rows = {row["key"]: row for row in schema(session.scenario, "physics")}
    assert rows["N"]["value"] == 6 and rows["Ts"]["value"] == 4.0 and rows["Ts"]["unit"] == "s"
    assert rows["sigma_state"]["unit"] == "m, m, rad" and rows["sigma_state"]["kind"] == "floats"
    assert rows["obstacle_gating"]["choices"] == ["reference", "symmetric"]
    assert unit_of("σ of the motion residual p_j + T u_j - p_{j+1} (m, m).") == "m, m"
    assert unit_of("LM maximum number of (successful) iterations.") == ""


def test_numeric_rows_carry_a_slider_range_log_where_it_spans_decades(session) -> None:
    rows = {row["key"]: row for row in schema(session.scenario, "physics")}
    assert (rows["Ts"]["min"], rows["Ts"]["max"], rows["Ts"]["log"]) == (0.5, 20.0, False)
    assert rows["sigma_obstacle"]["log"] and rows["lambda_initial"]["log"]
    assert rows["sigma_state"]["min"] is None and rows["linear_solver"]["min"] is None
    assert set(SLIDER_RANGES) <= set(parameter_keys())
    for key, (low, high) in SLIDER_RANGES.items():
        assert low < high, key
        assert rows[key]["min"] <= rows[key]["value"] <= rows[key]["max"], key


def test_the_reference_shapes_are_offered_and_an_unknown_one_is_refused(session) -> None:
    scene = _one(session.handle({"type": "hello"}), "scene")
    assert {"corridor", "straight", "sine", "circle"} <= set(scene["references"])
    scene = _one(session.handle({"type": "world", "value": "physics", "reference": "sine"}),
                 "scene")  # fmt: skip
    assert scene["reference"] == "sine" and session.lanes[0].policy.reference == "sine"
    error = _one(session.handle({"type": "world", "reference": "sinus"}), "error")
    assert "did you mean 'sine'" in error["message"] and session.reference == "sine"


def test_steps_advance_every_lane_and_play_until_done(session) -> None:
    _one(session.handle({"type": "step", "count": 5}), "frames")
    assert session.lanes[0].steps == 5
    session.handle({"type": "speed", "value": 50})
    session.handle({"type": "play"})
    for _ in range(1000):
        if not session.playing:
            break
        session.advance()
    assert session.done and session.lanes[0].status == "success"
    seek = _one(session.handle({"type": "seek", "index": 10}), "frames")
    assert seek["seek"] and seek["lanes"][0]["frame"]["i"] == 10
    assert len(seek["lanes"][0]["path"]) == 11


def test_update_rows_cover_every_frame_once(session) -> None:
    """The plots get one row per control period, however many an update advanced."""
    first = session.frames_message()["lanes"][0]["rows"]
    session.speed = 7
    second = session.advance()[0]["lanes"][0]["rows"]
    assert len(first) == 1 and len(second) == 7
    assert [row[0] for row in first + second] == [f["t"] for f in session.lanes[0].frames]


def test_a_pole_on_the_plan_changes_the_plan(session) -> None:
    before = _plan(session)
    middle = before[len(before) // 2]
    _one(session.handle({"type": "edit", "obstacles": [[*middle, 0.1]]}), "scene")
    after = _plan(session)
    assert after.shape == before.shape
    assert np.abs(after - before).max() > 0.3
    assert session.scenario.obstacles == ((*middle, 0.1),)


def test_team_and_formation_edits_rebuild_the_world(session) -> None:
    scene = _one(session.handle({"type": "edit", "robots": 6, "formation": "ring"}), "scene")
    assert scene["n_robots"] == 6 and scene["formation"] == "ring"
    assert len(session.lanes[0].frames[-1]["alive"]) == 6


@pytest.mark.parametrize(
    ("message", "words"),
    [
        ({"type": "param", "key": "N", "value": -3}, "planner.N must be a positive int"),
        ({"type": "param", "key": "Ts", "value": "fast"}, "planner.Ts: expected a number"),
        ({"type": "param", "key": "sigam_state", "value": 1}, "did you mean 'sigma_state'"),
        ({"type": "param", "key": "mpc.horizon", "value": 0}, "horizon must be a positive int"),
        ({"type": "edit", "goal": [1e400, 0]}, "goal[0]: expected a finite number"),
        ({"type": "edit", "robots": 0}, "robots: expected an integer in [1, 256]"),
        ({"type": "edit", "formation": "triangle"}, "formation"),
        ({"type": "edit", "colour": "red"}, "edit: unknown field 'colour'"),
        ({"type": "stpe"}, "unknown message type 'stpe'; did you mean 'step'?"),
        ({"type": "step", "count": 10**6}, "count: expected an integer in [1, 1000]"),
        ({"type": "policies", "specs": ["nope"]}, "unknown policy 'nope'"),
        ({"type": "fail", "robot": 9}, "robot: expected an integer in [0, 3]"),
        ({"type": "replay", "name": "missing.json"}, "cannot read the result"),
        ({"kind": "step"}, "expected a JSON object with a text `type`"),
        ("{not json", "not a JSON message"),
        ([1, 2], "expected a JSON object"),
    ],
)
def test_a_bad_message_gets_a_one_line_error_and_changes_nothing(session, message, words):
    session.handle({"type": "step", "count": 3})
    before = (session.scenario, session.lanes, session.lanes[0].steps)
    reply = _one(session.handle(message), "error")
    assert words in reply["message"] and "\n" not in reply["message"]
    assert (session.scenario, session.lanes, session.lanes[0].steps) == before
    assert session.handle({"type": "step"})[0]["lanes"][0]["frame"]["i"] == 4


def test_a_valid_parameter_reaches_the_planner(session) -> None:
    _one(session.handle({"type": "param", "key": "N", "value": 9}), "scene")
    assert session.lanes[0].policy.params.N == 9
    assert len(_plan(session)) == 10
    _one(session.handle({"type": "param", "key": "N", "value": None}), "scene")
    assert session.lanes[0].policy.params.N == 20  # back to the default


@pytest.mark.parametrize("name", ["../escape.yaml", "/etc/passwd", "a/b.yaml", "..yaml",
                                  "notes.txt", "", 7, ".hidden.yaml"])  # fmt: skip
def test_files_stay_in_the_folder(session, tmp_path, name) -> None:
    reply = _one(session.handle({"type": "save", "name": name}), "error")
    assert "name" in reply["message"]
    assert list(tmp_path.iterdir()) == []


def test_a_saved_layout_is_a_scenario_file_simulate_runs(session, tmp_path, capsys) -> None:
    session.handle({"type": "edit", "obstacles": [[2.0, -1.5, 0.1]], "goal": [4.0, 2.0]})
    session.handle({"type": "step", "count": 20})
    session.handle({"type": "disturb", "dy": 0.2})
    saved = _one(session.handle({"type": "save", "name": "edited.yaml"}), "saved")
    path = tmp_path / "edited.yaml"
    assert saved["path"] == str(path)
    loaded = read_scenario(str(path))
    assert loaded.goal[:2] == (4.0, 2.0) and loaded.obstacles == ((2.0, -1.5, 0.1),)
    assert loaded.planner == SMALL["planner"]
    assert [e.dy for e in loaded.events] == [0.2]
    assert main(["simulate", str(path), "--json", str(tmp_path / "run.json")]) == 0
    assert json.loads((tmp_path / "run.json").read_text())["success"] is True
    evaluated = tmp_path / "evaluated.json"
    assert main(["evaluate", "--scenario", str(path), "--json", str(evaluated), "--quiet"]) == 0
    assert json.loads(evaluated.read_text())["summary"]["success"]["rate"] == 1.0
    replayed = _one(session.handle({"type": "replay", "name": evaluated.name}), "replayed")
    assert replayed["same"] and session.scenario.obstacles == loaded.obstacles
    session.handle({"type": "save", "name": "edited.json"})
    assert load_scenario(tmp_path / "edited.json") == load_scenario(path)


def test_disturbance_and_failure_happen_now(session) -> None:
    session.handle({"type": "step", "count": 10})
    y = session.lanes[0].frames[-1]["payload"][1]
    event = _one(session.handle({"type": "disturb", "dy": 0.4}), "event")
    assert "t = 1.0 s" in event["message"]
    session.handle({"type": "step"})
    assert session.lanes[0].frames[-1]["payload"][1] - y == pytest.approx(0.4, abs=0.05)
    session.handle({"type": "fail", "robot": 2, "mode": "detach"})
    assert session.lanes[0].frames[-1]["alive"] == [1, 1, 1, 1]
    session.handle({"type": "step"})
    assert session.lanes[0].frames[-1]["alive"] == [1, 1, 0, 1]
    kinds = [type(e).__name__ for e in session.scenario.events]
    assert kinds == ["Disturbance", "RobotFailure"]


def test_two_policies_side_by_side_share_layout_and_seed(session) -> None:
    session.handle({"type": "edit", "obstacles": [[2.5, 1.5, 0.1]]})
    scene = _one(session.handle({"type": "policies", "specs": ["fg", "mpc-c"]}), "scene")
    assert scene["policies"] == ["fg", "mpc-c"]
    session.handle({"type": "step", "count": 30})
    fg, mpc = session.lanes
    assert fg.spec == "fg" and mpc.spec == "mpc-c"
    assert fg.frames[0]["payload"] == mpc.frames[0]["payload"]
    assert len(fg.frames) == len(mpc.frames) == 31
    assert fg.frames[-1]["plan"] != mpc.frames[-1]["plan"]


def test_kinematic_world_shows_one_plan_step_per_step(tmp_path) -> None:
    s = Session(_small(), tmp_path, world="kinematic")
    assert len(s.lanes[0].frames) == 1
    s.run_to_end()
    assert len(s.lanes[0].frames) == 7 and s.lanes[0].status == "success"
    assert _one(s.handle({"type": "fail", "robot": 0}), "error")["message"].startswith(
        "the kinematic world"
    )


def test_replays_a_simulate_result(tmp_path) -> None:
    scenario_file = tmp_path / "small.yaml"
    s = Session(_small(), tmp_path)
    s.handle({"type": "save", "name": scenario_file.name})
    result = tmp_path / "result.json"
    assert main(["simulate", str(scenario_file), "--world", "physics", "--seed", "2",
                 "--json", str(result)]) == 0  # fmt: skip
    replies = s.handle({"type": "replay", "name": "result.json"})
    replayed = _one(replies, "replayed")
    assert replayed["same"], replayed
    assert {r["key"] for r in replayed["rows"]} == {"success", "steps", "sim_time_s"}
    assert s.seed == 2 and s.lanes[0].done
    assert _one(s.handle({"type": "hello"}), "replayed") == replayed  # a page opened later
    s.close()


def test_replays_an_evaluate_result(tmp_path) -> None:
    result = tmp_path / "eval.json"
    assert main(["evaluate", "--policy", "fg", "--scenario", "exp2", "--seed", "1",
                 "--json", str(result), "--quiet"]) == 0  # fmt: skip
    s = Session(_small(), tmp_path)
    replayed = _one(s.handle({"type": "replay", "name": "eval.json"}), "replayed")
    assert replayed["same"], replayed
    assert s.scenario.name == "exp2" and s.seed == 1
    s.close()


def test_a_policy_without_a_plan_and_a_world_switch(session) -> None:
    _one(session.handle({"type": "policies", "specs": ["fg", "zero"]}), "scene")
    session.handle({"type": "step", "count": 5})
    assert session.lanes[1].frames[-1]["plan"] is None
    assert session.lanes[1].frames[-1]["payload"][:2] == [0.0, 0.0]  # zero wheels, no motion
    refused = _one(session.handle({"type": "world", "value": "kinematic"}), "error")
    assert "unknown planner 'zero'" in refused["message"]  # the pure simulation needs a planner
    assert session.world == "physics" and len(session.lanes) == 2
    session.handle({"type": "policies", "specs": ["mpc-p"]})
    scene = _one(session.handle({"type": "world", "value": "kinematic"}), "scene")
    assert scene["world"] == "kinematic" and session.lanes[0].world == "kinematic"
    assert (
        "choose one of physics, kinematic"
        in _one(session.handle({"type": "world", "value": "gazebo"}), "error")["message"]
    )


# --------------------------------------------------------------------------- paths


@pytest.fixture
def outside(tmp_path):
    """A folder beside the session's folder, with a run-like folder in it."""
    other = tmp_path.parent / f"{tmp_path.name}-outside"
    (other / "run").mkdir(parents=True, exist_ok=True)
    (other / "run" / "config.json").write_text("{}")
    return other


@pytest.mark.parametrize("kind", ["absolute", "dotdot", "symlink", "etc"])
def test_run_folders_outside_the_folder_are_refused(session, tmp_path, outside, kind) -> None:
    if kind == "symlink":
        (tmp_path / "link").symlink_to(outside / "run", target_is_directory=True)
    spec = {"absolute": f"bc:{outside / 'run'}", "dotdot": f"bc:../{outside.name}/run",
            "symlink": "bc:link", "etc": "bc:/etc"}[kind]  # fmt: skip
    session.handle({"type": "step", "count": 2})
    before = (session.specs, session.lanes)
    reply = _one(session.handle({"type": "policies", "specs": ["fg", spec]}), "error")
    assert "outside the folder" in reply["message"]
    assert (session.specs, session.lanes) == before


def test_a_run_folder_inside_the_folder_is_opened(session, tmp_path) -> None:
    (tmp_path / "runs" / "mine").mkdir(parents=True)
    reply = _one(session.handle({"type": "policies", "specs": ["bc:runs/mine"]}), "error")
    assert "is it a run folder" in reply["message"]  # checked, then read: it is no run
    assert session.policy_spec("mpc-c:gf") == "mpc-c:gf"  # a planner's variant is no path


def test_a_replay_opens_nothing_outside_the_folder(session, tmp_path, outside) -> None:
    (outside / "far.yaml").write_text("name: far\n")
    (tmp_path / "near.yaml").symlink_to(outside / "far.yaml")
    for record, words in (
        ({"policy": "bc:/etc", "scenario": "exp2", "episodes": [{"seed": 0}]},
         "outside the folder"),
        ({"policy": "fg", "file": str(outside / "far.yaml")}, "neither a file"),
        ({"policy": "fg", "file": "near.yaml"}, "neither a file"),
        ({"policy": "fg", "file": f"../{outside.name}/far.yaml"}, "neither a file"),
    ):  # fmt: skip
        (tmp_path / "result.json").write_text(json.dumps(record))
        before = (session.scenario, session.lanes, session.seed, session.specs)
        reply = _one(session.handle({"type": "replay", "name": "result.json"}), "error")
        assert words in reply["message"], reply
        assert (session.scenario, session.lanes, session.seed, session.specs) == before
    (tmp_path / "escape.json").symlink_to(outside / "run" / "config.json")
    assert "escape.json" not in _one(session.handle({"type": "files"}), "files")["names"]
    assert "outside" in _one(session.handle({"type": "replay", "name": "escape.json"}),
                             "error")["message"]  # fmt: skip


# --------------------------------------------------------------------------- history and undo


def test_a_replay_sends_its_whole_history_and_every_solver_record(tmp_path) -> None:
    """After a replay (as `mrcap view out.json` makes it) the page's hello gets every row,
    with the path and the replans' solver records, not only the final pose."""
    s = Session(_small(), tmp_path)
    s.handle({"type": "save", "name": "small.yaml"})
    assert main(["simulate", str(tmp_path / "small.yaml"), "--world", "physics",
                 "--json", str(tmp_path / "out.json")]) == 0  # fmt: skip
    s.handle({"type": "replay", "name": "out.json"})  # its replies go nowhere, as in the CLI
    frames = _one(s.handle({"type": "hello"}), "frames")
    rows = frames["lanes"][0]["rows"]
    assert frames["history"] and len(rows) == len(s.lanes[0].frames) > 100
    t, x, y = (np.array([r[ROW_KEYS.index(k)] for r in rows]) for k in ("t", "x", "y"))
    assert np.all(np.diff(t) > 0)
    assert np.hypot(x[-1] - x[0], y[-1] - y[0]) > 4.0  # the executed path, start to goal
    solved = [r for r in rows if r[ROW_KEYS.index("solve_ms")] is not None]
    assert solved and all(isinstance(r[ROW_KEYS.index("iterations")], int) for r in solved)
    assert {r[ROW_KEYS.index("solver_status")] for r in solved} <= {
        "ok",
        "early_exit",
        "not_converged",
    }
    f = s.lanes[0].frames[-1]
    assert len(f["joint_force"]) == 4 and len(f["wheels"]) == 8
    s.close()


def test_undo_takes_back_edits_parameters_and_policies(session) -> None:
    start = session.scenario
    session.handle({"type": "edit", "obstacles": [[2.0, 1.0, 0.1]]})
    session.handle({"type": "param", "key": "N", "value": 8})
    session.handle({"type": "param", "key": "N", "value": -1})  # refused: nothing to undo
    scene = _one(session.handle({"type": "policies", "specs": ["fg", "mpc-c"]}), "scene")
    assert scene["undo"] == 3
    assert _one(session.handle({"type": "undo"}), "scene")["policies"] == ["fg"]
    session.handle({"type": "undo"})
    assert session.lanes[0].policy.params.N == 6 and session.scenario.obstacles
    scene = _one(session.handle({"type": "undo"}), "scene")
    assert session.scenario == start and scene["undo"] == 0
    assert "nothing to undo" in _one(session.handle({"type": "undo"}), "error")["message"]


def test_the_kinematic_world_refuses_a_push(tmp_path) -> None:
    s = Session(_small(), tmp_path, world="kinematic")
    reply = _one(s.handle({"type": "disturb", "impulse": [1.0, 0.0]}), "error")
    assert "no forces to push with" in reply["message"] and s.scenario.events == ()
