"""Frontier extraction on hand-made grids."""

import numpy as np
import pytest
from scipy import ndimage

from navkit.errors import NavkitError
from navkit.frontiers import extract_frontiers, frontier_mask

U, O, F = 0, 1, 2


def _room_with_openings():
    """A 10 x 10 room (rows/cols 5..14) walled in, unknown outside, two 2-cell openings."""
    occ = np.full((20, 20), U, dtype=np.uint8)
    occ[4:16, 4:16] = O
    occ[5:15, 5:15] = F
    occ[4, 7:9] = F      # opening in the top wall
    occ[10:12, 15] = F   # opening in the right wall
    return occ


def test_frontier_mask_matches_brute_force():
    rng = np.random.default_rng(3)
    for _ in range(20):
        occ = rng.choice([U, O, F], size=(9, 11), p=[0.3, 0.2, 0.5]).astype(np.uint8)
        expected = np.zeros(occ.shape, dtype=bool)
        for r in range(9):
            for c in range(11):
                if occ[r, c] != F:
                    continue
                for dr in (-1, 0, 1):
                    for dc in (-1, 0, 1):
                        rr, cc = r + dr, c + dc
                        if 0 <= rr < 9 and 0 <= cc < 11 and occ[rr, cc] == U:
                            expected[r, c] = True
        np.testing.assert_array_equal(frontier_mask(occ), expected)


def test_two_openings_give_two_frontiers():
    fs = extract_frontiers(_room_with_openings(), robot_cell=(10, 10), inflation_cells=2)
    assert len(fs.frontiers) == 2
    cells = [sorted(map(tuple, f.cells.tolist())) for f in fs.frontiers]
    assert cells == [[(4, 7), (4, 8)], [(10, 15), (11, 15)]]
    assert [f.id for f in fs.frontiers] == [1, 2]
    assert [f.size for f in fs.frontiers] == [2, 2]
    # Both sit in a wall gap, inside the inflation, yet the robot reaches them.
    assert all(f.reachable for f in fs.frontiers)
    assert len(fs.reachable_frontiers) == 2
    assert fs.id_map.dtype == np.int32
    assert set(np.unique(fs.id_map)) == {0, 1, 2}
    assert fs.id_map[4, 7] == 1 and fs.id_map[11, 15] == 2 and fs.id_map[10, 10] == 0


def test_diagonal_contact_joins_frontiers():
    occ = np.full((6, 6), O, dtype=np.uint8)
    occ[2, 2] = occ[3, 3] = F
    occ[2, 3] = U  # 8-neighbour of both free cells
    fs = extract_frontiers(occ, robot_cell=(2, 2), inflation_cells=0)
    assert len(fs.frontiers) == 1 and fs.frontiers[0].size == 2

    apart = np.full((7, 7), O, dtype=np.uint8)
    apart[2, 2] = apart[4, 4] = F
    apart[3, 3] = U
    fs = extract_frontiers(apart, robot_cell=(2, 2), inflation_cells=0)
    assert len(fs.frontiers) == 2


def test_enclosed_pocket_is_unreachable():
    occ = np.full((30, 30), F, dtype=np.uint8)
    occ[0:12, 0:12] = O          # a sealed box ...
    occ[1:11, 1:11] = F          # ... with free floor inside ...
    occ[4:7, 4:7] = U            # ... and an unseen patch in it
    occ[20:25, 25:30] = U        # an unseen patch in the robot's open space
    fs = extract_frontiers(occ, robot_cell=(20, 5), inflation_cells=2)
    assert len(fs.frontiers) == 2
    pocket = fs.frontiers[fs.id_map[3, 5] - 1]
    outside = fs.frontiers[fs.id_map[20, 24] - 1]
    assert pocket.id != outside.id
    assert not pocket.reachable
    assert outside.reachable
    assert [f.id for f in fs.reachable_frontiers] == [outside.id]
    assert not fs.reachable_mask[5, 2] and fs.reachable_mask[20, 5]


