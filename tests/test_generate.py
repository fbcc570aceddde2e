"""Procedural buildings: validity over many seeds, structure, determinism, the suite writer."""

import time
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from scipy import ndimage

from navkit.errors import NavkitError
from navkit.scene.generate import generate_scene, generate_suite, split_sizes, validate_scene
from navkit.scene.gtmaps import compute_gt_maps
from navkit.scene.mesh import SceneMesh
from navkit.semantics import CEILING, DOOR, FLOOR, INDEX, WALL

SEEDS = range(6)
CASES = [(style, seed) for style in ("apartment", "office") for seed in SEEDS]
#: Furniture every room of a type must hold.
REQUIRED = {"bedroom": ["bed"], "bathroom": ["toilet", "sink"], "kitchen": ["counter"],
            "living_room": ["sofa"], "office": ["table", "chair"], "meeting": ["table", "chair"],
            "dining": ["table"], "storage": ["shelving"]}


@pytest.fixture(scope="module")
def scenes():
    built = {}
    for style, seed in CASES:
        start = time.perf_counter()
        mesh, meta = generate_scene(style=style, seed=seed)
        seconds = time.perf_counter() - start
        built[style, seed] = (mesh, meta, compute_gt_maps(mesh, floor_y=0.0), seconds)
    times = [v[3] for v in built.values()]
    print(f"\ngeneration incl. gt maps: mean {np.mean(times):.2f} s, max {np.max(times):.2f} s per scene")
    return built


def face_boxes(mesh, mask):
    v = mesh.vertices[mesh.faces[mask]]
    return v.min(axis=1), v.max(axis=1)


@pytest.mark.parametrize("style,seed", CASES)
def test_scene_is_valid(scenes, style, seed):
    mesh, meta, gt, _ = scenes[style, seed]
    assert validate_scene(mesh, gt, meta) == []
    # One island of free space eroded by the agent radius, computed here from scratch.
    free = gt.occupancy == 2
    clear = free & (ndimage.distance_transform_edt(free) * 0.05 > 0.10)
    _, islands = ndimage.label(clear, structure=np.ones((3, 3)))
    assert islands == 1
    np.testing.assert_array_equal(gt.navigable, clear)


@pytest.mark.parametrize("style,seed", CASES)
def test_doors_are_open_and_passable(scenes, style, seed):
    mesh, meta, gt, _ = scenes[style, seed]
    t, grid = meta["wall_thickness"], gt.grid
    wall_lo, wall_hi = face_boxes(mesh, mesh.face_category == WALL)
    door_lo, door_hi = face_boxes(mesh, mesh.face_category == DOOR)
    assert meta["doors"]
    for door in meta["doors"]:
        (x, z), w = door["centre"], door["width"]
        assert 0.8 - 1e-9 <= w <= (1.0 if door["kind"] != "opening" else 1.8) + 1e-9
        half = np.array([w / 2 - 0.01, t / 2 - 0.01])
        if door["axis"] == "z":
            half = half[::-1]
        lo, hi = np.array([x, z]) - half, np.array([x, z]) + half
        # No wall face reaches into the opening below the door height ...
        inside = ((wall_hi[:, [0, 2]] > lo) & (wall_lo[:, [0, 2]] < hi)).all(axis=1)
        assert not inside.any()
        # ... a lintel of category door spans it above ...
        over = ((door_hi[:, [0, 2]] > lo) & (door_lo[:, [0, 2]] < hi)).all(axis=1)
        assert over.any() and door_lo[over, 1].min() == pytest.approx(meta["door_height"])
        # ... and the agent passes: every cell on the line through the door centre, from
        # 0.3 m before the wall to 0.3 m after it, is navigable.
        offsets = np.arange(-0.3, 0.301, 0.025)
        px, pz = (x + 0 * offsets, z + offsets) if door["axis"] == "x" else (x + offsets, z + 0 * offsets)
        rows, cols = grid.world_to_cell(px, pz)
        assert gt.navigable[rows, cols].all(), door


