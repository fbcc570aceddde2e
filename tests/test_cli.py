"""The command line (navkit.cli): help, version, the perception stages end to end, and errors.

Commands run in-process: ``CliRunner`` on ``cli`` for output, ``main([...])`` for exit codes
(``main`` turns a NavkitError into one line on stderr and exit 1; usage errors exit 2).
Frames are rendered at 64 x 64 on the small hand-made scene of conftest.py, from the middle of
room A (x 1.5, z 1.5), whose walls stand 1.5 m away on every side.
"""

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy import ndimage

from conftest import FOUR_YAWS, PNG_MAGIC, ROOM_CENTRES, cli_error, run_cli, run_main, write_poses
from navkit import __version__
from navkit.artifacts import open_artifact
from navkit.cli.main import cli, main
from navkit.errors import NavkitError
from navkit.grid import FREE, OCCUPIED, UNKNOWN, GridSpec
from navkit.scene.io import load_scene

SIZE = 64
#: Four views from the middle of room A: -z, -x (left), +z, +x (through the door into B).
YAWS = FOUR_YAWS
ROBOT = ROOM_CENTRES["A"]


def assert_png(path):
    import matplotlib.image

    assert path.read_bytes()[:8] == PNG_MAGIC
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 50 and image.shape[1] > 50
    assert image[..., :3].std() > 0.01  # not a blank canvas


@pytest.fixture(scope="module")
def runner():
    return CliRunner()


@pytest.fixture(scope="module")
def pipeline(small_scene, tmp_path_factory, runner):
    """render -> map, map --oracle -> frontiers, once for the module; returns the paths."""
    out = tmp_path_factory.mktemp("pipeline")
    poses = write_poses(out / "poses.json", [{"position": list(ROBOT), "yaw": yaw} for yaw in YAWS])
    paths = {"scene": small_scene, "poses": poses, "frames": out / "frames.zarr", "maps": out / "maps.zarr",
             "oracle": out / "oracle.zarr", "frontiers": out / "frontiers.zarr", "dir": out}
    run_cli(runner, "render", small_scene, "--poses", poses, "--width", SIZE, "--height", SIZE, "-o", paths["frames"])
    run_cli(runner, "map", paths["frames"], "-o", paths["maps"])
    run_cli(runner, "map", paths["frames"], "--oracle", small_scene, "-o", paths["oracle"])
    run_cli(runner, "frontiers", paths["maps"], "-o", paths["frontiers"])
    return paths


# --------------------------------------------------------------------------- version and help


def test_version(runner, capsys):
    result = runner.invoke(cli, ["--version"])
    assert result.exit_code == 0
    assert result.output == f"navkit, version {__version__}\n"
    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"navkit, version {__version__}\n"


def test_the_command_lists_keep_each_commands_first_sentence_whole(runner):
    for args, group in (([], cli), (["scene"], cli.commands["scene"])):
        result = runner.invoke(cli, [*args, "--help"], terminal_width=80)
        listing = " ".join(result.output.split("Commands:")[1].split())
        assert "..." not in listing
        for name, command in group.commands.items():
            sentence = " ".join(command.get_short_help_str(limit=200).split())
            assert f"{name} {sentence}" in listing, name


def _command_paths(group=cli, prefix=()):
    yield prefix
    for name, command in group.commands.items():
        if hasattr(command, "commands"):
            yield from _command_paths(command, prefix + (name,))
        else:
            yield prefix + (name,)


COMMAND_PATHS = list(_command_paths())


def test_every_pipeline_command_is_registered():
    names = {path[0] for path in COMMAND_PATHS if path}
    assert {"scene", "episodes", "render", "map", "frontiers", "label", "train", "plan", "eval", "inspect",
            "show"} <= names
    assert ("scene", "generate") in COMMAND_PATHS and ("scene", "import-mp3d") in COMMAND_PATHS


@pytest.mark.parametrize("path", COMMAND_PATHS, ids=lambda p: " ".join(p) or "navkit")
def test_help_ends_with_an_example(runner, path):
    result = runner.invoke(cli, [*path, "--help"], prog_name="navkit")
    assert result.exit_code == 0, result.output
    text = result.output
    assert text.startswith(f"Usage: navkit {' '.join(path)}".rstrip())
    description = text.split("\nOptions:")[0]
    paragraphs = [p for p in description.split("\n\n") if p.strip()]
    example = paragraphs[-1].splitlines()
    # The description's last paragraph is the example: "Example:" then command lines.
    assert example[0].strip() == "Example:", description
    commands = [line.strip() for line in example[1:]]
    assert commands, description
    indent = len(example[1]) - len(example[1].lstrip())
    for line in example[1:]:
        # each line is a command, or a continuation indented deeper
        assert line.strip().startswith("navkit ") or len(line) - len(line.lstrip()) > indent, line
    own = f"navkit {' '.join(path)}".rstrip() + " "
    assert any(command.startswith(own) for command in commands), (own, commands)


# --------------------------------------------------------------------------- scene generate + show


def test_scene_generate_then_show_and_inspect(runner, tmp_path):
    scene_dir = tmp_path / "scenes" / "apt0"
    assert main(["scene", "generate", "--style", "apartment", "--seed", "0", "-o", str(scene_dir)]) == 0
    scene = load_scene(scene_dir)
    assert scene.name == "apt0" and scene.floor_y == 0.0
    assert scene.meta["generator"]["seed"] == 0
    gt = scene.gt
    assert gt.navigable.any() and (gt.occupancy == OCCUPIED).any()
    png = tmp_path / "apt0.png"
    run_cli(runner, "show", scene_dir, "-o", png)
    assert_png(png)
    described = json.loads(run_cli(runner, "inspect", scene_dir, "--json").output)
    assert described["kind"] == "scene"
    assert described["gt_maps"]["kind"] == "scene_maps"
    assert described["gt_maps"]["arrays"]["occupancy"]["shape"] == [gt.grid.rows, gt.grid.cols]
    assert described["mesh_bytes"] == (scene_dir / "mesh.ply").stat().st_size


# --------------------------------------------------------------------------- render, map, frontiers


