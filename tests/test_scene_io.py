"""The scene directory: save_scene / load_scene / list_scenes on hand-made meshes and maps."""

import json

import numpy as np
import pytest

from navkit.artifacts import open_artifact
from navkit.errors import ArtifactError, NavkitError
from navkit.grid import GridSpec
from navkit.scene.io import list_scenes, load_scene, save_scene
from navkit.scene.mesh import GroundTruthMaps, SceneMesh
from navkit.scene.ply import write_mesh_ply
from navkit.semantics import MPCAT40


def _floor_mesh():
    # a 2 m x 3 m floor quad at y = 0.1 (two triangles) and one wall triangle
    vertices = [[0, 0.1, 0], [2, 0.1, 0], [2, 0.1, 3], [0, 0.1, 3], [0, 2.5, 0]]
    # Colours differ per vertex and per channel, so a swapped channel or vertex order shows.
    colours = np.array([[200, 10, 30], [0, 255, 7], [90, 91, 92], [1, 2, 250], [128, 64, 32]])
    return SceneMesh(np.array(vertices), colours, np.array([[0, 1, 2], [0, 2, 3], [0, 1, 4]]),
                     face_category=[2, 2, 1], face_object=[3, 3, 4])


def _gt():
    grid = GridSpec(origin_x=-0.5, origin_z=-0.5, resolution=0.05, rows=4, cols=3)
    occupancy = np.array([[0, 1, 2], [2, 2, 2], [1, 1, 0], [0, 0, 0]], dtype=np.uint8)
    semantic = np.array([[0, 1, 2], [2, 3, 2], [1, 1, 0], [0, 0, 40]], dtype=np.uint8)
    return GroundTruthMaps(grid=grid, occupancy=occupancy, semantic=semantic, navigable=occupancy == 2)


META = {"floor_y": 0.1, "style": "apartment", "seed": 7, "rooms": [{"type": "kitchen", "bounds": [0, 0, 2, 3]}]}


def test_save_then_load_round_trips_every_part(tmp_path):
    mesh, gt = _floor_mesh(), _gt()
    save_scene(tmp_path / "apt7", mesh, dict(META, seed=np.int64(7)), gt)
    scene = load_scene(tmp_path / "apt7")
    assert scene.name == "apt7" and scene.floor_y == pytest.approx(0.1) and scene.path == tmp_path / "apt7"
    assert sorted(p.name for p in scene.path.iterdir()) == ["gt_maps.zarr", "mesh.glb", "mesh.ply",
                                                            "mesh.stage_config.json", "scene.json"]
    meta = scene.meta
    assert meta["source"] == "generated" and meta["units"] == "m" and meta["up_axis"] == "y"
    assert meta["bounds"] == {"min": [0.0, pytest.approx(0.1), 0.0], "max": [2.0, 2.5, 3.0]}
    assert meta["agent"] == {"radius": 0.1, "height": 1.5, "max_climb": 0.2, "camera_height": 1.25}
    assert len(meta["categories"]) == 41
    assert meta["categories"][3] == {"index": 3, "name": "chair", "color": MPCAT40[3][2]}
    # everything the generator reported lands, unchanged, under "generator"
    assert meta["generator"] == {"style": "apartment", "seed": 7, "rooms": META["rooms"]}
    np.testing.assert_array_equal(scene.mesh.faces, mesh.faces)
    np.testing.assert_allclose(scene.mesh.vertices, mesh.vertices, atol=1e-6)  # stored as float32
    np.testing.assert_array_equal(scene.mesh.colors, mesh.colors)
    np.testing.assert_array_equal(scene.mesh.face_object, mesh.face_object)
    np.testing.assert_array_equal(scene.mesh.face_category, [2, 2, 1])
    assert scene.mesh is scene.mesh  # cached after the first read
    assert scene.gt.grid == gt.grid
    for name in ("occupancy", "semantic", "navigable"):
        np.testing.assert_array_equal(getattr(scene.gt, name), getattr(gt, name))
    assert scene.gt.navigable.dtype == bool and scene.gt.occupancy.dtype == np.uint8


def test_gt_maps_is_a_scene_maps_artifact_with_grid_attrs(tmp_path):
    save_scene(tmp_path / "s", _floor_mesh(), META, _gt())
    with open_artifact(tmp_path / "s" / "gt_maps.zarr", "scene_maps") as artifact:
        assert artifact.attrs["grid"] == {"origin": [-0.5, -0.5], "resolution": 0.05, "shape": [4, 3]}
        assert artifact.array_names() == ["navigable", "occupancy", "semantic"]
        assert artifact["semantic"].dtype == np.uint8 and artifact["navigable"].dtype == bool


def test_load_is_lazy_and_source_metadata_section_follows_source(tmp_path):
    meta = {"floor_y": -1.0, "name": "scanA", "source": "mp3d", "import": {"scan": "scanA"}, "level": 0}
    save_scene(tmp_path / "dir", _floor_mesh(), meta, _gt())
    (tmp_path / "dir" / "mesh.ply").write_bytes(b"broken")  # not read until .mesh is used
    scene = load_scene(tmp_path / "dir")
    assert scene.name == "scanA" and scene.meta["import"] == {"scan": "scanA", "level": 0}
    assert "generator" not in scene.meta
    with pytest.raises(NavkitError, match="mesh.ply"):
        scene.mesh