def test_subgoal_is_the_frontier_cell_nearest_the_mean():
    # Unknown block rows 0..3 x cols 0..5 in free space: the frontier is the L of
    # row 4, cols 0..6 (7 cells) and col 6, rows 0..3 (4 cells). Its mean,
    # (34/11, 45/11) = (3.09, 4.09), is not a frontier cell; the nearest one is (4, 4).
    occ = np.full((12, 12), F, dtype=np.uint8)
    occ[0:4, 0:6] = U
    fs = extract_frontiers(occ, robot_cell=(10, 10), inflation_cells=0)
    (f,) = fs.frontiers
    assert f.size == 11
    assert f.subgoal_cell == (4, 4)
    # A straight frontier: the subgoal is its middle cell.
    occ = np.full((8, 9), F, dtype=np.uint8)
    occ[0, 2:7] = U
    occ[0, :2] = O
    occ[0, 7:] = O
    occ[1, :] = O
    occ[1, 2:7] = F
    fs = extract_frontiers(occ, robot_cell=(5, 4), inflation_cells=0)
    assert [f.subgoal_cell for f in fs.frontiers] == [(1, 4)]


def test_min_size_drops_small_frontiers_and_renumbers():
    occ = np.full((20, 20), F, dtype=np.uint8)
    occ[0, 0] = U              # frontier of 3 cells: (0,1), (1,0), (1,1)
    occ[10:13, 17:20] = U      # a bigger one
    every = extract_frontiers(occ, robot_cell=(10, 5), inflation_cells=0)
    assert [f.size for f in every.frontiers] == [3, 11]
    big = extract_frontiers(occ, robot_cell=(10, 5), inflation_cells=0, min_size=4)
    assert [(f.id, f.size) for f in big.frontiers] == [(1, 11)]
    assert big.id_map[1, 1] == 0 and big.id_map[9, 17] == 1
    np.testing.assert_array_equal(big.frontiers[0].cells, every.frontiers[1].cells)


def test_narrow_corridor_blocks_an_inflated_robot():
    # A room, then a corridor 2 cells wide leading to unknown space.
    occ = np.full((30, 40), O, dtype=np.uint8)
    occ[5:25, 2:20] = F
    occ[14:16, 20:34] = F
    occ[12:18, 34:40] = U
    wide = extract_frontiers(occ, robot_cell=(10, 10), inflation_cells=0)
    tight = extract_frontiers(occ, robot_cell=(10, 10), inflation_cells=2)
    assert [f.reachable for f in wide.frontiers] == [True]
    assert [f.reachable for f in tight.frontiers] == [False]
    # A frontier hugging the room's wall is touched from the region's edge.
    occ2 = occ.copy()
    occ2[5, 10] = U
    fs = extract_frontiers(occ2, robot_cell=(10, 10), inflation_cells=2)
    wall_side = fs.frontiers[fs.id_map[6, 10] - 1]
    assert wall_side.reachable
    # With no reach allowance it is not (it lies inside the inflation).
    fs = extract_frontiers(occ2, robot_cell=(10, 10), inflation_cells=2, reach_cells=0)
    assert not fs.frontiers[fs.id_map[6, 10] - 1].reachable


def test_robot_in_a_tight_spot_uses_the_nearest_free_cell():
    occ = np.full((30, 40), O, dtype=np.uint8)
    occ[5:25, 2:20] = F
    occ[14:16, 20:34] = F
    occ[5:8, 10:14] = U  # frontier in the room
    # The robot stands in the corridor, all of which is inside the inflation.
    fs = extract_frontiers(occ, robot_cell=(14, 25), inflation_cells=2)
    assert fs.reachable_mask[20, 10]
    assert fs.frontiers[0].reachable
    assert fs.robot_cell != (14, 25)
    # Unknown under the robot: it stands in for the nearest free cell.
    occ[10, 10] = U
    fs = extract_frontiers(occ, robot_cell=(10, 10), inflation_cells=2)
    assert fs.reachable_mask[20, 10]


