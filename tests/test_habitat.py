"""Scenes Habitat can load: the .glb (read back by hand, by our reader and by Open3D), its stage
config, `navkit scene export-glb`, `navkit episodes --scene-id-form habitat`, and the episodes
as habitat-lab's PointNav-v1 reader parses them."""

import gzip
import json
import os
import shutil
import struct

import numpy as np
import pytest
from click.testing import CliRunner

from navkit.cli.main import cli, main
from navkit.pointnav import read_episodes, resolve_scene
from navkit.scene.gltf import glb_bytes, linear_to_srgb, read_glb, srgb_to_linear, write_glb
from navkit.scene.io import load_scene
from navkit.scene.mesh import SceneMesh


def two_triangles():
    """A floor square at y = 0 (category 2) and a wall triangle (1) rising in +y at z = -1."""
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 0, -1], [0, 0, -1], [0, 2.5, -1]], float)
    colors = np.array([[10, 20, 30], [200, 100, 0], [255, 255, 255], [0, 0, 0], [128, 64, 32]])
    faces = np.array([[3, 2, 4], [0, 1, 2], [0, 2, 3]])  # the wall first: the glb groups by category
    return SceneMesh(vertices, colors, faces, np.array([1, 2, 2]), np.array([7, 3, 3]))


def test_glb_layout_by_hand():
    mesh = two_triangles()
    data = glb_bytes(mesh, name="tiny")
    magic, version, length = struct.unpack_from("<III", data, 0)
    assert (magic, version, length) == (0x46546C67, 2, len(data))
    json_length, json_type = struct.unpack_from("<II", data, 12)
    assert json_type == 0x4E4F534A and json_length % 4 == 0
    document = json.loads(data[20:20 + json_length])
    bin_length, bin_type = struct.unpack_from("<II", data, 20 + json_length)
    assert bin_type == 0x004E4942 and bin_length % 4 == 0
    assert 28 + json_length + bin_length == len(data)
    blob = data[28 + json_length:]
    assert document["asset"]["version"] == "2.0"
    assert document["buffers"] == [{"byteLength": 5 * 12 + 5 * 12 + 3 * 12}]
    # Positions: the mesh's vertices as float32, in its own frame (y up), first in the buffer.
    positions = np.frombuffer(blob, "<f4", 15).reshape(5, 3)
    np.testing.assert_array_equal(positions, mesh.vertices)
    assert document["accessors"][0]["max"] == [1.0, 2.5, 0.0] and document["accessors"][0]["min"] == [0.0, 0.0, -1.0]
    # Colours: linear, decoded from sRGB (0.5 sRGB is about 0.214 linear).
    colours = np.frombuffer(blob, "<f4", 15, offset=60).reshape(5, 3)
    assert colours[4, 0] == pytest.approx(((128 / 255 + 0.055) / 1.055) ** 2.4, rel=1e-6)
    assert colours[3].tolist() == [0.0, 0.0, 0.0] and colours[2].tolist() == [1.0, 1.0, 1.0]
    # One primitive per category, wall (1) then floor (2), triangles in mesh order within each.
    primitives = document["meshes"][0]["primitives"]
    assert [p["extras"] for p in primitives] == [{"mpcat40": 1, "name": "wall"}, {"mpcat40": 2, "name": "floor"}]
    assert [document["materials"][p["material"]]["name"] for p in primitives] == ["wall", "floor"]
    indices = np.frombuffer(blob, "<u4", 9, offset=120).reshape(3, 3)
    assert indices.tolist() == [[3, 2, 4], [0, 1, 2], [0, 2, 3]]
    assert [document["accessors"][p["indices"]]["byteOffset"] for p in primitives] == [0, 12]
    for accessor in document["accessors"]:
        assert accessor.get("byteOffset", 0) % 4 == 0


def test_glb_reads_back_the_same_triangles(small_scene, tmp_path):
    mesh = load_scene(small_scene).mesh
    path = write_glb(tmp_path / "mesh.glb", mesh)
    back = read_glb(path)
    order = np.argsort(mesh.face_category, kind="stable")
    np.testing.assert_array_equal(back.vertices, mesh.vertices)
    np.testing.assert_array_equal(back.colors, mesh.colors)
    np.testing.assert_array_equal(back.faces, mesh.faces[order])
    np.testing.assert_array_equal(back.face_category, mesh.face_category[order])
    with pytest.raises(Exception, match="already exists"):
        write_glb(path, mesh)


def test_srgb_round_trip_is_lossless():
    values = np.arange(256)
    assert np.array_equal(linear_to_srgb(srgb_to_linear(values)), values)


