"""Mappers on frames rendered in an analytic box room whose true maps are known cell by cell.

Room: x in [-2, 2], z in [-3, 3], floor y = 0, ceiling y = 2.5, plus a table-like box
(x in [0.5, 1.1], z in [-1.0, -0.6], top at 0.8 m). The grid's origin puts every multiple of
5 cm at a cell centre, so each wall and box face lies in the middle of one column or row of
cells and the true occupancy of every cell is unambiguous.
"""

import numpy as np
import pytest

from navkit.errors import NavkitError
from navkit.geometry import CameraIntrinsics, yaw_to_quat
from navkit.grid import FREE, OCCUPIED, UNKNOWN, GridSpec
from navkit.mapping import Mapper, OracleMapper, topmost_categories
from navkit.raycast import Renderer
from navkit.scene.mesh import GroundTruthMaps
from navkit.semantics import FLOOR, WALL
from meshes import box_room_quads, quads_mesh

RES = 0.05
TABLE = 5
GRID = GridSpec(origin_x=-2.525, origin_z=-3.525, resolution=RES, rows=141, cols=101)




def room_quads(x=2.0, z=3.0, c=2.5):
    return box_room_quads(x, z, c)


def box_quads(x0, x1, z0, z1, top, cat):
    return [
        ([[x0, top, z0], [x1, top, z0], [x1, top, z1], [x0, top, z1]], cat),
        ([[x0, 0, z0], [x1, 0, z0], [x1, top, z0], [x0, top, z0]], cat),
        ([[x0, 0, z1], [x1, 0, z1], [x1, top, z1], [x0, top, z1]], cat),
        ([[x0, 0, z0], [x0, 0, z1], [x0, top, z1], [x0, top, z0]], cat),
        ([[x1, 0, z0], [x1, 0, z1], [x1, top, z1], [x1, top, z0]], cat),
    ]


TABLE_BOX = (0.5, 1.1, -1.0, -0.6, 0.8)


def cells_of(x0, x1, z0, z1):
    """Row and column slices of the cells whose centres lie in [x0, x1] x [z0, z1]."""
    (r0, c0), (r1, c1) = (GRID.world_to_cell(x0 + 1e-6, z0 + 1e-6), GRID.world_to_cell(x1 - 1e-6, z1 - 1e-6))
    return slice(int(r0), int(r1) + 1), slice(int(c0), int(c1) + 1)


def true_maps():
    occupancy = np.zeros(GRID.shape, np.uint8)
    semantic = np.zeros(GRID.shape, np.uint8)
    occupancy[cells_of(-2, 2, -3, 3)] = OCCUPIED  # the walls' ring, interior overwritten next
    semantic[cells_of(-2, 2, -3, 3)] = WALL
    occupancy[cells_of(-1.95, 1.95, -2.95, 2.95)] = FREE
    semantic[cells_of(-1.95, 1.95, -2.95, 2.95)] = FLOOR
    x0, x1, z0, z1, _ = TABLE_BOX
    occupancy[cells_of(x0, x1, z0, z1)] = OCCUPIED
    semantic[cells_of(x0, x1, z0, z1)] = TABLE
    return occupancy, semantic


POSES = [(0.0, 1.5), (-1.0, -1.5), (1.2, -2.2), (-1.2, 1.0), (1.2, 1.8)]


@pytest.fixture(scope="module")
def walk():
    """Frames of a look-around (12 headings) at five places in the room."""
    renderer = Renderer(quads_mesh(room_quads() + box_quads(*TABLE_BOX, TABLE)))
    positions = np.array([[x, 0.0, z] for x, z in POSES for _ in range(12)])
    rotations = np.array([yaw_to_quat(np.deg2rad(30.0 * k)) for _ in POSES for k in range(12)])
    frames = renderer.render(positions, rotations)
    return frames, positions, rotations


def run(mapper, walk):
    frames, positions, rotations = walk
    for i in range(len(positions)):
        mapper.update(frames["depth"][i], frames["semantic"][i], positions[i], rotations[i])
    return mapper