@pytest.mark.parametrize("style,seed", CASES)
def test_building_dimensions_and_categories(scenes, style, seed):
    mesh, meta, gt, _ = scenes[style, seed]
    lo, hi = mesh.bounds
    assert 8.0 <= hi[0] - lo[0] <= 30.5 and 8.0 <= hi[2] - lo[2] <= 30.5
    assert all(8.0 <= s <= 30.0 for s in meta["size"])
    assert meta["floor_y"] == 0.0 and 0.10 <= meta["wall_thickness"] <= 0.15
    assert len(mesh.faces) < 50_000
    present = set(mesh.face_category.tolist())
    assert {WALL, FLOOR, CEILING, DOOR} <= present
    wall_y = mesh.vertices[mesh.faces[mesh.face_category == WALL]][..., 1]
    assert wall_y.min() == 0.0 and wall_y.max() == pytest.approx(meta["ceiling_height"])
    assert 2.4 <= meta["ceiling_height"] <= 2.8
    assert (mesh.vertices[mesh.faces[mesh.face_category == FLOOR]][..., 1] == 0.0).all()
    np.testing.assert_allclose(mesh.vertices[mesh.faces[mesh.face_category == CEILING]][..., 1], 2.6, atol=1e-6)
    # Each room type holds its furniture, inside its own bounds.
    centres = mesh.vertices[mesh.faces].mean(axis=1)
    for room in meta["rooms"]:
        x0, z0, x1, z1 = room["bounds"]
        inside = (centres[:, 0] > x0) & (centres[:, 0] < x1) & (centres[:, 2] > z0) & (centres[:, 2] < z1)
        for name in REQUIRED.get(room["type"], []):
            assert (mesh.face_category[inside] == INDEX[name]).any(), (room, name)
    # Every object is one category; objects of one category vary in colour.
    obj, cat = mesh.face_object, mesh.face_category
    pairs = np.unique(np.stack([obj, cat], axis=1), axis=0)
    assert len(np.unique(pairs[:, 0])) == len(pairs)
    chairs = np.unique(obj[cat == INDEX["chair"]])
    if len(chairs) > 1:
        colours = {tuple(mesh.colors[mesh.faces[obj == c][0, 0]]) for c in chairs}
        assert len(colours) > 1


def test_layout_structure(scenes):
    """Corridors and hubs connect everything; most rooms are dead ends; loops exist somewhere."""
    one_door, rooms_total, loops = 0, 0, 0
    for (style, _), (_, meta, _, _) in scenes.items():
        types = [r["type"] for r in meta["rooms"]]
        graph = nx.Graph()
        graph.add_nodes_from(range(len(types)))
        for door in meta["doors"] + meta["openings"]:
            graph.add_edge(*door["rooms"])
        assert nx.is_connected(graph)
        loops += len(nx.cycle_basis(graph)) > 0
        for node, kind in enumerate(types):
            if kind not in ("corridor", "lobby", "living_room"):
                rooms_total += 1
                one_door += graph.degree[node] == 1
        if style == "apartment":
            assert types.count("living_room") == 1 and "kitchen" in types and "bathroom" in types
            assert "bedroom" in types and "corridor" in types
        else:
            assert "corridor" in types and types.count("office") >= 3 and "bathroom" in types
            # Offices are many and similar: their frontage on the door's wall varies little.
            frontage = []
            for door in meta["doors"]:
                a, b = door["rooms"]
                for r, other in ((a, b), (b, a)):
                    if types[r] == "office" and types[other] == "corridor":
                        x0, z0, x1, z1 = meta["rooms"][r]["bounds"]
                        frontage.append(x1 - x0 if door["axis"] == "x" else z1 - z0)
            assert max(frontage) <= 2 * min(frontage) and max(frontage) <= 6.0
    assert one_door / rooms_total >= 0.6
    assert loops >= 2


def test_offices_are_bigger_than_apartments(scenes):
    area = {s: [np.prod(m["size"]) for (style, _), (_, m, _, _) in scenes.items() if style == s]
            for s in ("apartment", "office")}
    assert np.mean(area["office"]) > 2 * np.mean(area["apartment"])
    rooms = {s: [len(m["rooms"]) for (style, _), (_, m, _, _) in scenes.items() if style == s]
             for s in ("apartment", "office")}
    assert min(rooms["office"]) > np.mean(rooms["apartment"])


def test_generation_is_fast(scenes):
    assert np.mean([v[3] for v in scenes.values()]) < 2.0


