"""The label stage on the small hand-made scene: artifact layout, mask consistency,
determinism, resume by extending the number of trials, and refusal of mismatched settings."""

from dataclasses import replace

import numpy as np
import pytest
from scipy import ndimage

from navkit.artifacts import open_artifact
from navkit.errors import NavkitError
from navkit.grid import GridSpec
from navkit.dataset import ARRAYS, CELL_ARRAYS, DENSE_ARRAYS, MAP_ARRAYS, SAMPLE_ARRAYS, VECTOR_ARRAYS, DatasetReader, FrontierDataset
from navkit.stages.label import LabelOptions, label_scene
from navkit.scene.io import load_scene

#: Short trials, most steps saved: enough samples to check, little rendering.
OPTIONS = LabelOptions(trials=2, save_prob=0.6, max_steps=10, seed=0)


def read_dataset(path):
    """Attributes and arrays: each stored array as ``raw[name]``, and every sample's dense
    arrays (:data:`SAMPLE_ARRAYS`, read back by DatasetReader) stacked, with the vectors."""
    with open_artifact(path, "dataset") as artifact:
        reader = DatasetReader(artifact)
        samples = [reader.sample(i) for i in range(len(reader))]
        data = {name: np.stack([s[name] for s in samples]) for name in SAMPLE_ARRAYS} if samples else {}
        data.update({name: artifact.read(name) for name in VECTOR_ARRAYS})
        data["raw"] = {name: artifact.read(name) for name in artifact.array_names()}
        return artifact.attrs, data


@pytest.fixture(scope="module")
def runs(small_scene, tmp_path_factory):
    """Dataset ``two`` (trials=2), a fresh ``four`` (trials=4), then ``two`` extended to 4."""
    root = tmp_path_factory.mktemp("label")
    two, four = root / "two.zarr", root / "four.zarr"
    result_two = label_scene(small_scene, two, OPTIONS, progress=False)
    snapshot_two = read_dataset(two)
    result_four = label_scene(small_scene, four, replace(OPTIONS, trials=4), progress=False)
    result_extended = label_scene(small_scene, two, replace(OPTIONS, trials=4), progress=False)
    return {"two": snapshot_two, "four": read_dataset(four), "extended": read_dataset(two), "path_two": two,
            "result_two": result_two, "result_four": result_four, "result_extended": result_extended}


def test_artifact_layout(runs, small_scene):
    attrs, data = runs["four"]
    scene = load_scene(small_scene)
    n = attrs["num_samples"]
    assert n == runs["result_four"]["samples"] > 0
    assert attrs["trials_done"] == 4 and attrs["scene"] == "small"
    assert GridSpec.from_attrs(attrs["grid"]) == scene.gt.grid
    r, c = scene.gt.grid.shape
    raw = data["raw"]
    assert attrs["schema_version"] == 2
    # On disk: the two maps dense, the labels on the frontier cells alone, sample after sample.
    for name in DENSE_ARRAYS:
        assert raw[name].shape == (n, r, c) and raw[name].dtype == np.uint8, name
    cells = int(raw["cell_count"].sum())
    assert raw["cell_count"].shape == (n,) and cells == int(data["mask_ps"].sum()) > 0
    for name, (shape, dtype) in CELL_ARRAYS.items():
        assert raw[name].shape == (cells,) + shape and raw[name].dtype == np.dtype(dtype), name
    starts = np.concatenate([[0], np.cumsum(raw["cell_count"])])
    for k in range(n):
        own = raw["cells"][starts[k]:starts[k + 1]]
        np.testing.assert_array_equal(own, np.argwhere(data["mask_ps"][k]))  # row-major, as argwhere
        np.testing.assert_array_equal(raw["goal_offset"][starts[k]:starts[k + 1]],
                                      data["goal_map"][k][:, own[:, 0], own[:, 1]].T)
    # Read back: dense maps of the grid's shape.
    for name, dtype in MAP_ARRAYS.items():
        assert data[name].shape == (n, r, c) and data[name].dtype == np.dtype(dtype), name
    assert data["goal_map"].shape == (n, 2, r, c) and data["goal_map"].dtype == np.float32
    for name, (shape, dtype) in VECTOR_ARRAYS.items():
        assert data[name].shape == (n,) + shape and data[name].dtype == np.dtype(dtype), name
    assert set(np.unique(data["episode"])) <= {0, 1, 2, 3}
    assert len(np.unique(data["episode"])) >= 3  # most trials saved something
    # Samples are in trial order, and in step order within a trial.
    order = np.lexsort((data["step"], data["episode"]))
    assert (order == np.arange(n)).all()
    assert (data["step"] >= 0).all() and (data["step"] < OPTIONS.max_steps).all()
    # The robot stood on navigable ground; every map holds only the three occupancy values.
    rows, cols = scene.gt.grid.world_to_cell(data["robot"][:, 0], data["robot"][:, 2])
    assert scene.gt.navigable[rows, cols].all()
    assert set(np.unique(data["occupancy"])) <= {0, 1, 2}