def test_built_map_agrees_with_true_occupancy(walk):
    occupancy, semantic = true_maps()
    mapper = run(Mapper(GRID), walk)
    observed = mapper.observed
    assert (mapper.occupancy[~observed] == UNKNOWN).all()
    assert not observed[occupancy == 0].any()  # nothing outside the room
    interior = occupancy != 0
    assert observed[interior].mean() > 0.9
    agreement = (mapper.occupancy[observed] == occupancy[observed]).mean()
    assert agreement >= 0.97
    # Every wall and table cell seen is occupied (occupied is sticky).
    seen_solid = observed & (occupancy == OCCUPIED)
    assert seen_solid.sum() > 400 and (mapper.occupancy[seen_solid] == OCCUPIED).mean() > 0.97
    labelled = mapper.semantic != 0
    assert labelled.sum() > 0.9 * interior.sum()
    assert (mapper.semantic[labelled] == semantic[labelled]).mean() >= 0.97
    x0, x1, z0, z1, _ = TABLE_BOX
    assert (mapper.semantic[cells_of(x0 + 0.05, x1 - 0.05, z0 + 0.05, z1 - 0.05)] == TABLE).all()


def test_oracle_map_equals_ground_truth_on_the_same_observed_cells(walk):
    occupancy, semantic = true_maps()
    gt = GroundTruthMaps(grid=GRID, occupancy=occupancy, semantic=semantic, navigable=occupancy == FREE)
    oracle = run(OracleMapper(gt), walk)
    built = run(Mapper(GRID), walk)
    observed = oracle.observed
    assert observed.sum() > 0.9 * (occupancy != 0).sum()
    np.testing.assert_array_equal(oracle.occupancy[observed], occupancy[observed])
    np.testing.assert_array_equal(oracle.semantic[observed], semantic[observed])
    assert (oracle.occupancy[~observed] == UNKNOWN).all()
    np.testing.assert_array_equal(observed, built.observed & (occupancy != 0))


def test_oracle_keeps_cells_without_geometry_unknown(walk):
    occupancy, semantic = true_maps()
    occupancy[cells_of(-1.0, 1.0, 0.0, 1.0)] = 0  # pretend the ground truth has a hole here
    gt = GroundTruthMaps(grid=GRID, occupancy=occupancy, semantic=semantic, navigable=occupancy == FREE)
    oracle = run(OracleMapper(gt), walk)
    assert (oracle.occupancy[cells_of(-1.0, 1.0, 0.0, 1.0)] == UNKNOWN).all()


def test_topmost_majority_ignores_ceiling_and_lower_points():
    cells = np.array([4, 4, 4, 4, 4, 4, 4, 9, 9, 2])
    heights = np.array([0.80, 0.76, 0.74, 0.79, 2.5, 0.30, 0.0, 0.0, 0.0, 2.5])
    # cell 4: 3 chair + 1 table near the top, a ceiling point above them, a sofa and a floor
    # point below the 0.1 m band; cell 9: floor; cell 2: only a ceiling point.
    cats = np.array([3, 3, 3, 5, 17, 10, 2, 2, 2, 17])
    c, top, cat = topmost_categories(cells, heights, cats, num_cells=16)
    result = dict(zip(c.tolist(), zip(top.tolist(), cat.tolist())))
    assert set(result) == {4, 9}
    assert result[4][1] == 3 and result[4][0] == pytest.approx(0.80)
    assert result[9] == (0.0, 2)
    # With the ceiling points labelled "table" instead they would win: the band is what counts.
    c2, _, cat2 = topmost_categories(cells, heights, np.where(cats == 17, 5, cats), num_cells=16)
    assert dict(zip(c2.tolist(), cat2.tolist()))[4] == 5


def test_semantic_and_occupancy_precedence_across_frames():
    """A higher top surface replaces the category; a later lower view does not; occupied sticks."""
    empty = Renderer(quads_mesh(room_quads()))
    furnished = Renderer(quads_mesh(room_quads() + box_quads(*TABLE_BOX, TABLE)))
    pose = (np.array([[0.8, 0.0, 0.6]]), yaw_to_quat(0.0)[None])  # table top 1.2 m ahead
    a, b = empty.render(*pose), furnished.render(*pose)
    table = cells_of(0.6, 1.0, -0.9, -0.7)
    mapper = Mapper(GRID)
    mapper.update(a["depth"][0], a["semantic"][0], pose[0][0], pose[1][0])
    assert (mapper.semantic[table] == FLOOR).all() and (mapper.occupancy[table] == FREE).all()
    mapper.update(b["depth"][0], b["semantic"][0], pose[0][0], pose[1][0])
    assert (mapper.semantic[table] == TABLE).all() and (mapper.occupancy[table] == OCCUPIED).all()
    mapper.update(a["depth"][0], a["semantic"][0], pose[0][0], pose[1][0])
    assert (mapper.semantic[table] == TABLE).all() and (mapper.occupancy[table] == OCCUPIED).all()