def test_an_inflation_that_leaves_no_clear_cell_reaches_the_whole_free_space():
    # The room's free cells lie at most 5 cells from its walls (rows and columns 9 and 10):
    # an inflation of 4 leaves them clear, one of 5 leaves none, and the reachable region is
    # then the robot's whole free space, which the set says.
    occ = _room_with_openings()
    clear = extract_frontiers(occ, robot_cell=(9, 9), inflation_cells=4)
    assert not clear.cramped
    assert clear.reachable_mask.sum() < clear.free_mask.sum()
    cramped = extract_frontiers(occ, robot_cell=(9, 9), inflation_cells=5)
    assert cramped.cramped
    assert np.array_equal(cramped.reachable_mask, cramped.free_mask)
    assert [f.reachable for f in cramped.frontiers] == [True, True]
    assert cramped.robot_cell == (9, 9)


def test_bad_robot_cell_raises():
    occ = _room_with_openings()
    with pytest.raises(NavkitError, match="off"):
        extract_frontiers(occ, robot_cell=(25, 3))
    with pytest.raises(NavkitError, match="occupied"):
        extract_frontiers(occ, robot_cell=(4, 4))


def test_no_frontiers():
    occ = np.full((10, 10), F, dtype=np.uint8)
    fs = extract_frontiers(occ, robot_cell=(5, 5))
    assert fs.frontiers == [] and not fs.id_map.any() and fs.reachable_frontiers == []


def test_extraction_on_the_known_window_equals_the_whole_grid():
    """extract_frontiers works on the bounding box of the known cells; on random partial maps
    (a known patch of rooms and clutter in a large unknown grid, the robot anywhere on it) it
    must give what the whole-grid computation gives: frontiers, ids, cells, subgoals,
    reachability, id map, region, seed, free mask and reach."""
    from navkit.frontiers import _extract_frontiers, free_component

    rng = np.random.default_rng(11)
    for trial in range(40):
        occupancy = np.zeros((90, 120), np.uint8)
        r0, c0 = rng.integers(0, 60), rng.integers(0, 90)
        h, w = rng.integers(5, 30), rng.integers(5, 30)
        patch = np.where(rng.random((h, w)) < 0.15, 1, 2).astype(np.uint8)
        patch[rng.random((h, w)) < 0.1] = 0
        occupancy[r0:r0 + h, c0:c0 + w] = patch[:90 - r0, :120 - c0]
        free = np.argwhere(occupancy == 2)
        robot = tuple(free[rng.integers(len(free))]) if trial % 4 else (int(rng.integers(90)), int(rng.integers(120)))
        if occupancy[robot] == 1:
            continue
        for inflation in (0, 2):
            got = extract_frontiers(occupancy, robot_cell=robot, inflation_cells=inflation, min_size=2)
            want = _extract_frontiers(occupancy, robot, inflation, 2, None)
            assert len(got.frontiers) == len(want.frontiers)
            for a, b in zip(got.frontiers, want.frontiers):
                assert (a.id, a.size, a.subgoal_cell, a.reachable) == (b.id, b.size, b.subgoal_cell, b.reachable)
                np.testing.assert_array_equal(a.cells, b.cells)
            np.testing.assert_array_equal(got.id_map, want.id_map)
            np.testing.assert_array_equal(got.reachable_mask, want.reachable_mask)
            assert got.robot_cell == want.robot_cell and all(type(v) is int for v in got.robot_cell)
            np.testing.assert_array_equal(got.free_mask, want.free_mask)
            np.testing.assert_array_equal(got.reach_mask, want.reach_mask)
            # The reach: free cells within the inflation (a Euclidean disk) of the region, and a
            # frontier is reachable exactly when one of its cells lies there.
            if got.reachable_mask.any():
                near = ndimage.distance_transform_edt(~got.reachable_mask) <= inflation + 1e-9
                np.testing.assert_array_equal(got.reach_mask, near & (occupancy == 2))
            else:
                assert not got.reach_mask.any()
            for f in got.frontiers:
                assert f.reachable == bool(got.reach_mask[f.cells[:, 0], f.cells[:, 1]].any())
            if occupancy[got.robot_cell] == 2:  # the free mask is the seed's edge-connected free space
                np.testing.assert_array_equal(got.free_mask, free_component(occupancy, got.robot_cell))



