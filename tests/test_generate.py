"""Procedural buildings: validity over many seeds, structure, determinism, the suite writer."""

import hashlib
import json
import time
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from scipy import ndimage

from navkit.errors import NavkitError
from navkit.scene.generate import (SUITE_MIXES, SUITE_STYLES, GeneratorOptions, _build, generate_scene,
                                   generate_scene_with_maps, split_sizes, validate_scene)
from navkit.scene.gtmaps import compute_gt_maps
from navkit.scene.mesh import SceneMesh
from navkit.semantics import CEILING, DOOR, FLOOR, INDEX, WALL
from navkit.stages.scene import generate_suite

SEEDS = range(6)
CASES = [(style, seed) for style in ("apartment", "office") for seed in SEEDS]
#: Furniture every room of a type must hold.
REQUIRED = {"bedroom": ["bed"], "bathroom": ["toilet", "sink"], "kitchen": ["counter"],
            "living_room": ["sofa"], "office": ["table", "chair"], "meeting": ["table", "chair"],
            "dining": ["table"], "storage": ["shelving"], "closet": ["shelving"], "utility": ["appliances"],
            "lab": ["table"], "lecture": ["table", "chair"]}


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
    assert_doors_open_and_passable(*scenes[style, seed][:3])


def assert_doors_open_and_passable(mesh, meta, gt):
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
    assert_rooms_furnished(mesh, meta)
    # Every object is one category; objects of one category vary in colour.
    obj, cat = mesh.face_object, mesh.face_category
    pairs = np.unique(np.stack([obj, cat], axis=1), axis=0)
    assert len(np.unique(pairs[:, 0])) == len(pairs)
    chairs = np.unique(obj[cat == INDEX["chair"]])
    if len(chairs) > 1:
        colours = {tuple(mesh.colors[mesh.faces[obj == c][0, 0]]) for c in chairs}
        assert len(colours) > 1


def assert_rooms_furnished(mesh, meta):
    """Each room type holds its furniture, inside its own bounds."""
    centres = mesh.vertices[mesh.faces].mean(axis=1)
    for room in meta["rooms"]:
        x0, z0, x1, z1 = room["bounds"]
        inside = (centres[:, 0] > x0) & (centres[:, 0] < x1) & (centres[:, 2] > z0) & (centres[:, 2] < z1)
        for name in REQUIRED.get(room["type"], []):
            assert (mesh.face_category[inside] == INDEX[name]).any(), (room, name)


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


def test_overwrite_replaces_a_suite_and_keeps_what_is_not_a_generated_scene(tmp_path):
    """--overwrite with a smaller count (or another style) leaves no scene of the old suite
    behind, outside the split lists; a folder the generator did not write stays. A scene
    directory is refused as the suite's folder."""
    from navkit.scene.io import SCENE_JSON

    from navkit.stages.scene import generate_scenes

    out = tmp_path / "g"
    generate_scenes(out / "apt0", style="apartment", seed=0)  # a scene of its own, generated: no suite's
    generate_suite(out, count=3, seed=1, style="apartment", overwrite=True)
    assert (out / "apt0" / SCENE_JSON).is_file()
    (out / "notes").mkdir()
    (out / "notes" / SCENE_JSON).write_text('{"name": "mine"}')  # not generated: no generator record
    result = generate_suite(out, count=2, seed=1, style="office", overwrite=True)
    scenes = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert scenes == ["apt0", "gen-office-0000", "gen-office-0001", "notes"]
    assert sorted(result["train"] + result["val"] + result["test"]) == ["gen-office-0000", "gen-office-0001"]
    with pytest.raises(NavkitError, match="is a scene .* not a folder of scenes"):
        generate_suite(out / "gen-office-0000", count=2, seed=1, overwrite=True)
    assert sorted(p.name for p in (out / "gen-office-0000").iterdir())[:2] == ["gt_maps.zarr", "mesh.glb"]


# --------------------------------------------------------------------------- home and campus
#
# The layout checks run on many seeds without ground-truth maps (the rooms, doors and
# furniture of a seed's first attempt that builds, before validation); full scenes, maps
# included, on a few small ones. Limits are the task's, computed here from the metadata.

LAYOUT_SEEDS = {"home": range(10), "campus": range(6)}
FULL = [("home", 0), ("home", 1), ("home", 2), ("campus", 8)]
HALLWAY = ("corridor", "lobby")
ONE_DOOR = ("bedroom", "bathroom", "closet")


def first_layout(style, seed):
    for attempt in range(40):
        built = _build(np.random.default_rng([seed, attempt]), style, GeneratorOptions())
        if built is not None:
            return built
    raise AssertionError(f"no {style} layout for seed {seed}")


