"""``navkit plan``: one LSP decision on a saved map, checked against the expected-cost recursion."""

import itertools
import json

import numpy as np
import pytest

from navkit.artifacts import write_artifact
from navkit.cli.main import main
from navkit.expected_cost import ordering_cost
from navkit.grid import FREE, OCCUPIED, UNKNOWN, GridSpec

GRID = GridSpec(0.0, 0.0, 0.05, 60, 100)


def write_maps(path, occupancy, robot_xz):
    with write_artifact(path, "maps", params={"oracle": False}) as artifact:
        artifact.create_array("occupancy", occupancy)
        artifact.create_array("semantic", np.zeros_like(occupancy))
        artifact.create_array("observed", occupancy != UNKNOWN)
        artifact.create_array("pose", np.array([[robot_xz[0], 0.0, robot_xz[1], 0, 0, 0, 1]], np.float32))
        artifact.set_attrs(grid=GRID.to_attrs(), floor_y=0.0, num_steps=1, oracle=False)


@pytest.fixture
def room(tmp_path):
    """A known room with two openings (east and north) into unknown space; the robot inside."""
    occupancy = np.full(GRID.shape, UNKNOWN, np.uint8)
    occupancy[19:42, 9:42] = OCCUPIED
    occupancy[20:41, 10:41] = FREE
    occupancy[26:36, 41] = FREE
    occupancy[19, 18:28] = FREE
    robot = GRID.cell_centre(30, 25)
    write_maps(tmp_path / "maps.zarr", occupancy, robot)
    return tmp_path, occupancy, (float(robot[0]), float(robot[1]))


def test_plan_lists_every_frontier_and_picks_the_least_expected_cost(room, untrained_model_path, capsys):
    folder, _, robot = room
    goal = GRID.cell_centre(30, 90)
    code = main(["plan", str(folder / "maps.zarr"), "--goal", f"{goal[0]},{goal[1]}",
                 "--model", str(untrained_model_path), "-o", str(folder / "plan.json"),
                 "--png", str(folder / "plan.png")])
    assert code == 0
    assert capsys.readouterr().out.endswith(f"wrote {folder / 'plan.json'}\nwrote {folder / 'plan.png'}\n")
    plan = json.loads((folder / "plan.json").read_text())
    assert plan["mode"] == "frontier" and plan["robot_xz"] == pytest.approx(list(robot))
    frontiers = plan["frontiers"]
    assert len(frontiers) == 2  # the two openings
    for f in frontiers:
        assert set(f) >= {"id", "size", "subgoal_xz", "ps", "rs", "re", "distance", "q", "considered"}
        assert 0.0 <= f["ps"] <= 1.0 and f["rs"] >= 0 and f["re"] >= 0 and f["distance"] > 0
    ids = [f["id"] for f in frontiers]
    assert sorted(plan["ordering"]) == sorted(ids) and plan["chosen"] == plan["ordering"][0]
    # Q of the chosen frontier is the minimum, and equals the plan's expected cost.
    by_id = {f["id"]: f for f in frontiers}
    assert by_id[plan["chosen"]]["q"] == pytest.approx(min(f["q"] for f in frontiers))
    assert plan["expected_cost"] == pytest.approx(by_id[plan["chosen"]]["q"])
    # ... and is the brute-force minimum of Eq. 1 over orderings, given the distances it used.
    between = np.array(plan["frontier_distances"])
    assert between.shape == (2, 2) and (np.diag(between) == 0).all() and (between[~np.eye(2, dtype=bool)] > 0).all()
    props = {k: np.array([f[k] for f in frontiers]) for k in ("distance", "ps", "rs", "re")}
    costs = {order: ordering_cost(props["distance"], between, props["ps"], props["rs"], props["re"], order)
             for order in itertools.permutations(range(2))}
    best = min(costs, key=costs.get)
    assert plan["expected_cost"] == pytest.approx(costs[best], abs=1e-3)
    assert plan["ordering"] == [ids[i] for i in best]
    # Both openings are reached through known space: the robot heads for the chosen subgoal.
    assert plan["target_xz"] == pytest.approx(by_id[plan["chosen"]]["subgoal_xz"])
    assert plan["target_through_unknown"] is False
    assert (folder / "plan.png").stat().st_size > 1000


def test_plan_goes_to_a_goal_in_known_space(room, untrained_model_path):
    folder, _, _ = room
    goal = GRID.cell_centre(35, 35)
    assert main(["plan", str(folder / "maps.zarr"), "--goal", f"{goal[0]},{goal[1]}",
                 "--model", str(untrained_model_path), "-o", str(folder / "plan.json")]) == 0
    plan = json.loads((folder / "plan.json").read_text())
    assert plan["mode"] == "goal" and plan["frontiers"] == []