# --------------------------------------------------------------------------- where to head for


def _streak_world():
    """A walled 20 x 30 room (rows 10..29, cols 0..29; robot at (20, 15)) with a two-cell gap in
    its top wall at (9, 29) and (9, 30), and beyond it a streak of floor seen far off that
    leaves the gap diagonally: cells (8 - k, 31 + k), k = 0..7, each touching the next at a
    corner only. Frontier cells join over corners, so gap and streak are one frontier; a path
    over cell edges through known free space gets onto the gap, never onto the streak."""
    occ = np.full((30, 45), U, np.uint8)
    occ[9, 0:31] = O
    occ[9:30, 30] = O
    occ[10:30, 0:30] = F
    occ[9, 29:31] = F
    for k in range(8):
        occ[8 - k, 31 + k] = F
    return occ


def test_entry_cell_of_a_frontier_reached_at_one_end_only():
    from navkit.frontiers import entry_cell, free_component
    from navkit.grid import GridSpec
    from navkit.localnav import LocalPlanner

    occ = _streak_world()
    fs = extract_frontiers(occ, robot_cell=(20, 15), inflation_cells=0, reach_cells=2)
    (f,) = fs.frontiers
    streak = [(8 - k, 31 + k) for k in range(8)]
    assert sorted(map(tuple, f.cells)) == sorted([(9, 29), (9, 30)] + streak)
    assert f.reachable and tuple(f.subgoal_cell) in streak[2:]  # the subgoal lies out on the streak
    own = free_component(occ, (20, 15))
    # Of the frontier's cells only the gap's join the room over cell edges; (9, 30) is nearer.
    assert entry_cell(f, own) == (9, 30)
    # The local planner, kept to known space, gets to that cell, and neither one corner step
    # further on nor to the subgoal.
    grid = GridSpec(0.0, 0.0, 0.05, *occ.shape)
    x, z = grid.cell_centre(20, 15)
    for cell, status in (((9, 30), "path"), ((8, 31), "no_path"), (tuple(f.subgoal_cell), "no_path")):
        local = LocalPlanner(resolution=0.05)
        local.act(occ, grid, np.array([x, 0.0, z]), 0.0, grid.cell_centre(*cell), unknown_is_free=False)
        assert local.last_plan.status == status, cell
    assert entry_cell(f, np.zeros_like(own)) is None  # no cell of it reachable: nowhere to head


def test_entry_cell_is_the_subgoal_when_reachable_else_the_nearest_reachable_cell():
    """On hand-made cells and masks, against a brute-force nearest cell."""
    from types import SimpleNamespace

    from navkit.frontiers import entry_cell

    rng = np.random.default_rng(3)
    for _ in range(50):
        cells = np.unique(rng.integers(0, 12, size=(15, 2)), axis=0)
        subgoal = tuple(cells[rng.integers(len(cells))])
        frontier = SimpleNamespace(cells=cells, subgoal_cell=subgoal)
        reachable = rng.random((12, 12)) < 0.3
        hits = [tuple(c) for c in cells if reachable[tuple(c)]]
        got = entry_cell(frontier, reachable)
        if reachable[subgoal]:
            assert got == subgoal  # even where other cells lie nearer the robot
        elif not hits:
            assert got is None
        else:
            best = min((c[0] - subgoal[0]) ** 2 + (c[1] - subgoal[1]) ** 2 for c in hits)
            assert got in hits and (got[0] - subgoal[0]) ** 2 + (got[1] - subgoal[1]) ** 2 == best


def test_free_component_follows_cell_edges_only():
    from navkit.frontiers import free_component

    occ = _streak_world()
    own = free_component(occ, (20, 15))
    assert own.sum() == 20 * 30 + 2  # the room and the gap; the streak joins it at corners only
    assert own[9, 30] and not own[8, 31]
    assert free_component(occ, (8, 31)).sum() == 1
    assert not free_component(occ, (0, 0)).any()  # an unknown cell is in no free component
