"""The turn angle as an option: the agent, the closed loop, and `navkit eval --turn-angle`.

Habitat's PointNav configs turn 10 degrees an action, navkit's default (the paper's agent) 30.
"""

import json

import numpy as np
import pytest

from navkit import simulator as actions
from navkit.simulator import Agent
from navkit.artifacts import write_json
from navkit.closedloop import LoopOptions, run_episode, scan_turns
from navkit.errors import NavkitError
from navkit.stages.eval import EvalConfig, evaluate_planner
from navkit.geometry import CameraIntrinsics
from navkit.grid import GridSpec
from navkit.planners import KnownMapPlanner
from navkit.raycast import Renderer


def test_agent_turns_by_its_turn_angle():
    nav = np.ones((10, 10), bool)
    agent = Agent(nav, GridSpec(0.0, 0.0, 0.1, 10, 10), [0.5, 0.0, 0.5], 0.0, turn_angle=np.deg2rad(10))
    agent.step(actions.TURN_LEFT)
    assert agent.yaw == pytest.approx(np.deg2rad(10))
    for _ in range(3):
        agent.step(actions.TURN_RIGHT)
    assert agent.yaw == pytest.approx(np.deg2rad(-20))
    for _ in range(36):  # a full circle in 10 degree steps
        agent.step(actions.TURN_LEFT)
    assert agent.yaw == pytest.approx(np.deg2rad(-20))
    for bad in (0.0, -0.1, 4.0, float("nan")):
        with pytest.raises(NavkitError, match="turn_angle"):
            Agent(nav, GridSpec(0.0, 0.0, 0.1, 10, 10), [0.5, 0.0, 0.5], 0.0, turn_angle=bad)


def test_scan_turns_follow_the_turn_angle():
    # ceil((360 - 90) / turn): 9 turns of 30 degrees, 27 of 10, 6 of 45.
    assert (scan_turns(90.0), scan_turns(90.0, 10.0), scan_turns(90.0, 45.0)) == (9, 27, 6)


@pytest.fixture(scope="module")
def generated_scene(tmp_path_factory):
    """A small generated apartment and six of its episodes, 2 to 8 m apart."""
    from navkit.episode_sampling import sample_episodes
    from navkit.scene.generate import generate_scene_with_maps
    from navkit.scene.io import load_scene, save_scene

    mesh, meta, gt = generate_scene_with_maps(style="apartment", seed=3)
    path = save_scene(tmp_path_factory.mktemp("generated") / "apt3", mesh, meta, gt)
    scene = load_scene(path)
    episodes = sample_episodes([(scene.name, scene.gt.navigable, scene.gt.grid, scene.floor_y)], n_per_scene=6,
                               seed=1, min_geodesic=2.0, max_geodesic=8.0)
    return scene, episodes


@pytest.mark.parametrize("turn", [10.0, 30.0])
def test_known_map_planner_succeeds_at_habitats_turn_angle(generated_scene, turn):
    scene, episodes = generated_scene
    renderer = Renderer(scene.mesh, CameraIntrinsics(64, 64, 90.0), threads=1)
    planner = KnownMapPlanner()
    options = LoopOptions(turn_angle_deg=turn, initial_scan=True)
    for episode in episodes:
        row, record = run_episode(scene, renderer, episode, planner, options)
        assert row["success"] == 1.0, (turn, episode["episode_id"], row)
        # The known map's route is near the shortest one whatever the turn: turns add no length.
        assert row["spl"] > 0.8, (turn, episode["episode_id"], row)
        # The initial scan sweeps the circle in turns of this angle.
        assert record.actions[:scan_turns(90.0, turn)] == [actions.TURN_LEFT] * scan_turns(90.0, turn)


def test_eval_records_the_turn_angle_and_resumes_only_the_same(small_scene, tmp_path):
    episodes = tmp_path / "episodes.json"
    write_json(episodes, {"episodes": [{
        "episode_id": "0", "scene_id": "small", "start_position": [4.6, 0.0, 1.5],
        "start_rotation": [0.0, 0.7071068, 0.0, 0.7071068], "goals": [{"position": [1.5, 0.0, 1.5], "radius": 0.2}],
        "info": {}, "shortest_paths": None, "start_room": None}]})
    config = EvalConfig(planner="known", scenes_dir=str(small_scene.parent), episodes=str(episodes), max_steps=80,
                        turn_angle=10.0)
    out = tmp_path / "run"
    summary = evaluate_planner(config, out, progress=False)
    assert summary["turn_angle"] == 10.0 and summary["success"]["mean"] == 100.0
    run = json.loads((out / "run.json").read_text())
    assert run["config"]["turn_angle"] == 10.0
    assert json.loads((out / "summary.json").read_text())["turn_angle"] == 10.0
    evaluate_planner(config, out, progress=False)  # the same angle resumes
    with pytest.raises(NavkitError, match="turn_angle"):
        evaluate_planner(EvalConfig(**{**config.__dict__, "turn_angle": 30.0}), out, progress=False)
    # A run.json from before the option (no turn_angle) was a 30 degree run and resumes as one.
    default = EvalConfig(**{**config.__dict__, "turn_angle": 30.0})
    evaluate_planner(default, out, overwrite=True, progress=False)
    recorded = json.loads((out / "run.json").read_text())
    del recorded["config"]["turn_angle"]
    write_json(out / "run.json", recorded, overwrite=True)
    assert evaluate_planner(default, out, progress=False)["num_episodes"] == 1


def test_cli_takes_turn_angle(small_scene, tmp_path):
    from navkit.cli.main import main

    episodes = tmp_path / "episodes.json"
    write_json(episodes, {"episodes": [{
        "episode_id": "0", "scene_id": "small", "start_position": [4.6, 0.0, 1.5],
        "start_rotation": [0.0, 0.7071068, 0.0, 0.7071068], "goals": [{"position": [1.5, 0.0, 1.5], "radius": 0.2}],
        "info": {}, "shortest_paths": None, "start_room": None}]})
    args = ["eval", "--planner", "known", "--scenes-dir", str(small_scene.parent), "--episodes", str(episodes),
            "--max-steps", "80", "-o", str(tmp_path / "run")]
    assert main(args + ["--turn-angle", "10"]) == 0
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["turn_angle"] == 10.0
    assert main(args + ["--turn-angle", "0"]) == 2  # a usage error
