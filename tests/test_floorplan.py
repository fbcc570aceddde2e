"""navkit scene import-floorplan (navkit/scene/floorplan.py) on hand-made map_server plans.

The main plan is 40 columns x 30 rows at 0.1 m with origin (0, 0), so world x runs 0..4 m
and world z -3..0 m (z = -map y; image row i covers z -3.0 + [i, i + 1] * 0.1). Image cells::

    row 0              outer wall
    rows 1-7           hallway, cols 1-38 (rows 1-3, cols 34-38 labelled unknown)
    row 8              wall, door at cols 6-14 (hallway <-> room A)
    rows 9-28          room A cols 1-19 | wall col 20, door at rows 15-23 | room B cols 21-38
                       clutter block in B: rows 20-24, cols 28-33
    row 29             outer wall; cols 0 and 39 are outer walls
"""

import json
import re

import cv2
import numpy as np
import pytest

from conftest import cli_error
from navkit.cli.main import main
from navkit.episode_sampling import sample_scene_episodes
from navkit.errors import NavkitError
from navkit.geometry import CameraIntrinsics
from navkit.grid import FREE, OCCUPIED, UNKNOWN
from navkit.raycast import Renderer
from navkit.scene.floorplan import (
    merge_rectangles,
    occupancy_from_image,
    read_floorplan,
    split_by_building,
)
from navkit.scene.io import list_scenes, load_scene
from navkit.semantics import CEILING, DOOR, FLOOR, WALL, category_index
from navkit.stages.scene import collect_stats, import_floorplan

BACKGROUND, CLUTTER, DOOR_LABEL, HALLWAY, ROOM, UNKNOWN_LABEL = range(6)
ROWS, COLS = 30, 40
FURNITURE = category_index("furniture")


def hand_plan():
    """(image, labels) of the main plan: grey 0 occupied / 254 free, labels as labels.json."""
    labels = np.full((ROWS, COLS), BACKGROUND, np.uint8)
    labels[1:8, 1:39] = HALLWAY
    labels[1:4, 34:39] = UNKNOWN_LABEL
    labels[9:29, 1:20] = ROOM
    labels[9:29, 21:39] = ROOM
    labels[8, 6:15] = DOOR_LABEL
    labels[15:24, 20] = DOOR_LABEL
    labels[20:25, 28:34] = CLUTTER
    image = np.where(np.isin(labels, [HALLWAY, ROOM, DOOR_LABEL, UNKNOWN_LABEL]), 254, 0).astype(np.uint8)
    return image, labels


def expected_occupancy():
    """What the scene must show per plan cell: walls and clutter occupied, the rest free, unknown block 0."""
    image, labels = hand_plan()
    out = np.where(image == 0, OCCUPIED, FREE).astype(np.uint8)
    out[labels == UNKNOWN_LABEL] = UNKNOWN
    return out


def write_plan(folder, name, image, *, labels=None, label_names=None, drop=(), **fields):
    """Write NAME.png (+ NAME.labels.png, labels.json) and NAME.yaml; ``drop`` leaves keys out."""
    folder.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(folder / f"{name}.png"), image)
    if labels is not None:
        assert cv2.imwrite(str(folder / f"{name}.labels.png"), labels)
    if label_names is not None:
        (folder / "labels.json").write_text(json.dumps(label_names))
    doc = {"image": f"{name}.png", "resolution": 0.1, "origin": [0.0, 0.0, 0.0], "negate": 0,
           "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary", **fields}
    (folder / f"{name}.yaml").write_text("".join(f"{k}: {json.dumps(v)}\n" for k, v in doc.items() if k not in drop))
    return folder / f"{name}.yaml"


NAMES = {"0": "background", "1": "clutter", "2": "door", "3": "hallway", "4": "room", "5": "unknown"}


def write_hand_plan(folder, name="hall-1"):
    image, labels = hand_plan()
    return write_plan(folder, name, image, labels=labels, label_names=NAMES)


def gt_at_plan_cells(gt, *, min_x, min_z, rows, cols):
    """The 5 cm ground truth, cropped to the plan's extent: (2 rows, 2 cols) cells per plan cell."""
    c0 = int(round((min_x - gt.grid.origin_x) / gt.grid.resolution))
    r0 = int(round((min_z - gt.grid.origin_z) / gt.grid.resolution))
    return gt.occupancy[r0 : r0 + 2 * rows, c0 : c0 + 2 * cols]


