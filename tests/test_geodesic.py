"""Distance fields against analytic shortest paths."""


import numpy as np
import pytest

from navkit.errors import NavkitError
from navkit.geodesic import descend, distance_field, geodesic_distance


def test_straight_corridor_is_exact():
    free = np.zeros((20, 300), dtype=bool)
    free[8:12, :] = True
    d = distance_field(free, np.array([(9, 0)]), resolution=0.05)
    # Along the source's own row the front is a plane wave: distances are exact.
    np.testing.assert_allclose(d[9, :], np.arange(300) * 0.05, atol=1e-9)
    assert np.all(np.isinf(d[~free]))
    assert geodesic_distance(free, (9, 299), (9, 0), resolution=0.05) == pytest.approx(299 * 0.05, abs=1e-9)


def test_open_space_matches_euclidean_on_every_angle():
    n = 121
    c = n // 2
    d = distance_field(np.ones((n, n), dtype=bool), np.array([(c, c)]), resolution=1.0)
    rows, cols = np.mgrid[:n, :n]
    euclid = np.hypot(rows - c, cols - c)
    excess = d - euclid
    # The documented bound: at most 0.35 cells long, never short by more than 0.05.
    assert excess.max() < 0.35
    assert excess.min() > -0.05
    # Pure diagonal far out, where an 8-connected Dijkstra would be exact but a
    # 4-connected one 41 % long, and the 22.5 degree ray where 8-connected is 8 % long.
    assert d[c - 60, c - 60] == pytest.approx(60 * np.sqrt(2), abs=0.35)
    assert d[c - 60, c + 25] == pytest.approx(np.hypot(60, 25), abs=0.35)


def test_l_bend_goes_round_the_inner_corner():
    # Free: the bottom arm (rows 50..59) and the right arm (cols 50..59); the block
    # rows 0..49 x cols 0..49 is wall. Shortest path from (55, 5) to (5, 55) touches the
    # inner corner: its length lies between the path through the wall's true corner at
    # (49.5, 49.5) and the path through the first free cell centre (50, 50).
    free = np.zeros((60, 60), dtype=bool)
    free[50:, :] = True
    free[:, 50:] = True
    d = distance_field(free, np.array([(5, 55)]), resolution=0.1)
    lower = 2 * np.hypot(5.5, 44.5) * 0.1
    upper = 2 * np.hypot(5.0, 45.0) * 0.1
    assert lower - 0.01 < d[55, 5] < upper + 0.035
    # Far more than the straight line through the wall.
    assert d[55, 5] > np.hypot(50, 50) * 0.1 + 1.5


def test_unreachable_and_blocked_cells_are_inf():
    free = np.ones((30, 30), dtype=bool)
    free[:, 15] = False  # a full wall splits the grid
    d = distance_field(free, np.array([(5, 5)]), resolution=0.05)
    assert np.all(np.isinf(d[:, 15:]))
    assert np.all(np.isfinite(d[:, :15]))
    assert geodesic_distance(free, (5, 5), (5, 20), resolution=0.05) == np.inf


def test_corner_only_contact_does_not_pass():
    free = np.zeros((4, 4), dtype=bool)
    free[:2, :2] = True
    free[2:, 2:] = True
    d = distance_field(free, np.array([(0, 0)]), resolution=1.0)
    assert np.all(np.isinf(d[2:, 2:]))
    # ... while the source's own block is reached: one cell to either side, the far corner by
    # about the diagonal (first-order marching: 1 + 1/sqrt 2 rather than sqrt 2).
    assert d[0, 0] == 0 and d[0, 1] == pytest.approx(1.0) and d[1, 0] == pytest.approx(1.0)
    assert np.sqrt(2) <= d[1, 1] <= 1.71


def test_mask_and_cell_sources_agree_and_multiple_sources_take_the_nearest():
    free = np.ones((40, 40), dtype=bool)
    cells = np.array([(5, 5), (30, 30)])
    mask = np.zeros_like(free)
    mask[cells[:, 0], cells[:, 1]] = True
    a = distance_field(free, cells, resolution=1.0)
    b = distance_field(free, mask, resolution=1.0)
    np.testing.assert_array_equal(a, b)
    assert a[5, 5] == 0.0 and a[30, 30] == 0.0
    single = np.minimum(distance_field(free, cells[:1], resolution=1.0),
                        distance_field(free, cells[1:], resolution=1.0))
    np.testing.assert_allclose(a, single, atol=0.35)


def test_no_source_gives_all_inf_and_bad_input_raises():
    free = np.ones((5, 5), dtype=bool)
    assert np.all(np.isinf(distance_field(free, np.zeros((0, 2), int), resolution=1.0)))
    with pytest.raises(NavkitError):
        distance_field(free, np.array([(9, 9)]), resolution=1.0)
    with pytest.raises(NavkitError):
        distance_field(free.astype(np.uint8), np.array([(0, 0)]), resolution=1.0)


def test_max_distance_truncates():
    free = np.ones((50, 50), dtype=bool)
    full = distance_field(free, np.array([(0, 0)]), resolution=0.1)
    near = distance_field(free, np.array([(0, 0)]), resolution=0.1, max_distance=2.0)
    inside = full <= 2.0
    np.testing.assert_allclose(near[inside], full[inside])
    assert np.all(np.isinf(near[full > 2.0]))