def test_same_seed_same_scene_other_seed_other_scene(scenes):
    mesh, meta, _, _ = scenes["office", 3]
    again, meta_again = generate_scene(style="office", seed=3)
    for name in ("vertices", "colors", "faces", "face_category", "face_object"):
        np.testing.assert_array_equal(getattr(mesh, name), getattr(again, name))
    assert meta == meta_again
    other = scenes["office", 4][0]
    assert mesh.vertices.shape != other.vertices.shape or not np.array_equal(mesh.vertices, other.vertices)
    assert scenes["apartment", 0][1]["rooms"] != scenes["apartment", 1][1]["rooms"]


def add_box(mesh: SceneMesh, lo, hi, category) -> SceneMesh:
    """``mesh`` plus one closed box (outward faces)."""
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (2, 3, 7, 6), (0, 4, 5, 1), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = np.array([[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads]) + len(mesh.vertices)
    return SceneMesh(np.concatenate([mesh.vertices, c]), np.concatenate([mesh.colors, np.zeros((8, 3))]),
                     np.concatenate([mesh.faces, tris]), np.concatenate([mesh.face_category, [category] * 12]),
                     np.concatenate([mesh.face_object, [-1] * 12]))


def test_validate_reports_blocked_doors_and_bad_footprints(scenes):
    mesh, meta, _, _ = scenes["apartment", 2]
    uses = np.bincount([r for d in meta["doors"] + meta["openings"] for r in d["rooms"]])
    door = next(d for d in meta["doors"] if d["kind"] == "door" and min(uses[d["rooms"]]) == 1)
    (x, z), w = door["centre"], door["width"]
    half = np.array([w / 2 + 0.05, 0.06]) if door["axis"] == "x" else np.array([0.06, w / 2 + 0.05])
    blocked = add_box(mesh, (x - half[0], 0.0, z - half[1]), (x + half[0], 2.0, z + half[1]), WALL)
    problems = validate_scene(blocked, compute_gt_maps(blocked, floor_y=0.0), meta)
    assert any("not passable" in p for p in problems)
    assert any("navigable islands" in p for p in problems)
    gt = compute_gt_maps(mesh, floor_y=0.0)
    assert any("outside 8-30 m" in p for p in validate_scene(mesh, gt, {**meta, "size": [35.0, 9.0]}))
    room = meta["rooms"][0]
    x0, z0, x1, z1 = room["bounds"]
    filled = add_box(mesh, (x0, 0.0, z0), (x1, 1.0, z1), INDEX["table"])
    assert any(f"room {room['id']}" in p for p in validate_scene(filled, compute_gt_maps(filled, floor_y=0.0), meta))


def test_bad_arguments_raise():
    with pytest.raises(NavkitError, match="style"):
        generate_scene(style="castle", seed=0)
    with pytest.raises(NavkitError, match="seed"):
        generate_scene(style="office", seed=-1)


def test_split_sizes():
    assert split_sizes(90) == (61, 11, 18)
    assert split_sizes(180) == (122, 22, 36)
    assert sum(split_sizes(7)) == 7 and split_sizes(5) == (3, 1, 1)
    with pytest.raises(NavkitError):
        split_sizes(5, (1, 2))


def test_generate_suite_writes_scenes_and_splits(tmp_path):
    pytest.importorskip("navkit.scene.io")
    from navkit.scene.io import list_scenes, load_scene

    result = generate_suite(tmp_path / "a", count=5, seed=7)
    names = [f"gen-{'apartment' if i % 2 == 0 else 'office'}-{i:04d}" for i in range(5)]
    listed = {s: (tmp_path / "a" / f"{s}.txt").read_text().split() for s in ("train", "val", "test")}
    assert [len(listed[s]) for s in ("train", "val", "test")] == [3, 1, 1]
    assert sorted(sum(listed.values(), [])) == sorted(names)
    assert {s: result[s] for s in listed} == listed
    assert [p.name for p in list_scenes(tmp_path / "a", "val")] == listed["val"]
    scene = load_scene(tmp_path / "a" / names[1])
    assert scene.floor_y == 0.0 and scene.gt.navigable.any()
    # Scene i does not depend on the suite's size; the deal into splits depends on the seed.
    small = generate_suite(tmp_path / "b", count=2, seed=7, style="office")
    assert small["train"] + small["val"] + small["test"] and Path(tmp_path / "b" / "gen-office-0001").is_dir()
    np.testing.assert_array_equal(load_scene(tmp_path / "b" / "gen-office-0001").mesh.vertices,
                                  scene.mesh.vertices)