@pytest.fixture(scope="module")
def hand_scene(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plans")
    out = tmp_path_factory.mktemp("scenes") / "hall-1"
    import_floorplan(write_hand_plan(folder), out, seed=3)
    return load_scene(out)


# --------------------------------------------------------------------------- the scene


def test_ground_truth_reproduces_the_plan(hand_scene):
    gt = hand_scene.gt
    assert gt.grid.resolution == 0.05
    occupancy = gt_at_plan_cells(gt, min_x=0.0, min_z=-3.0, rows=ROWS, cols=COLS)
    want = np.repeat(np.repeat(expected_occupancy(), 2, axis=0), 2, axis=1)
    assert occupancy.shape == want.shape == (60, 80)
    known = want != UNKNOWN
    agreement = (occupancy[known] == want[known]).mean()
    assert agreement >= 0.99
    # the labelled-unknown block (rows 1-3, cols 34-38) has no floor: the scene is unknown there
    assert (occupancy[2:8, 68:78] == UNKNOWN).all()
    assert hand_scene.meta["import"]["gt_agreement"] == pytest.approx(agreement)


def test_metadata_rooms_and_doors_match_the_hand_made_plan(hand_scene):
    meta = hand_scene.meta
    assert meta["source"] == "floorplan" and meta["floor_y"] == 0.0
    section = meta["import"]
    rooms = section["rooms"]
    # room components first (raster order: A, then B), then the hallway
    assert [r["type"] for r in rooms] == ["room", "room", "hallway"]
    assert [r["id"] for r in rooms] == [0, 1, 2]
    assert rooms[0]["bounds"] == pytest.approx([0.1, -2.1, 2.0, -0.1])
    assert rooms[0]["area"] == pytest.approx(20 * 19 * 0.01)
    assert rooms[1]["bounds"] == pytest.approx([2.1, -2.1, 3.9, -0.1])
    assert rooms[1]["area"] == pytest.approx((20 * 18 - 5 * 6) * 0.01)  # less the clutter block
    assert rooms[2]["bounds"] == pytest.approx([0.1, -2.9, 3.9, -2.2])
    assert rooms[2]["area"] == pytest.approx((7 * 38 - 3 * 5) * 0.01)  # less the unknown block
    doors = section["doors"]
    assert len(doors) == 2
    hall_door, room_door = doors
    assert hall_door["centre"] == pytest.approx([1.05, -2.15])  # col 10, row 8
    assert hall_door["width"] == pytest.approx(0.9) and hall_door["axis"] == "x"
    assert hall_door["rooms"] == [0, 2]
    assert room_door["centre"] == pytest.approx([2.05, -1.05])  # col 20, row 19
    assert room_door["width"] == pytest.approx(0.9) and room_door["axis"] == "z"
    assert room_door["rooms"] == [0, 1]
    assert section["cells"] == {"outside": 15, "wall": 1200 - 7 * 38 - 380 - 360 - 18,
                                "floor": 7 * 38 - 15 + 380 + 360 - 30, "door": 18, "clutter": 30}
    assert section["bounds"] == pytest.approx([0.1, -2.9, 3.9, -0.1])
    assert section["inputs"]["labels"]["path"].endswith("hall-1.labels.png")  # found beside the YAML
    assert len(section["inputs"]["yaml"]["sha256"]) == 64


def test_mesh_categories_doors_and_clutter(hand_scene):
    mesh = hand_scene.mesh
    categories = set(np.unique(mesh.face_category).tolist())
    assert categories == {WALL, FLOOR, CEILING, DOOR, FURNITURE}
    # hallway and room cells are plain floor: no region categories leak into the semantics
    gt = hand_scene.gt
    semantic = gt.semantic[gt.occupancy == FREE]
    assert set(np.unique(semantic).tolist()) <= {FLOOR, DOOR}
    # door frames: lintels from 2.0 m to the 2.5 m wall height, over the door cells only
    door_y = mesh.vertices[mesh.faces[mesh.face_category == DOOR]][..., 1]
    assert door_y.min() == pytest.approx(2.0) and door_y.max() == pytest.approx(2.5)
    # one clutter object, 0.5 to 1.2 m tall, over the clutter block x 2.8..3.4, z -1.0..-0.5
    clutter = mesh.vertices[mesh.faces[mesh.face_category == FURNITURE]].reshape(-1, 3)
    assert 0.5 <= clutter[:, 1].max() <= 1.2
    assert clutter[:, 0].min() == pytest.approx(2.8, abs=2e-3) and clutter[:, 0].max() == pytest.approx(3.4, abs=2e-3)
    assert clutter[:, 2].min() == pytest.approx(-1.0, abs=2e-3) and clutter[:, 2].max() == pytest.approx(-0.5, abs=2e-3)
    assert len(np.unique(mesh.face_object[mesh.face_category == FURNITURE])) == 1
    # the doorways are passable: one navigable island joins hallway, room A and room B
    nav = gt.navigable
    for x, z in ((2.0, -2.5), (1.0, -1.0), (3.0, -0.3)):  # hallway, A, B
        row, col = gt.grid.world_to_cell(x, z)
        assert nav[row, col], (x, z)


def test_walls_are_few_boxes(hand_scene):
    section = hand_scene.meta["import"]["mesh"]
    wall_cells = hand_scene.meta["import"]["cells"]["wall"]
    assert wall_cells == 176 and section["boxes"]["wall"] <= 12
    assert section["triangles"] == len(hand_scene.mesh.faces)


def test_a_frame_renders_and_an_episode_samples(hand_scene):
    gt = hand_scene.gt
    episodes = sample_scene_episodes("hall-1", gt.navigable, gt.grid, hand_scene.floor_y, n=1, seed=0,
                                     min_geodesic=1.0, max_geodesic=6.0)
    assert len(episodes) == 1 and episodes[0]["scene_id"] == "hall-1"
    start = np.array(episodes[0]["start_position"])
    row, col = gt.grid.world_to_cell(start[0], start[2])
    assert gt.navigable[row, col]
    # From room B at (3.1, -1.8) facing +z (yaw pi): the wall at z = -0.1 is 1.7 m ahead, the
    # clutter block (z -1.0..-0.5, below the camera) shows in the lower half.
    renderer = Renderer(hand_scene.mesh, CameraIntrinsics(width=64, height=64))
    yaw = np.pi
    frame = renderer.render(np.array([[3.1, 0.0, -1.8]]), np.array([[0.0, np.sin(yaw / 2), 0.0, np.cos(yaw / 2)]]))
    depth, semantic = frame["depth"][0], frame["semantic"][0]
    assert depth[31:33, 31:33].mean() == pytest.approx(1.7, abs=0.03)
    assert semantic[31, 31] == WALL
    assert (semantic[40:] == FURNITURE).any()
    assert frame["rgb"][0].std() > 1


def test_stats_of_a_plan_imported_without_labels_show_no_rooms_rather_than_zero(tmp_path):
    """Without labels the plan names no room or door: stats leave those values out (``None``,
    printed "-"), as for an MP3D import, and the summary's medians skip it, not count 0."""
    image, _ = hand_plan()
    out = import_floorplan(write_plan(tmp_path, "bare", image), tmp_path / "bare-scene")
    labelled = import_floorplan(write_hand_plan(tmp_path / "labelled"), tmp_path / "hall-1")
    report = collect_stats([out, labelled], pairs=10, seed=0)
    bare, hall = report["scenes"]
    assert bare["metadata"] is None and bare["free_area_m2"] == pytest.approx((image == 254).sum() * 0.1 ** 2, rel=0.05)
    assert all(bare[key] is None for key in ("rooms", "doors", "one_door_share", "hallway_share", "room_area_m2"))
    assert (hall["rooms"], hall["doors"]) == (2, 2)
    assert report["summary"]["rooms"]["count"] == 1 and report["summary"]["rooms"]["median"] == 2


def test_row_zero_of_the_image_is_the_far_edge(tmp_path):
    # 10 rows x 20 cols, origin (1, 2): a wall block at image rows 1-2, cols 3-6, elsewhere free.
    image = np.full((10, 20), 254, np.uint8)
    image[1:3, 3:7] = 0
    yaml_path = write_plan(tmp_path, "asym", image, origin=[1.0, 2.0, 0.0])
    out = import_floorplan(yaml_path, tmp_path / "asym-scene")
    gt = load_scene(out).gt

    def at(x, z):
        row, col = gt.grid.world_to_cell(x, z)
        return gt.occupancy[row, col]

    # map_server: row i of an H-row image holds map y in origin_y + (H - 1 - i + [0, 1]) * res, so
    # rows 1-2 are map y 2.7..2.9 and world z = -y is -2.9..-2.7; cols 3-6 are x 1.3..1.7.
    assert at(1.5, -2.8) == OCCUPIED
    assert at(1.35, -2.85) == OCCUPIED and at(1.65, -2.75) == OCCUPIED
    assert at(1.5, -2.1) == FREE  # the same block mirrored top-bottom (rows 7-8)
    assert at(2.5, -2.8) == FREE  # mirrored left-right (cols 13-16)
    assert at(1.25, -2.8) == FREE and at(1.75, -2.8) == FREE and at(1.5, -2.95) == FREE
    assert (gt.occupancy == OCCUPIED).sum() == 4 * 8  # 2 x 4 plan cells, 2 x 2 each
    meta = load_scene(out).meta["import"]
    assert meta["extent"] == pytest.approx([1.0, -3.0, 3.0, -2.0])
    assert meta["rooms"] == [] and meta["doors"] == [] and meta["inputs"]["labels"] is None


# --------------------------------------------------------------------------- map_server values


def test_trinary_scale_and_raw_values():
    # p = (255 - v) / 255: 0 -> 1 occupied, 100 -> 0.61 unknown, 205 -> 0.196 unknown, 254 -> 0.004 free
    assert occupancy_from_image([0, 100, 205, 254]).tolist() == [OCCUPIED, UNKNOWN, UNKNOWN, FREE]
    assert occupancy_from_image([0, 100, 205, 254], mode="scale").tolist() == [OCCUPIED, UNKNOWN, UNKNOWN, FREE]
    assert occupancy_from_image([0, 254], mode="scale", alpha=[255, 0]).tolist() == [OCCUPIED, UNKNOWN]
    # negate: p = v / 255
    assert occupancy_from_image([0, 100, 254], negate=True).tolist() == [FREE, UNKNOWN, OCCUPIED]
    # raw: the value is the occupancy 0..100 (thresholded as v / 100); above 100 unknown
    assert occupancy_from_image([0, 10, 50, 100, 255], mode="raw").tolist() == [FREE, FREE, UNKNOWN, OCCUPIED,
                                                                                 UNKNOWN]
    assert occupancy_from_image([255, 155], mode="raw", negate=True).tolist() == [FREE, OCCUPIED]
    # thresholds come from the YAML
    assert occupancy_from_image([100], occupied_thresh=0.5).tolist() == [OCCUPIED]


@pytest.mark.parametrize("mode, negate, pixels, want", [
    ("trinary", 0, [0, 100, 254], [OCCUPIED, UNKNOWN, FREE]),
    ("trinary", 1, [0, 100, 254], [FREE, UNKNOWN, OCCUPIED]),
    ("scale", 0, [0, 205, 254], [OCCUPIED, UNKNOWN, FREE]),
    ("raw", 0, [100, 255, 0], [OCCUPIED, UNKNOWN, FREE]),
])
def test_yaml_mode_and_negate_are_read(tmp_path, mode, negate, pixels, want):
    image = np.array([pixels], np.uint8)
    plan = read_floorplan(write_plan(tmp_path, "tiny", image, mode=mode, negate=negate))
    assert plan.occupancy.tolist() == [want]
    assert plan.params["mode"] == mode and plan.params["negate"] == bool(negate)


def test_yaml_numbers_are_read_as_map_server_reads_them_and_bad_ones_refused(tmp_path):
    """yaml-cpp reads every scalar as text, so ``1e-1`` (a string to PyYAML), a quoted "0.05"
    or ``negate: "1"`` are numbers to map_server, and to navkit; what spells no number is refused
    in one line naming the key."""
    from navkit.scene.floorplan import read_map_yaml

    cv2.imwrite(str(tmp_path / "p.png"), np.zeros((2, 2), np.uint8))

    def read(text):
        (tmp_path / "p.yaml").write_text("image: p.png\n" + text)
        return read_map_yaml(tmp_path / "p.yaml")

    params = read('resolution: 1e-1\norigin: ["-2.5", 1e1, 0]\nnegate: "1"\noccupied_thresh: "0.7"\n')
    assert params["resolution"] == 0.1 and params["origin"] == [-2.5, 10.0, 0.0]
    assert params["negate"] is True and params["occupied_thresh"] == 0.7
    assert read('resolution: "5e-2"\norigin: [0, 0, 0]\nnegate: 0\n')["negate"] is False
    assert read('resolution: 0.1\norigin: [1.5, -2]\n')["origin"] == [1.5, -2.0, 0.0]  # no yaw: yaw 0
    for text, says in (('resolution: fine\norigin: [0, 0, 0]\n', "'resolution' must be a number, got 'fine'"),
                       ('resolution: "nan"\norigin: [0, 0, 0]\n', "'resolution' must be a number"),
                       ('resolution: -1\norigin: [0, 0, 0]\n', "'resolution' must be positive"),
                       ('resolution: 0.1\norigin: [0, "x", 0]\n', "'origin' must be [x, y, yaw]"),
                       ('resolution: 0.1\norigin: [3]\n', "'origin' must be [x, y, yaw]"),
                       ('resolution: 0.1\norigin: [0, 0, 0, 1]\n', "'origin' must be [x, y, yaw]"),
                       ('resolution: 0.1\norigin: [0, 0, 0]\nnegate: "2"\n', "'negate' must be 0 or 1, got 2"),
                       ('resolution: 0.1\norigin: [0, 0, 0]\nnegate: "yes please"\n', "'negate' must be 0 or 1")):
        with pytest.raises(NavkitError, match=re.escape(says)):
            read(text)


def test_colour_images_are_averaged_and_defaults_fill_in(tmp_path):
    image = np.zeros((1, 2, 3), np.uint8)
    image[0, 1] = (250, 254, 255)  # mean 253: free
    plan = read_floorplan(write_plan(tmp_path, "rgb", image, drop=("negate", "occupied_thresh", "free_thresh",
                                                                    "mode")))
    assert plan.occupancy.tolist() == [[OCCUPIED, FREE]]
    assert plan.params["occupied_thresh"] == 0.65 and plan.params["mode"] == "trinary"


@pytest.mark.parametrize("layout", ["grey+alpha", "BGRA"])
def test_an_alpha_channel_makes_transparent_pixels_unknown_in_scale_mode_only(tmp_path, layout):
    # Pixels: opaque 254 (free), transparent 254, opaque 0 (occupied). map_server reads a
    # transparent pixel as unknown in scale mode and ignores alpha in trinary mode.
    grey, alpha = np.array([[254, 254, 0]], np.uint8), np.array([[255, 0, 255]], np.uint8)
    for mode, want in (("scale", [FREE, UNKNOWN, OCCUPIED]), ("trinary", [FREE, FREE, OCCUPIED])):
        yaml_path = write_plan(tmp_path / mode, "a", np.zeros((1, 3), np.uint8), mode=mode)
        if layout == "grey+alpha":  # PIL writes the two-channel PNG that cv2 cannot
            from PIL import Image

            Image.fromarray(np.dstack([grey, alpha]), "LA").save(yaml_path.with_suffix(".png"))
        else:
            assert cv2.imwrite(str(yaml_path.with_suffix(".png")), np.dstack([grey, grey, grey, alpha]))
        assert read_floorplan(yaml_path).occupancy.tolist() == [want], mode


# --------------------------------------------------------------------------- rectangles


def test_merged_rectangles_cover_the_cells_exactly():
    rng = np.random.default_rng(0)
    grid = np.zeros((60, 70), np.int64)
    for _ in range(40):  # overlapping blocks of three values
        r, c = rng.integers(0, 55), rng.integers(0, 65)
        grid[r : r + rng.integers(1, 15), c : c + rng.integers(1, 15)] = rng.integers(1, 4)
    rects = merge_rectangles(grid)
    painted = np.zeros_like(grid)
    count = np.zeros_like(grid)
    for r0, c0, r1, c1, value in rects:
        assert (grid[r0:r1, c0:c1] == value).all()
        painted[r0:r1, c0:c1] = value
        count[r0:r1, c0:c1] += 1
    np.testing.assert_array_equal(painted, grid)
    assert count.max() == 1  # no overlaps
    assert len(rects) < (grid > 0).sum() / 5


def test_hand_plan_walls_merge_into_few_boxes():
    image, _ = hand_plan()
    walls = image == 0
    rects = merge_rectangles(walls)
    painted = np.zeros(walls.shape, bool)
    for r0, c0, r1, c1, _ in rects:
        painted[r0:r1, c0:c1] = True
    np.testing.assert_array_equal(painted, walls)
    assert (rects[:, 2] - rects[:, 0]) @ (rects[:, 3] - rects[:, 1]) == walls.sum()
    assert len(rects) <= 12 and walls.sum() == 176 + 30  # walls and the clutter block


# --------------------------------------------------------------------------- suites and splits


def test_split_keeps_buildings_whole_and_meets_the_counts():
    names = ["a-0", "a-1", "a-2", "b-0", "b-1", "c-0", "c-1", "d-0", "e-0"]  # buildings of 3, 2, 2, 1, 1
    for seed in range(5):
        lists = split_by_building(names, (4, 2, 3), seed=seed)
        assert sorted(sum(lists.values(), [])) == sorted(names)
        assert [len(lists[k]) for k in ("train", "val", "test")] == [4, 2, 3]  # 3+1, 2, 2+1 exists
        buildings = [{n.rsplit("-", 1)[0] for n in lists[k]} for k in ("train", "val", "test")]
        assert not (buildings[0] & buildings[1] or buildings[0] & buildings[2] or buildings[1] & buildings[2])
    assert split_by_building(names, (4, 2, 3), seed=1) == split_by_building(names, (4, 2, 3), seed=1)
    # counts that do not sum to the floors are scaled (9 floors, 8:1:1 -> 7, 1, 1)
    lists = split_by_building(names, (8, 1, 1), seed=0)
    assert [len(lists[k]) for k in ("train", "val", "test")] == [7, 1, 1]


def test_a_split_that_would_leave_a_requested_split_empty_is_refused():
    """Three floors of two buildings cannot fill 1:1:1 without splitting a building: refused,
    naming the empty split, rather than a suite without the test floor asked for."""
    for seed in range(4):
        with pytest.raises(NavkitError, match=r"3 floors of 2 buildings cannot be split 1:1:1 with no building "
                                              r"in two splits: (train|val|test) would be empty"):
            split_by_building(["54-16", "54-6", "33-3"], (1, 1, 1), seed=seed)
    with pytest.raises(NavkitError, match="4 floors of 1 building cannot be split 2:1:1 .*: val and test would "
                                          "be empty"):
        split_by_building(["54-16", "54-6", "54-7", "54-8"], (2, 1, 1), seed=1)
    # 0 asks for no such split; it may stay empty.
    assert split_by_building(["54-16", "54-6", "33-3"], (2, 0, 1)) == \
        {"train": ["54-16", "54-6"], "val": [], "test": ["33-3"]}


def test_cli_suite_writes_scenes_and_split_lists(tmp_path):
    image, labels = hand_plan()
    small = image[:10, :12].copy()  # hallway corner: a wall row and column, free inside
    small[9, :] = 0
    small[:, 11] = 0
    plans = [write_plan(tmp_path / "plans", name, small) for name in ("a-0", "a-1", "b-0", "c-0", "c-1")]
    out = tmp_path / "suite"
    code = main(["scene", "import-floorplan", *map(str, plans), "--split-by-building", "2:1:2", "-o", str(out)])
    assert code == 0
    scenes = {p.name for p in list_scenes(out)}
    assert scenes == {"a-0", "a-1", "b-0", "c-0", "c-1"}
    splits = {k: [p.name for p in list_scenes(out, k)] for k in ("train", "val", "test")}
    assert splits == {"train": sorted(splits["train"]), "val": ["b-0"], "test": sorted(splits["test"])}
    assert {splits["train"][0][0], splits["test"][0][0]} == {"a", "c"}
    assert (out / "val.txt").read_text() == "b-0\n"
    assert load_scene(out / "a-0").source == "floorplan"


# --------------------------------------------------------------------------- bad input


def _bad_plans(folder):
    image, labels = hand_plan()
    bad = {}
    bad["missing image"] = write_plan(folder / "a", "p", image)
    (folder / "a" / "p.png").unlink()
    bad["no resolution"] = write_plan(folder / "b", "p", image, drop=("resolution",))
    bad["label size"] = write_plan(folder / "c", "p", image, labels=labels[:, :-1])
    odd = labels.copy()
    odd[5, 5] = 9
    bad["label value"] = write_plan(folder / "d", "p", image, labels=odd, label_names=NAMES)
    bad["yaw"] = write_plan(folder / "e", "p", image, origin=[0.0, 0.0, 0.5])
    (folder / "f").mkdir()
    (folder / "f" / "p.yaml").write_text("image: [p.png\nresolution: 0.1\n")
    bad["unreadable"] = folder / "f" / "p.yaml"
    return bad


@pytest.mark.parametrize("case, words", [
    ("missing image", ["p.png", "does not exist"]),
    ("no resolution", ["resolution"]),
    ("label size", ["39 x 30", "40 x 30", "match"]),
    ("label value", ["9", "labels.json"]),
    ("yaw", ["yaw", "origin"]),
    ("unreadable", ["not readable YAML"]),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, case, words):
    bad = _bad_plans(tmp_path / "plans")
    out = tmp_path / "out"
    line = cli_error(capsys, "scene", "import-floorplan", bad[case], "-o", out)
    for word in words:
        assert word in line, line
    assert not out.exists()
    # in a suite, one bad plan among good ones leaves nothing either
    good = write_hand_plan(tmp_path / "good", "g-0")
    cli_error(capsys, "scene", "import-floorplan", good, bad[case], "-o", out)
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["good", "plans"]


def test_wall_height_below_the_doors_and_existing_output_are_refused(tmp_path, capsys):
    plan = write_hand_plan(tmp_path)
    line = cli_error(capsys, "scene", "import-floorplan", plan, "--wall-height", "1.8", "-o", tmp_path / "x")
    assert "wall height" in line and not (tmp_path / "x").exists()
    (tmp_path / "taken").mkdir()
    assert "--overwrite" in cli_error(capsys, "scene", "import-floorplan", plan, "-o", tmp_path / "taken")
    with pytest.raises(NavkitError, match="no free cells"):
        import_floorplan(write_plan(tmp_path / "solid", "s", np.zeros((4, 4), np.uint8)), tmp_path / "s")
    # Centimetres read as metres: 83 x 61 pixels at 100 m would need an array of 111 GiB.
    far = write_plan(tmp_path / "far", "f", np.full((61, 83), 254, np.uint8), resolution=100)
    line = cli_error(capsys, "scene", "import-floorplan", far, "-o", tmp_path / "f")
    assert "the plan is 83 x 61 pixels at 100 m a pixel, so 8300 x 6100 m, longer than a floor" in line
    assert not (tmp_path / "f").exists()
    # Millimetres read as metres (a 6 x 4 mm room), and a corridor one 10 cm pixel wide: free
    # cells, but none the 0.1 m-radius agent fits in.
    walled = np.zeros((40, 60), np.uint8)
    walled[1:-1, 1:-1] = 254
    narrow = np.zeros((20, 40), np.uint8)
    narrow[10, 1:-1] = 254
    for name, image, res, area in (("mm", walled, 0.0001, 38 * 58 * 1e-8), ("narrow", narrow, 0.1, 0.38)):
        line = cli_error(capsys, "scene", "import-floorplan", write_plan(tmp_path / name, name, image, resolution=res),
                         "-o", tmp_path / f"{name}-scene")
        assert f"plan {name} has no place the agent (radius 0.1 m) fits: its free space is {area:.3g} m2" in line
        assert "'resolution'" in line and not (tmp_path / f"{name}-scene").exists()


def test_explicit_labels_with_other_values_and_names(tmp_path):
    image, labels = hand_plan()
    remapped = np.choose(labels, [10, 11, 12, 13, 14, 15]).astype(np.uint8)  # every value + 10
    plan_yaml = write_plan(tmp_path / "plan", "p", image)
    cv2.imwrite(str(tmp_path / "elsewhere.png"), remapped)
    (tmp_path / "names.json").write_text(json.dumps({str(int(k) + 10): v for k, v in NAMES.items()}))
    out = tmp_path / "scene"
    assert main(["scene", "import-floorplan", str(plan_yaml), "--labels", str(tmp_path / "elsewhere.png"),
                 "--label-names", str(tmp_path / "names.json"), "-o", str(out)]) == 0
    section = load_scene(out).meta["import"]
    assert [r["type"] for r in section["rooms"]] == ["room", "room", "hallway"]
    assert len(section["doors"]) == 2 and section["cells"]["clutter"] == 30
    assert section["label_names"]["12"] == "door"


def test_without_labels_every_occupied_cell_is_wall(tmp_path, capsys):
    image, _ = hand_plan()
    plan = read_floorplan(write_plan(tmp_path, "bare", image))
    assert plan.labels is None
    from navkit.scene.floorplan import WALL_CELL, cell_kinds

    kinds = cell_kinds(plan)
    np.testing.assert_array_equal(kinds == WALL_CELL, image == 0)
    line = cli_error(capsys, "scene", "import-floorplan", tmp_path / "bare.yaml", "--label-names",
                      tmp_path / "none.json", "-o", tmp_path / "out")
    assert "label" in line and not (tmp_path / "out").exists()


def test_clutter_heights_follow_the_seed(tmp_path):
    from navkit.scene.floorplan import floorplan_mesh

    plan = read_floorplan(write_hand_plan(tmp_path))
    a, summary = floorplan_mesh(plan, seed=1)
    b, _ = floorplan_mesh(plan, seed=1)
    c, _ = floorplan_mesh(plan, seed=2)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    top = [m.vertices[m.faces[m.face_category == FURNITURE]][..., 1].max() for m in (a, c)]
    assert top[0] != top[1] and all(0.5 <= t <= 1.2 for t in top)
    assert summary["clutter_objects"] == 1 and summary["door_frames"] == 2


def test_an_empty_split_list_is_named_when_scenes_are_chosen_by_split(tmp_path):
    from navkit.stages.scene import scene_dirs

    (tmp_path / "suite").mkdir()
    (tmp_path / "suite" / "test.txt").write_text("# no floor\n\n")
    with pytest.raises(NavkitError, match=r"suite/test.txt lists no scenes: the suite's test split is empty"):
        scene_dirs([tmp_path / "suite"], "test")


def test_a_folder_of_plans_imports_its_yamls(tmp_path, capsys):
    image, _ = hand_plan()
    small = image[:10, :12].copy()
    small[9, :] = 0
    small[:, 11] = 0
    for name in ("a-0", "a-1", "b-0"):
        write_plan(tmp_path / "plans", name, small)
    (tmp_path / "plans" / "README.md").write_text("not a plan\n")
    out = tmp_path / "suite"
    assert main(["scene", "import-floorplan", str(tmp_path / "plans"), "--split-by-building", "2:0:1",
                 "-o", str(out)]) == 0
    assert "wrote 3 scenes (2 train, 0 val, 1 test)" in capsys.readouterr().out
    assert {p.name for p in list_scenes(out)} == {"a-0", "a-1", "b-0"}
    (tmp_path / "empty").mkdir()
    assert main(["scene", "import-floorplan", str(tmp_path / "empty"), "-o", str(tmp_path / "x")]) == 1
    assert "empty holds no map_server YAML" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    # The plans' own folder as the output would be deleted by --overwrite: refused, kept.
    listing = sorted(p.name for p in (tmp_path / "plans").iterdir())
    for args in ([tmp_path / "plans", "--split-by-building", "2:0:1"], [tmp_path / "plans" / "a-0.yaml"]):
        line = cli_error(capsys, "scene", "import-floorplan", *args, "-o", tmp_path / "plans", "--overwrite")
        assert "plans holds the input" in line and "write the output elsewhere" in line
    assert sorted(p.name for p in (tmp_path / "plans").iterdir()) == listing
    # So is the folder of an image the YAML names elsewhere.
    (tmp_path / "images").mkdir()
    (tmp_path / "plans" / "a-0.png").rename(tmp_path / "images" / "a-0.png")
    yaml_text = (tmp_path / "plans" / "a-0.yaml").read_text().replace('"a-0.png"', '"../images/a-0.png"')
    (tmp_path / "plans" / "a-0.yaml").write_text(yaml_text)
    line = cli_error(capsys, "scene", "import-floorplan", tmp_path / "plans" / "a-0.yaml", "-o", tmp_path / "images",
                     "--overwrite")
    assert "images holds the input" in line and (tmp_path / "images" / "a-0.png").is_file()


def test_a_yaml_named_otherwise_than_its_image_finds_the_images_labels(tmp_path):
    plan = write_hand_plan(tmp_path / "plans", "hall-1")
    renamed = tmp_path / "plans" / "copy-of-hall.yaml"
    renamed.write_text(plan.read_text())  # image: hall-1.png; no copy-of-hall.labels.png
    original, copy = read_floorplan(plan), read_floorplan(renamed)
    assert copy.labels is not None
    np.testing.assert_array_equal(copy.labels, original.labels)


def test_show_names_a_plans_rooms_from_its_labels(hand_scene, tmp_path, monkeypatch):
    """The panel promises rooms: a floor plan's come from its labels (two rooms, the hallway),
    each label inside its room's bounds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from navkit.stages.show import show

    kept = []
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    show(hand_scene.path, tmp_path / "plan.png")
    nav_ax = kept[-1].axes[1]
    labels = [t for t in nav_ax.texts if t.get_text().strip()]
    assert sorted(t.get_text() for t in labels) == ["hallway", "room", "room"]
    for text in labels:
        x, z = text.get_position()
        assert any(r["bounds"][0] <= x <= r["bounds"][2] and r["bounds"][1] <= z <= r["bounds"][3]
                   for r in hand_scene.meta["import"]["rooms"] if r["type"] == text.get_text())
    plt.close("all")