def test_descend_reaches_the_source_around_the_wall():
    free = np.ones((30, 30), dtype=bool)
    free[10, 0:25] = False  # a wall with a gap at the right
    goal = (2, 2)
    d = distance_field(free, np.array([goal]), resolution=1.0)
    path = descend(d, (20, 2))
    assert tuple(path[0]) == (20, 2) and tuple(path[-1]) == goal
    assert np.all(free[path[:, 0], path[:, 1]])
    steps = np.abs(np.diff(path, axis=0))
    assert steps.max() == 1  # 8-neighbour moves only
    assert np.all(np.diff(d[path[:, 0], path[:, 1]]) < 0)  # strictly downhill
    assert path[:, 1].max() >= 25  # it went through the gap
    # Its length is close to the field's value at the start.
    length = np.hypot(*np.diff(path, axis=0).T).sum()
    assert length == pytest.approx(d[20, 2], rel=0.1)
    with pytest.raises(NavkitError):
        descend(d, (10, 5))


def test_descend_does_not_cut_obstacle_corners():
    free = np.ones((6, 6), dtype=bool)
    free[2, 3] = False
    free[3, 2] = False
    d = distance_field(free, np.array([(0, 5)]), resolution=1.0)
    path = descend(d, (5, 0))
    for (r0, c0), (r1, c1) in zip(path[:-1], path[1:]):
        if r0 != r1 and c0 != c1:
            assert free[r0, c1] and free[r1, c0]


def test_speed_scales_travel_time_and_bends_paths():
    free = np.ones((30, 60), dtype=bool)
    half = distance_field(free, np.array([(15, 0)]), resolution=0.1, speed=np.full(free.shape, 0.5))
    plain = distance_field(free, np.array([(15, 0)]), resolution=0.1)
    np.testing.assert_allclose(half, 2 * plain, rtol=1e-9)
    # A slow band over cols 20..39 (speed 0.2) except a fast lane in rows 0..2: the way
    # round through the lane beats going straight through the band.
    speed = np.ones(free.shape)
    speed[:, 20:40] = 0.2
    speed[0:3, :] = 1.0
    t = distance_field(free, np.array([(15, 0)]), resolution=1.0, speed=speed)
    through = 20 + 20 / 0.2 + 19           # straight along row 15
    around = np.hypot(13, 20) + 20 + np.hypot(13, 19)  # to row 2, along the lane, back down
    assert t[15, 59] < through
    assert t[15, 59] == pytest.approx(around, rel=0.1)


def test_field_marcher_reused_over_many_sources_equals_fresh_fields():
    from navkit.geodesic import FieldMarcher

    rng = np.random.default_rng(11)
    free = rng.random((40, 50)) < 0.7
    free[:5] = False  # a blocked margin, so the marcher crops
    marcher = FieldMarcher(free, resolution=0.1)
    for trial in range(12):
        cells = rng.integers(0, [40, 50], size=(int(rng.integers(1, 8)), 2))
        sources = cells if trial % 3 else np.isin(np.arange(free.size).reshape(free.shape),
                                                  cells[:, 0] * 50 + cells[:, 1])
        expected = distance_field(free, sources, resolution=0.1)
        np.testing.assert_array_equal(marcher.field(sources), expected)
    # A source that lies off the grid is refused as distance_field refuses it.
    with pytest.raises(NavkitError, match="off the"):
        marcher.field(np.array([(40, 0)]))


def test_unsigned_source_cells_do_not_wrap_round():
    # Cells are shifted into the traversable cells' bounding box; unsigned ones must not wrap.
    free = np.zeros((300, 4), dtype=bool)
    free[5:] = True
    d = distance_field(free, np.array([[0, 0]], np.uint8), resolution=1.0)  # a blocked cell: no source
    assert np.all(np.isinf(d))
    d = distance_field(free, np.array([[6, 1]], np.uint16), resolution=1.0)
    assert d[6, 1] == 0.0 and np.isfinite(d[299, 3])


def test_a_bad_speed_is_refused_even_with_nothing_to_march():
    free = np.ones((6, 6), dtype=bool)
    with pytest.raises(NavkitError, match="positive"):
        distance_field(free, np.zeros((0, 2), int), resolution=1.0, speed=np.zeros((6, 6)))
    with pytest.raises(NavkitError, match="shape"):
        distance_field(free, np.array([(0, 0)]), resolution=1.0, speed=np.ones((5, 6)))


def test_travel_time_on_a_crop_reads_the_crops_own_speeds():
    """A uniform speed of 0.5 on the traversable cells doubles every distance, whatever the
    speed is on the cells around them: the marcher crops to the traversable cells' box, and
    skfmm must see that crop's speeds (it read a view of the whole grid as if contiguous, and
    so took other cells' speeds: travel times off by metres on real floors)."""
    traversable = np.zeros((12, 14), bool)
    traversable[2:10, 3:12] = True
    traversable[5, 5:9] = False  # an obstacle inside, so the field is not a plain cone
    speed = np.full((12, 14), 1.0)
    speed[traversable] = 0.5
    sources = np.array([[2, 3]])
    timed = distance_field(traversable, sources, resolution=0.1, speed=speed)
    plain = distance_field(traversable, sources, resolution=0.1)
    assert np.isfinite(timed[traversable]).all()
    np.testing.assert_allclose(timed[traversable], 2.0 * plain[traversable], rtol=1e-9)
