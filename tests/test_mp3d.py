"""MP3D import on a tiny hand-written scan: a z-up box room with a chair, and a second level."""

import struct

import numpy as np
import pytest

from navkit.errors import NavkitError
from navkit.scene.io import load_scene
from navkit.scene.mp3d import mp3d_to_habitat, parse_house
from navkit.stages.scene import import_mp3d

# object ids of the .house file below
WALL, FLOOR, CEILING, CHAIR, NO_CATEGORY, UNLABELED, UPPER_FLOOR, NOT_IN_HOUSE = 0, 1, 2, 3, 4, 5, 6, 99

HOUSE = """ASCII 1.1
H tiny_house a 0 0 0 0 0 7 6 2 0 2  0 0 0 0 0  0 0 -0.1 4 3 5.5  0 0 0 0 0
L 0 1 -  2 1.5 1.2  0 0 -0.1 4 3 2.6  0 0 0 0 0
L 1 1 -  2 1.5 4  0 0 2.9 4 3 5.5  0 0 0 0 0
R 0 0 0 0 l  2 1.5 1.2  0 0 -0.1 4 3 2.6  2.5 0 0 0 0
R 1 1 0 0 b  2 1.5 4  0 0 2.9 4 3 5.5  2.5 0 0 0 0
C 0 1 wall 1 wall 0 0 0 0 0
C 1 2 floor 2 floor 0 0 0 0 0
C 2 4 ceiling 17 ceiling 0 0 0 0 0
C 3 7 office#chair 3 chair 0 0 0 0 0
C 4 9 unknown 41 unlabeled 0 0 0 0 0
O 0 0 0  2 1.5 1.2  1 0 0  0 1 0  2 1.5 1.3  0 0 0 0 0 0 0 0
O 1 0 1  2 1.5 0  1 0 0  0 1 0  2 1.5 0.01  0 0 0 0 0 0 0 0
O 2 0 2  2 1.5 2.5  1 0 0  0 1 0  2 1.5 0.01  0 0 0 0 0 0 0 0
O 3 0 3  1.25 1.25 0.4  1 0 0  0 1 0  0.25 0.25 0.4  0 0 0 0 0 0 0 0
O 4 0 -1  3 2.5 0.1  1 0 0  0 1 0  0.1 0.1 0.1  0 0 0 0 0 0 0 0
O 5 0 4  3 0.5 0.1  1 0 0  0 1 0  0.1 0.1 0.1  0 0 0 0 0 0 0 0
O 6 1 1  2 1.5 3  1 0 0  0 1 0  2 1.5 0.01  0 0 0 0 0 0 0 0
E 0 0 1 1.0 2 1.5 1.2 0 0 0 4 3 2.6 0 0 0 0 0
"""


class _Builder:
    """MP3D z-up triangles, each with the object id of its face (winding gives the normal)."""

    def __init__(self):
        self.vertices, self.faces, self.objects = [], [], []

    def quad(self, corners, obj):
        base = len(self.vertices)
        self.vertices.extend(corners)
        self.faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
        self.objects += [obj, obj]

    def box(self, lo, hi, obj):
        (x0, y0, z0), (x1, y1, z1) = lo, hi
        self.quad([(x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)], obj)  # top, +z
        self.quad([(x0, y0, z0), (x0, y1, z0), (x1, y1, z0), (x1, y0, z0)], obj)  # bottom, -z
        self.quad([(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)], obj)  # -y
        self.quad([(x0, y1, z0), (x0, y1, z1), (x1, y1, z1), (x1, y1, z0)], obj)  # +y
        self.quad([(x0, y0, z0), (x0, y0, z1), (x0, y1, z1), (x0, y1, z0)], obj)  # -x
        self.quad([(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)], obj)  # +x