def test_open3d_reads_the_glb(small_scene, tmp_path):
    o3d = pytest.importorskip("open3d")
    mesh = load_scene(small_scene).mesh
    path = write_glb(tmp_path / "mesh.glb", mesh)
    read = o3d.io.read_triangle_mesh(str(path))
    vertices, triangles = np.asarray(read.vertices), np.asarray(read.triangles)
    colours = np.asarray(read.vertex_colors)
    assert len(triangles) == len(mesh.faces)

    # Compare triangles by their corner coordinates (Open3D renumbers vertices).
    def key(points):
        return tuple(np.round(points, 5).ravel().tolist())

    expected = {key(mesh.vertices[f].astype(float)): mesh.colors[f] for f in mesh.faces}
    for triangle in triangles:
        corners = key(vertices[triangle])
        assert corners in expected
        np.testing.assert_allclose(colours[triangle], srgb_to_linear(expected[corners]), atol=1e-6)


def test_scene_directory_holds_glb_and_stage_config(small_scene, tmp_path):
    scene = load_scene(small_scene)
    assert scene.glb_path.is_file()
    config = json.loads((scene.path / "mesh.stage_config.json").read_text())
    assert config["render_asset"] == "mesh.glb" and config["up"] == [0.0, 1.0, 0.0]
    assert config["front"] == [0.0, 0.0, -1.0] and config["nav_asset"] == "mesh.navmesh"
    document = read_glb(scene.glb_path).document
    assert document["asset"]["extras"]["navkit"]["scene"] == "small"
    assert document["asset"]["extras"]["navkit"]["floor_y"] == 0.0
    # A scene without them (written before) still loads, and export-glb adds them.
    old = tmp_path / "old"
    shutil.copytree(small_scene, old)
    (old / "mesh.glb").unlink()
    (old / "mesh.stage_config.json").unlink()
    assert load_scene(old).gt.navigable.any()
    result = CliRunner().invoke(cli, ["scene", "export-glb", str(old)])
    assert result.exit_code == 0, result.output
    assert np.array_equal(read_glb(old / "mesh.glb").faces, read_glb(scene.glb_path).faces)
    assert main(["scene", "export-glb", str(old)]) == 0  # has both: skipped (see the tests below)
    assert main(["scene", "export-glb", str(old), "--overwrite"]) == 0
    # A scene named twice (by itself and through a link above it) is written once: no --overwrite needed.
    (old / "mesh.glb").unlink()
    (old / "mesh.stage_config.json").unlink()
    (tmp_path / "link").symlink_to(tmp_path, target_is_directory=True)
    assert main(["scene", "export-glb", str(old), str(tmp_path / "link" / "old")]) == 0
    assert (old / "mesh.glb").is_file()


@pytest.fixture(scope="module")
def export_suite(tmp_path_factory):
    """A generated suite of three scenes (each with its mesh.glb and stage config)."""
    suite = tmp_path_factory.mktemp("export") / "suite"
    assert main(["scene", "generate", "--style", "apartment", "--count", "3", "--split", "1:1:1",
                 "-o", str(suite)]) == 0
    return suite


HABITAT_FILES = ("mesh.glb", "mesh.stage_config.json")
SKIPPED = "mesh.glb and mesh.stage_config.json already (--overwrite rewrites them)"


def habitat_files(suite):
    """{path: (bytes, mtime_ns)} of every scene's mesh.glb and stage config under ``suite``."""
    return {path: (path.read_bytes(), path.stat().st_mtime_ns)
            for path in sorted(suite.glob("*/mesh*")) if path.name in HABITAT_FILES}


def aged(files):
    """Set the files' mtimes an hour back, so that a rewrite shows however coarse the clock."""
    for path in files:
        old = path.stat().st_mtime_ns - 3600 * 10**9
        os.utime(path, ns=(old, old))