def test_masks_and_labels_are_consistent(runs):
    _, data = runs["four"]
    ps, rs, re = data["mask_ps"], data["mask_rs"], data["mask_re"]
    assert ((rs | re) == ps).all()
    assert not (rs & re).any()
    assert ps.reshape(len(ps), -1).any(axis=1).all()  # a sample is only saved with a labelled frontier
    label_ps = data["label_ps"]
    assert set(np.unique(label_ps[ps])) <= {0.0, 1.0}
    assert (label_ps[rs] == 1).all() and (label_ps[re] == 0).all()
    assert (label_ps[~ps] == 0).all() and (data["label_rs"][~rs] == 0).all() and (data["label_re"][~re] == 0).all()
    assert (data["label_rs"][rs] >= 0).all() and np.isfinite(data["label_rs"][rs]).all()
    # R_S is 0 only on a frontier that holds the goal's cell (navkit.labels: the goal is there).
    attrs, _ = runs["four"]
    grid = GridSpec.from_attrs(attrs["grid"])
    for sample in np.flatnonzero((rs & (data["label_rs"] == 0)).reshape(len(rs), -1).any(axis=1)):
        row, col = grid.world_to_cell(data["goal"][sample, 0], data["goal"][sample, 2])
        assert rs[sample, row, col] and data["label_rs"][sample, row, col] == 0
    assert (data["label_rs"][rs] > 0).any()
    # R_E may be 0: a frontier with no unknown ground-truth free space behind it (navkit.labels).
    assert (data["label_re"][re] >= 0).all() and np.isfinite(data["label_re"][re]).all()
    assert (data["label_re"][re] > 0).any()
    # Frontier cells are free cells of the partial map.
    assert (data["occupancy"][ps] == 2).all()
    # Frontiers are 8-connected groups of cells, so the per-sample counts are component counts.
    eight = np.ones((3, 3), bool)
    for k in range(len(ps)):
        assert data["frontier_count"][k] == ndimage.label(ps[k], structure=eight)[1]
        assert data["frontier_positive"][k] == ndimage.label(rs[k], structure=eight)[1]