@pytest.fixture(scope="module")
def layouts():
    return {(style, seed): first_layout(style, seed) for style, seeds in LAYOUT_SEEDS.items() for seed in seeds}


@pytest.fixture(scope="module")
def large_scenes():
    built = {}
    for style, seed in FULL:
        start = time.perf_counter()
        built[style, seed] = (*generate_scene_with_maps(style=style, seed=seed), time.perf_counter() - start)
    print("\n" + ", ".join(f"{s} {n}: {v[3]:.1f} s" for (s, n), v in built.items()))
    return built


def rect_area(room):
    x0, z0, x1, z1 = room["bounds"]
    return (x1 - x0) * (z1 - z0)


def door_counts(meta):
    counts = np.zeros(len(meta["rooms"]), int)
    for door in meta["doors"]:
        for r in door["rooms"]:
            counts[r] += 1
    return counts


def room_graph(meta):
    """Rooms joined by doors and open edges; two doors between the same rooms are two edges."""
    graph = nx.MultiGraph()
    graph.add_nodes_from(range(len(meta["rooms"])))
    graph.add_edges_from(d["rooms"] for d in meta["doors"] + meta["openings"])
    return graph


def independent_cycles(graph):
    return graph.number_of_edges() - graph.number_of_nodes() + nx.number_connected_components(graph)


def hallway_graph(meta):
    hallways = [r["id"] for r in meta["rooms"] if r["type"] in HALLWAY]
    graph = nx.Graph()
    graph.add_nodes_from(hallways)
    graph.add_edges_from(d["rooms"] for d in meta["doors"] + meta["openings"] if set(d["rooms"]) <= set(hallways))
    return graph


def object_boxes(mesh):
    """{object id: (category, lo (3,), hi (3,))} of the mesh's objects."""
    boxes = {}
    for obj in np.unique(mesh.face_object):
        faces = mesh.face_object == obj
        v = mesh.vertices[mesh.faces[faces]].reshape(-1, 3)
        boxes[int(obj)] = (int(mesh.face_category[faces][0]), v.min(axis=0), v.max(axis=0))
    return boxes


@pytest.mark.parametrize("style,seed", FULL)
def test_large_scene_is_valid(large_scenes, style, seed):
    mesh, meta, gt, _ = large_scenes[style, seed]
    assert validate_scene(mesh, gt, meta) == []
    free = gt.occupancy == 2
    clear = free & (ndimage.distance_transform_edt(free) * 0.05 > 0.10)
    assert ndimage.label(clear, structure=np.ones((3, 3)))[1] == 1
    assert_doors_open_and_passable(mesh, meta, gt)
    assert_rooms_furnished(mesh, meta)
    assert all(set(r) == {"id", "type", "bounds"} for r in meta["rooms"])
    assert all(set(d) == {"centre", "width", "axis", "rooms", "kind"} for d in meta["doors"])
    free_area = free.sum() * 0.05 ** 2
    if style == "campus":
        assert 700 <= free_area <= 2100
    else:
        assert 100 <= sum(rect_area(r) for r in meta["rooms"]) <= 350


def test_home_layouts(layouts):
    """8-20 rooms on 100-350 m²; bedrooms, bathrooms and closets have one door; a tree plus
    at most one loop; an L, T or U footprint; open plan in some homes."""
    open_plan, loops = 0, set()
    for seed in LAYOUT_SEEDS["home"]:
        _, meta = layouts["home", seed]
        rooms, types = meta["rooms"], [r["type"] for r in meta["rooms"]]
        area = sum(rect_area(r) for r in rooms)
        assert 100 <= area <= 350 and 8 <= len(rooms) <= 20, (seed, area, len(rooms))
        counts = door_counts(meta)
        opened = {r for o in meta["openings"] for r in o["rooms"]}
        for room, kind in zip(rooms, types):
            if kind in ONE_DOOR:
                assert counts[room["id"]] == 1 and room["id"] not in opened, (seed, room)
        graph = room_graph(meta)
        assert nx.is_connected(graph)
        loops.add(independent_cycles(graph))
        # Not a rectangle: the rooms (which do not overlap) leave a good part of the box empty.
        b = np.array([r["bounds"] for r in rooms])
        box = (b[:, 2].max() - b[:, 0].min()) * (b[:, 3].max() - b[:, 1].min())
        assert area <= 0.92 * box, seed
        for i in range(len(b)):
            for j in range(i + 1, len(b)):
                assert min(b[i, 2], b[j, 2]) - max(b[i, 0], b[j, 0]) < 1e-6 or \
                    min(b[i, 3], b[j, 3]) - max(b[i, 1], b[j, 1]) < 1e-6
        assert types.count("living_room") == 1 and "kitchen" in types and types.count("bedroom") >= 2
        assert "bathroom" in types and types.count("corridor") >= 2
        open_plan += any({types[a], types[b]} == {"kitchen", "living_room"} for a, b in
                         (o["rooms"] for o in meta["openings"]))
    assert loops <= {0, 1} and loops == {0, 1}
    assert open_plan >= 1