def _scan(tmp_path, house=HOUSE):
    b = _Builder()
    b.quad([(0, 0, 0), (4, 0, 0), (4, 3, 0), (0, 3, 0)], FLOOR)  # floor at z = 0, facing +z
    b.quad([(0, 0, 2.5), (0, 3, 2.5), (4, 3, 2.5), (4, 0, 2.5)], CEILING)
    b.box((-0.1, -0.1, 0), (0, 3.1, 2.5), WALL)   # x = 0 wall
    b.box((4, -0.1, 0), (4.1, 3.1, 2.5), WALL)    # x = 4 wall
    b.box((0, -0.1, 0), (4, 0, 2.5), WALL)        # y = 0 wall
    b.box((0, 3, 0), (4, 3.1, 2.5), WALL)         # y = 3 wall
    b.box((1.0, 1.0, 0), (1.5, 1.5, 0.8), CHAIR)  # chair: 0.5 m square, 0.8 m tall
    b.box((3.0, 2.5, 0), (3.1, 2.6, 0.1), NO_CATEGORY)
    b.box((3.0, 0.5, 0), (3.1, 0.6, 0.1), UNLABELED)
    b.box((2.0, 2.0, 0), (2.05, 2.05, 0.05), NOT_IN_HOUSE)
    n_lower = len(b.faces)
    b.quad([(0, 0, 3), (4, 0, 3), (4, 3, 3), (0, 3, 3)], UPPER_FLOOR)  # level 1 floor at z = 3
    scan = tmp_path / "tinyScan"
    scan.mkdir()
    header = ("ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\n"
              "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face {}\n"
              "property list uchar int vertex_indices\nproperty int object_id\nend_header\n"
              ).format(len(b.vertices), len(b.faces)).encode()
    body = b"".join(struct.pack("<3f3B", *v, 1, 2, 3) for v in b.vertices)
    body += b"".join(struct.pack("<B3ii", 3, *f, o) for f, o in zip(b.faces, b.objects))
    (scan / "tinyScan_semantic.ply").write_bytes(header + body)
    (scan / "tinyScan.house").write_text(house)
    return scan, np.array(b.vertices, dtype=np.float32), np.array(b.objects), n_lower


def test_mp3d_to_habitat_is_a_rotation_mapping_up_to_y():
    points = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(mp3d_to_habitat(points), [[1.0, 3.0, -2.0], [0.0, 1.0, -0.0]])


def test_parse_house_reads_levels_categories_objects():
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "h.house").write_text(HOUSE)
        house = parse_house(Path(d) / "h.house")
    assert house["name"] == "tiny_house"
    assert house["levels"][1]["bounds_min"] == [0, 0, 2.9] and house["levels"][1]["bounds_max"] == [4, 3, 5.5]
    assert house["categories"][3] == {"mapping_index": 7, "mapping_name": "office chair",
                                      "mpcat40_index": 3, "mpcat40_name": "chair"}
    assert house["objects"][3]["category_index"] == 3 and house["objects"][4]["category_index"] == -1
    assert len(house["objects"]) == 7


def test_import_converts_frame_maps_categories_and_builds_maps(tmp_path):
    scan, vertices, objects, _ = _scan(tmp_path)
    import_mp3d(scan, tmp_path / "out")
    scene = load_scene(tmp_path / "out")
    mesh = scene.mesh
    # every vertex (x, y, z) lands at (x, z, -y); the chair's top corner as one known point
    np.testing.assert_array_equal(mesh.vertices, np.stack([vertices[:, 0], vertices[:, 2], -vertices[:, 1]], 1))
    chair_corner = np.flatnonzero((vertices == np.float32([1.5, 1.0, 0.8])).all(1))[0]
    np.testing.assert_allclose(mesh.vertices[chair_corner], [1.5, 0.8, -1.0])
    expected = {WALL: 1, FLOOR: 2, CEILING: 17, CHAIR: 3, NO_CATEGORY: 0, UNLABELED: 0, UPPER_FLOOR: 2,
                NOT_IN_HOUSE: 0}
    np.testing.assert_array_equal(mesh.face_category, [expected[o] for o in objects])
    np.testing.assert_array_equal(mesh.face_object, objects)
    assert scene.meta["source"] == "mp3d" and scene.name == "tinyScan"
    assert scene.floor_y == pytest.approx(0.0)  # lowest level's floor, not the upper one at 3 m
    assert scene.meta["import"]["level"] is None and scene.meta["import"]["faces_kept"] == len(objects)
    # ground truth, looked up at habitat (x, z) = mp3d (x, -y)
    gt = scene.gt

    def cell(x_mp3d, y_mp3d):
        row, col = gt.grid.world_to_cell(x_mp3d, -y_mp3d)
        return int(row), int(col)

    assert gt.occupancy[cell(1.25, 1.25)] == 1  # the chair
    assert gt.occupancy[cell(3.0, 2.0)] == 2 and gt.navigable[cell(3.0, 2.0)]
    assert gt.occupancy[cell(-0.05, 1.5)] == 1  # wall
    assert gt.occupancy[cell(-1.0, 1.5)] == 0  # outside the building
    # seen from above, the whole house's top surface is the upper floor slab
    assert gt.semantic[cell(1.25, 1.25)] == 2