def test_render_writes_frames_with_known_depths(pipeline):
    with open_artifact(pipeline["frames"], "frames") as frames:
        assert frames["rgb"].shape == (4, SIZE, SIZE, 3) and frames["rgb"].dtype == np.uint8
        assert frames["depth"].shape == (4, SIZE, SIZE) and frames["depth"].dtype == np.float32
        assert frames["semantic"].shape == (4, SIZE, SIZE) and frames["semantic"].dtype == np.uint8
        pose = frames.read("pose")
        depth = frames.read("depth")
        semantic = frames.read("semantic")
        attrs = frames.attrs
    # pose = position + [0, sin(t/2), 0, cos(t/2)]
    expected = np.array([[*ROBOT, 0.0, np.sin(t / 2), 0.0, np.cos(t / 2)] for t in YAWS], np.float32)
    np.testing.assert_allclose(pose, expected, atol=1e-6)
    assert attrs["intrinsics"]["fx"] == pytest.approx(32.0) and attrs["intrinsics"]["cx"] == 32.0
    assert attrs["params"]["scene"] == str(pipeline["scene"])
    assert attrs["num_frames"] == 4
    centre = depth[:, SIZE // 2 - 1: SIZE // 2 + 1, SIZE // 2 - 1: SIZE // 2 + 1].mean(axis=(1, 2))
    # walls 1.5 m ahead at z = 0, x = 0, z = 3; the fourth view looks through the door at z 1..2
    # to room B's east wall at x = 6.1.
    np.testing.assert_allclose(centre, [1.5, 1.5, 1.5, 4.6], atol=0.01)
    assert (semantic[:, SIZE // 2, SIZE // 2] == 1).all()  # wall
    # The bottom row meets the floor: the ray through v = 63.5 drops (63.5 - 32) / 32 per metre
    # of depth, so it reaches y = 0 from the camera's 1.25 m at depth 1.25 * 32 / 31.5.
    np.testing.assert_allclose(depth[:3, -1, SIZE // 2], 1.25 * 32 / 31.5, atol=0.01)
    assert (semantic[:, -1, SIZE // 2] == 2).all()  # floor
    assert (semantic[:, 0, SIZE // 2] == 17).all()  # ceiling, 1.25 m above the camera


def test_map_uses_the_scene_grid_and_sees_walls(pipeline):
    scene = load_scene(pipeline["scene"])
    with open_artifact(pipeline["maps"], "maps") as maps:
        grid = GridSpec.from_attrs(maps.attrs["grid"])
        occupancy, observed = maps.read("occupancy"), maps.read("observed")
        assert maps.attrs["oracle"] is False and maps.attrs["num_steps"] == 4
    assert grid == scene.gt.grid  # the frames recorded the scene, so map used its grid
    assert occupancy.shape == grid.shape and occupancy.dtype == np.uint8
    np.testing.assert_array_equal(occupancy != UNKNOWN, observed)
    row, col = grid.world_to_cell(1.5, 0.75)  # between the robot and the north wall
    assert occupancy[row, col] == FREE
    # the cells holding the faces of the walls seen straight ahead (z = 0, x = 0, z = 3)
    for x, z in [(1.5, 0.02), (0.02, 1.5), (1.5, 3.02)]:
        assert occupancy[grid.world_to_cell(x, z)] == OCCUPIED, (x, z)
    assert occupancy[grid.world_to_cell(1.5, -0.07)] == UNKNOWN  # a wall's inside is never seen
    assert occupancy[grid.world_to_cell(4.6, 4.0)] == UNKNOWN  # room C is out of sight


def test_oracle_map_equals_ground_truth_where_observed(pipeline):
    gt = load_scene(pipeline["scene"]).gt
    with open_artifact(pipeline["oracle"], "maps") as oracle, open_artifact(pipeline["maps"], "maps") as built:
        assert oracle.attrs["oracle"] is True and oracle.attrs["params"]["oracle"] is True
        occupancy, semantic, observed = (oracle.read(n) for n in ("occupancy", "semantic", "observed"))
        built_observed = built.read("observed")
    assert observed.any() and not observed.all()
    np.testing.assert_array_equal(occupancy[observed], gt.occupancy[observed])
    np.testing.assert_array_equal(semantic[observed], gt.semantic[observed])
    assert (occupancy[~observed] == UNKNOWN).all()
    # The cells the built map observes, plus ground-truth obstacles next to obstacle hits (a wall
    # face on a cell border puts its hits in the cell in front of it).
    assert (observed >= built_observed).all()
    extra = observed & ~built_observed
    assert (gt.occupancy[extra] == 1).all()
    from scipy import ndimage

    with open_artifact(pipeline["maps"], "maps") as built:
        built_occupied = built.read("occupancy") == 1
    assert (extra <= ndimage.binary_dilation(built_occupied, structure=np.ones((3, 3), bool))).all()
    assert (semantic[observed] == 5).any()  # the table was seen


def test_frontiers_match_brute_force(pipeline):
    with open_artifact(pipeline["maps"], "maps") as maps:
        occupancy = maps.read("occupancy")
    with open_artifact(pipeline["frontiers"], "frontiers") as fr:
        id_map, ids = fr.read("id_map"), fr.read("frontier_id")
        sizes, subgoal, subgoal_xz = fr.read("size"), fr.read("subgoal_cell"), fr.read("subgoal_xz")
        grid = GridSpec.from_attrs(fr.attrs["grid"])
        assert fr.attrs["robot_xz"] == [ROBOT[0], ROBOT[2]]  # default: the last pose
        assert fr.attrs["num_frontiers"] == len(ids)
    # Brute force: free cells with an unknown 8-neighbour (off the grid counts as known).
    padded = np.pad(occupancy, 1, constant_values=FREE)
    near_unknown = np.zeros(occupancy.shape, bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            near_unknown |= padded[1 + dr: 1 + dr + occupancy.shape[0], 1 + dc: 1 + dc + occupancy.shape[1]] == UNKNOWN
    expected_mask = (occupancy == FREE) & near_unknown
    np.testing.assert_array_equal(id_map > 0, expected_mask)
    labels, count = ndimage.label(expected_mask, structure=np.ones((3, 3)))
    assert count == len(ids) > 0
    np.testing.assert_array_equal(ids, np.arange(1, count + 1))
    for k, fid in enumerate(ids):
        cells = np.argwhere(id_map == fid)
        assert sizes[k] == len(cells)
        assert len(np.unique(labels[id_map == fid])) == 1  # one connected component per id
        nearest = cells[np.argmin(((cells - cells.mean(axis=0)) ** 2).sum(axis=1))]
        np.testing.assert_array_equal(subgoal[k], nearest)
        np.testing.assert_allclose(subgoal_xz[k], grid.cell_centre(*nearest), atol=1e-6)


def test_show_frames_and_maps_with_frontiers(pipeline, runner):
    sheet = pipeline["dir"] / "frames.png"
    run_cli(runner, "show", pipeline["frames"], "-o", sheet)
    assert_png(sheet)
    picture = pipeline["dir"] / "map.png"
    run_cli(runner, "show", pipeline["maps"], "--frontiers", pipeline["frontiers"], "-o", picture)
    assert_png(picture)


def test_show_names_the_command_for_what_it_does_not_draw(pipeline, capsys, tmp_path):
    png = tmp_path / "x.png"
    line = cli_error(capsys, "show", pipeline["frontiers"], "-o", png)
    assert f"navkit show MAPS --frontiers {pipeline['frontiers']}" in line
    results = tmp_path / "results"
    results.mkdir()
    (results / "run.json").write_text("{}")
    line = cli_error(capsys, "show", results, "-o", png)
    assert "an unfinished eval run (rerun the navkit eval" in line and "navkit report" not in line
    (results / "summary.json").write_text("{}")
    line = cli_error(capsys, "show", results, "-o", png)
    assert "an eval results folder" in line and "navkit report" in line and "damaged" not in line
    (tmp_path / "m.pt").write_bytes(b"PK")
    assert "navkit inspect" in cli_error(capsys, "show", tmp_path / "m.pt", "-o", png)
    # A suite and a scene's own ground-truth maps point to the scene.
    scene = pipeline["scene"]
    line = cli_error(capsys, "show", scene.parent, "-o", png)
    assert "is a folder of scenes" in line and f"navkit show {scene.parent}/SCENE" in line
    line = cli_error(capsys, "show", scene / "gt_maps.zarr", "-o", png)
    assert f"drawn with the scene: navkit show {scene} -o {png}" in line
    # An episodes file and an eval summary are named for what they are, with what draws them.
    (tmp_path / "e.json").write_text(json.dumps({"episodes": []}))
    line = cli_error(capsys, "show", tmp_path / "e.json", "-o", png)
    assert "is an episodes file" in line and "RUN/episodes/" in line and "navkit plan" not in line
    (results / "summary.json").write_text(json.dumps({"planner": "optimistic", "spl": None}))
    line = cli_error(capsys, "show", results / "summary.json", "-o", png)
    assert "is an eval summary" in line and f"navkit report {results}" in line
    # --frontiers on anything but maps is refused rather than ignored.
    for path, what in ((pipeline["scene"], "a scene"), (pipeline["frames"], "a frames artifact")):
        line = cli_error(capsys, "show", path, "--frontiers", pipeline["frontiers"], "-o", png)
        assert f"the path is {what}: drop --frontiers" in line
    assert not png.exists()


def test_a_step_of_a_map_that_keeps_only_its_last_is_refused(pipeline, capsys, tmp_path):
    """The maps keep the last step only (no --every-step): that step is drawn, any other is
    refused in one line (an index past the poses once raised an IndexError)."""
    last = len(YAWS) - 1
    for step in (-1, last):
        code, _, err = run_main(capsys, "show", pipeline["maps"], "--step", step, "-o", tmp_path / f"{step}.png")
        assert code == 0, err
    for step in (0, last + 5, -7):
        assert "--every-step" in cli_error(capsys, "show", pipeline["maps"], "--step", step, "-o", tmp_path / "x.png")


def test_inspect_of_a_folder_of_runs_gives_a_line_a_run(capsys, tmp_path):
    done, stopped, known = tmp_path / "runs" / "opt", tmp_path / "runs" / "lsp", tmp_path / "runs" / "known"
    for run, config in ((done, {"planner": "optimistic", "oracle_map": True}), (stopped, {"planner": "lsp"}),
                        (known, {"planner": "known"})):
        run.mkdir(parents=True)
        (run / "run.json").write_text(json.dumps({"kind": "eval_run", "config": config, "num_episodes": 3}))
        (run / "episodes.jsonl").write_text(json.dumps({"episode_id": "0"}) + "\n")
    (done / "summary.json").write_text(json.dumps({"planner": "optimistic", "num_valid": 3, "spl": {"mean": 81.25}}))
    for row in range(1, 3):
        with open(done / "episodes.jsonl", "a") as handle:
            handle.write(json.dumps({"episode_id": str(row)}) + "\n")
    # An earlier, shorter pass's summary beside a stopped resume, and a run whose summary is torn.
    (stopped / "summary.json").write_text(json.dumps({"planner": "lsp", "num_valid": 1, "spl": {"mean": 50.0}}))
    torn = tmp_path / "runs" / "torn"
    shutil.copytree(done, torn)
    (torn / "summary.json").write_text('{"planner": "optim')
    code, out, _ = run_main(capsys, "inspect", tmp_path / "runs", "--json")
    assert code == 0
    description = json.loads(out)
    assert description["kind"] == "eval_runs" and description["runs"] == {
        "lsp": "lsp, built map: unfinished (1 of 3 episodes): rerun the navkit eval command that wrote it to resume it",
        "opt": "optimistic, oracle map: SPL 81.2 on 3 valid episodes",
        "known": "known, known map: unfinished (1 of 3 episodes): rerun the navkit eval command that wrote it to resume it",
        "torn": description["runs"]["torn"]}
    assert description["runs"]["torn"].startswith("unreadable: ") and "summary.json" in description["runs"]["torn"]


def _strict_loads(text):
    """json.loads that refuses NaN and infinities, as jq and JavaScript do."""
    def refuse(name):
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


def test_json_output_is_strict_where_the_figures_are_nan(capsys, tmp_path, monkeypatch):
    """A model's empty error bands (NaN) or a scene statistic that is NaN print as null under
    --json, not as Python's NaN."""
    import navkit.stages.scene as scene_stage
    from navkit.model import FrontierUNet, ModelConfig, save_checkpoint

    model = save_checkpoint(tmp_path / "m.pt", FrontierUNet(ModelConfig(base_channels=4, depth=1, downsample=2)),
                            metrics={"final": {"val_rs_mae_m": float("nan"), "bands": [1.0, float("inf")]}})
    code, out, _ = run_main(capsys, "inspect", model, "--json")
    assert code == 0 and _strict_loads(out)["metrics"]["final"] == {"val_rs_mae_m": None, "bands": [1.0, None]}
    monkeypatch.setattr(scene_stage, "collect_stats", lambda *a, **k: {"scenes": [{"ratio": float("nan")}]})
    code, out, _ = run_main(capsys, "scene", "stats", tmp_path, "--json")
    assert code == 0 and _strict_loads(out) == {"scenes": [{"ratio": None}]}
    # validate's rows (an AUC over no frontiers, an empty band) and compare's result likewise.
    import navkit.stages.compare as compare_stage
    import navkit.stages.validate as validate_stage

    rows = [{"model": "m.pt", "trained_on": [], "samples": 1, "ps_auc": float("nan"), "bands": [float("inf")]}]
    monkeypatch.setattr(validate_stage, "validate_checkpoints", lambda *a, **k: rows)
    code, out, _ = run_main(capsys, "validate", tmp_path, "--json")
    assert code == 0 and _strict_loads(out) == [{**rows[0], "ps_auc": None, "bands": [None]}]
    monkeypatch.setattr(compare_stage, "compare_runs", lambda *a, **k: {"warnings": [], "spl": float("nan")})
    code, out, _ = run_main(capsys, "compare", tmp_path, tmp_path, "--json")
    assert code == 0 and _strict_loads(out) == {"warnings": [], "spl": None}


def test_inspect_writes_none_for_what_a_model_lacks():
    from navkit.stages.inspect import format_description

    text = format_description({"kind": "model", "planner": {}, "provenance": None, "epoch": 3, "calibration": {"a": 1}})
    assert text.splitlines() == ["kind: model", "planner: none", "provenance: none", "epoch: 3", "calibration:",
                                 "  a: 1"]


def test_inspect_of_a_scene_without_its_mesh_says_it_is_incomplete(small_scene, capsys, tmp_path):
    import shutil

    scene = tmp_path / "scene"
    shutil.copytree(small_scene, scene)
    code, out, _ = run_main(capsys, "inspect", scene)
    assert code == 0 and "incomplete" not in out
    (scene / "mesh.ply").unlink()
    code, out, _ = run_main(capsys, "inspect", scene)
    assert code == 0 and "hint: incomplete: no mesh.ply, which rendering and the planners read" in out


def test_inspect_of_an_unfinished_eval_run_says_to_resume_it(capsys, tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    (results / "run.json").write_text(json.dumps({"kind": "eval_run", "config": {"planner": "optimistic"},
                                                  "num_episodes": 5}))
    (results / "episodes.jsonl").write_text(json.dumps({"episode_id": "0"}) + "\n" + json.dumps({"episode_id": "1"}) + "\n")
    code, out, _ = run_main(capsys, "inspect", results, "--json")
    assert code == 0
    description = json.loads(out)
    assert description["kind"] == "eval_results" and description["finished_episodes"] == 2
    assert description["num_episodes"] == 5
    assert description["hint"].startswith("unfinished (2 of 5 episodes): rerun") and "resume" in description["hint"]
    # Finished, it shows its summary and what it was run with.
    (results / "summary.json").write_text(json.dumps({"planner": "optimistic", "num_valid": 2}))
    inputs = [{"path": "test.json.gz", "sha256": "a" * 64}]
    (results / "run.json").write_text(json.dumps({"kind": "eval_run", "inputs": inputs,
                                                  "config": {"planner": "optimistic", "max_steps": 500}}))
    code, out, _ = run_main(capsys, "inspect", results, "--json")
    description = json.loads(out)
    assert description["summary"]["num_valid"] == 2 and description["config"]["max_steps"] == 500
    assert description["inputs"] == inputs


def test_frames_are_not_mapped_on_another_scene(pipeline, capsys, tmp_path):
    """The frames record their scene's scene.json hash: mapping them with another scene's grid
    and ground truth is refused; the same scene copied elsewhere is taken."""
    from conftest import build_small_scene

    copy = tmp_path / "copy"
    shutil.copytree(pipeline["scene"], copy)
    code, _, err = run_main(capsys, "map", pipeline["frames"], "--oracle", copy, "-o", tmp_path / "ok.zarr")
    assert code == 0, err
    other = build_small_scene(tmp_path / "other")
    meta = json.loads((other / "scene.json").read_text())
    meta["name"] = "other"
    (other / "scene.json").write_text(json.dumps(meta))
    for flag in ("--oracle", "--scene"):
        line = cli_error(capsys, "map", pipeline["frames"], flag, other, "-o", tmp_path / "m.zarr")
        assert "was rendered in another scene" in line
    assert not (tmp_path / "m.zarr").exists()


def test_frontiers_of_another_map_are_not_drawn_on_this_one(pipeline, capsys, tmp_path):
    from navkit.artifacts import write_artifact

    with open_artifact(pipeline["frontiers"]) as fr:
        names = {n: fr.read(n) for n in fr.array_names()}
        attrs = fr.attrs
    names["id_map"] = names["id_map"][:-3]  # a map three rows shorter
    other = tmp_path / "other-frontiers.zarr"
    with write_artifact(other, "frontiers", params=attrs.get("params")) as out:
        for name, value in names.items():
            out.create_array(name, value)
    line = cli_error(capsys, "show", pipeline["maps"], "--frontiers", other, "-o", tmp_path / "x.png")
    assert "pass the frontiers of this map" in line
    assert not (tmp_path / "x.png").exists()
    # Of a map of the same size (here the frontiers moved 7 cells over): their cells are no
    # frontier of this map.
    names["id_map"] = np.roll(names["id_map"], 7, axis=1)
    names["id_map"] = np.concatenate([names["id_map"], np.zeros((3, names["id_map"].shape[1]), np.int32)])
    shifted = tmp_path / "shifted-frontiers.zarr"
    with write_artifact(shifted, "frontiers", params=attrs.get("params")) as out:
        for name, value in names.items():
            out.create_array(name, value)
    line = cli_error(capsys, "show", pipeline["maps"], "--frontiers", shifted, "-o", tmp_path / "x.png")
    assert "was not found on this map" in line and "pass the frontiers of this map and step" in line
    assert not (tmp_path / "x.png").exists()
    assert main(["show", str(pipeline["maps"]), "--frontiers", str(pipeline["frontiers"]),
                 "-o", str(tmp_path / "ok.png")]) == 0


def test_inspect_text_and_json(pipeline, runner):
    text = run_cli(runner, "inspect", pipeline["frames"]).output
    assert "kind: frames" in text and "format: zarr" in text
    for name in ("depth", "pose", "rgb", "semantic"):
        assert f"  {name} " in text
    description = json.loads(run_cli(runner, "inspect", pipeline["maps"], "--json").output)
    assert description["kind"] == "maps" and description["format"] == "zarr"
    with open_artifact(pipeline["maps"]) as maps:
        for name in maps.array_names():
            entry = description["arrays"][name]
            assert entry["shape"] == list(maps[name].shape)
            assert entry["dtype"] == str(maps[name].dtype)
        assert description["attrs"] == maps.attrs
    assert set(description["arrays"]) == {"occupancy", "semantic", "observed", "pose"}


def test_render_to_hdf5_then_map(pipeline, runner, tmp_path):
    frames = tmp_path / "frames.h5"
    run_cli(runner, "render", pipeline["scene"], "--poses", pipeline["poses"], "--width", 16, "--height", 16,
            "-o", frames)
    run_cli(runner, "map", frames, "--scene", pipeline["scene"], "-o", tmp_path / "maps.h5")
    with open_artifact(frames, "frames") as artifact:
        assert artifact.hdf5 and artifact["depth"].shape == (4, 16, 16)
    with open_artifact(tmp_path / "maps.h5", "maps") as artifact:
        assert artifact.hdf5 and artifact.attrs["num_steps"] == 4


# --------------------------------------------------------------------------- user errors: one line, exit 1


def test_poses_with_nan_are_refused(pipeline, capsys, tmp_path):
    poses = tmp_path / "nan.json"
    poses.write_text('[{"position": [1.5, 0.0, NaN], "yaw": 0.0}]')
    line = cli_error(capsys, "render", pipeline["scene"], "--poses", poses, "-o", tmp_path / "f.zarr")
    assert "pose 0 contains NaN or infinite values" in line
    assert not (tmp_path / "f.zarr").exists()


def test_pose_outside_the_scene_is_refused(pipeline, capsys, tmp_path):
    poses = write_poses(tmp_path / "out.json", [{"position": list(ROBOT), "yaw": 0.0},
                                                {"position": [50.0, 0.0, 1.5], "yaw": 0.0}])
    line = cli_error(capsys, "render", pipeline["scene"], "--poses", poses, "-o", tmp_path / "f.zarr")
    assert "pose 1 at x=50.00, z=1.50 is outside the scene small" in line
    assert not (tmp_path / "f.zarr").exists()


def test_bad_poses_files(pipeline, capsys, tmp_path):
    cases = {
        "empty.json": ("[]", "non-empty JSON list"),
        "norot.json": ('[{"position": [1.5, 0.0, 1.5]}]', "neither 'rotation'"),
        "short.json": ('[{"position": [1.5, 0.0], "yaw": 0}]', "position must have 3 numbers"),
        "zero.json": ('[{"position": [1.5, 0.0, 1.5], "rotation": [0, 0, 0, 0]}]', "zero length"),
        "broken.json": ('[{"position": ', "is not valid JSON"),
    }
    for name, (text, message) in cases.items():
        (tmp_path / name).write_text(text)
        line = cli_error(capsys, "render", pipeline["scene"], "--poses", tmp_path / name, "-o", tmp_path / "f.zarr")
        assert message in line, line


def _copy_scene(pipeline, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(pipeline["scene"], copy)
    return copy


def test_truncated_mesh_is_refused(pipeline, capsys, tmp_path):
    scene = _copy_scene(pipeline, tmp_path)
    mesh = scene / "mesh.ply"
    data = mesh.read_bytes()
    mesh.write_bytes(data[: len(data) // 2])
    line = cli_error(capsys, "render", scene, "--poses", pipeline["poses"], "-o", tmp_path / "f.zarr")
    assert "mesh.ply" in line and "truncated" in line
    mesh.write_bytes(b"")
    line = cli_error(capsys, "render", scene, "--poses", pipeline["poses"], "-o", tmp_path / "f.zarr")
    assert "mesh.ply" in line
    mesh.unlink()
    line = cli_error(capsys, "render", scene, "--poses", pipeline["poses"], "-o", tmp_path / "f.zarr")
    assert "has no mesh.ply" in line
    assert not (tmp_path / "f.zarr").exists()


def test_ply_without_face_properties_is_refused(pipeline, capsys, tmp_path):
    scene = _copy_scene(pipeline, tmp_path)
    header = ["ply", "format ascii 1.0", "element vertex 3", "property float x", "property float y",
              "property float z", "element face 1", "property list uchar int vertex_indices", "end_header"]
    body = ["0 0 0", "1 0 0", "0 0 1", "3 0 2 1"]
    (scene / "mesh.ply").write_text("\n".join(header + body) + "\n")
    line = cli_error(capsys, "render", scene, "--poses", pipeline["poses"], "-o", tmp_path / "f.zarr")
    assert "no face property 'category'" in line
    # and a PLY with no faces at all
    (scene / "mesh.ply").write_text("\n".join(header[:6] + ["end_header"] + body[:3]) + "\n")
    line = cli_error(capsys, "render", scene, "--poses", pipeline["poses"], "-o", tmp_path / "f.zarr")
    assert "no 'face' element" in line


def test_existing_output_needs_overwrite(pipeline, capsys, runner):
    frames = pipeline["dir"] / "frames.zarr"
    before = (frames / "zarr.json").read_bytes()
    line = cli_error(capsys, "render", pipeline["scene"], "--poses", pipeline["poses"], "-o", frames)
    assert line == f"navkit: error: {frames} already exists; pass --overwrite to replace it"
    assert (frames / "zarr.json").read_bytes() == before
    for args in (["map", pipeline["frames"], "-o", pipeline["maps"]],
                 ["frontiers", pipeline["maps"], "-o", pipeline["frontiers"]],
                 ["show", pipeline["maps"], "-o", pipeline["maps"]]):
        assert "already exists; pass --overwrite" in cli_error(capsys, *args)
    # --overwrite replaces the output (16 px frames now)
    copy = pipeline["dir"] / "frames_again.zarr"
    shutil.copytree(frames, copy)
    run_cli(runner, "render", pipeline["scene"], "--poses", pipeline["poses"], "--width", 16, "--height", 16,
            "-o", copy, "--overwrite")
    with open_artifact(copy, "frames") as artifact:
        assert artifact["depth"].shape == (4, 16, 16)


def test_inspect_of_a_non_artifact(capsys, tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    line = cli_error(capsys, "inspect", tmp_path / "notes.txt")
    assert "is not a navkit artifact" in line
    (tmp_path / "folder").mkdir()
    line = cli_error(capsys, "inspect", tmp_path / "folder")
    assert "is a folder, not a navkit artifact" in line and "damaged" not in line
    (tmp_path / "empty.zarr").mkdir()
    assert "cannot be read as Zarr" in cli_error(capsys, "inspect", tmp_path / "empty.zarr")
    (tmp_path / "junk.h5").write_bytes(b"\0" * 100)
    assert "cannot be read as HDF5" in cli_error(capsys, "inspect", tmp_path / "junk.h5")


def test_inspect_of_malformed_episodes(capsys, tmp_path):
    from navkit.artifacts import write_json

    write_json(tmp_path / "text.json.gz", {"episodes": "x"})
    assert "is not a PointNav-v1 dataset" in cli_error(capsys, "inspect", tmp_path / "text.json.gz")
    good = {"episode_id": "0", "scene_id": "apt0", "start_position": [0, 0, 0], "start_rotation": [0, 0, 0, 1],
            "goals": [{"position": [1, 0, 0], "radius": 0.2}], "info": {"geodesic_distance": 1.0}}
    write_json(tmp_path / "mixed.json.gz", {"episodes": [1, {"info": 3}, good]})
    code, out, _ = run_main(capsys, "inspect", tmp_path / "mixed.json.gz", "--json")
    description = json.loads(out)
    assert code == 0 and description["episodes"] == 3 and description["malformed"] == 2
    assert description["scenes"] == ["apt0"] and description["geodesic_m"]["max"] == 1.0


def test_damaged_artifact_is_a_user_error(pipeline, capsys, tmp_path):
    maps = tmp_path / "maps.zarr"
    shutil.copytree(pipeline["maps"], maps)
    (maps / "occupancy" / "zarr.json").write_text("garbage")
    assert "damaged" in cli_error(capsys, "inspect", maps)
    assert "damaged" in cli_error(capsys, "frontiers", maps, "-o", tmp_path / "f.zarr")


def test_an_error_mid_progress_bar_starts_its_own_line(capsys, tmp_path):
    # scene stats draws a bar over its scenes and fails on the second: the bar is closed (its
    # line ended) before the error is printed, and is not drawn again after it.
    good, bad = tmp_path / "good", tmp_path / "bad"
    assert main(["scene", "generate", "--style", "apartment", "--seed", "0", "-o", str(good)]) == 0
    shutil.copytree(good, bad)
    (bad / "scene.json").write_text("{")
    code, _, err = run_main(capsys, "scene", "stats", good, bad, good, "--pairs", "5")
    assert code == 1
    assert "scene stats:" in err  # the bar was drawn
    before, error = err.split("navkit: error: ")
    assert before.endswith("\n"), err
    assert error.count("\n") == 1 and error.endswith("\n"), err
    assert "scene.json is not valid JSON" in error


def test_an_unwritable_output_folder_is_one_line_before_any_work(pipeline, capsys, tmp_path, make_read_only,
                                                                  monkeypatch):
    import navkit.frontiers

    monkeypatch.setattr(navkit.frontiers, "extract_frontiers", lambda *a, **k: pytest.fail("worked"))
    (tmp_path / "out").mkdir()
    folder = make_read_only(tmp_path / "out")
    line = cli_error(capsys, "frontiers", pipeline["maps"], "-o", folder / "f.zarr")
    assert "out is not writable, so" in line and "make the folder writable" in line
    assert list(folder.iterdir()) == []


def test_an_output_that_is_or_holds_the_stages_input_is_refused_even_with_overwrite(pipeline, capsys, tmp_path):
    """Replacing the output would delete the input: refused before anything is read or written."""
    work = tmp_path / "work"
    shutil.copytree(pipeline["dir"], work)
    before = {p: p.stat().st_mtime_ns for p in work.rglob("*")}
    for args, says in (
            (["map", work / "frames.zarr", "-o", work / "frames.zarr"], "frames.zarr is the input"),
            (["map", work / "frames.zarr", "--oracle", pipeline["scene"], "-o", pipeline["scene"]], "is the input"),
            (["frontiers", work / "maps.zarr", "-o", work / "maps.zarr"], "maps.zarr is the input"),
            (["render", pipeline["scene"], "--poses", work / "poses.json", "-o", work], "work holds the input")):
        line = cli_error(capsys, *args, "--overwrite")
        assert says in line and "write the output elsewhere" in line, line
    assert {p: p.stat().st_mtime_ns for p in work.rglob("*")} == before
    assert (pipeline["scene"] / "scene.json").is_file()


def test_an_existing_output_inside_an_input_scene_is_not_replaced(pipeline, capsys, tmp_path):
    """--overwrite on a path in a scene an input holds (its gt_maps.zarr or scene.json, a scene
    of --scenes-dir, also one reached through a link) would damage it: refused, and nothing in
    it changes. Other outputs inside an input folder are written and replaced."""
    suite, store = tmp_path / "suite", tmp_path / "store"
    scene = suite / "small"
    shutil.copytree(pipeline["scene"], scene)
    shutil.copytree(pipeline["scene"], store / "other")
    (suite / "other").symlink_to(store / "other", target_is_directory=True)
    episodes = tmp_path / "e.json"
    assert main(["episodes", str(suite), "-n", "1", "-o", str(episodes)]) == 0
    before = {p: p.stat().st_mtime_ns for p in [*suite.rglob("*"), *store.rglob("*")]}
    for args, part in (
            (["render", scene, "--poses", pipeline["poses"], "-o", scene / "gt_maps.zarr"], "lies inside the scene"),
            (["map", pipeline["frames"], "--oracle", scene, "-o", scene / "gt_maps.zarr"], "lies inside the scene"),
            (["label", scene, "--trials", 1, "--max-steps", 5, "-o", scene / "gt_maps.zarr"], "lies inside the scene"),
            (["episodes", suite, "-n", 1, "-o", scene / "scene.json"], "lies inside the scene"),
            (["episodes", suite, "-n", 1, "-o", store / "other" / "scene.json"], "lies inside the scene"),
            (["eval", "--planner", "optimistic", "--scenes-dir", suite, "--episodes", episodes, "-o", scene],
             "is the scene"),
            (["eval", "--planner", "optimistic", "--scenes-dir", suite, "--episodes", episodes, "-o", store / "other"],
             "is the input")):
        line = cli_error(capsys, *args, "--overwrite")
        assert part in line and "write the output elsewhere" in line, line
    line = cli_error(capsys, "eval", "--planner", "optimistic", "--scenes-dir", suite, "--episodes", episodes,
                     "-o", scene)  # a scene it reads, without --overwrite too
    assert f"the output {scene} is the input {scene};" in line
    lone = store / "lone"
    shutil.copytree(pipeline["scene"], lone)
    line = cli_error(capsys, "eval", "--planner", "optimistic", "--scenes-dir", suite, "--episodes", episodes,
                     "-o", lone)  # a scene it does not read: --overwrite, which would delete it, is not offered
    assert line == f"navkit: error: {lone} is a scene directory; write the eval run to another folder"
    before[lone] = lone.stat().st_mtime_ns
    before.update({p: p.stat().st_mtime_ns for p in lone.rglob("*")})
    assert {p: p.stat().st_mtime_ns for p in [*suite.rglob("*"), *store.rglob("*")]} == before
    for _ in range(2):  # written, then replaced: not part of a scene
        assert main(["episodes", str(suite), "-n", "1", "-o", str(suite / "test.json.gz"), "--overwrite"]) == 0
    assert main(["render", str(scene), "--poses", str(pipeline["poses"]), "--width", "8", "--height", "8",
                 "-o", str(scene / "frames.zarr")]) == 0  # new inside a scene: written
    assert (scene / "frames.zarr").is_dir()


@pytest.mark.parametrize("option,value", [("--hfov", "nan"), ("--ps-noise", "nan"), ("--depth-noise", "inf"),
                                          ("--turn-angle", "nan"), ("--rank-weight", "inf"), ("--save-prob", "nan"),
                                          ("--wall-height", "-inf")])
def test_real_valued_options_refuse_nan_and_infinity(pipeline, capsys, tmp_path, option, value):
    """NaN compares false with every bound, so a range check alone lets it through (and with it
    black frames, NaN weights or a run.json that is not JSON)."""
    out = tmp_path / "out"
    command = {"--hfov": ["render", pipeline["scene"], "--poses", pipeline["poses"], "-o", out / "f.zarr"],
               "--ps-noise": ["eval", "--planner", "lsp-truth", "--scenes-dir", tmp_path, "--episodes", "e.json",
                              "-o", out],
               "--depth-noise": ["eval", "--planner", "optimistic", "--scenes-dir", tmp_path, "--episodes", "e.json",
                                 "-o", out],
               "--turn-angle": ["tune", "m.pt", "--scenes-dir", tmp_path, "--episodes", "e.json", "-o", out / "m.pt"],
               "--rank-weight": ["train", "d.zarr", "-o", out / "m.pt"],
               "--save-prob": ["label", pipeline["scene"], "-o", out / "d.zarr"],
               "--wall-height": ["scene", "import-floorplan", "plan.yaml", "-o", out / "s"]}[option]
    words = 2 if command[0] == "scene" else 1  # the option first: click checks in the order given
    err = cli_error(capsys, *command[:words], option, value, *command[words:], code=2)
    assert f"Invalid value for '{option}': '{value}' is not a finite number." in err, err
    assert not out.exists()


def test_map_warns_when_the_scene_its_frames_were_rendered_in_is_gone(pipeline, capsys, tmp_path):
    scene = tmp_path / "moved"
    shutil.copytree(pipeline["scene"], scene)
    frames = tmp_path / "frames.zarr"
    assert main(["render", str(scene), "--poses", str(pipeline["poses"]), "--width", "8", "--height", "8",
                 "-o", str(frames)]) == 0
    code, _, err = run_main(capsys, "map", frames, "-o", tmp_path / "here.zarr")
    assert code == 0 and "warning" not in err, err
    scene.rename(tmp_path / "elsewhere")
    code, _, err = run_main(capsys, "map", frames, "-o", tmp_path / "gone.zarr")
    assert code == 0, err
    assert f"navkit: warning: the scene the frames were rendered in, {scene} (the path render was given), is not " \
           "found from here" in err
    assert "pass --scene DIR to map on its grid" in err
    code, _, err = run_main(capsys, "map", frames, "--scene", tmp_path / "elsewhere", "-o", tmp_path / "given.zarr")
    assert code == 0 and "warning" not in err, err


def test_the_machines_os_errors_are_user_errors_and_others_internal(capsys, monkeypatch):
    """Permission, read-only and full-disk errors met mid-stage are one line saying what to do;
    any other OSError is a bug, reported as an internal error."""
    import errno

    import navkit.cli.main as cli_main

    for number, says in ((errno.EACCES, "check its permissions"), (errno.EROFS, "read-only"),
                         (errno.ENOSPC, "free some space")):
        def fail(args, number=number):
            raise OSError(number, os.strerror(number), "/data/maps.zarr")

        monkeypatch.setattr(cli_main, "_run", fail)
        line = cli_error(capsys, "inspect", "x")
        assert line.startswith(f"navkit: error: /data/maps.zarr: {os.strerror(number)}; ") and says in line
    monkeypatch.setattr(cli_main, "_run", lambda args: (_ for _ in ()).throw(OSError(errno.EIO, "I/O error")))
    assert "internal error: OSError" in cli_error(capsys, "inspect", "x", prefix="navkit: internal error")


def test_a_model_given_for_an_artifact_is_named_as_one(capsys, tmp_path):
    (tmp_path / "m.pt").write_bytes(b"PK\x03\x04")
    line = cli_error(capsys, "frontiers", tmp_path / "m.pt", "-o", tmp_path / "f.zarr")
    assert "m.pt is a model checkpoint (a command that takes one has --model), not a navkit artifact" in line


def test_wrong_kind_of_artifact(pipeline, capsys, tmp_path):
    line = cli_error(capsys, "map", pipeline["maps"], "-o", tmp_path / "m.zarr")
    assert "is a 'maps' artifact, expected 'frames'" in line
    line = cli_error(capsys, "frontiers", pipeline["frames"], "-o", tmp_path / "f.zarr")
    assert "is a 'frames' artifact, expected 'maps'" in line
    line = cli_error(capsys, "show", pipeline["frontiers"], "-o", tmp_path / "f.png")
    assert "holds frontiers, drawn on their map" in line
    assert not any(tmp_path.iterdir())


def test_frontiers_robot_off_the_map_or_in_an_obstacle(pipeline, capsys, tmp_path):
    out = tmp_path / "f.zarr"
    line = cli_error(capsys, "frontiers", pipeline["maps"], "--robot", "100,100", "-o", out)
    assert "--robot 100.00,100.00 is off the map" in line
    # the face of the north wall straight ahead of the first view is occupied on the map
    with open_artifact(pipeline["maps"], "maps") as maps:
        grid = GridSpec.from_attrs(maps.attrs["grid"])
        assert maps.read("occupancy")[grid.world_to_cell(1.5, 0.02)] == OCCUPIED
    line = cli_error(capsys, "frontiers", pipeline["maps"], "--robot", "1.5,0.02", "-o", out)
    assert "lies inside an obstacle" in line
    assert not out.exists()
    # from a free cell the same command works
    assert main(["frontiers", str(pipeline["maps"]), "--robot", "1.5,1.0", "-o", str(out)]) == 0
    with open_artifact(out, "frontiers") as fr:
        assert fr.attrs["robot_xz"] == [1.5, 1.0]


def test_frontiers_warn_when_the_inflation_leaves_no_clear_cell(pipeline, capsys, tmp_path):
    # Room A's walls stand 1.5 m (30 cells) from the robot: an inflation of 40 cells covers it all.
    code, out, err = run_main(capsys, "frontiers", pipeline["maps"], "--inflation", "40", "-o", tmp_path / "f.zarr")
    assert code == 0 and "navkit: warning: the inflation leaves no cell of the robot's free space clear" in err
    with open_artifact(tmp_path / "f.zarr", "frontiers") as fr:
        assert fr.attrs["params"]["cramped"] is True
    code, out, err = run_main(capsys, "frontiers", pipeline["maps"], "-o", tmp_path / "g.zarr")
    assert code == 0 and "warning" not in err
    with open_artifact(tmp_path / "g.zarr", "frontiers") as fr:
        assert fr.attrs["params"]["cramped"] is False


def test_user_errors_through_cli_runner_raise_navkit_error(pipeline, runner, tmp_path):
    result = runner.invoke(cli, ["frontiers", str(pipeline["maps"]), "--robot", "100,100", "-o",
                                 str(tmp_path / "f.zarr")])
    assert result.exit_code == 1
    assert isinstance(result.exception, NavkitError)


# --------------------------------------------------------------------------- usage errors: exit 2


@pytest.mark.parametrize("split", ["1:2", "a:b:c", "0:0:0", "1:-1:2"])
def test_bad_split_is_a_usage_error(capsys, tmp_path, split):
    err = cli_error(capsys, "scene", "generate", "--count", "3", "--split", split, "-o", tmp_path / "s", code=2)
    assert "Invalid value for '--split'" in err and "TRAIN:VAL:TEST" in err
    assert not (tmp_path / "s").exists()


def test_a_split_that_leaves_a_named_split_empty_is_refused(capsys, tmp_path):
    """2 scenes cannot fill 1:1:1, nor one building's plan 1:1:1 (its floors stay together):
    refused before anything is written, where an empty list would stop a workflow later."""
    err = cli_error(capsys, "scene", "generate", "--count", "2", "--split", "1:1:1", "-o", tmp_path / "s", code=2)
    assert "leaves test empty with 2 scenes" in err and "--count" in err
    plan = Path(__file__).resolve().parents[1] / "examples" / "plans" / "office.yaml"
    err = cli_error(capsys, "scene", "import-floorplan", plan, "--split-by-building", "1:1:1", "-o", tmp_path / "p",
                    code=2)
    assert "leaves val and test empty with 1 building" in err and "--split-by-building" in err
    assert not any(tmp_path.iterdir())
    # A split that names only what it can fill is taken.
    code, _, err = run_main(capsys, "scene", "generate", "--count", "2", "--split", "1:0:1", "--style", "office",
                            "-o", tmp_path / "s")
    assert code == 0, err


def test_split_without_count_is_a_usage_error(capsys, tmp_path):
    err = cli_error(capsys, "scene", "generate", "--split", "1:1:1", "-o", tmp_path / "s", code=2)
    assert "--split needs --count" in err


@pytest.mark.parametrize("robot", ["1,2,3", "abc", "1;2", "nan,1", "1,inf"])
def test_bad_robot_is_a_usage_error(pipeline, capsys, tmp_path, robot):
    err = cli_error(capsys, "frontiers", pipeline["maps"], "--robot", robot, "-o", tmp_path / "f.zarr", code=2)
    assert "Invalid value for '--robot'" in err
    assert not (tmp_path / "f.zarr").exists()


def test_missing_inputs_are_usage_errors(capsys, tmp_path):
    err = cli_error(capsys, "render", tmp_path / "nowhere", "--poses", tmp_path / "p.json", "-o", tmp_path / "f",
                    code=2)
    assert "does not exist" in err
    err = cli_error(capsys, "frobnicate", code=2)
    assert "No such command 'frobnicate'" in err


def test_inspect_names_every_dataset_of_a_model(tmp_path, capsys):
    """A model's long dataset list is printed whole, by the stems that name its scenes, not cut."""
    import torch

    from navkit.model import FrontierUNet, save_checkpoint

    torch.manual_seed(0)
    names = [f"gen-campus-{i:04d}" for i in range(20)] + ["33-3", "W11-1"]
    save_checkpoint(tmp_path / "m.pt", FrontierUNet(), datasets=[f"/data/train/{n}.zarr" for n in names])
    code, out, _ = run_main(capsys, "inspect", tmp_path / "m.pt")
    assert code == 0
    assert "datasets: 22 datasets (their paths: navkit inspect --json)" in out
    block = out.split("datasets: 22 datasets")[1].split("\nmetrics")[0]
    assert [n.strip() for n in " ".join(block.splitlines()[1:]).split(",")] == names