def test_export_glb_fills_in_the_scenes_that_lack_both_files_and_skips_the_rest(export_suite, tmp_path, capsys):
    suite = tmp_path / "suite"
    shutil.copytree(export_suite, suite)
    a, b, c = sorted(p.parent for p in suite.glob("*/scene.json"))
    originals = habitat_files(suite)
    for name in HABITAT_FILES:  # a lacks both files, b has both, c its glb alone
        (a / name).unlink()
    (c / "mesh.stage_config.json").unlink()
    aged(habitat_files(suite))
    before = habitat_files(suite)
    capsys.readouterr()
    # A lone file may be another's (a z-up scan's glb): refused, before anything is written.
    assert main(["scene", "export-glb", str(suite)]) == 1
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert f"{c} has mesh.glb but no mesh.stage_config.json" in err and "--overwrite with only this scene" in err
    assert habitat_files(suite) == before
    (c / "mesh.glb").unlink()
    before = habitat_files(suite)
    assert main(["scene", "export-glb", str(suite)]) == 0
    assert capsys.readouterr().out.splitlines() == [f"wrote {a / 'mesh.glb'}", f"wrote {c / 'mesh.glb'}",
                                                    f"skipped 1 scene that has {SKIPPED}"]
    now = habitat_files(suite)
    assert {path: now[path] for path in before} == before  # b's files untouched, mtime and all
    # What was written is what navkit wrote with the scenes (same mesh, same version: same bytes).
    assert {p: v[0] for p, v in now.items()} == {p: v[0] for p, v in originals.items()}

    # A second run writes nothing.
    aged(now)
    before = habitat_files(suite)
    assert main(["scene", "export-glb", str(suite)]) == 0
    assert capsys.readouterr().out.splitlines() == [f"skipped 3 scenes that have {SKIPPED}"]
    assert habitat_files(suite) == before
    from navkit.stages.scene import export_glb

    assert export_glb([suite]) == {"written": [], "skipped": [a, b, c]}
    # --overwrite rewrites every scene's files.
    assert main(["scene", "export-glb", str(suite), "--overwrite"]) == 0
    assert capsys.readouterr().out.splitlines() == [f"wrote {scene / 'mesh.glb'}" for scene in (a, b, c)]
    after = habitat_files(suite)
    assert all(after[path][1] != before[path][1] for path in before)