def test_a_scan_given_as_dot_is_named_after_its_folder(tmp_path, monkeypatch):
    scan, _, objects, _ = _scan(tmp_path)
    monkeypatch.chdir(scan)
    import_mp3d(".", tmp_path / "out")
    scene = load_scene(tmp_path / "out")
    assert scene.name == "tinyScan" and len(scene.mesh.face_object) == len(objects)
    # A link to a scan stored under another name is named by the link, as Habitat's layout has it.
    blob = tmp_path / "store" / "blob"
    blob.parent.mkdir()
    scan.rename(blob)
    (tmp_path / "tinyScan").symlink_to(blob)
    import_mp3d(tmp_path / "tinyScan", tmp_path / "linked")
    assert load_scene(tmp_path / "linked").name == "tinyScan"


def _cell(gt, x_mp3d, y_mp3d):
    row, col = gt.grid.world_to_cell(x_mp3d, -y_mp3d)
    return int(row), int(col)


def test_level_filter_keeps_only_that_levels_faces(tmp_path):
    scan, vertices, objects, n_lower = _scan(tmp_path)
    import_mp3d(scan, tmp_path / "l0", level=0)
    lower = load_scene(tmp_path / "l0")
    assert len(lower.mesh.faces) == n_lower and lower.name == "tinyScan_level0"
    assert lower.mesh.vertices[:, 1].max() == pytest.approx(2.5)  # nothing from 3 m up
    assert UPPER_FLOOR not in lower.mesh.face_object
    assert lower.floor_y == pytest.approx(0.0)
    assert lower.meta["import"]["level_bounds_mp3d"] == {"min": [0, 0, -0.1], "max": [4, 3, 2.6]}
    gt = lower.gt
    assert gt.occupancy[_cell(gt, 1.25, 1.25)] == 1 and gt.semantic[_cell(gt, 1.25, 1.25)] == 3  # the chair
    assert gt.semantic[_cell(gt, 3.0, 2.0)] == 2  # the floor under the (ignored) ceiling
    assert gt.semantic[_cell(gt, -0.05, 1.5)] == 1  # wall top
    assert gt.semantic[_cell(gt, 3.05, 2.55)] == 0 and gt.semantic[_cell(gt, 3.05, 0.55)] == 0  # void objects
    assert not gt.navigable[_cell(gt, 1.25, 1.25)] and gt.navigable[_cell(gt, 3.0, 1.5)]

    import_mp3d(scan, tmp_path / "l1", level=1)
    upper = load_scene(tmp_path / "l1")
    assert upper.mesh.face_object.tolist() == [UPPER_FLOOR, UPPER_FLOOR]
    assert len(upper.mesh.vertices) == 4  # unused vertices dropped, faces re-indexed
    np.testing.assert_allclose(upper.mesh.vertices[upper.mesh.faces].reshape(-1, 3)[:, 1], 3.0)
    # floor faces, not the level box's lower bound (2.9), give the floor height
    assert upper.floor_y == pytest.approx(3.0)
    assert (upper.gt.occupancy[upper.gt.navigable] == 2).all() and upper.gt.navigable.any()


def test_import_errors_are_clear(tmp_path):
    scan, *_ = _scan(tmp_path)
    with pytest.raises(NavkitError, match="has no level 5; its levels are: 0, 1"):
        import_mp3d(scan, tmp_path / "out", level=5)
    import_mp3d(scan, tmp_path / "out", level=1)
    with pytest.raises(NavkitError, match="already exists"):
        import_mp3d(scan, tmp_path / "out", level=1)
    with pytest.raises(NavkitError, match="does not exist"):
        import_mp3d(tmp_path / "nope", tmp_path / "o2")
    (scan / "tinyScan.house").write_text("H something\n")
    with pytest.raises(NavkitError, match="ASCII 1.1"):
        import_mp3d(scan, tmp_path / "o2")
    (scan / "tinyScan.house").write_text("ASCII 1.1\nC 0 1 wall\n")
    with pytest.raises(NavkitError, match="line 2: C record has 3 fields"):
        import_mp3d(scan, tmp_path / "o2")
    (scan / "tinyScan.house").unlink()
    with pytest.raises(NavkitError, match="has no tinyScan.house"):
        import_mp3d(scan, tmp_path / "o2")
    assert not (tmp_path / "o2").exists()
