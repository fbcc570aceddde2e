"""Frontier labels (navkit.labels) on hand-made grids with answers known from their geometry."""

import itertools
import random
from dataclasses import dataclass

import numpy as np
import pytest

from navkit.errors import NavkitError
from navkit.grid import GridSpec
from navkit.dataset import make_sample
from navkit.labels import FrontierLabels, SceneLabeller, beyond_known, label_frontiers
from navkit.tsp import solve_closed_tour

RES = 0.05


@dataclass(frozen=True, eq=False)
class F:
    """Stand-in with the fields of navkit.frontiers.Frontier."""

    id: int
    cells: np.ndarray
    size: int
    subgoal_cell: tuple
    reachable: bool = True


def frontier(cells, subgoal=None, *, id=1, reachable=True):
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    subgoal = tuple(int(v) for v in (cells[len(cells) // 2] if subgoal is None else subgoal))
    return F(id, cells, len(cells), subgoal, reachable)


def two_way_map():
    """A start room with an east corridor to the goal and a north door into a closed room.

    Observed: the start room, the corridor's first two columns and the door's lower two rows.
    """
    free = np.zeros((30, 42), dtype=bool)
    free[12:21, 2:11] = True          # start room
    free[15:18, 11:39] = True         # corridor east, 3 wide, to the goal at (16, 37)
    free[9:12, 5:8] = True            # door north
    free[2:9, 2:13] = True            # closed north room
    observed = np.zeros_like(free)
    observed[12:21, 2:11] = True
    observed[15:18, 11:13] = True
    observed[10:12, 5:8] = True
    east = frontier([(15, 12), (16, 12), (17, 12)], id=1)
    north = frontier([(10, 5), (10, 6), (10, 7)], id=2)
    return free, observed, [east, north], (16, 37)


def test_ps_is_one_through_the_corridor_and_zero_into_the_closed_room():
    free, observed, frontiers, goal = two_way_map()
    labels = SceneLabeller(free, resolution=RES).label(observed, frontiers, goal)
    assert labels.ps.tolist() == [1.0, 0.0]
    assert np.isnan(labels.re[0]) and np.isnan(labels.rs[1])
    assert labels.re[1] > 0


def test_rs_is_the_corridor_length():
    free, observed, frontiers, goal = two_way_map()
    labels = SceneLabeller(free, resolution=RES).label(observed, frontiers[:1], goal)
    # Straight down the corridor: 37 - 12 = 25 cells (fast marching from the goal's point
    # source: up to 0.35 cells long, never short).
    assert 25 * RES - 1e-9 <= labels.rs[0] <= 25.4 * RES


def test_rs_round_a_bend_matches_the_centre_line():
    # One-cell corridor: east 20 cells, then south 15 cells (edge connectivity: no shortcut).
    free = np.zeros((20, 26), dtype=bool)
    free[2, 2:23] = True
    free[2:18, 22] = True
    observed = np.zeros_like(free)
    observed[2, 2:4] = True
    labels = SceneLabeller(free, resolution=RES).label(observed, [frontier([(2, 3)])], (17, 22))
    assert labels.ps[0] == 1.0
    assert labels.rs[0] == pytest.approx((19 + 15) * RES, rel=0.02)


def test_goal_next_to_the_component_counts_as_reached():
    free = np.zeros((5, 12), dtype=bool)
    free[2, 1:11] = True
    observed = np.zeros_like(free)
    observed[2, 1:3] = True
    observed[2, 10] = True            # the goal cell itself is already seen
    labels = SceneLabeller(free, resolution=RES).label(observed, [frontier([(2, 2)])], (2, 10))
    assert labels.ps[0] == 1.0
    assert labels.rs[0] == pytest.approx(8 * RES, abs=1e-6)


def skeleton_edges(skeleton):
    """Independent m-adjacency edge list of a skeleton: (pixel, pixel, length in cells)."""
    pixels = {tuple(p) for p in np.argwhere(skeleton)}
    edges = []
    for (r, c) in pixels:
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            q = (r + dr, c + dc)
            if q not in pixels:
                continue
            if dr and dc and ((r + dr, c) in pixels or (r, c + dc) in pixels):
                continue                  # linked already through a shared edge neighbour
            edges.append(((r, c), q, float(np.hypot(dr, dc))))
    return pixels, edges


def t_map():
    """One-cell T: bar row 5, cols 3..27; stem col 15, rows 5..22; the stem's foot seen."""
    free = np.zeros((25, 31), dtype=bool)
    free[5, 3:28] = True
    free[5:23, 15] = True
    observed = np.zeros_like(free)
    observed[18:23, 15] = True
    return free, observed, frontier([(18, 15)]), (22, 15)


def test_re_on_a_t_is_the_doubled_tree_walk():
    free, observed, f, goal = t_map()
    labeller = SceneLabeller(free, resolution=RES)
    assert np.array_equal(labeller.skeleton, free)     # a one-cell line is its own skeleton
    labels = labeller.label(observed, [f], goal)
    # Unknown stem rows 6..17 up to the junction at row 5: 12 edges; the bar: 24 edges;
    # the subgoal sits one cell below the stem's unknown end.
    expected = 2 * (12 + 24) * RES + 2 * 1 * RES
    assert labels.ps[0] == 0.0
    assert labels.re[0] == pytest.approx(expected, abs=1e-6)
    assert labels.tsp_exact[0]


@pytest.mark.parametrize("exact_max", [10, 3])
def test_re_on_a_plus_is_the_doubled_tree_walk_exact_and_heuristic(exact_max):
    free = np.zeros((31, 31), dtype=bool)
    free[12, 3:28] = True
    free[3:28, 15] = True
    observed = np.zeros_like(free)
    observed[20:28, 15] = True
    labeller = SceneLabeller(free, resolution=RES, exact_tsp_max_nodes=exact_max)
    labels = labeller.label(observed, [frontier([(20, 15)])], (27, 15))
    # Arms from the junction (12, 15): north 9, west 12, east 12, south to row 19: 7.
    expected = 2 * (9 + 12 + 12 + 7) * RES + 2 * RES
    assert labels.re[0] == pytest.approx(expected, abs=1e-6)
    assert labels.tsp_nodes[0] == 6                     # 4 ends, the junction, the start
    assert bool(labels.tsp_exact[0]) == (exact_max >= 6)


def test_re_on_a_wide_t_is_the_doubled_skeleton_plus_the_approach():
    free = np.zeros((30, 31), dtype=bool)
    free[4:7, 3:28] = True                # bar, 3 wide
    free[5:27, 14:17] = True              # stem, 3 wide
    observed = np.zeros_like(free)
    observed[22:27, 14:17] = True
    f = frontier([(22, 14), (22, 15), (22, 16)], subgoal=(22, 15))
    labeller = SceneLabeller(free, resolution=RES)
    inside = labeller.skeleton & ~observed
    pixels, edges = skeleton_edges(inside)
    # Preconditions of the identity: the skeleton in the unknown part is one tree, and it runs
    # down the stem's centre line to the cell just above the subgoal.
    assert len(edges) == len(pixels) - 1
    assert (21, 15) in pixels
    labels = labeller.label(observed, [f], (26, 15))
    expected = 2 * sum(w for _, _, w in edges) * RES + 2 * 1 * RES
    assert labels.re[0] == pytest.approx(expected, abs=1e-6)


def test_single_cell_component_costs_two_cell_widths():
    free = np.zeros((5, 8), dtype=bool)
    free[2, 1:7] = True
    observed = np.zeros_like(free)
    observed[2, 1:6] = True               # only the dead end (2, 6) is unknown
    labels = SceneLabeller(free, resolution=RES).label(observed, [frontier([(2, 5)])], (2, 1))
    assert labels.ps[0] == 0.0
    assert labels.re[0] == pytest.approx(2 * RES)


def test_component_without_skeleton_costs_twice_the_farthest_reach():
    free = np.zeros((12, 14), dtype=bool)
    free[1:11, 1:13] = True
    labeller = SceneLabeller(free, resolution=RES)
    observed = free.copy()
    observed[1, 4:9] = False              # a sliver along the top wall, far from the skeleton
    assert not (labeller.skeleton & ~observed).any()
    f = frontier([(2, c) for c in range(3, 10)], subgoal=(2, 6))
    labels = labeller.label(observed, [f], (10, 12))
    # Farthest sliver cells (1, 4) / (1, 8) from the subgoal (2, 6): about sqrt(5) cells
    # (fast marching: up to ~0.4 cells long).
    assert labels.re[0] == pytest.approx(2 * np.sqrt(5) * RES, abs=2 * 0.45 * RES)
    assert labels.re[0] >= 2 * np.sqrt(5) * RES - 1e-9


def test_frontier_with_nothing_behind_it_and_unreachable_frontier():
    free, observed, frontiers, goal = two_way_map()
    wall_side = frontier([(20, 4)], id=3)                 # no unknown free cell next to it
    far = frontier([(16, 12)], id=4, reachable=False)
    labels = SceneLabeller(free, resolution=RES).label(observed, [wall_side, far], goal)
    assert labels.ps[0] == 0.0 and labels.re[0] == 0.0
    assert np.isnan(labels.ps[1]) and np.isnan(labels.rs[1]) and np.isnan(labels.re[1])


def pocket_row():
    """A one-cell corridor, row 2, cols 1..10: the robot's known floor at cols 1-2, unknown
    cols 3-4, floor seen beyond them at cols 5-6 (through a gap, say), unknown cols 7-10."""
    free = np.zeros((5, 12), dtype=bool)
    free[2, 1:11] = True
    occupancy = np.zeros(free.shape, dtype=np.uint8)
    occupancy[2, 1:3] = 2
    occupancy[2, 5:7] = 2
    robot_reach = np.zeros(free.shape, dtype=bool)    # where the robot gets to in known space
    robot_reach[2, 1:3] = True
    return free, occupancy, robot_reach, frontier([(2, 2)])


def test_floor_seen_beyond_unknown_cells_joins_the_unknown_region():
    free, occupancy, robot_reach, f = pocket_row()
    labeller = SceneLabeller(free, resolution=RES)
    beyond = beyond_known(occupancy, robot_reach)
    assert np.argwhere(beyond).tolist() == [[2, 5], [2, 6]]
    # Without it the seen floor splits the unknown cells in two and the goal at col 9 seems
    # out of the frontier's reach.
    assert labeller.label(occupancy != 0, [f], (2, 9)).ps[0] == 0.0
    labels = labeller.label(occupancy != 0, [f], (2, 9), beyond=beyond)
    # One step into col 3, then 6 cells along the corridor to col 9.
    assert labels.ps[0] == 1.0
    assert labels.rs[0] == pytest.approx(7 * RES, abs=1e-6)


def test_exploration_tour_runs_on_past_floor_seen_beyond():
    free, occupancy, robot_reach, f = pocket_row()
    goal = (0, 0)                                          # off the corridor: P_S = 0 either way
    labeller = SceneLabeller(free, resolution=RES)
    assert np.argwhere(labeller.skeleton).tolist() == [[2, c] for c in range(1, 11)]
    # A tree: twice its edges inside the components plus twice the subgoal's step onto it.
    alone = labeller.label(occupancy != 0, [f], goal)      # cols 3-4: one edge
    assert alone.ps[0] == 0.0 and alone.re[0] == pytest.approx((2 * 1 + 2 * 1) * RES, abs=1e-6)
    joined = labeller.label(occupancy != 0, [f], goal, beyond=beyond_known(occupancy, robot_reach))
    assert joined.ps[0] == 0.0 and joined.re[0] == pytest.approx((2 * 7 + 2 * 1) * RES, abs=1e-6)


def test_pocket_behind_a_frontier_the_robot_cannot_reach_leads_to_the_goal():
    """The edge case met in the paper configuration's validation data: the only frontier
    touching the goal's unknown pocket lay on floor the robot had seen but could not get to,
    so every frontier it could reach read P_S = 0."""
    from navkit.frontiers import extract_frontiers

    free = np.ones((5, 14), dtype=bool)
    occupancy = np.zeros(free.shape, dtype=np.uint8)
    occupancy[:, 0:4] = 2                                  # the robot's room
    occupancy[:, 6:9] = 2                                  # floor seen beyond two unknown columns
    fs = extract_frontiers(occupancy, robot_cell=(2, 1), inflation_cells=0)
    reachable = [f for f in fs.frontiers if f.reachable]
    assert len(reachable) == 1 and set(map(tuple, reachable[0].cells[:, 1:])) == {(3,)}
    seen_beyond = np.zeros(free.shape, dtype=bool)
    seen_beyond[:, 6:9] = True
    assert np.array_equal(beyond_known(occupancy, fs.reach_mask), seen_beyond)
    labeller = SceneLabeller(free, resolution=RES)
    goal = (2, 12)
    assert labeller.label(occupancy != 0, fs.frontiers, goal).ps[fs.frontiers.index(reachable[0])] == 0.0
    labels = labeller.label(occupancy != 0, fs.frontiers, goal, beyond=beyond_known(occupancy, fs.reach_mask))
    k = fs.frontiers.index(reachable[0])
    assert labels.ps[k] == 1.0
    # From col 3 one step east, then 8 cells to the goal (fast marching: up to 0.4 cells long).
    assert 9 * RES - 1e-9 <= labels.rs[k] <= 9.4 * RES
    # Frontiers on the seen floor are not the robot's to reach and stay unlabelled.
    assert all(np.isnan(labels.ps[i]) for i, f in enumerate(fs.frontiers) if not f.reachable)


def test_a_way_to_the_goal_along_seen_floor_the_robot_cannot_get_down_yet():
    """A corridor's first stretch is seen from a room's doorway: three cells of floor hugging
    the corridor's north wall, so close to it that the inflated robot cannot get down it as
    the map stands, though the floor is joined to the robot's own. Past the wall's end the
    corridor opens north into the goal's room. The reachable frontier (the doorway and the
    seen floor's south edge) leads there along that floor."""
    from navkit.frontiers import extract_frontiers

    occupancy = np.zeros((24, 50), np.uint8)
    occupancy[1:21, 1:22] = 1
    occupancy[2:20, 2:21] = 2                      # the room
    occupancy[6:13, 21] = 2                        # a doorway in its east wall
    occupancy[5, 22:31] = 1                        # the corridor's north wall
    occupancy[6:9, 22:41] = 2                      # the seen stretch of corridor
    occupancy[6:9, 41] = 1                         # and an obstacle at its far end
    free = np.zeros(occupancy.shape, bool)
    free[2:20, 2:21] = free[6:13, 21] = True
    free[6:9, 22:41] = True                        # the corridor
    free[9:13, 22:30] = True                       # a closet off it, below the doorway
    free[2:6, 31:46] = True                        # the goal's room, north past the wall's end
    goal = (3, 40)
    fs = extract_frontiers(occupancy, robot_cell=(10, 10), inflation_cells=3)
    [reachable] = [f for f in fs.frontiers if f.reachable]
    k = fs.frontiers.index(reachable)
    assert fs.free_mask[6:9, 22:41].all()          # the robot's own free space ...
    assert not fs.reach_mask[6:9, 25:41].any()     # ... but out of its reach
    labeller = SceneLabeller(free, resolution=RES)
    # Through unknown cells alone the frontier reaches only the closet.
    assert labeller.label(occupancy != 0, fs.frontiers, goal).ps[k] == 0.0
    labels = labeller.label(occupancy != 0, fs.frontiers, goal, beyond=beyond_known(occupancy, fs.reach_mask))
    assert labels.ps[k] == 1.0
    # From the frontier's cell (8, 40) one step north, then four more to the goal.
    assert labels.rs[k] == pytest.approx(5 * RES, abs=0.4 * RES)


def brute_force_tour(distance):
    n = len(distance)
    best = np.inf
    for perm in itertools.permutations(range(1, n)):
        order = (0,) + perm
        best = min(best, sum(distance[order[i], order[(i + 1) % n]] for i in range(n)))
    return best


def random_graph_metric(rng, n):
    """Shortest-path metric of a random connected weighted graph on n nodes."""
    from scipy.sparse.csgraph import shortest_path
    w = np.zeros((n, n))
    for i in range(1, n):                  # a random spanning tree keeps it connected
        j = int(rng.integers(i))
        w[i, j] = w[j, i] = rng.uniform(0.5, 3.0)
    extra = rng.random((n, n)) < 0.3
    extra = np.triu(extra, 1) & (w == 0)
    w[extra] = rng.uniform(0.5, 3.0, int(extra.sum()))
    w = np.maximum(w, w.T)
    return shortest_path(w, directed=False)


@pytest.mark.parametrize("n", [4, 5, 6, 7])
def test_tour_matches_brute_force_on_random_graphs(n):
    rng = np.random.default_rng(n)
    for _ in range(5):
        d = random_graph_metric(rng, n)
        optimum = brute_force_tour(d)
        exact = solve_closed_tour(d)
        assert exact.exact and exact.length == pytest.approx(optimum)
        assert sorted(exact.order) == list(range(n)) and exact.order[0] == 0
        heuristic = solve_closed_tour(d, exact_max_nodes=0, seed=1)
        assert not heuristic.exact
        assert optimum - 1e-9 <= heuristic.length <= 2 * heuristic.mst_weight + 1e-9
        assert heuristic.mst_weight <= optimum + 1e-9


def test_heuristic_tour_is_near_exact_at_ten_nodes():
    rng = np.random.default_rng(11)
    excess = []
    for _ in range(15):
        d = random_graph_metric(rng, 10)
        exact = solve_closed_tour(d).length            # python-tsp's dynamic programme
        heuristic = solve_closed_tour(d, exact_max_nodes=0).length
        assert heuristic >= exact - 1e-9
        excess.append(heuristic / exact - 1)
    assert max(excess) < 0.06 and np.mean(excess) < 0.01


@pytest.mark.parametrize("n", [11, 24, 45])
def test_heuristic_tour_is_two_opt_optimal_and_reports_its_own_length(n):
    """Beyond the exact solver's size: the length given is the sum of the tour's own edges, and
    no 2-opt move (node 0 kept first) shortens the tour, checked move by move."""
    rng = np.random.default_rng(n)
    for _ in range(3):
        d = random_graph_metric(rng, n)
        tour = solve_closed_tour(d)
        order = list(tour.order)
        assert not tour.exact and sorted(order) == list(range(n)) and order[0] == 0
        assert tour.length == pytest.approx(sum(d[order[k], order[(k + 1) % n]] for k in range(n)), abs=1e-9)
        for i in range(n - 2):
            for j in range(i + 2, n if i else n - 1):
                a, b, c, e = order[i], order[i + 1], order[j], order[(j + 1) % n]
                assert d[a, b] + d[c, e] - d[a, c] - d[b, e] <= 1e-9, (i, j)
        assert tour.mst_weight <= tour.length <= 2 * tour.mst_weight + 1e-9


def test_member_is_isin():
    from navkit.labels import _member

    rng = np.random.default_rng(3)
    labels = rng.integers(0, 9, (40, 30)).astype(np.int32)
    for wanted in ([], [4], [0, 8], [2, 2, 5], [1, 3, 5, 7], [6, 12, 40], [0, 1, 2, 3, 4, 5, 6, 7, 8]):
        np.testing.assert_array_equal(_member(labels, wanted), np.isin(labels, wanted))


def test_component_boxes_are_scipys_find_objects():
    """The labeller finds a component's box by a flood fill from a cell it met; the boxes must
    be ``ndimage.find_objects``'s, in any order of asking, on maps full of small and winding
    components (diagonal neighbours belong to different components)."""
    from scipy import ndimage

    from navkit.grid import edge_components
    from navkit.labels import _Scratch

    rng = np.random.default_rng(11)
    for density in (0.3, 0.55, 0.7):
        unknown = rng.random((37, 53)) < density
        components, count = edge_components(unknown)
        scene = _Scratch(components=components, region=unknown.view(np.uint8), skeleton_labels=np.zeros(0))
        scene.touching(np.argwhere(np.ones_like(unknown)))  # every component meets some cell
        expected = ndimage.find_objects(ndimage.label(unknown)[0])
        assert count == len(expected) > 10
        for label in rng.permutation(count) + 1:
            assert scene.box(int(label)) == expected[label - 1], (density, label)
            assert scene.single(int(label)) == ((components == label).sum() == 1)


def test_heuristic_tour_is_optimal_on_a_tree_metric():
    rng = np.random.default_rng(5)
    from scipy.sparse.csgraph import shortest_path
    n = 9
    w = np.zeros((n, n))
    for i in range(1, n):
        j = int(rng.integers(i))
        w[i, j] = w[j, i] = rng.uniform(0.5, 3.0)
    d = shortest_path(w, directed=False)
    tour = solve_closed_tour(d, exact_max_nodes=0)
    assert tour.length == pytest.approx(2 * w.sum() / 2)
    assert tour.length == pytest.approx(brute_force_tour(d))


def comb_map(teeth=20):
    """A spine row with one-cell teeth hanging off it: a tree skeleton with many ends."""
    cols = 8 + 3 * teeth
    free = np.zeros((14, cols), dtype=bool)
    free[3, 1:cols - 2] = True            # spine, cols 1 .. cols - 3
    for k in range(teeth):
        free[4:10, 5 + 3 * k] = True      # teeth, rows 4..9
    free[3:13, 3] = True                  # the way in, from the bottom
    observed = np.zeros_like(free)
    observed[8:13, 3] = True
    return free, observed, frontier([(8, 3)]), (12, 3)


def test_cap_subsamples_nodes_and_never_lengthens_the_tour():
    free, observed, f, goal = comb_map()
    full_labeller = SceneLabeller(free, resolution=RES, max_tsp_nodes=100)
    assert np.array_equal(full_labeller.skeleton, free)
    full = full_labeller.label(observed, [f], goal)
    capped = SceneLabeller(free, resolution=RES, max_tsp_nodes=12).label(observed, [f], goal)
    assert not full.tsp_capped[0] and capped.tsp_capped[0]
    assert full.tsp_nodes[0] == capped.tsp_nodes[0] > 12
    assert capped.re[0] <= full.re[0] + 1e-9
    # The uncapped tree: spine cols 1..65 (64 edges) + leg rows 4..7 (4 edges up to the
    # spine, from the cut above the seen part) + 20 teeth of 6 edges, plus one approach
    # step, all doubled.
    assert full.re[0] == pytest.approx(2 * (64 + 4 + 20 * 6) * RES + 2 * RES, abs=1e-6)
    # Farthest-point sampling keeps the far end: the tour still reaches the last tooth
    # (spine from col 3 to col 62, its 6 cells down, the leg, the approach; there and back).
    assert capped.re[0] >= 2 * (4 + 59 + 6 + 1) * RES - 1e-9


def test_labels_are_deterministic_and_leave_random_alone():
    free, observed, f, goal = comb_map()
    random.seed(123)
    before = random.getstate()
    a = SceneLabeller(free, resolution=RES, max_tsp_nodes=30, exact_tsp_max_nodes=4, seed=3)
    first = a.label(observed, [f], goal)
    again = a.label(observed, [f], goal)
    other = SceneLabeller(free, resolution=RES, max_tsp_nodes=30, exact_tsp_max_nodes=4, seed=3)
    third = other.label(observed, [f], goal)
    assert random.getstate() == before
    for name in ("ps", "rs", "re", "tsp_nodes", "tour_to_mst"):
        assert np.array_equal(getattr(first, name), getattr(again, name), equal_nan=True)
        assert np.array_equal(getattr(first, name), getattr(third, name), equal_nan=True)
    assert not first.tsp_exact[0] and 1.0 <= first.tour_to_mst[0] <= 2.0


def test_label_frontiers_matches_the_labeller():
    free, observed, frontiers, goal = two_way_map()
    ps, rs, re = label_frontiers(gt_free=free, observed=observed, frontiers=frontiers,
                                 goal_cell=goal, resolution=RES)
    labels = SceneLabeller(free, resolution=RES).label(observed, frontiers, goal)
    assert np.array_equal(ps, labels.ps) and np.array_equal(rs, labels.rs, equal_nan=True)
    assert np.array_equal(re, labels.re, equal_nan=True)


def test_bad_inputs_say_what_to_fix():
    free, observed, frontiers, goal = two_way_map()
    with pytest.raises(NavkitError, match="gt_free"):
        SceneLabeller(free.astype(np.uint8), resolution=RES)
    labeller = SceneLabeller(free, resolution=RES)
    with pytest.raises(NavkitError, match="observed"):
        labeller.label(observed[:-1], frontiers, goal)
    with pytest.raises(NavkitError, match="goal_cell"):
        labeller.label(observed, frontiers, (99, 0))


def test_make_sample_masks_labels_and_goal_map():
    grid = GridSpec(origin_x=-1.0, origin_z=2.0, resolution=0.5, rows=6, cols=6)
    occupancy = np.zeros((6, 6), np.uint8)
    semantic = np.full((6, 6), 2, np.uint8)
    a = frontier([(1, 1), (1, 2), (1, 3)], subgoal=(1, 2), id=1)
    b = frontier([(4, 4), (5, 4)], subgoal=(4, 4), id=2)
    c = frontier([(3, 0)], id=3, reachable=False)
    fs = type("FS", (), {"frontiers": [a, b, c]})()
    labels = FrontierLabels(ps=np.array([1.0, 0.0, np.nan]), rs=np.array([2.5, np.nan, np.nan]),
                            re=np.array([np.nan, 4.0, np.nan]), tsp_nodes=np.zeros(3, np.int64),
                            tsp_capped=np.zeros(3, bool), tsp_exact=np.zeros(3, bool),
                            tour_to_mst=np.full(3, np.nan))
    goal_xz = (1.3, 3.1)
    s = make_sample(occupancy=occupancy, semantic=semantic, frontier_set=fs, labels=labels,
                    goal_xz=goal_xz, grid=grid)
    assert s["occupancy"].dtype == np.uint8 and s["semantic"].dtype == np.uint8
    assert s["goal_map"].shape == (2, 6, 6) and s["goal_map"].dtype == np.float32
    for name in ("label_ps", "label_rs", "label_re"):
        assert s[name].dtype == np.float32
    expected_ps = np.zeros((6, 6), bool)
    expected_ps[1, 1:4] = True
    expected_ps[4:6, 4] = True
    assert np.array_equal(s["mask_ps"], expected_ps)
    assert np.array_equal(s["mask_rs"], expected_ps & (np.arange(6)[:, None] == 1))
    assert np.array_equal(s["mask_re"], expected_ps & (np.arange(6)[:, None] >= 4))
    assert s["label_ps"][1, 2] == 1.0 and s["label_ps"][4, 4] == 0.0
    assert s["label_rs"][1, 1] == 2.5 and s["label_re"][5, 4] == 4.0
    assert s["label_rs"].sum() == 3 * 2.5 and s["label_re"].sum() == 2 * 4.0
    # Subgoal (1, 2) centre: x = -1 + 2.5 * 0.5 = 0.25, z = 2 + 1.5 * 0.5 = 2.75.
    assert s["goal_map"][:, 1, 3].tolist() == pytest.approx([1.3 - 0.25, 3.1 - 2.75])
    # Subgoal (4, 4) centre: x = -1 + 4.5 * 0.5 = 1.25, z = 2 + 4.5 * 0.5 = 4.25.
    assert s["goal_map"][:, 5, 4].tolist() == pytest.approx([1.3 - 1.25, 3.1 - 4.25])
    off = ~expected_ps
    assert not s["goal_map"][:, off].any()        # the unreachable frontier gets nothing


def test_packed_sample_is_the_packed_dense_sample():
    """make_packed_sample gives pack_sample(make_sample(...)) to the bit: every array, dtype, shape
    and order, on random frontier sets with success, exploration, unlabelled and unreachable ones."""
    from navkit.dataset import make_packed_sample, pack_sample

    rng = np.random.default_rng(7)
    grid = GridSpec(origin_x=-3.0, origin_z=1.0, resolution=0.05, rows=30, cols=40)
    for _ in range(20):
        cells = rng.permutation(grid.rows * grid.cols)
        frontiers, start = [], 0
        for k in range(int(rng.integers(0, 7))):
            size = int(rng.integers(1, 12))
            own = np.stack(np.divmod(cells[start:start + size], grid.cols), axis=1)
            start += size
            frontiers.append(frontier(own, subgoal=tuple(own[0]), id=k + 1, reachable=bool(rng.random() < 0.8)))
        n = len(frontiers)
        ps = rng.choice([0.0, 1.0, np.nan], n)
        labels = FrontierLabels(ps=ps, rs=np.where(ps == 1, rng.uniform(0, 30, n), np.nan),
                                re=np.where(ps == 0, rng.uniform(0, 90, n), np.nan),
                                tsp_nodes=np.zeros(n, np.int64), tsp_capped=np.zeros(n, bool),
                                tsp_exact=np.zeros(n, bool), tour_to_mst=np.full(n, np.nan))
        args = dict(occupancy=rng.integers(0, 3, grid.shape).astype(np.uint8),
                    semantic=rng.integers(0, 41, grid.shape).astype(np.uint8),
                    frontier_set=type("FS", (), {"frontiers": frontiers})(), labels=labels,
                    goal_xz=tuple(rng.uniform(-2, 2, 2)), grid=grid)
        want, got = pack_sample(make_sample(**args)), make_packed_sample(**args)
        assert sorted(got) == sorted(want)
        for name in want:
            assert got[name].dtype == want[name].dtype and got[name].shape == want[name].shape, name
            np.testing.assert_array_equal(got[name], want[name], err_msg=name)


def rooms_map():
    """Four rooms (walls 1 cell, doors 3 cells) on a 40 x 40 grid, with a pillar loop."""
    occ = np.full((40, 40), 2, np.uint8)
    occ[[0, -1], :] = 1
    occ[:, [0, -1]] = 1
    occ[20, :] = 1
    occ[:, 20] = 1
    occ[20, 8:11] = occ[20, 28:31] = occ[6:9, 20] = occ[30:33, 20] = 2
    occ[8:12, 8:12] = 1                    # a pillar: the skeleton loops round it
    return occ


def test_labels_on_random_partial_maps_obey_their_bounds():
    from navkit.frontiers import extract_frontiers
    occ = rooms_map()
    free = occ == 2
    labeller = SceneLabeller(free, resolution=RES, max_tsp_nodes=8, exact_tsp_max_nodes=5)
    rng = np.random.default_rng(0)
    cells = np.argwhere(free)
    seen_any = {0: 0, 1: 0}
    for _ in range(12):
        centre = cells[rng.integers(len(cells))]
        rr, cc = np.mgrid[:40, :40]
        observed = (rr - centre[0]) ** 2 + (cc - centre[1]) ** 2 <= int(rng.integers(4, 12)) ** 2
        partial = np.where(observed, occ, 0).astype(np.uint8)
        fs = extract_frontiers(partial, robot_cell=tuple(centre), inflation_cells=0)
        goal = cells[rng.integers(len(cells))]
        labels = labeller.label(observed, fs.frontiers, goal)
        for f, ps, rs, re in zip(fs.frontiers, labels.ps, labels.rs, labels.re):
            if not f.reachable:
                assert np.isnan(ps)
                continue
            seen_any[int(ps)] += 1
            if ps == 1:
                # No path beats the straight line from the frontier's nearest cell (fast
                # marching from the goal's point: never more than 0.05 cells short).
                straight = np.min(np.hypot(*(f.cells - goal).T)) * RES
                assert np.isfinite(rs) and rs >= straight - 0.1 * RES and np.isnan(re)
            else:
                assert ps == 0 and np.isnan(rs) and np.isfinite(re) and re >= 0
    assert seen_any[0] > 0 and seen_any[1] > 0


def _rooms_map(size, door=18):
    """A size x size navigable map of 100-cell rooms, walls 8 cells thick (the navigable map's
    walls: wall and agent radius), one door of ``door`` cells per wall at a random place."""
    rng = np.random.default_rng(5)
    free = np.ones((size, size), bool)
    free[:4], free[-4:], free[:, :4], free[:, -4:] = False, False, False, False
    for k in range(100, size, 100):
        free[k - 4:k + 4, :] = False
        free[:, k - 4:k + 4] = False
    for k in range(100, size, 100):
        for j in range(0, size, 100):
            a, b = rng.integers(j + 10, j + 100 - door - 10, 2)
            free[k - 4:k + 4, a:a + door] = True
            free[b:b + door, k - 4:k + 4] = True
    return free


def _partial(free, rows, cols):
    """Observed: the cells of the given window; frontiers: its free border cells facing
    unknown free space, one frontier per side."""
    observed = np.zeros(free.shape, bool)
    observed[rows, cols] = True
    frontiers = []
    r0, r1, c0, c1 = rows.start, rows.stop - 1, cols.start, cols.stop - 1
    for side in ([(r0, c) for c in range(c0, c1 + 1)], [(r1, c) for c in range(c0, c1 + 1)],
                 [(r, c0) for r in range(r0, r1 + 1)], [(r, c1) for r in range(r0, r1 + 1)]):
        cells = np.array([p for p in side if free[p]])
        if len(cells):
            frontiers.append(frontier(cells, id=len(frontiers) + 1))
    return observed, frontiers


def test_exploration_tours_kept_between_maps_equal_fresh_ones():
    """R_E is kept for a frontier whose cells and components are those of the last map: a
    labeller that labelled the map before gives what a fresh one gives."""
    free = _rooms_map(300)
    kept = SceneLabeller(free, resolution=0.05)
    for rows, cols in ((slice(110, 190), slice(110, 190)), (slice(105, 195), slice(110, 190)),
                       (slice(105, 195), slice(110, 190))):
        observed, frontiers = _partial(free, rows, cols)
        got = kept.label(observed, frontiers, (150, 150))  # the goal seen: every frontier explores
        want = SceneLabeller(free, resolution=0.05).label(observed, frontiers, (150, 150))
        assert (want.ps == 0).all()
        for name in ("ps", "rs", "re", "tsp_nodes", "tsp_capped", "tsp_exact", "tour_to_mst"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    assert kept.tours_reused > 0


@pytest.mark.parametrize("coarse", [False, True])
def test_a_skeleton_piece_beyond_the_first_window_is_attached(monkeypatch, coarse):
    """A corridor 9 cells wide whose west end and a patch in its middle are seen: one unknown
    component (round the patch), two pieces of skeleton (cut by the patch). The far piece
    starts 5.4 m from the subgoal, beyond the first attachment march (ATTACH_SEARCH_RADIUS),
    so an unbounded march attaches it (on a large map, on coarse cells). The tour: the near
    piece there and back (cols 10 to 109), the far one there and back (round the patch to col
    115, then to the skeleton's end at col 215)."""
    import navkit.labels as labels_module

    if coarse:
        monkeypatch.setattr(labels_module, "COARSE_GOAL_CELLS", 0)
    free = np.zeros((11, 222), bool)
    free[1:10, 1:221] = True
    observed = np.zeros_like(free)
    observed[:, :11] = True
    observed[3:8, 110:115] = True
    labeller = SceneLabeller(free, resolution=RES)
    assert np.flatnonzero(labeller.skeleton[5]).max() == 215
    assert 5.3 > labels_module.ATTACH_SEARCH_RADIUS
    f = frontier([(r, 10) for r in range(1, 10)], subgoal=(5, 10))
    labels = labeller.label(observed, [f], (5, 0))
    # Round the patch: to (2, 110) in a straight line, along row 2 to col 114, then to (5, 115).
    around = (np.hypot(100, 3) + 4 + np.hypot(1, 3)) * RES
    want = 2 * (109 - 10) * RES + 2 * (around + (215 - 115) * RES)
    assert labels.ps[0] == 0
    assert labels.re[0] == pytest.approx(want, rel=0.03 if coarse else 0.015)


def test_large_map_rs_from_a_coarse_field_is_within_a_coarse_cell(monkeypatch):
    """On a map of more than COARSE_GOAL_CELLS cells the goal's field marches on cells three
    times as wide: R_S within about a coarse cell (0.15 m) of the fine field's, P_S and R_E
    the same."""
    import navkit.labels as labels_module

    free = _rooms_map(700)
    assert free.size > labels_module.COARSE_GOAL_CELLS
    observed, frontiers = _partial(free, slice(310, 390), slice(310, 390))
    goal = (650, 40)
    coarse = SceneLabeller(free, resolution=0.05).label(observed, frontiers, goal)
    monkeypatch.setattr(labels_module, "COARSE_GOAL_CELLS", free.size)
    fine = SceneLabeller(free, resolution=0.05).label(observed, frontiers, goal)
    assert (fine.ps == 1).sum() >= 2
    np.testing.assert_array_equal(coarse.ps, fine.ps)
    np.testing.assert_array_equal(coarse.re, fine.re)
    ok = fine.ps == 1
    assert np.all(np.abs(coarse.rs[ok] - fine.rs[ok]) <= 0.15), (coarse.rs[ok], fine.rs[ok])


@pytest.mark.parametrize("cap", [10, 3])
def test_node_distances_keep_zero_weight_edges(cap):
    """An attachment edge may weigh 0 (a skeleton piece whose nearest pixel shares the
    subgoal's coarse cell on a large map). The TSP's distance matrix must still see it: equal
    to a Floyd-Warshall over the same edges, and finite (a campus floor's labelling once
    stopped with 'distance must be a finite square matrix' when sparse addition dropped it)."""
    from navkit.skeleton import graph_from_edges

    # Nodes 0-1-2 a chain, 3 hangs off 1; the start (4) is attached to 2 at 0 m and to 3 at 0.3 m.
    head, tail, weight = np.array([0, 1, 1, 4, 4]), np.array([1, 2, 3, 2, 3]), np.array([1.0, 0.5, 2.0, 0.0, 0.3])
    graph = graph_from_edges([(head, tail, weight)], 5)
    labeller = SceneLabeller(np.ones((3, 3), bool), resolution=RES, max_tsp_nodes=cap)
    chosen, distance = labeller._choose_nodes(graph, 4, 5)
    brute = np.full((5, 5), np.inf)
    np.fill_diagonal(brute, 0.0)
    for a, b, w in zip(head, tail, weight):
        brute[a, b] = brute[b, a] = min(brute[a, b], w)
    for k in range(5):
        brute = np.minimum(brute, brute[:, [k]] + brute[[k], :])
    assert chosen[0] == 4 and len(chosen) == min(cap, 5)
    assert np.isfinite(distance).all()
    np.testing.assert_allclose(distance, brute[np.ix_(chosen, chosen)])
    assert brute[4, 2] == 0.0 and brute[4, 0] == 1.5  # through the 0 m edge
