"""Ground-truth maps of hand-built meshes whose cells are known analytically."""

from collections import deque

import numpy as np
import pytest
from scipy.spatial import cKDTree

from navkit.errors import NavkitError
from navkit.scene.gtmaps import compute_gt_maps, largest_island, navigable_islands
from navkit.scene.mesh import SceneMesh
from navkit.semantics import CEILING, FLOOR, INDEX, WALL

TABLE, SHELF, STEP, CABINET, PARTITION = (
    INDEX["table"], INDEX["shelving"], INDEX["objects"], INDEX["cabinet"], INDEX["column"])


class MeshBuilder:
    """Triangles with outward normals: closed boxes, open-bottom boxes and single quads."""

    def __init__(self):
        self.vertices, self.faces, self.categories = [], [], []

    def quad(self, corners, category):
        base = sum(len(v) for v in self.vertices)
        self.vertices.append(np.asarray(corners, float))
        self.faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
        self.categories += [category, category]

    def box(self, x0, y0, z0, x1, y1, z1, category, *, bottom=True):
        c = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)])
        # corner index = 4 * ix + 2 * iy + iz
        quads = [(0, 1, 3, 2), (4, 6, 7, 5), (2, 3, 7, 6), (0, 4, 5, 1), (0, 2, 6, 4), (1, 5, 7, 3)]
        if not bottom:
            quads.remove((0, 4, 5, 1))
        centre = c.mean(axis=0)
        for q in quads:
            v = c[list(q)]
            normal = np.cross(v[1] - v[0], v[2] - v[0])
            assert normal @ (v.mean(axis=0) - centre) > 0, "test helper: face must point outward"
            self.quad(v, category)

    def mesh(self) -> SceneMesh:
        v = np.concatenate(self.vertices)
        n = len(self.categories)
        return SceneMesh(v, np.zeros_like(v), np.array(self.faces), np.array(self.categories), np.arange(n))


# A 4 m x 3 m room, walls 0.1 m thick, ceiling at 2.5 m.
WALLS = [(-0.1, -0.1, 4.1, 0.0), (-0.1, 3.0, 4.1, 3.1), (-0.1, 0.0, 0.0, 3.0), (4.0, 0.0, 4.1, 3.0)]
TABLE_XZ = (1.03, 0.93, 2.07, 1.61)  # 0.75 m high: in the obstacle band
CABINET_XZ = (3.21, 2.17, 3.79, 2.83)  # 0.0-2.0 m, open underneath (no bottom face)
STEP_XZ = (0.43, 2.13, 0.87, 2.57)  # 0.1 m high: below max_climb, free
SHELF_XZ = (0.33, 0.23, 0.97, 0.47)  # 1.7-1.9 m: above the band, free
PARTITION_X, PARTITION_Z = 2.52, (1.9, 3.0)  # a zero-thickness wall, one quad


def room_mesh() -> SceneMesh:
    b = MeshBuilder()
    b.quad([[-0.1, 0, -0.1], [-0.1, 0, 3.1], [4.1, 0, 3.1], [4.1, 0, -0.1]], FLOOR)
    b.quad([[0, 2.5, 0], [4, 2.5, 0], [4, 2.5, 3], [0, 2.5, 3]], CEILING)
    for x0, z0, x1, z1 in WALLS:
        b.box(x0, 0.0, z0, x1, 2.5, z1, WALL)
    b.box(TABLE_XZ[0], 0.0, TABLE_XZ[1], TABLE_XZ[2], 0.75, TABLE_XZ[3], TABLE)
    b.box(CABINET_XZ[0], 0.0, CABINET_XZ[1], CABINET_XZ[2], 2.0, CABINET_XZ[3], CABINET, bottom=False)
    b.box(STEP_XZ[0], 0.0, STEP_XZ[1], STEP_XZ[2], 0.1, STEP_XZ[3], STEP)
    b.box(SHELF_XZ[0], 1.7, SHELF_XZ[1], SHELF_XZ[2], 1.9, SHELF_XZ[3], SHELF)
    (z0, z1), x = PARTITION_Z, PARTITION_X
    b.quad([[x, 0, z0], [x, 0, z1], [x, 2.5, z1], [x, 2.5, z0]], PARTITION)
    return b.mesh()


@pytest.fixture(scope="module")
def room():
    return compute_gt_maps(room_mesh(), floor_y=0.0)


