"""Exact shortest paths against hand geometry and a brute-force visibility graph."""

import math

import numpy as np
import pytest

from navkit.simulator import free_distance
from navkit.errors import NavkitError
from navkit.geodesic import distance_field
from navkit.grid import GridSpec
from navkit.shortest_path import ShortestPaths, reflex_corners, segments_clear, shortest_distance, shortest_paths
from visibility import brute_force_distance

RES = 0.05


def centre(grid, row, col):
    return tuple(float(v) for v in grid.cell_centre(row, col))


def assert_hand(value, expected):
    """The issue's bound (0.1 % or 1 cm, whichever is larger); the search is exact to rounding."""
    assert abs(value - expected) <= max(1e-3 * expected, 0.01)
    assert value == pytest.approx(expected, abs=1e-9)


def test_line_of_sight_is_the_straight_line():
    nav = np.ones((40, 60), bool)
    nav[10:30, 25:30] = False  # a pillar the segments pass beside
    grid = GridSpec(-1.0, 2.0, RES, 40, 60)
    paths = ShortestPaths(nav, grid)
    for a, b in (((2, 3), (37, 21)), ((5, 5), (5, 55)), ((35, 2), (2, 24)), ((33, 31), (3, 58))):
        pa, pb = centre(grid, *a), centre(grid, *b)
        assert paths.clear(pa, pb)
        assert paths.distance(pa, pb) == pytest.approx(math.dist(pa, pb), abs=1e-12)
        assert paths.path(pa, pb).tolist() == [list(pa), list(pb)]


def test_around_one_corner():
    # An L: the bottom arm (rows 50..59) and the right arm (cols 50..59); the taut path from
    # (55, 5) to (5, 55) touches the inner corner, the grid vertex (row 50, col 50).
    nav = np.zeros((60, 60), bool)
    nav[50:, :] = True
    nav[:, 50:] = True
    grid = GridSpec(0.0, 0.0, 0.1, 60, 60)
    a, b = centre(grid, 55, 5), centre(grid, 5, 55)
    hand = 2 * math.hypot(5.5, 44.5) * 0.1
    assert_hand(shortest_distance(nav, grid, a, b), hand)
    np.testing.assert_allclose(ShortestPaths(nav, grid).path(a, b), [a, (5.0, 5.0), b], atol=1e-12)
    # Fast marching runs longer here (the bound navkit.geodesic states).
    assert distance_field(nav, [(5, 55)], resolution=0.1)[55, 5] > hand


def test_around_two_corners():
    # A wall hanging from the top edge, cols 20..29, rows 0..39 of a 50 x 50 room: from the
    # left to the right of it the path rounds its two bottom corners, (40, 20) and (40, 30).
    nav = np.ones((50, 50), bool)
    nav[:40, 20:30] = False
    grid = GridSpec(1.0, -3.0, RES, 50, 50)
    a, b = centre(grid, 10, 4), centre(grid, 2, 45)
    hand = RES * (math.hypot(20 - 4.5, 40 - 10.5) + 10 + math.hypot(45.5 - 30, 40 - 2.5))
    assert_hand(shortest_distance(nav, grid, a, b), hand)
    path = ShortestPaths(nav, grid).path(a, b)
    np.testing.assert_allclose(path[1:3], [(1.0 + 20 * RES, -3.0 + 40 * RES), (1.0 + 30 * RES, -3.0 + 40 * RES)],
                               atol=1e-12)


def door_map():
    """A 60 x 90 room split by a wall 5 cells thick (cols 40..44) with a door at rows 20..29."""
    nav = np.ones((60, 90), bool)
    nav[:20, 40:45] = False
    nav[30:, 40:45] = False
    return nav, GridSpec(0.0, 0.0, RES, 60, 90)


def test_through_a_door_along_its_jamb():
    # Start and goal both above the door: the path runs to the near top corner of the door,
    # along the jamb through the wall's thickness, and up from the far top corner.
    nav, grid = door_map()
    a, b = centre(grid, 5, 10), centre(grid, 5, 75)
    hand = RES * (math.hypot(40 - 10.5, 20 - 5.5) + 5 + math.hypot(75.5 - 45, 20 - 5.5))
    assert_hand(shortest_distance(nav, grid, a, b), hand)
    # Moved into free space by 1e-6 cells, every segment passes the agent's own motion test.
    path = ShortestPaths(nav, grid).path(a, b)
    nudged = path + np.array([[0, 0], [-1e-6, 1e-6], [1e-6, 1e-6], [0, 0]]) * RES
    for p, q in zip(nudged[:-1], nudged[1:]):
        length = float(np.hypot(*(q - p)))
        assert free_distance(nav, grid, p, (q - p) / length, length) == (pytest.approx(length), False)


def test_through_a_door_diagonally():
    # Steeply from above-left to below-right the path touches the top jamb's near corner
    # (row 20, col 40) and the bottom jamb's far corner (30, 45), crossing the door between.
    nav, grid = door_map()
    a, b = centre(grid, 2, 35), centre(grid, 57, 50)
    hand = RES * (math.hypot(40 - 35.5, 20 - 2.5) + math.hypot(5, 10) + math.hypot(50.5 - 45, 57.5 - 30))
    assert_hand(shortest_distance(nav, grid, a, b), hand)
    # The door closed: no way through.
    nav[20:30, 40:45] = False
    assert shortest_distance(nav, grid, a, b) == math.inf