def test_saved_labels_are_those_of_the_saved_map_against_the_ground_truth(runs, small_scene):
    """Each saved sample, relabelled from scratch: the frontiers of its partial map as seen from
    its robot cell, labelled against the scene's navigable ground with the seen floor beyond
    the robot's reach counted as unknown (navkit.labels) carry the values the dataset holds.
    This checks that the stage saves the labels of the map, goal and robot it saved (the library
    calls are the stage's own); on this small scene no sample has floor seen beyond the robot's
    reach, which test_a_step_sample_counts_floor_seen_beyond_the_robots_reach_as_unknown checks
    on a hand-made map."""
    from navkit.frontiers import extract_frontiers
    from navkit.grid import UNKNOWN, traversable_start
    from navkit.labels import beyond_known, label_frontiers

    attrs, data = runs["four"]
    scene = load_scene(small_scene)
    grid, inflation = scene.gt.grid, attrs["params"]["inflation_cells"]
    checked = 0
    for k in range(0, len(data["occupancy"]), 3):
        occupancy = data["occupancy"][k]
        robot = grid.world_to_cell(data["robot"][k, 0], data["robot"][k, 2])
        start = traversable_start(occupancy, robot, inflation) or robot
        frontiers = extract_frontiers(occupancy, robot_cell=start, inflation_cells=inflation,
                                      min_size=attrs["params"]["min_frontier_size"])
        goal = grid.world_to_cell(data["goal"][k, 0], data["goal"][k, 2])
        ps, rs, re = label_frontiers(gt_free=scene.gt.navigable, observed=occupancy != UNKNOWN,
                                     frontiers=frontiers.frontiers, goal_cell=goal, resolution=grid.resolution,
                                     beyond=beyond_known(occupancy, frontiers.reach_mask))
        labelled = np.zeros(grid.shape, bool)
        for frontier, p, r_s, r_e in zip(frontiers.frontiers, ps, rs, re):
            if not frontier.reachable:
                continue
            rows, cols = frontier.cells[:, 0], frontier.cells[:, 1]
            labelled[rows, cols] = True
            np.testing.assert_allclose(data["label_ps"][k][rows, cols], p)
            np.testing.assert_allclose(data["label_rs" if p == 1 else "label_re"][k][rows, cols],
                                       r_s if p == 1 else r_e, rtol=1e-5)
            checked += 1
        np.testing.assert_array_equal(labelled, data["mask_ps"][k])  # no other cell labelled
    assert checked >= 5


def test_a_step_sample_counts_floor_seen_beyond_the_robots_reach_as_unknown():
    """navkit.labels' pocket case, through the stage's own step: the robot's room (cols 0-3),
    two unknown columns, floor seen beyond them (cols 6-8), the goal in unknown space at col 12.
    Only through that seen floor does the robot's one frontier (col 3) lead to the goal, so its
    saved P_S is 1, and R_S the 9 cells to the goal; labelled with the seen floor as known
    ground, it would read P_S = 0."""
    from types import SimpleNamespace

    from navkit.labels import SceneLabeller
    from navkit.stages.label import step_sample

    grid = GridSpec(0.0, 0.0, 0.05, 5, 14)
    occupancy = np.zeros(grid.shape, np.uint8)
    occupancy[:, 0:4] = occupancy[:, 6:9] = 2
    mapper = SimpleNamespace(occupancy=occupancy, semantic=np.zeros_like(occupancy), observed=occupancy != 0)
    x, z = grid.cell_centre(2, 1)
    gx, gz = grid.cell_centre(2, 12)
    agent = SimpleNamespace(position=np.array([x, 0.0, z]))
    labeller = SceneLabeller(np.ones(grid.shape, bool), resolution=grid.resolution)
    packed = step_sample(labeller, grid, mapper, agent, SimpleNamespace(goal=np.array([gx, 0.0, gz])), step=4,
                         trial=1, inflation_cells=0, min_frontier_size=1)
    assert packed["cells"][:, 1].tolist() == [3] * 5  # the reachable frontier alone is labelled
    assert (packed["label_ps"] == 1).all() and packed["frontier_positive"] == 1
    assert np.all((9 * 0.05 - 1e-6 <= packed["label_rs"]) & (packed["label_rs"] <= 9.4 * 0.05))