def test_plan_refuses_a_robot_inside_an_obstacle(room, untrained_model_path, capsys):
    folder, _, _ = room
    x, z = GRID.cell_centre(19, 30)  # on the room's wall
    code = main(["plan", str(folder / "maps.zarr"), "--goal", "4.0,1.5", "--robot", f"{x},{z}", "--model",
                 str(untrained_model_path), "-o", str(folder / "plan.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and err[0].startswith("navkit: error:") and "obstacle" in err[0]


def test_plan_refuses_a_robot_in_unknown_space_far_from_free_space(room, untrained_model_path, capsys):
    """The robot's own cell may be unseen (the planners start from the nearest free cell), but a
    position more than a metre from free space is not one a robot mapped from: refused."""
    folder, _, _ = room
    near = GRID.cell_centre(30, 55)  # 14 cells (0.70 m) east of the east opening's free cell (30, 41)
    far = GRID.cell_centre(30, 70)  # 29 cells: 1.45 m
    args = ["plan", str(folder / "maps.zarr"), "--goal", "4.0,1.5", "--model", str(untrained_model_path)]
    code = main(args + ["--robot", f"{far[0]},{far[1]}", "-o", str(folder / "far.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1, err
    assert "lies in unknown space on the map, 1.45 m from the nearest free cell" in err[0]
    assert not (folder / "far.json").exists()
    assert main(args + ["--robot", f"{near[0]},{near[1]}", "-o", str(folder / "near.json")]) == 0


def test_plan_refuses_a_damaged_model(room, tmp_path, capsys):
    folder, _, _ = room
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    code = main(["plan", str(folder / "maps.zarr"), "--goal", "4.0,1.5", "--model", str(bad), "-o",
                 str(folder / "plan.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and "checkpoint" in err[0]


def test_plan_takes_the_models_tuned_settings_for_its_one_decision(room, untrained_model_path, tmp_path):
    """A model tuned to shift P_S by +2 logits and cap R_E at 1 m (navkit tune) plans with
    both; its travel budget and decision interval span an episode, so one decision leaves them out."""
    import torch

    from navkit.planners import BIAS_CLIP, shift_logit

    folder, _, _ = room
    goal = GRID.cell_centre(30, 90)
    payload = torch.load(untrained_model_path, map_location="cpu", weights_only=True)
    payload["planner"] = {"ps_bias": 2.0, "max_re": 1.0, "fallback_after": 3.0, "replan_every": 2.0}
    torch.save(payload, tmp_path / "tuned.pt")
    plans = {}
    for name, model in (("plain", untrained_model_path), ("tuned", tmp_path / "tuned.pt")):
        assert main(["plan", str(folder / "maps.zarr"), "--goal", f"{goal[0]},{goal[1]}", "--model", str(model),
                     "-o", str(folder / f"{name}.json")]) == 0
        plans[name] = json.loads((folder / f"{name}.json").read_text())
    assert plans["plain"]["settings"] == {} and plans["tuned"]["settings"] == {"ps_bias": 2.0, "max_re": 1.0}
    plain, tuned = ({f["id"]: f for f in plans[k]["frontiers"]} for k in ("plain", "tuned"))
    assert sorted(plain) == sorted(tuned)
    for key in plain:
        assert tuned[key]["ps"] == pytest.approx(float(shift_logit(plain[key]["ps"], 2.0, clip=BIAS_CLIP)))
        assert tuned[key]["re"] == pytest.approx(min(plain[key]["re"], 1.0))


def test_plan_checks_both_outputs_before_writing_either(room, untrained_model_path, capsys):
    """An existing picture, one name for both outputs, an output that is an input, or a name
    of another format: refused, with nothing written and the inputs untouched."""
    from conftest import run_main

    folder, _, _ = room
    maps = folder / "maps.zarr"
    common = ["plan", maps, "--goal", "2.0,1.5", "--model", untrained_model_path]
    (folder / "old.png").write_bytes(b"kept")
    code, _, err = run_main(capsys, *common, "-o", folder / "new.json", "--png", folder / "old.png")
    assert code == 1 and "old.png already exists" in err and not (folder / "new.json").exists()
    code, _, err = run_main(capsys, *common, "-o", folder / "same.json", "--png", folder / "same.json",
                            "--overwrite")
    assert code == 2 and "names the same file as --png" in err and not (folder / "same.json").exists()
    code, _, err = run_main(capsys, *common, "-o", maps, "--overwrite")
    assert code == 2 and "is the maps the plan reads" in err and (maps / "zarr.json").is_file()
    code, _, err = run_main(capsys, *common, "--png", untrained_model_path, "--overwrite")
    assert code == 2 and "is the model the plan reads" in err
    code, _, err = run_main(capsys, *common, "-o", folder / "plan.png")
    assert code == 1 and "a plan is written as .json or .json.gz" in err and not (folder / "plan.png").exists()
    assert (folder / "old.png").read_bytes() == b"kept"
    assert run_main(capsys, *common, "-o", folder / "plan.json")[0] == 0
    assert json.loads((folder / "plan.json").read_text())["step"] == -1


def test_a_picture_in_an_unwritable_folder_leaves_the_plan_unwritten(room, untrained_model_path, capsys,
                                                                     make_read_only, tmp_path):
    from conftest import run_main

    folder, _, _ = room
    (tmp_path / "pictures").mkdir()
    pictures = make_read_only(tmp_path / "pictures")
    code, _, err = run_main(capsys, "plan", folder / "maps.zarr", "--goal", "2.0,1.5", "--model",
                            untrained_model_path, "-o", tmp_path / "plan.json", "--png", pictures / "plan.png")
    assert code == 1 and "pictures is not writable" in err and not (tmp_path / "plan.json").exists()