def test_corner_contact_is_no_passage():
    # Two rooms touching only at one grid vertex, and a diagonal wall of single cells.
    nav = np.zeros((20, 20), bool)
    nav[:10, :10] = True
    nav[10:, 10:] = True
    grid = GridSpec(0.0, 0.0, 1.0, 20, 20)
    assert shortest_distance(nav, grid, (5.5, 5.5), (14.5, 14.5)) == math.inf
    assert not segments_clear(nav, [[5.5, 5.5], [0.0, 10.0]], [[14.5, 14.5], [20.0, 10.0]]).any()
    wall = np.ones((20, 20), bool)
    wall[np.arange(20), np.arange(20)] = False  # cells (k, k): only corners touch
    wall[19, 19] = True  # a gap at the far end
    d = shortest_distance(wall, grid, (0.5, 10.5), (10.5, 0.5))  # across the diagonal
    assert d > 2 * math.hypot(10.5 - 19, 19 - 0.5) - 1e-9  # round the wall's end, through (19, 19)


def test_along_a_wall_is_clear_but_not_through_a_pinch():
    nav = np.ones((4, 6), bool)
    nav[0, :] = False
    assert segments_clear(nav, [[0.0, 1.0]], [[6.0, 1.0]]).tolist() == [True]  # along the wall face
    nav[2, 3] = False
    nav[1, 2] = False
    # The line v = 2 from u = 0 to 6 passes the vertex (u 3, v 2) between blocked cells
    # (1, 2) and (2, 3), free cells (1, 3) and (2, 2): it would switch sides through a pinch.
    assert segments_clear(nav, [[0.0, 2.0]], [[6.0, 2.0]]).tolist() == [False]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_brute_force_visibility_graph(seed):
    rng = np.random.default_rng(seed)
    nav = np.ones((26, 26), bool)
    for _ in range(6):
        r, c = rng.integers(0, 24, 2)
        h, w = rng.integers(1, 7, 2)
        nav[r:r + h, c:c + w] = False
    for _ in range(8):  # single blocked cells make pinches
        nav[tuple(rng.integers(0, 26, 2))] = False
    grid = GridSpec(0.0, 0.0, 1.0, 26, 26)
    paths = ShortestPaths(nav, grid)
    cells = np.argwhere(nav)
    for _ in range(5):
        (r0, c0), (r1, c1) = cells[rng.integers(len(cells), size=2)]
        a = (c0 + rng.random(), r0 + rng.random())
        b = (c1 + rng.random(), r1 + rng.random())
        brute = brute_force_distance(nav, grid, a, b)
        exact = paths.distance(a, b)
        guided = paths.distance(a, b, field=distance_field(nav, [(r1, c1)], resolution=1.0))
        if math.isinf(brute):
            assert exact == guided == math.inf
        else:
            assert exact == pytest.approx(brute, abs=1e-4)
            assert guided == pytest.approx(exact, abs=1e-9)


def test_scene_distances_match_brute_force(small_scene):
    from navkit.scene.io import load_scene

    gt = load_scene(small_scene).gt
    paths = shortest_paths(gt.navigable, gt.grid)
    assert shortest_paths(gt.navigable.copy(), gt.grid) is paths  # cached by content
    # Room A to room C: through both doors.
    for a, b in (((1.5, 1.5), (4.6, 4.0)), ((0.3, 2.7), (5.9, 0.2)), ((2.0, 0.4), (4.6, 1.5))):
        exact = paths.distance(a, b)
        assert exact == pytest.approx(brute_force_distance(gt.navigable, gt.grid, a, b), abs=1e-4)
        assert exact >= math.dist(a, b) - 1e-12


def test_reflex_corners_of_an_l():
    nav = np.ones((4, 4), bool)
    nav[:2, :2] = False
    corners, side = reflex_corners(nav)
    assert corners.tolist() == [[2, 2]] and side.tolist() == [[-1, -1]]


def test_points_off_the_region_and_bad_input():
    nav = np.ones((10, 10), bool)
    nav[1:, 5] = False  # a wall with a gap in the top row
    grid = GridSpec(0.0, 0.0, 1.0, 10, 10)
    paths = ShortestPaths(nav, grid)
    assert paths.distance((5.5, 5.5), (1.5, 1.5)) == math.inf  # start inside the wall
    assert paths.distance((-3.0, 1.0), (1.5, 1.5)) == math.inf  # off the map
    assert paths.distance((1.5, 1.5), (1.5, 1.5)) == 0.0
    assert paths.distance((1.5, 5.5), (8.5, 5.5)) == pytest.approx(math.hypot(3.5, 4.5) + 1 + math.hypot(2.5, 4.5))
    assert not paths.clear((-3.0, 1.0), (1.5, 1.5))
    with pytest.raises(NavkitError, match="field has shape"):
        paths.distance((1.5, 5.5), (8.5, 5.5), field=np.zeros((3, 3)))
    with pytest.raises(NavkitError, match="bool array"):
        ShortestPaths(nav.astype(int), grid)