def test_goal_channels_point_from_each_subgoal_to_the_goal(runs):
    """goal - goal_map on a frontier cell is that frontier's subgoal point: a cell of the mask."""
    attrs, data = runs["four"]
    grid = GridSpec.from_attrs(attrs["grid"])
    goal_map, mask = data["goal_map"], data["mask_ps"]
    assert (goal_map[:, 0][~mask] == 0).all() and (goal_map[:, 1][~mask] == 0).all()
    for k in range(0, len(mask), max(1, len(mask) // 8)):
        cells = np.argwhere(mask[k])
        sub_x = data["goal"][k, 0] - goal_map[k, 0][mask[k]]
        sub_z = data["goal"][k, 2] - goal_map[k, 1][mask[k]]
        rows, cols = grid.world_to_cell(sub_x + 1e-4, sub_z + 1e-4)  # cell centres, nudged off float ties
        assert mask[k][rows, cols].all()
        assert len(cells) == len(rows)


def test_deterministic_for_a_seed(runs):
    """Trials 0 and 1 of the fresh 4-trial run are exactly the 2-trial run's samples."""
    attrs2, two = runs["two"]
    _, four = runs["four"]
    n2 = attrs2["num_samples"]
    assert n2 == runs["result_two"]["samples"] > 0
    assert n2 == int((four["episode"] < 2).sum())
    for name in ARRAYS:
        rows = int(two["raw"]["cell_count"].sum()) if name in CELL_ARRAYS else n2
        np.testing.assert_array_equal(four["raw"][name][:rows], two["raw"][name], err_msg=name)


def test_resume_to_more_trials_equals_a_fresh_run(runs):
    attrs_e, extended = runs["extended"]
    attrs_f, four = runs["four"]
    assert attrs_e["num_samples"] == attrs_f["num_samples"]
    assert attrs_e["trials_done"] == 4
    assert runs["result_extended"]["new_samples"] == attrs_f["num_samples"] - runs["two"][0]["num_samples"]
    for name in ARRAYS:
        np.testing.assert_array_equal(extended["raw"][name], four["raw"][name], err_msg=name)


def test_finished_dataset_is_not_relabelled(runs, small_scene):
    result = label_scene(small_scene, runs["path_two"], replace(OPTIONS, trials=4), progress=False)
    assert result["new_samples"] == 0 and result["trials_done"] == 4
    assert read_dataset(runs["path_two"])[0]["num_samples"] == runs["extended"][0]["num_samples"]


def test_a_dataset_left_before_its_first_trial_is_relabelled_with_other_settings(small_scene, tmp_path, monkeypatch):
    """A run that failed at its first trial leaves a dataset with no trial; a rerun with other
    settings takes it over instead of refusing it (no work would be lost)."""
    import navkit.stages.label as stage

    out = tmp_path / "d.zarr"
    monkeypatch.setattr(stage, "_run_trial", lambda trial: (_ for _ in ()).throw(RuntimeError("first trial")))
    with pytest.raises(RuntimeError, match="first trial"):
        label_scene(small_scene, out, OPTIONS, progress=False)
    assert read_dataset(out)[0]["trials_done"] == 0
    monkeypatch.undo()
    other = replace(OPTIONS, trials=1, seed=5)
    result = label_scene(small_scene, out, other, progress=False)
    attrs, _ = read_dataset(out)
    assert result["trials_done"] == attrs["trials_done"] == 1 and attrs["params"]["seed"] == 5
    with pytest.raises(NavkitError, match="other settings"):  # now it holds a trial: refused as before
        label_scene(small_scene, out, replace(other, seed=6), progress=False)


def test_a_resume_of_a_copy_that_lost_a_chunk_is_refused_untouched(runs, small_scene, tmp_path):
    """A resume reads the committed cell counts to cut the per-cell arrays back: a lost chunk
    read as zeros would cut every sample's cells away. It is refused, and nothing changes."""
    import shutil

    copy = tmp_path / "copy.zarr"
    shutil.copytree(runs["path_two"], copy)
    shutil.rmtree(copy / "cell_count" / "c")
    with open_artifact(copy, "dataset") as artifact:
        shapes = {name: artifact[name].shape for name in ARRAYS}
    with pytest.raises(NavkitError, match="chunk cell_count/c/0 is missing"):
        label_scene(small_scene, copy, replace(OPTIONS, trials=6), progress=False)
    with open_artifact(copy, "dataset") as artifact:
        assert {name: artifact[name].shape for name in ARRAYS} == shapes


def test_the_scene_itself_as_the_output_is_refused_even_with_overwrite(small_scene):
    with pytest.raises(NavkitError, match="is the input .*; write the output elsewhere"):
        label_scene(small_scene, small_scene, OPTIONS, overwrite=True, progress=False)
    assert (small_scene / "scene.json").is_file()


def test_a_damaged_scene_is_refused_before_an_existing_dataset_is_replaced(runs, small_scene, tmp_path):
    """A truncated mesh.ply fails label before --overwrite replaces the dataset, and a new
    output is not left behind as an empty dataset."""
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(small_scene, broken)
    mesh = broken / "mesh.ply"
    mesh.write_bytes(mesh.read_bytes()[:5000])
    kept = tmp_path / "kept.zarr"
    shutil.copytree(runs["path_two"], kept)
    with pytest.raises(NavkitError, match="truncated"):
        label_scene(broken, kept, OPTIONS, overwrite=True, progress=False)
    assert read_dataset(kept)[0]["trials_done"] == 4
    with pytest.raises(NavkitError, match="truncated"):
        label_scene(broken, tmp_path / "new.zarr", OPTIONS, progress=False)
    assert not (tmp_path / "new.zarr").exists()


@pytest.mark.parametrize("change", [dict(save_prob=0.3), dict(seed=1), dict(map="oracle"), dict(max_steps=11)])
def test_mismatched_settings_raise(runs, small_scene, change):
    with pytest.raises(NavkitError, match="other settings"):
        label_scene(small_scene, runs["path_two"], replace(OPTIONS, trials=5, **change), progress=False)
    assert read_dataset(runs["path_two"])[0]["trials_done"] == 4  # untouched


def test_another_seed_gives_other_trials(runs, small_scene, tmp_path):
    label_scene(small_scene, tmp_path / "seed1.zarr", replace(OPTIONS, trials=1, seed=1), progress=False)
    attrs, other = read_dataset(tmp_path / "seed1.zarr")
    _, four = runs["four"]
    first = four["episode"] == 0
    assert not np.array_equal(other["goal"][:1], four["goal"][first][:1]) or \
        not np.array_equal(other["robot"][:1], four["robot"][first][:1])


# --------------------------------------------------------------------------- LSP-driven trials (DAgger)


def test_lsp_trials_follow_the_lsp_planner_and_record_the_model(small_scene, untrained_model_path, tmp_path,
                                                                 monkeypatch):
    import hashlib

    from navkit.closedloop import LoopOptions, run_episode
    from navkit.stages.label import trial_episode
    from navkit.model import load_checkpoint
    from navkit.planners import LSPPlanner
    from navkit.raycast import Renderer

    calls = []
    plan = LSPPlanner.plan
    monkeypatch.setattr(LSPPlanner, "plan", lambda self, context: calls.append(context.step) or plan(self, context))
    options = replace(OPTIONS, trials=1, save_prob=1.0, planner="lsp", model=str(untrained_model_path))
    out = tmp_path / "lsp.zarr"
    label_scene(small_scene, out, options, progress=False)
    assert calls  # the trials were planned by LSP
    attrs, data = read_dataset(out)
    params = attrs["params"]
    assert params["planner"] == "lsp" and "model" not in params
    assert params["model_sha256"] == hashlib.sha256(untrained_model_path.read_bytes()).hexdigest()
    assert any(entry.get("sha256") == params["model_sha256"] for entry in attrs["inputs"])
    # Every saved step lies on the trajectory the LSP planner drives, reproduced here on its own.
    calls.clear()
    scene = load_scene(small_scene)
    model, _ = load_checkpoint(untrained_model_path, device="cpu")
    _, record = run_episode(scene, Renderer(scene.mesh), trial_episode(scene, 0, OPTIONS.seed), LSPPlanner(model),
                            LoopOptions(max_steps=OPTIONS.max_steps, seed=0))
    positions = np.asarray(record.positions, np.float32)
    assert attrs["num_samples"] > 0
    for robot in data["robot"]:
        assert np.abs(positions - robot[[0, 2]]).max(axis=1).min() < 1e-3  # the record rounds to 0.1 mm


def test_lsp_trials_plan_with_the_models_tuned_settings(small_scene, untrained_model_path, tmp_path):
    import torch

    import navkit.stages.label as stage

    payload = torch.load(untrained_model_path, map_location="cpu", weights_only=True)
    payload["planner"] = {"ps_bias": 2.5, "max_re": 15.0, "fallback_after": 3.0}
    torch.save(payload, tmp_path / "tuned.pt")
    options = replace(OPTIONS, trials=1, planner="lsp", model=str(tmp_path / "tuned.pt"))
    stage._init_worker(str(small_scene), options)
    planner = stage._trial_planner(stage._WORKER["options"])
    assert (planner.ps_bias, planner.max_re, planner.max_detour, planner._travel.factor) == (2.5, 15.0, None, 3.0)


def test_lsp_trial_settings_are_checked(small_scene, untrained_model_path, tmp_path):
    from navkit.model import shipped_model_path

    # As eval --planner lsp: without a model, the shipped one drives the trials.
    assert LabelOptions(planner="lsp").model == str(shipped_model_path())
    with pytest.raises(NavkitError, match="lsp trials only"):
        LabelOptions(model=str(untrained_model_path))
    with pytest.raises(NavkitError, match="optimistic or the lsp"):
        LabelOptions(planner="known")
    with pytest.raises(NavkitError, match="does not exist"):
        LabelOptions(planner="lsp", model=str(tmp_path / "missing.pt"))
    # Optimistic datasets keep the identity they were written with before LSP trials existed.
    assert "planner" not in OPTIONS.identity() and "model_sha256" not in OPTIONS.identity()
    # Extending an LSP dataset with another model is refused: its samples came from the first.
    out = tmp_path / "lsp.zarr"
    options = replace(OPTIONS, trials=1, max_steps=3, planner="lsp", model=str(untrained_model_path))
    label_scene(small_scene, out, options, progress=False)
    other = tmp_path / "other.pt"
    other.write_bytes(untrained_model_path.read_bytes() + b"\0")
    with pytest.raises(NavkitError, match="other settings"):
        label_scene(small_scene, out, replace(options, trials=2, model=str(other)), progress=False)
    assert read_dataset(out)[0]["trials_done"] == 1


def test_a_schema1_dataset_is_read_but_not_extended(runs, small_scene, tmp_path):
    """A dataset written before schema 2 (every map dense) counts as finished when it holds the
    trials asked for, and extending it is refused with nothing changed."""
    from navkit.artifacts import write_artifact

    attrs, data = read_dataset(runs["path_two"])
    old = tmp_path / "old.zarr"
    with write_artifact(old, "dataset", params=attrs["params"], inputs=attrs["inputs"]) as artifact:
        for name in (*SAMPLE_ARRAYS, *VECTOR_ARRAYS):
            artifact.create_array(name, data[name], chunks=(1,) + data[name].shape[1:])
        artifact.set_attrs(**{k: attrs[k] for k in ("grid", "scene", "scene_path", "num_samples", "trials_done")})
    assert label_scene(small_scene, old, replace(OPTIONS, trials=4), progress=False)["new_samples"] == 0
    with pytest.raises(NavkitError, match="schema-1 dataset"):
        label_scene(small_scene, old, replace(OPTIONS, trials=5), progress=False)
    again, kept = read_dataset(old)
    assert again["trials_done"] == 4
    for name in SAMPLE_ARRAYS:
        np.testing.assert_array_equal(kept[name], data[name], err_msg=name)


#: Run in a child process: label the two trials of OPTIONS into OUT and die (``os._exit``, no
#: clean-up) on the second trial at the moment KILL names: ``commit`` (as the root metadata
#: marking it done is written, Zarr), ``append`` (half-way through appending its samples) or
#: ``between`` (while it is labelled, before anything of it is written).
KILLED_RUN = """
import json, os, sys
import navkit.artifacts
import navkit.stages.label
from navkit.stages.label import LabelOptions, label_scene

scene, out, kill = sys.argv[1:]
if kill == "commit":
    import zarr.storage

    original_set = zarr.storage.LocalStore.set

    async def set_(self, key, value):
        if key == "zarr.json" and json.loads(value.to_bytes()).get("attributes", {}).get("trials_done") == 2:
            os._exit(9)
        return await original_set(self, key, value)

    zarr.storage.LocalStore.set = set_
elif kill == "append":
    original_append = navkit.artifacts.Artifact.append
    calls = []

    def append(self, name, data, **kwargs):
        if name == "label_rs":
            calls.append(name)
            if len(calls) == 2:
                os._exit(9)
        return original_append(self, name, data, **kwargs)

    navkit.artifacts.Artifact.append = append
else:
    original_trial = navkit.stages.label._run_trial

    def run_trial(trial):
        if trial == 1:
            os._exit(9)
        return original_trial(trial)

    navkit.stages.label._run_trial = run_trial
label_scene(scene, out, LabelOptions(trials=2, save_prob=0.6, max_steps=10, seed=0), progress=False)
"""


def killed_run(small_scene, out, kill):
    import subprocess
    import sys

    child = subprocess.run([sys.executable, "-c", KILLED_RUN, str(small_scene), str(out), kill],
                           capture_output=True, text=True, timeout=300)
    assert child.returncode == 9, child.stderr[-2000:]


@pytest.mark.parametrize("suffix, kill", [(".zarr", "commit"), (".zarr", "append"), (".zarr", "between"),
                                          (".h5", "between")])
def test_a_killed_run_keeps_its_committed_trials_and_resumes_to_a_clean_run(runs, small_scene, tmp_path,
                                                                             suffix, kill):
    """A run killed during trial 1 keeps trial 0, committed, whole (num_samples and trials_done
    written as one; on HDF5, flushed), and the rerun gives the uninterrupted run's dataset."""
    out = tmp_path / f"killed{suffix}"
    killed_run(small_scene, out, kill)
    attrs_two, two = runs["two"]
    first_trial = int((two["episode"] == 0).sum())
    assert 0 < first_trial < attrs_two["num_samples"]
    with open_artifact(out, "dataset") as artifact:
        assert (artifact.attrs["trials_done"], artifact.attrs["num_samples"]) == (1, first_trial)
    result = label_scene(small_scene, out, OPTIONS, progress=False)
    assert result["new_samples"] == attrs_two["num_samples"] - first_trial
    attrs, resumed = read_dataset(out)
    assert (attrs["num_samples"], attrs["trials_done"]) == (attrs_two["num_samples"], 2)
    for name in ARRAYS:
        np.testing.assert_array_equal(resumed["raw"][name], two["raw"][name], err_msg=name)


def test_an_hdf5_dataset_killed_while_writing_is_refused_unchanged(small_scene, tmp_path):
    """HDF5 keeps no journal: a kill in the middle of an append can leave even committed chunks
    pointing at other data, so such a file is refused (one line, what to do), not resumed."""
    out = tmp_path / "killed.h5"
    killed_run(small_scene, out, "append")
    before = out.read_bytes()
    with pytest.raises(NavkitError, match="was being written when its run was killed.*overwrite.*zarr"):
        label_scene(small_scene, out, OPTIONS, progress=False)
    with pytest.raises(NavkitError, match="was being written when its label run was killed.*--overwrite"):
        FrontierDataset([out])  # train, validate and calibrate read through it: none may trust the file either
    assert out.read_bytes() == before
    label_scene(small_scene, out, OPTIONS, overwrite=True, progress=False)
    with open_artifact(out, "dataset") as artifact:
        assert artifact.attrs["trials_done"] == 2 and not artifact.attrs["writing"]
        samples = int(artifact.attrs["num_samples"])
    assert len(FrontierDataset([out])) == samples > 0