def cell_geometry(grid):
    rows, cols = np.meshgrid(np.arange(grid.rows), np.arange(grid.cols), indexing="ij")
    x, z = grid.cell_centre(rows, cols)
    return x, z, grid.resolution / 2


def centre_in(x, z, rect):
    x0, z0, x1, z1 = rect
    return (x > x0) & (x < x1) & (z > z0) & (z < z1)


def square_touches(x, z, h, rect):
    """Whether the cell's square meets the rect (within 1 mm: float32 geometry on a cell edge)."""
    x0, z0, x1, z1 = rect
    h = h + 1e-3
    return (x + h >= x0) & (x - h <= x1) & (z + h >= z0) & (z - h <= z1)


def test_grid_covers_mesh_bounds_plus_margin(room):
    g = room.grid
    assert g.origin_x == pytest.approx(-0.6) and g.origin_z == pytest.approx(-0.6)
    assert (g.rows, g.cols) == (int(np.ceil(4.2 / 0.05)), int(np.ceil(5.2 / 0.05)))
    assert room.occupancy.dtype == np.uint8 and room.navigable.dtype == bool


def test_occupancy_matches_the_analytic_room(room):
    x, z, h = cell_geometry(room.grid)
    obstacles = [*WALLS, TABLE_XZ, CABINET_XZ]
    partition = (PARTITION_X, PARTITION_Z[0], PARTITION_X, PARTITION_Z[1])
    must_occupy = np.any([centre_in(x, z, r) for r in obstacles], axis=0)
    touches = np.any([square_touches(x, z, h, r) for r in [*obstacles, partition]], axis=0)
    inside = centre_in(x, z, (-0.1, -0.1, 4.1, 3.1))
    occ = room.occupancy
    assert (occ[must_occupy] == 1).all()
    assert (occ[inside & ~touches] == 2).all()  # incl. under the step and the overhead shelf
    assert (occ[~square_touches(x, z, h, (-0.1, -0.1, 4.1, 3.1))] == 0).all()
    # Only cells cut by an obstacle's outline are left to either side.
    assert ((occ == 1) & ~must_occupy).sum() <= (touches & ~must_occupy).sum()


def test_thin_wall_is_found_in_every_row_it_crosses(room):
    g = room.grid
    rows = np.arange(g.rows)
    _, zc = g.cell_centre(rows, 0)
    crossed = rows[(zc > PARTITION_Z[0]) & (zc < PARTITION_Z[1])]
    col = int(np.floor((PARTITION_X - g.origin_x) / g.resolution))
    assert len(crossed) >= 20
    assert (room.occupancy[crossed, col] == 1).all()
    # A downward ray at the cell centre would see only floor there: the band test alone misses it.
    assert (room.semantic[crossed, col] == FLOOR).all()


def test_semantic_is_topmost_non_ceiling_surface(room):
    x, z, h = cell_geometry(room.grid)
    sem = room.semantic
    for rect, category in ((TABLE_XZ, TABLE), (CABINET_XZ, CABINET), (STEP_XZ, STEP), (SHELF_XZ, SHELF)):
        assert (sem[centre_in(x, z, rect)] == category).all()
    assert (sem[centre_in(x, z, (-0.1, 0.0, 0.0, 3.0))] == WALL).all()
    open_floor = centre_in(x, z, (0.0, 0.0, 4.0, 3.0)) & ~np.any(
        [square_touches(x, z, h, r) for r in (TABLE_XZ, CABINET_XZ, STEP_XZ, SHELF_XZ)], axis=0)
    assert (sem[open_floor] == FLOOR).all()  # the ceiling above is ignored
    assert (sem[~square_touches(x, z, h, (-0.1, -0.1, 4.1, 3.1))] == 0).all()


def brute_force_navigable(free, res, radius):
    """Clearance by nearest-neighbour search, islands by breadth-first search."""
    padded = np.pad(free, 1)
    blocked = np.argwhere(~padded)
    dist, _ = cKDTree(blocked).query(np.argwhere(padded))
    clear = np.zeros(padded.shape, bool)
    clear[tuple(np.argwhere(padded).T)] = dist * res > radius
    clear = clear[1:-1, 1:-1]
    islands = []
    seen = np.zeros_like(clear)
    for start in map(tuple, np.argwhere(clear)):
        if seen[start]:
            continue
        seen[start], island, queue = True, [start], deque([start])
        while queue:
            r, c = queue.popleft()
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    n = (r + dr, c + dc)
                    if 0 <= n[0] < clear.shape[0] and 0 <= n[1] < clear.shape[1] and clear[n] and not seen[n]:
                        seen[n] = True
                        island.append(n)
                        queue.append(n)
        islands.append(island)
    return clear, islands