def test_carving_frees_unseen_floor_up_to_a_close_obstacle():
    # A 1 m tall block 1.0-1.2 m in front of the camera hides the floor behind it; the floor in
    # front lies in the camera's blind zone (nothing nearer than 1.25 m below a 45 deg half-FoV).
    block = box_quads(-0.2, 0.2, -1.2, -1.0, 1.0, TABLE)
    renderer = Renderer(quads_mesh(room_quads() + block))
    frame = renderer.render(np.zeros((1, 3)), yaw_to_quat(0.0)[None])
    blind = cells_of(-0.05, 0.05, -0.9, -0.1)
    shadow = cells_of(-0.05, 0.05, -2.8, -1.4)
    front_face = cells_of(-0.15, 0.15, -1.0, -1.0)

    plain = Mapper(GRID, carve=False)
    plain.update(frame["depth"][0], frame["semantic"][0], [0.0, 0.0, 0.0], yaw_to_quat(0.0))
    assert (plain.occupancy[blind] == UNKNOWN).all()  # no floor point lands there

    carved = Mapper(GRID)
    carved.update(frame["depth"][0], frame["semantic"][0], [0.0, 0.0, 0.0], yaw_to_quat(0.0))
    assert (carved.occupancy[blind] == FREE).all()
    assert (carved.occupancy[front_face] == OCCUPIED).all()
    assert (carved.occupancy[shadow] == UNKNOWN).all()  # carving stops at the first obstacle
    assert (carved.occupancy[GRID.world_to_cell(0.0, 0.0)] == FREE)  # under the camera


def test_invalid_depth_is_no_return(walk):
    frames, positions, rotations = walk
    depth = frames["depth"][0].copy()
    rng = np.random.default_rng(0)
    bad = rng.random(depth.shape) < 0.3
    noisy = depth.copy()
    noisy[bad] = rng.choice([np.nan, -1.0, np.inf, 25.0], size=bad.sum())
    zeroed = np.where(bad, 0.0, depth).astype(np.float32)
    a, b = Mapper(GRID), Mapper(GRID)
    a.update(noisy, frames["semantic"][0], positions[0], rotations[0])
    b.update(zeroed, frames["semantic"][0], positions[0], rotations[0])
    np.testing.assert_array_equal(a.occupancy, b.occupancy)
    np.testing.assert_array_equal(a.semantic, b.semantic)
    assert a.observed.any()
    empty = Mapper(GRID)
    empty.update(np.full(depth.shape, np.nan, np.float32), frames["semantic"][0], positions[0], rotations[0])
    assert not empty.observed.any() and not empty.semantic.any()


@pytest.mark.parametrize(
    "depth_shape, semantic_shape, position, rotation, match",
    [
        ((128, 256), (128, 256), [0, 0, 0], [0, 0, 0, 1], "depth has shape"),
        ((256, 256), (256, 128), [0, 0, 0], [0, 0, 0, 1], "semantic has shape"),
        ((256, 256), (256, 256), [0, np.nan, 0], [0, 0, 0, 1], "not finite"),
        ((256, 256), (256, 256), [0, 0, 0], [0, 0, 0, 0], "zero quaternion"),
        ((256, 256), (256, 256), [[0, 0, 0], [1, 0, 0]], [[0, 0, 0, 1]] * 2, "one pose"),
    ],
)
def test_bad_frames_raise(depth_shape, semantic_shape, position, rotation, match):
    mapper = Mapper(GRID, CameraIntrinsics())
    with pytest.raises(NavkitError, match=match):
        mapper.update(np.ones(depth_shape, np.float32), np.zeros(semantic_shape, np.uint8),
                      np.array(position, float), np.array(rotation, float))


def test_semantic_out_of_range_raises():
    with pytest.raises(NavkitError, match="mpcat40"):
        Mapper(GRID).update(np.ones((256, 256), np.float32), np.full((256, 256), 41, np.uint8),
                            [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])


def test_inconsistent_heights_raise():
    with pytest.raises(NavkitError, match="obstacle_min_height"):
        Mapper(GRID, obstacle_min_height=1.6)