def test_home_furniture_hides_far_side(layouts):
    """In many bedrooms a tall wardrobe stands across the line of sight from the door."""
    hidden, bedrooms = 0, 0
    for seed in LAYOUT_SEEDS["home"]:
        mesh, meta = layouts["home", seed]
        tall = [(lo, hi) for cat, lo, hi in object_boxes(mesh).values()
                if cat in (INDEX["cabinet"], INDEX["shelving"]) and hi[1] >= 1.7]
        for room in meta["rooms"]:
            if room["type"] != "bedroom":
                continue
            bedrooms += 1
            door = next(d for d in meta["doors"] if room["id"] in d["rooms"])
            x0, z0, x1, z1 = room["bounds"]
            (x, z), along = door["centre"], 1 if door["axis"] == "x" else 0  # the axis the line runs along
            sign = np.sign((z0 + z1) / 2 - z if along else (x0 + x1) / 2 - x)
            points = np.array([[x, z]] * 12, float)
            points[:, along] += sign * np.linspace(0.9, 2.2, 12)
            hidden += any(((points >= [lo[0], lo[2]]) & (points <= [hi[0], hi[2]])).all(axis=1).any()
                          for lo, hi in tall)
    print(f"\n{hidden} of {bedrooms} bedrooms hide their far side")
    assert hidden >= 0.4 * bedrooms, (hidden, bedrooms)


def test_campus_layouts(layouts):
    """18-90 rooms on a network of 1.5-3 m hallways (a fifth to two thirds of the floor) with
    one to three loops; 10-30% of rooms with two doors, most with one; dead-end branches;
    cluttered labs and lecture rooms; at most about 60 x 120 m."""
    for seed in LAYOUT_SEEDS["campus"]:
        mesh, meta = layouts["campus", seed]
        rooms = [r for r in meta["rooms"] if r["type"] not in HALLWAY]
        halls = [r for r in meta["rooms"] if r["type"] in HALLWAY]
        area = sum(rect_area(r) for r in meta["rooms"])
        # The free area (walls and furniture off) is about 80% of this: 700-2,100 m².
        assert 900 <= area <= 2450 and 18 <= len(rooms) <= 90, (seed, area, len(rooms))
        assert 0.2 <= sum(rect_area(r) for r in halls) / area <= 2 / 3
        for r in halls:
            x0, z0, x1, z1 = r["bounds"]
            assert r["type"] == "lobby" or 1.5 - 1e-6 <= min(x1 - x0, z1 - z0) <= 3.0 + 1e-6, r
        lo, hi = np.array([r["bounds"][:2] for r in meta["rooms"]]).min(0), \
            np.array([r["bounds"][2:] for r in meta["rooms"]]).max(0)
        assert max(hi - lo) <= 120 and min(hi - lo) <= 60
        graph = hallway_graph(meta)
        assert nx.is_connected(graph) and 1 <= len(nx.cycle_basis(graph)) <= 3, seed
        assert nx.is_connected(room_graph(meta))
        counts = door_counts(meta)[[r["id"] for r in rooms]]
        assert 0.10 <= np.mean(counts >= 2) <= 0.30 and np.mean(counts == 1) >= 0.6 and counts.min() >= 1
        # Dead-end hallway branches: wings whose corridor leads on to no other hallway.
        assert sum(graph.degree[n] == 1 for n in graph) >= 1, seed
        centres = {obj: (lo_ + hi_) / 2 for obj, (_, lo_, hi_) in object_boxes(mesh).items()}
        for r in rooms:
            if r["type"] in ("lab", "lecture"):
                x0, z0, x1, z1 = r["bounds"]
                inside = sum(x0 < c[0] < x1 and z0 < c[2] < z1 and c[1] < 1.5 for c in centres.values())
                assert inside >= (3 if r["type"] == "lab" else 8), (seed, r)


def test_large_styles_are_deterministic(layouts, large_scenes):
    mesh, meta, _, _ = large_scenes["home", 1]
    again, meta_again = generate_scene(style="home", seed=1)
    for name in ("vertices", "colors", "faces", "face_category", "face_object"):
        np.testing.assert_array_equal(getattr(mesh, name), getattr(again, name))
    assert meta == meta_again
    assert layouts["home", 0][1]["rooms"] != layouts["home", 1][1]["rooms"]
    mesh, meta = first_layout("campus", 2)
    np.testing.assert_array_equal(mesh.vertices, layouts["campus", 2][0].vertices)
    assert meta == layouts["campus", 2][1] and meta["rooms"] != layouts["campus", 3][1]["rooms"]