@pytest.fixture(scope="module")
def habitat_episodes(small_scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("episodes")
    names, habitat = out / "names.json.gz", out / "habitat.json.gz"
    for form, path in (("name", names), ("habitat", habitat)):
        result = CliRunner().invoke(cli, ["episodes", str(small_scene), "-n", "4", "--seed", "3",
                                          "--scene-id-form", form, "-o", str(path)])
        assert result.exit_code == 0, result.output
    return names, habitat


def test_habitat_scene_id_form(habitat_episodes, small_scene):
    names, habitat = habitat_episodes
    by_name, by_glb = read_episodes(names), read_episodes(habitat)
    assert {ep["scene_id"] for ep in by_glb} == {"small/mesh.glb"}
    # The same episodes, only the scene_id differs.
    assert [{**ep, "scene_id": None} for ep in by_glb] == [{**ep, "scene_id": None} for ep in by_name]
    # The scene_id is the glb's path under the scenes folder, and navkit eval's reader resolves it.
    assert (small_scene.parent / "small/mesh.glb").is_file()
    assert resolve_scene("small/mesh.glb", small_scene.parent) == small_scene.parent / "small"


def test_habitat_form_needs_the_glb(small_scene, tmp_path, capsys):
    old = tmp_path / "old"
    shutil.copytree(small_scene, old)
    (old / "mesh.glb").unlink()
    capsys.readouterr()
    assert main(["episodes", str(old), "-n", "1", "--scene-id-form", "habitat", "-o", str(tmp_path / "e.json.gz")]) == 1
    assert "navkit scene export-glb" in capsys.readouterr().err


# --------------------------------------------------------------------------- habitat-lab's reader
#
# habitat-lab 0.3.3 (pip install habitat-lab) cannot be imported without habitat-sim, which is
# not on PyPI: `import habitat` reaches `habitat.sims.habitat_simulator`, which imports magnum
# and habitat_sim. So its reader runs here only where habitat-sim is installed (a Habitat
# machine), and otherwise this test reproduces what `PointNavDatasetV1.from_json` does with
# each episode (habitat/datasets/pointnav/pointnav_dataset.py, habitat/tasks/nav/nav.py,
# habitat/core/dataset.py of habitat-lab 0.3.3): `NavigationEpisode(**episode)` is an attrs
# class with keyword-only fields that refuses unknown keys and None in its required ones, each
# goal becomes `NavigationGoal(**goal)`, and the scene path is `scenes_dir` joined to the
# scene_id less a leading "data/scene_datasets/".

EPISODE_FIELDS = {"episode_id", "scene_id", "scene_dataset_config", "additional_obj_config_paths",
                  "start_position", "start_rotation", "info", "goals", "start_room", "shortest_paths"}
EPISODE_REQUIRED = {"episode_id", "scene_id", "start_position", "start_rotation", "goals"}
GOAL_FIELDS = {"position", "radius"}
DEFAULT_SCENE_PATH_PREFIX = "data/scene_datasets/"


def pointnav_v1_from_json(json_str, scenes_dir):
    """The (scene path, episode) pairs habitat-lab's PointNav-v1 reader makes, with its checks."""
    parsed = []
    for episode in json.loads(json_str)["episodes"]:
        unknown = set(episode) - EPISODE_FIELDS
        assert not unknown, f"NavigationEpisode() got unexpected keyword arguments {unknown}"
        for name in EPISODE_REQUIRED:
            assert episode.get(name) is not None, f"{name} must not be None"
        for goal in episode["goals"]:
            assert set(goal) <= GOAL_FIELDS and goal.get("position") is not None
        scene_id = episode["scene_id"]
        if scene_id.startswith(DEFAULT_SCENE_PATH_PREFIX):
            scene_id = scene_id[len(DEFAULT_SCENE_PATH_PREFIX):]
        parsed.append((os.path.join(scenes_dir, scene_id), episode))
    return parsed


def test_pointnav_v1_reader_parses_the_episodes(habitat_episodes, small_scene):
    _, habitat = habitat_episodes
    with gzip.open(habitat, "rt") as handle:
        text = handle.read()
    parsed = pointnav_v1_from_json(text, str(small_scene.parent))
    assert len(parsed) == 4
    for scene_path, episode in parsed:
        assert os.path.isfile(scene_path) and scene_path.endswith("mesh.glb")  # what habitat-sim loads
        assert len(episode["start_position"]) == 3 and len(episode["start_rotation"]) == 4
        assert isinstance(episode["episode_id"], str) and episode["goals"][0]["radius"] == 0.2


def test_habitat_labs_own_reader(habitat_episodes, small_scene):
    pointnav = pytest.importorskip("habitat.datasets.pointnav.pointnav_dataset",
                                   reason="habitat-lab with habitat-sim is not installed")
    _, habitat = habitat_episodes
    dataset = pointnav.PointNavDatasetV1()
    with gzip.open(habitat, "rt") as handle:
        dataset.from_json(handle.read(), scenes_dir=str(small_scene.parent))
    assert len(dataset.episodes) == 4
    for episode in dataset.episodes:
        assert os.path.isfile(episode.scene_id)
        assert episode.goals[0].radius == 0.2


def _habitat_lab_reader():
    """habitat-lab's own episode classes and ``PointNavDatasetV1.from_json``, compiled from its
    installed source without importing the package (which needs habitat-sim); skip if absent."""
    import ast
    import importlib.util
    from pathlib import Path
    from typing import Any, Dict, List, Optional

    attr = pytest.importorskip("attr")
    spec = importlib.util.find_spec("habitat")
    if spec is None or not spec.submodule_search_locations:
        pytest.skip("habitat-lab is not installed (pip install --no-deps habitat-lab)")
    root = Path(list(spec.submodule_search_locations)[0])
    namespace = {"attr": attr, "Any": Any, "Dict": Dict, "List": List, "Optional": Optional, "json": json, "os": os,
                 "ShortestPathPoint": dict, "CONTENT_SCENES_PATH_FIELD": "content_scenes_path",
                 "DEFAULT_SCENE_PATH_PREFIX": DEFAULT_SCENE_PATH_PREFIX}

    def define(relative, kind, names):
        tree = ast.parse((root / relative).read_text())
        nodes = [n for n in tree.body if isinstance(n, kind) and n.name in names]
        if len(nodes) != len(names):
            pytest.skip(f"this habitat-lab has no {names} in {relative}")
        exec(compile(ast.Module(nodes, []), str(root / relative), "exec"), namespace)

    define("core/utils.py", ast.FunctionDef, ["not_none_validator"])
    define("core/dataset.py", ast.ClassDef, ["BaseEpisode", "Episode"])
    define("tasks/nav/nav.py", ast.ClassDef, ["NavigationGoal", "NavigationEpisode"])
    tree = ast.parse((root / "datasets/pointnav/pointnav_dataset.py").read_text())
    dataset = next((n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "PointNavDatasetV1"), None)
    method = next((n for n in dataset.body if isinstance(n, ast.FunctionDef) and n.name == "from_json"), None) \
        if dataset is not None else None
    if method is None:
        pytest.skip("this habitat-lab has no PointNavDatasetV1.from_json")
    exec(compile(ast.Module([method], []), "pointnav_dataset.py", "exec"), namespace)
    return namespace["from_json"]


def test_habitat_labs_reader_from_its_source(habitat_episodes, small_scene):
    from_json = _habitat_lab_reader()
    _, habitat = habitat_episodes

    class Dataset:
        episodes: list = []
        content_scenes_path = ""

    dataset = Dataset()
    dataset.episodes = []
    with gzip.open(habitat, "rt") as handle:
        from_json(dataset, handle.read(), scenes_dir=str(small_scene.parent))
    assert len(dataset.episodes) == 4
    for episode in dataset.episodes:
        assert os.path.isfile(episode.scene_id) and episode.goals[0].radius == 0.2