def test_overwrite_is_refused_then_replaces_whole_directory(tmp_path):
    save_scene(tmp_path / "s", _floor_mesh(), META, _gt())
    (tmp_path / "s" / "stray.txt").write_text("old")
    with pytest.raises(ArtifactError, match="already exists"):
        save_scene(tmp_path / "s", _floor_mesh(), META, _gt())
    save_scene(tmp_path / "s", _floor_mesh(), dict(META, floor_y=0.5), _gt(), overwrite=True)
    assert load_scene(tmp_path / "s").floor_y == 0.5
    assert not (tmp_path / "s" / "stray.txt").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["s"]  # no temporaries left beside it


def test_failed_save_leaves_nothing(tmp_path):
    bad = _gt()
    bad.semantic = bad.semantic[:2]
    with pytest.raises(NavkitError, match="semantic has shape"):
        save_scene(tmp_path / "s", _floor_mesh(), META, bad)
    with pytest.raises(NavkitError, match="floor_y"):
        save_scene(tmp_path / "s", _floor_mesh(), {"style": "office"}, _gt())
    with pytest.raises(NavkitError, match="JSON"):
        save_scene(tmp_path / "s", _floor_mesh(), dict(META, when=object()), _gt())
    assert list(tmp_path.iterdir()) == []


def test_load_errors_are_one_clear_line(tmp_path):
    with pytest.raises(ArtifactError, match="does not exist"):
        load_scene(tmp_path / "nope")
    for part in ("scene.json", "mesh.ply", "gt_maps.zarr"):
        save_scene(tmp_path / part, _floor_mesh(), META, _gt())
        target = tmp_path / part / part
        if target.is_dir():
            import shutil

            shutil.rmtree(target)
        else:
            target.unlink()
        with pytest.raises(ArtifactError, match=f"has no {part}") as info:
            load_scene(tmp_path / part)
        assert "\n" not in str(info.value)
    save_scene(tmp_path / "j", _floor_mesh(), META, _gt())
    (tmp_path / "j" / "scene.json").write_text("{not json")
    with pytest.raises(ArtifactError, match="not valid JSON"):
        load_scene(tmp_path / "j")
    (tmp_path / "j" / "scene.json").write_text(json.dumps({"name": "j"}))
    with pytest.raises(ArtifactError, match="floor_y"):
        load_scene(tmp_path / "j")


def test_unknown_face_categories_are_reported(tmp_path):
    save_scene(tmp_path / "s", _floor_mesh(), META, _gt())
    # replace the mesh by one whose categories exceed mpcat40 (write_mesh_ply itself refuses them)
    mesh = _floor_mesh()
    path = tmp_path / "s" / "mesh.ply"
    path.unlink()
    write_mesh_ply(path, mesh)
    data = bytearray(path.read_bytes())
    # the category byte of face 0 is at body offset 5 * 15 + 13 (after count and 3 ints)
    data[data.index(b"end_header\n") + 11 + 5 * 15 + 13] = 77
    path.write_bytes(bytes(data))
    with pytest.raises(NavkitError, match=r"categories \[77\]"):
        load_scene(tmp_path / "s").mesh


def test_list_scenes_all_and_by_split(tmp_path):
    for name in ("b", "a", "c"):
        save_scene(tmp_path / name, _floor_mesh(), META, _gt())
    (tmp_path / "not_a_scene").mkdir()
    assert [p.name for p in list_scenes(tmp_path)] == ["a", "b", "c"]
    (tmp_path / "train.txt").write_text("c\n\n# comment\na\n")
    (tmp_path / "val.txt").write_text("b\nmissing\n")
    assert [p.name for p in list_scenes(tmp_path, "train")] == ["c", "a"]
    with pytest.raises(ArtifactError, match="line 2 names 'missing'"):
        list_scenes(tmp_path, "val")
    with pytest.raises(ArtifactError, match="test.txt does not exist"):
        list_scenes(tmp_path, "test")
    with pytest.raises(NavkitError, match="unknown split 'dev'"):
        list_scenes(tmp_path, "dev")


def test_a_folder_of_scenes_given_as_a_scene_says_so(tmp_path):
    from navkit.errors import ArtifactError
    from navkit.scene.io import load_scene
    from navkit.stages.inspect import describe

    (tmp_path / "suite" / "b-0").mkdir(parents=True)
    (tmp_path / "suite" / "b-0" / "scene.json").write_text("{}")
    (tmp_path / "suite" / "test.txt").write_text("b-0\n")
    with pytest.raises(ArtifactError, match=r"suite is a folder of scenes, not a scene; pass one of its scenes "
                                            r"\(.*suite/b-0\)"):
        load_scene(tmp_path / "suite")
    summary = describe(tmp_path / "suite")
    assert summary["kind"] == "suite" and summary["scenes"] == 1 and summary["splits"] == {"test": 1}