def _rounded(value):
    if isinstance(value, float):
        return round(value, 6)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_rounded(v) for v in value]
    return value


def _digest(mesh, meta) -> str:
    text = json.dumps(_rounded(meta), sort_keys=True) + \
        f"|{len(mesh.faces)}|{mesh.vertices.sum():.3f}|{mesh.colors.sum():.0f}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def test_the_shipped_results_buildings_are_generated_as_they_were(scenes, large_scenes):
    """Not a check of correctness (the tests above are) but of reproducibility: the shipped
    tables were measured on buildings of these generators and seeds (apartments and offices:
    Table 1 and the smoke pipeline; homes and campus floors: the headroom split and the default
    model's data). A change to a generator that moves these digests invalidates those results:
    rerun them, or keep the old buildings under their seeds, before updating the digests."""
    expected = {("apartment", 0): "1c965043ce72336a", ("apartment", 5): "4ff5d50a0e740fea",
                ("office", 0): "258de5d5829e0d66", ("office", 5): "3c048e3fa7b4ae04"}
    for key, digest in expected.items():
        assert _digest(*scenes[key][:2]) == digest, key
    expected = {("home", 0): "d5dd3693755d78ca", ("home", 1): "0d0a8a2a190f598c", ("campus", 8): "464d481135e8c01a"}
    for key, digest in expected.items():
        assert _digest(*large_scenes[key][:2]) == digest, key


def test_suite_styles_and_cli_choice(tmp_path):
    from navkit.cli.scene import generate

    assert SUITE_MIXES["home-campus"] == ("home", "campus") and SUITE_MIXES["mixed"] == ("apartment", "office")
    style = next(p for p in generate.params if p.name == "style")
    assert tuple(style.type.choices) == SUITE_STYLES
    generate_suite(tmp_path, count=1, style="home-campus", seed=3)
    assert (tmp_path / "gen-home-0000").is_dir()


def test_validate_checks_the_footprint_per_style(large_scenes):
    mesh, meta, gt, _ = large_scenes["campus", 8]
    assert validate_scene(mesh, gt, meta) == []
    assert any("outside 15-125 m" in p for p in validate_scene(mesh, gt, {**meta, "size": [130.0, 40.0]}))


def footprint_shape(meta, cell=0.25):
    """"U", "T" or "L" from the rooms alone: a line across the footprint that crosses two
    separate runs of rooms (the two wings) makes a U; otherwise the parts of the bounding box
    no room covers are one notch (L) or two (T, one either side of the wing)."""
    b = np.array([r["bounds"] for r in meta["rooms"]]) + [-0.2, -0.2, 0.2, 0.2]  # close the wall gaps
    lo = b[:, :2].min(axis=0)
    covered = np.zeros(np.round((b[:, 2:].max(axis=0) - lo) / cell).astype(int), bool)
    for x0, z0, x1, z1 in b:
        i0, j0 = np.round((np.array([x0, z0]) - lo) / cell).astype(int)
        i1, j1 = np.round((np.array([x1, z1]) - lo) / cell).astype(int)
        covered[i0:i1, j0:j1] = True
    # Runs of rooms along every row and column: starts of a covered stretch.
    runs = max((np.diff(covered.astype(int), axis=axis, prepend=0) == 1).sum(axis=axis).max() for axis in (0, 1))
    if runs >= 2:
        return "U"
    labels, n = ndimage.label(~covered)
    notches = sum((labels == k).sum() * cell ** 2 >= 4.0 for k in range(1, n + 1))
    return {1: "L", 2: "T"}.get(int(notches), f"other ({notches} notches)")


def test_home_footprints_come_in_their_proportions():
    """L, T and U footprints, read from the rooms, come about as often as SHAPES draws them
    (a U's two wings rarely fitted the area limit when every draw was a fresh shape)."""
    from navkit.scene.generate_home import SHAPES

    seeds = range(60)
    shapes = [footprint_shape(first_layout("home", seed)[1]) for seed in seeds]
    counts = {shape: shapes.count(shape) for shape in set(shapes)}
    assert set(counts) == set(SHAPES), counts
    for shape, p in SHAPES.items():
        # Binomial(60, p): 3 standard deviations either side (the old draw gave 7 U in 60 for p = 0.35).
        sd = (len(seeds) * p * (1 - p)) ** 0.5
        assert abs(counts[shape] - len(seeds) * p) <= 3 * sd, counts