def test_navigable_is_eroded_free_space(room):
    clear, islands = brute_force_navigable(room.occupancy == 2, 0.05, 0.10)
    assert len(islands) == 1
    np.testing.assert_array_equal(room.navigable, clear)
    # 0.1 m radius at 5 cm cells: no navigable cell touches (even diagonally) a non-free one.
    x, z, h = cell_geometry(room.grid)
    assert not room.navigable[centre_in(x, z, TABLE_XZ)].any()


def test_two_rooms_keep_only_the_larger_island():
    b = MeshBuilder()
    for ox, size in ((0.0, 2.0), (3.0, 3.0)):
        b.quad([[ox, 0, 0], [ox, 0, size], [ox + size, 0, size], [ox + size, 0, 0]], FLOOR)
        for x0, z0, x1, z1 in ((ox, 0, ox + size, 0.1), (ox, size - 0.1, ox + size, size),
                               (ox, 0, ox + 0.1, size), (ox + size - 0.1, 0, ox + size, size)):
            b.box(x0, 0, z0, x1, 2.0, z1, WALL)
    gt = compute_gt_maps(b.mesh(), floor_y=0.0)
    labels, count = navigable_islands(gt.occupancy == 2, resolution=0.05, agent_radius=0.10)
    clear, islands = brute_force_navigable(gt.occupancy == 2, 0.05, 0.10)
    assert count == len(islands) == 2
    np.testing.assert_array_equal(labels > 0, clear)
    biggest = max(islands, key=len)
    expected = np.zeros_like(clear)
    expected[tuple(np.array(biggest).T)] = True
    np.testing.assert_array_equal(gt.navigable, expected)
    x, _, _ = cell_geometry(gt.grid)
    assert gt.navigable.any() and (x[gt.navigable] > 3.0).all()


def test_navigable_islands_on_a_hand_grid():
    free = np.zeros((9, 14), bool)
    free[1:8, 1:6] = True  # 7 x 5: at 0.1 m cells and radius 0.1, the inner 5 x 3 is clear
    free[1:4, 8:13] = True  # 3 x 5: inner 1 x 3
    labels, count = navigable_islands(free, resolution=0.1, agent_radius=0.1)
    assert count == 2
    assert sorted(np.bincount(labels.ravel())[1:].tolist()) == [3, 15]
    assert (largest_island(labels, count) == (labels == labels[4, 3])).all()
    # Free cells on the grid's border count as next to an obstacle.
    labels, count = navigable_islands(np.ones((5, 5), bool), resolution=0.1, agent_radius=0.1)
    assert count == 1 and labels.sum() == 9
    assert not largest_island(*navigable_islands(np.zeros((3, 3), bool), resolution=0.1)).any()


def test_floor_y_shifts_the_band():
    b = MeshBuilder()
    b.quad([[0, 1.0, 0], [0, 1.0, 2], [2, 1.0, 2], [2, 1.0, 0]], FLOOR)
    b.box(0.83, 1.0, 0.83, 1.17, 1.5, 1.17, TABLE)  # 0.5 m above this floor
    mesh = b.mesh()
    gt = compute_gt_maps(mesh, floor_y=1.0)
    x, z, _ = cell_geometry(gt.grid)
    assert (gt.occupancy[centre_in(x, z, (0.83, 0.83, 1.17, 1.17))] == 1).all()
    assert (gt.occupancy[centre_in(x, z, (0.0, 0.0, 0.5, 0.5))] == 2).all()
    # Measured from y = 0 the floor is out of reach: nothing is free.
    assert not (compute_gt_maps(mesh, floor_y=0.0).occupancy == 2).any()


def test_bad_options_raise():
    mesh = room_mesh()
    with pytest.raises(NavkitError, match="resolution"):
        compute_gt_maps(mesh, floor_y=0.0, resolution=0.0)
    with pytest.raises(NavkitError, match="max_climb"):
        compute_gt_maps(mesh, floor_y=0.0, max_climb=2.0)
    empty = SceneMesh(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0))
    with pytest.raises(NavkitError, match="no triangles"):
        compute_gt_maps(empty, floor_y=0.0)
