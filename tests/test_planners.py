"""High-level planners on hand-made partial maps, with a stub in place of the U-Net.

The world (5 cm cells, origin (0, 0), so cell (row, col) is centred at x = (col + .5) * .05,
z = (row + .5) * .05)::

    rows 0..18     unknown
    row 19         wall, open at cols 18..27  -> the corridor frontier (north)
    rows 20..40    the known room, cols 10..40, robot at (30, 25)
    col 41         wall, open at rows 26..35  -> the room frontier (east)
    row 41         wall
    goal           (30, 90), in unknown space due east

Treating unknown as free, the shortest path runs east through the east opening (65 cells);
through the north opening it is at least 11 + 65 cells. The stub says the east frontier
leads into a dead end (P_S 0.05, R_E 2 m) and the north one into a corridor to the goal
(P_S 0.9): LSP must pick the north frontier, the optimistic planner heads east.
"""

import numpy as np
import pytest

from navkit import model_inputs as model_module
from navkit.closedloop import first_frontier_on_path
from navkit.errors import NavkitError
from navkit.geodesic import distance_field
from navkit.grid import FREE, OCCUPIED, UNKNOWN, GridSpec
from navkit.localnav import LocalPlanner
from navkit.planners import (PLANNERS, KnownMapPlanner, LSPPlanner, OptimisticPlanner, PlanningContext,
                             make_planner)

GRID = GridSpec(0.0, 0.0, 0.05, 60, 100)
ROBOT_CELL = (30, 25)
GOAL_CELL = (30, 90)
EAST_ROWS = slice(26, 36)  # the east opening, in wall column 41
NORTH_COLS = slice(18, 28)  # the north opening, in wall row 19
ROOM = dict(ps=0.05, rs=3.0, re=2.0)
CORRIDOR = dict(ps=0.9, rs=8.0, re=8.0)


def centre(cell):
    x, z = GRID.cell_centre(*cell)
    return float(x), float(z)


def world(*, east_open=True, north_open=True):
    occupancy = np.full(GRID.shape, UNKNOWN, np.uint8)
    occupancy[19:42, 9:42] = OCCUPIED
    occupancy[20:41, 10:41] = FREE
    if east_open:
        occupancy[EAST_ROWS, 41] = FREE
    if north_open:
        occupancy[19, NORTH_COLS] = FREE
    return occupancy


def context(occupancy, goal_cell=GOAL_CELL):
    x, z = centre(ROBOT_CELL)
    return PlanningContext(occupancy=occupancy, semantic=np.zeros(GRID.shape, np.uint8), grid=GRID,
                           position=np.array([x, 0.0, z]), yaw=0.0, goal_xz=centre(goal_cell))


def in_east_opening(cell):
    return EAST_ROWS.start <= cell[0] < EAST_ROWS.stop and 40 <= cell[1] <= 42


def in_north_opening(cell):
    return 18 <= cell[0] <= 20 and NORTH_COLS.start <= cell[1] < NORTH_COLS.stop


class StubPredictor:
    """Stands in for navkit.model_inputs.predict_frontiers: fixed properties by where a frontier lies."""

    def __init__(self, *, nan=False):
        self.calls = []
        self.nan = nan

    def __call__(self, model, occupancy, semantic, goal_map, frontier_id_map, frontier_ids, **kwargs):
        self.calls.append({"ids": list(frontier_ids), "goal_map": goal_map.copy()})
        ps, rs, re = [], [], []
        for fid in frontier_ids:
            mean_row, mean_col = np.argwhere(frontier_id_map == fid).mean(axis=0)
            values = ROOM if mean_col > 38 else CORRIDOR
            ps.append(values["ps"])
            rs.append(values["rs"])
            re.append(values["re"])
        ps, rs, re = (np.array(v, float) for v in (ps, rs, re))
        if self.nan:
            ps[:] = np.nan
        return ps, rs, re


@pytest.fixture
def stub(monkeypatch):
    predictor = StubPredictor()
    monkeypatch.setattr(model_module, "predict_frontiers", predictor)
    return predictor


def expected_cost(order, robot_to, between, props):
    """Eq. 1 written out for an ordering (the brute force the planner's DP must match)."""
    cost, weight, here = 0.0, 1.0, None
    for index in order:
        travel = robot_to[index] if here is None else between[here][index]
        p = props[index]
        cost += weight * (travel + p["ps"] * p["rs"] + (1 - p["ps"]) * p["re"])
        weight *= 1 - p["ps"]
        here = index
    return cost


# --------------------------------------------------------------------------- the two-frontier world


def test_optimistic_shortest_path_goes_through_the_dead_end_room():
    occupancy = world()
    decision = OptimisticPlanner().plan(context(occupancy))
    assert decision.unknown_is_free is True
    assert decision.target_xz == pytest.approx(centre(GOAL_CELL))
    # Independent check of where that optimistic path crosses into unknown space: the frontier
    # cell minimising (robot -> cell) + (cell -> goal) through non-occupied cells.
    passable = occupancy != OCCUPIED
    from_robot = distance_field(passable, np.array([ROBOT_CELL]), resolution=GRID.resolution)
    from_goal = distance_field(passable, np.array([GOAL_CELL]), resolution=GRID.resolution)
    east = np.array([(r, 41) for r in range(EAST_ROWS.start, EAST_ROWS.stop)])
    north = np.array([(19, c) for c in range(NORTH_COLS.start, NORTH_COLS.stop)])
    via = lambda cells: (from_robot[tuple(cells.T)] + from_goal[tuple(cells.T)]).min()
    assert via(east) < via(north) - 0.5
    # The local planner, given the decision, heads east (its first frontier cell is the east opening).
    local = LocalPlanner(resolution=GRID.resolution, lookahead=2.0)
    local.act(occupancy, GRID, context(occupancy).position, 0.0, decision.target_xz,
              unknown_is_free=decision.unknown_is_free)
    path = np.rint(local.last_plan.path).astype(int)
    cell = first_frontier_on_path(occupancy, path)
    assert cell is not None and in_east_opening(cell), cell


def test_lsp_chooses_the_corridor_frontier(stub):
    occupancy = world()
    planner = LSPPlanner(model=object())
    ctx = context(occupancy)
    result = planner.estimate(ctx, report=True)
    assert result["mode"] == "frontier"
    frontiers = result["frontiers"]
    assert len(frontiers) == 2
    kinds = ["room" if in_east_opening(f.subgoal_cell) else "corridor" if in_north_opening(f.subgoal_cell) else "?"
             for f in frontiers]
    assert sorted(kinds) == ["corridor", "room"]
    # The stub got the two reachable frontiers and goal channels pointing at the goal.
    assert sorted(stub.calls[0]["ids"]) == sorted(f.id for f in frontiers)
    gx, gz = centre(GOAL_CELL)
    for f in frontiers:
        sx, sz = centre(f.subgoal_cell)
        r, c = f.cells[0]
        assert stub.calls[0]["goal_map"][:, r, c] == pytest.approx([gx - sx, gz - sz])
    # Robot-to-frontier distances are known-space ones: at least the straight line, at most a detour.
    for f, d in zip(frontiers, result["robot_to"]):
        straight = GRID.resolution * np.hypot(*(f.cells - np.array(ROBOT_CELL)).T).min()
        assert straight - 1e-9 <= d <= 1.3 * straight + 0.2
    # The ordering is the brute-force best of the two (Eq. 1). The frontier-to-frontier
    # distance is bracketed by the straight line and a 30 % + 20 cm detour round the inflated
    # corner; the choice is the same anywhere in that bracket, and so must be the cost.
    props = [ROOM if k == "room" else CORRIDOR for k in kinds]
    gap = np.hypot(*(frontiers[0].cells[:, None] - frontiers[1].cells[None]).T).min() * GRID.resolution
    bounds = {}
    for order in ((0, 1), (1, 0)):
        bounds[order] = [expected_cost(order, result["robot_to"], [[0, d], [d, 0]], props)
                         for d in (gap, 1.3 * gap + 0.2)]
    best = min(bounds, key=lambda o: bounds[o][1])
    other = (best[1], best[0])
    assert bounds[best][1] < bounds[other][0]  # the choice does not depend on the detour
    assert kinds[best[0]] == "corridor"
    assert tuple(result["ordering"]) == best
    assert bounds[best][0] - 1e-9 <= result["cost"] <= bounds[best][1] + 1e-9
    assert result["q"][best[0]] == pytest.approx(result["cost"])
    assert result["q"][best[1]] > result["q"][best[0]]

    decision = planner.plan(ctx)
    assert decision.unknown_is_free is False
    assert "fallback" not in decision.info
    chosen = GRID.world_to_cell(*decision.subgoal_xz)
    assert in_north_opening(chosen), chosen
    assert decision.target_xz == pytest.approx(decision.subgoal_xz)


def test_lsp_raises_r_s_to_the_straight_line_to_the_goal(monkeypatch):
    """A network that says R_S = 0.5 m: no path from either opening to the goal is that short,
    so the planner uses each frontier's straight-line distance to the goal instead (computed
    here from the frontier cells), and keeps 0.5 m nowhere."""
    monkeypatch.setitem(globals(), "ROOM", dict(ROOM, rs=0.5))
    monkeypatch.setitem(globals(), "CORRIDOR", dict(CORRIDOR, rs=0.5))
    monkeypatch.setattr(model_module, "predict_frontiers", StubPredictor())
    result = LSPPlanner(model=object()).estimate(context(world()))
    gx, gz = centre(GOAL_CELL)
    for f, rs in zip(result["frontiers"], result["rs"]):
        x, z = GRID.cell_centre(f.cells[:, 0], f.cells[:, 1])
        straight = np.hypot(x - gx, z - gz).min()
        assert straight > 2.0  # the goal lies 2.4 m or more beyond either opening
        assert rs == pytest.approx(straight - 0.5 * GRID.resolution)


def test_lsp_with_swapped_predictions_chooses_the_room(monkeypatch):
    """The choice follows the predictions, not the geometry: swap them and LSP goes east."""
    monkeypatch.setattr(model_module, "predict_frontiers", StubPredictor())
    monkeypatch.setitem(globals(), "ROOM", dict(CORRIDOR))
    monkeypatch.setitem(globals(), "CORRIDOR", dict(ps=0.05, rs=3.0, re=2.0))
    decision = LSPPlanner(model=object()).plan(context(world()))
    assert in_east_opening(GRID.world_to_cell(*decision.subgoal_xz))


def test_lsp_goes_to_a_goal_reachable_in_known_space(monkeypatch):
    def must_not_predict(*args, **kwargs):
        raise AssertionError("the model is not needed when the goal is reachable in known space")

    monkeypatch.setattr(model_module, "predict_frontiers", must_not_predict)
    goal = (36, 36)
    decision = LSPPlanner(model=object()).plan(context(world(), goal_cell=goal))
    assert decision.target_xz == pytest.approx(centre(goal))
    assert decision.unknown_is_free is False
    assert "fallback" not in decision.info
    assert "known space" in decision.reason


def test_lsp_falls_back_without_a_reachable_frontier(stub):
    planner = LSPPlanner(model=object())
    decision = planner.plan(context(world(east_open=False, north_open=False)))
    assert decision.info["fallback"] == "none"
    assert decision.unknown_is_free is True
    assert decision.target_xz == pytest.approx(centre(GOAL_CELL))
    assert stub.calls == []
    assert planner.fallbacks == 1


def test_lsp_falls_back_when_frontiers_are_out_of_reach(stub):
    """An opening too narrow for the inflated robot: the frontier exists but is unreachable."""
    occupancy = world(east_open=False, north_open=False)
    occupancy[19, 22] = FREE  # a one-cell gap in the north wall
    planner = LSPPlanner(model=object())
    assert planner.estimate(context(occupancy))["mode"] == "none"
    assert planner.plan(context(occupancy)).info["fallback"] == "none"


def test_lsp_falls_back_on_nan_predictions(monkeypatch):
    monkeypatch.setattr(model_module, "predict_frontiers", StubPredictor(nan=True))
    decision = LSPPlanner(model=object()).plan(context(world()))
    assert decision.info["fallback"] == "nan"
    assert decision.unknown_is_free is True
    assert decision.target_xz == pytest.approx(centre(GOAL_CELL))


def test_known_map_planner_plans_on_the_ground_truth():
    from navkit.scene.mesh import GroundTruthMaps

    navigable = world() == FREE
    gt = GroundTruthMaps(GRID, world(), np.zeros(GRID.shape, np.uint8), navigable)
    planner = KnownMapPlanner()
    planner.reset(gt=gt)
    decision = planner.plan(context(np.zeros(GRID.shape, np.uint8)))
    assert decision.unknown_is_free is False
    assert decision.target_xz == pytest.approx(centre(GOAL_CELL))
    assert (decision.occupancy == np.where(navigable, FREE, OCCUPIED)).all()


def test_make_planner():
    assert isinstance(make_planner("optimistic"), OptimisticPlanner)
    assert isinstance(make_planner("known"), KnownMapPlanner)
    lsp = make_planner("lsp", model=object(), inflation_cells=3)
    assert isinstance(lsp, LSPPlanner) and lsp.inflation_cells == 3
    assert set(PLANNERS) == {"optimistic", "lsp", "known", "lsp-truth"}
    from navkit.cli.navigation import eval_command  # the CLI lists them without importing planners

    choice = next(p for p in eval_command.params if p.name == "planner").type.choices
    assert set(choice) == set(PLANNERS)
    assert isinstance(make_planner("lsp-truth"), LSPPlanner)  # no model: it reads the ground truth
    with pytest.raises(NavkitError, match="ground-truth"):
        make_planner("lsp-truth").reset(gt=None)
    with pytest.raises(NavkitError, match="needs a model"):
        make_planner("lsp")
    with pytest.raises(NavkitError, match="unknown planner"):
        make_planner("greedy")


# --------------------------------------------------------------------------- closed loop, small scene


@pytest.fixture(scope="module")
def scene_and_renderer(small_scene):
    from navkit.raycast import Renderer
    from navkit.scene.io import load_scene

    scene = load_scene(small_scene)
    return scene, Renderer(scene.mesh)


def test_known_map_planner_spl_near_one(scene_and_renderer):
    from navkit.closedloop import LoopOptions, run_episode
    from navkit.episode_sampling import sample_scene_episodes

    scene, renderer = scene_and_renderer
    episodes = sample_scene_episodes(scene.name, scene.gt.navigable, scene.gt.grid, scene.floor_y, n=3, seed=3,
                                     min_geodesic=2.0, max_geodesic=6.0)
    rows = [run_episode(scene, renderer, e, KnownMapPlanner(), LoopOptions(max_steps=150))[0] for e in episodes]
    assert all(r["success"] == 1.0 for r in rows), rows
    assert np.mean([r["spl"] for r in rows]) >= 0.9, rows
    assert all(r["collisions"] == 0 for r in rows), rows


def test_lsp_planner_reaches_goal_in_small_scene(scene_and_renderer, monkeypatch):
    """LSP in the loop, from dead-end room C back to A, with a stub that reads the goal channels
    the planner built (R_S = straight distance from the frontier to the goal, P_S 0.5)."""
    from navkit.closedloop import LoopOptions, run_episode

    def goal_aware(model, occupancy, semantic, goal_map, frontier_id_map, frontier_ids, **kwargs):
        rs = np.array([np.hypot(*goal_map[:, frontier_id_map == f].mean(axis=1)) for f in frontier_ids])
        return np.full(len(rs), 0.5), rs, np.full(len(rs), 2.0)

    monkeypatch.setattr(model_module, "predict_frontiers", goal_aware)
    scene, renderer = scene_and_renderer
    episode = {"episode_id": "lsp", "scene_id": "small", "start_position": [4.6, 0.0, 4.0],
               "start_rotation": [0.0, 0.0, 0.0, 1.0], "goals": [{"position": [1.5, 0.0, 1.5], "radius": 0.2}]}
    planner = LSPPlanner(model=object())
    row, record = run_episode(scene, renderer, episode, planner, LoopOptions(max_steps=150))
    assert row["success"] == 1.0, row
    assert row["spl"] > 0.8, row
    assert row["fallbacks"] == 0 == planner.fallbacks
    assert any(s is not None for s in record.subgoals)  # it did head for frontiers on the way


# --------------------------------------------------------------------------- frontier field cache


def _fresh_both_ways(frontiers, passable, resolution):
    """Every frontier's own field, read at every other frontier: M[i, j] from i's field."""
    from navkit.frontier_distances import coarse_passable

    coarse, cells = coarse_passable(passable, frontiers, 2)
    out = np.zeros((len(frontiers), len(frontiers)))
    for i in range(len(frontiers)):
        field = distance_field(coarse, cells[i], resolution=2 * resolution)
        out[i] = [field[c[:, 0], c[:, 1]].min() for c in cells]
    return out


def test_frontier_field_cache_reuses_fields_only_where_exact():
    """A square room split by a wall with a gap at the bottom; frontiers A (top left),
    B (top right), C (bottom left). Opening a shortcut through the wall near the top must
    shorten A-B; a change far from every path (an isolated patch) must march nothing."""
    from types import SimpleNamespace

    from navkit.frontier_distances import FrontierFieldCache, frontier_distances

    res = 0.05
    passable = np.zeros((64, 64), bool)
    passable[10:52, 10:52] = True
    passable[10:46, 30:32] = False  # the wall, open at rows 46..51
    frontiers = [SimpleNamespace(cells=np.array([[12, c] for c in range(12, 16)])),
                 SimpleNamespace(cells=np.array([[12, c] for c in range(46, 50)])),
                 SimpleNamespace(cells=np.array([[48, c] for c in range(12, 16)]))]

    def check(result, grid):
        both = _fresh_both_ways(frontiers, grid, res)
        for i in range(len(frontiers)):
            for j in range(len(frontiers)):
                if i != j:
                    assert result[i, j] == result[j, i]
                    assert np.isclose(result[i, j], both[i, j]) or np.isclose(result[i, j], both[j, i])

    cache = FrontierFieldCache()
    first = frontier_distances(frontiers, passable, resolution=res, cache=cache)
    check(first, passable)
    assert cache.marched == 2  # K - 1 fields
    assert first[0, 1] > 2.0  # round the wall's far end: about 2 x 1.8 m, not the 1.7 m straight line
    shortcut = passable.copy()
    shortcut[12:18, 30:32] = True
    second = frontier_distances(frontiers, shortcut, resolution=res, cache=cache)
    check(second, shortcut)
    assert second[0, 1] < 2.0 and second[0, 1] < first[0, 1] - 0.5
    far = shortcut.copy()
    far[56:60, 56:60] = True  # unreachable from every frontier
    marched = cache.marched
    third = frontier_distances(frontiers, far, resolution=res, cache=cache)
    assert cache.marched == marched  # every distance came from a kept field
    np.testing.assert_array_equal(third, second)
    # A room opens east, beyond every kept field's box, with a new frontier at its far side:
    # kept fields read it as unreached, and the distances are still those of fresh fields.
    grown = far.copy()
    grown[20:30, 52:64] = True
    frontiers.append(SimpleNamespace(cells=np.array([[r, 63] for r in range(22, 26)])))
    fourth = frontier_distances(frontiers, grown, resolution=res, cache=cache)
    check(fourth, grown)
    assert np.all(np.isfinite(fourth)) and fourth[0, 3] > 2.0



def _fine_distances(frontiers, passable, resolution):
    """Frontier-to-frontier distances with fields marched on the fine grid itself."""
    from navkit.frontier_distances import frontier_distances

    return frontier_distances(frontiers, passable, resolution=resolution, factor=1)


def test_coarse_fields_keep_a_one_cell_passage_open():
    """A frontier seen through a one-cell gap at an odd column (the pattern of an office episode):
    a coarse cell that needs all four fine cells passable cut it off (1e6 in the programme);
    the coarse distance must be finite and within a few coarse cells of the fine one."""
    from types import SimpleNamespace

    from navkit.frontier_distances import frontier_distances

    res = 0.05
    passable = np.zeros((40, 40), bool)
    passable[4:20, 4:36] = True  # the known room
    passable[20:23, 21] = True  # a one-cell passage through the wall below it, at an odd column
    passable[23, 20:23] = True  # the frontier cells beyond it
    frontiers = [SimpleNamespace(cells=np.array([[23, 20], [23, 21], [23, 22]])),
                 SimpleNamespace(cells=np.array([[5, c] for c in range(4, 8)]))]
    fine = _fine_distances(frontiers, passable, res)
    coarse = frontier_distances(frontiers, passable, resolution=res)
    assert np.isfinite(fine[0, 1]) and np.isfinite(coarse[0, 1])
    assert abs(coarse[0, 1] - fine[0, 1]) < 3 * 2 * res


@pytest.mark.parametrize("wall_col", [20, 21])
def test_coarse_fields_do_not_open_an_inflated_wall(wall_col):
    """A one-cell wall between two rooms, open only at the bottom, inflated by the planner's
    smallest allowed inflation (1 cell: a 3-cell band) at either column parity: the coarse
    distance from one top corner to the other must go round the wall's end, like the fine one."""
    from types import SimpleNamespace

    from navkit.grid import known_traversable
    from navkit.frontier_distances import frontier_distances

    res = 0.05
    occupancy = np.full((44, 44), OCCUPIED, np.uint8)
    occupancy[2:42, 2:42] = FREE
    occupancy[2:34, wall_col] = OCCUPIED  # open at rows 34..41
    passable = known_traversable(occupancy, 1)
    frontiers = [SimpleNamespace(cells=np.array([[4, c] for c in range(4, 8)])),
                 SimpleNamespace(cells=np.array([[4, c] for c in range(36, 40)]))]
    fine = _fine_distances(frontiers, passable, res)
    coarse = frontier_distances(frontiers, passable, resolution=res)
    round_the_end = 2 * (34 - 4) * res  # down to the opening and back up, at least
    assert fine[0, 1] > round_the_end and coarse[0, 1] > round_the_end
    assert abs(coarse[0, 1] - fine[0, 1]) < 0.1 * fine[0, 1]


def test_coarse_grid_keeps_every_fine_connection():
    """On random grids, any two cells connected through edges on the fine grid lie in one
    component of the coarse grid (brute force by component labelling)."""
    from scipy import ndimage

    from navkit.frontier_distances import coarse_passable

    rng = np.random.default_rng(4)
    for _ in range(30):
        fine = rng.random((31, 27)) < 0.55
        coarse, _ = coarse_passable(fine, [], 2)
        fine_labels, n = ndimage.label(fine)
        coarse_labels, _ = ndimage.label(coarse)
        rows, cols = np.nonzero(fine)
        for label in range(1, n + 1):
            members = fine_labels[rows, cols] == label
            assert len(set(coarse_labels[rows[members] // 2, cols[members] // 2].tolist())) == 1



def test_robot_distances_agree_with_a_fine_field():
    """Robot on one side of a wall open at its end, frontiers near and beyond it: the coarse
    robot-to-frontier distances match a fine field's to within a coarse cell or two."""
    from types import SimpleNamespace

    from navkit.frontier_distances import robot_distances

    res = 0.05
    passable = np.zeros((50, 50), bool)
    passable[5:45, 5:45] = True
    passable[5:38, 24:27] = False  # a wall as the planner inflates it (3 cells), open at rows 38..44
    robot = (10, 10)
    frontiers = [SimpleNamespace(cells=np.array([[5, c] for c in range(12, 16)])),
                 SimpleNamespace(cells=np.array([[8, c] for c in range(40, 44)])),
                 SimpleNamespace(cells=np.array([[r, 44] for r in range(30, 34)]))]
    fine_field = distance_field(passable, np.array([robot]), resolution=res)
    fine = np.array([fine_field[f.cells[:, 0], f.cells[:, 1]].min() for f in frontiers])
    coarse = robot_distances(frontiers, passable, robot, resolution=res)
    assert fine[1] > 2 * (38 - 10) * res  # round the wall's end
    np.testing.assert_allclose(coarse, fine, atol=2 * 2 * res)


def test_near_changes_equal_a_whole_grid_dilation():
    """The cache's reuse limit looks within two cells of every change; the windowed dilation
    must mark exactly the cells a 5 x 5 dilation of the whole grid marks."""
    from scipy import ndimage

    from navkit.frontier_distances import _near_changes

    rng = np.random.default_rng(1)
    for _ in range(100):
        old = rng.random((40, 37)) < 0.5
        new = old.copy()
        for _ in range(rng.integers(0, 6)):
            r, c = rng.integers(0, 40), rng.integers(0, 37)
            new[r, c] = ~new[r, c]
        got = _near_changes(old, new)
        if not (old != new).any():
            assert got is None
            continue
        mask = np.zeros(old.shape, bool)
        mask[got[0]] = got[1]
        np.testing.assert_array_equal(mask, ndimage.binary_dilation(old != new, structure=np.ones((5, 5), bool)))

def test_lsp_planner_refuses_no_inflation():
    with pytest.raises(NavkitError, match="inflation_cells >= 1"):
        LSPPlanner(model=object(), inflation_cells=0)

def test_lsp_truth_predicts_the_labels_and_reaches_the_goal(scene_and_renderer):
    """From dead-end room C back to A: at every decision the ground-truth planner's P_S is 0 or
    1 and the episode succeeds."""
    from navkit.closedloop import LoopOptions, run_episode

    scene, renderer = scene_and_renderer
    planner = make_planner("lsp-truth")
    seen = []
    original = planner.predict

    def recording(context, frontiers, goal_map, frontier_set, ids):
        ps, rs, re = original(context, frontiers, goal_map, frontier_set, ids)
        seen.append(ps)
        return ps, rs, re

    planner.predict = recording
    episode = {"episode_id": "truth", "scene_id": "small", "start_position": [4.6, 0.0, 4.0],
               "start_rotation": [0.0, 0.0, 0.0, 1.0], "goals": [{"position": [1.5, 0.0, 1.5], "radius": 0.2}]}
    row, record = run_episode(scene, renderer, episode, planner, LoopOptions(max_steps=150, initial_scan=True))
    assert row["success"] == 1.0 and row["spl"] > 0.8, row
    assert seen and all(set(np.unique(ps)) <= {0.0, 1.0} for ps in seen)
    assert any((ps == 1.0).any() for ps in seen)  # a frontier towards A was known to lead there


def test_goal_window_connectivity_agrees_with_the_robot_field():
    # The planner decides "goal reachable" by this test alone (the field is marched only for a report);
    # on random grids this must say exactly where the field would be finite near the goal.
    from navkit.geodesic import distance_field
    from navkit.frontier_distances import near_value, window_connected

    rng = np.random.default_rng(4)
    agree = {True: 0, False: 0}
    for trial in range(300):
        mask = rng.random((24, 30)) < rng.uniform(0.45, 0.75)
        start = (int(rng.integers(24)), int(rng.integers(30)))
        mask[start] = True
        target = (int(rng.integers(-8, 30)), int(rng.integers(-8, 36)))  # sometimes far off the grid
        field = distance_field(mask, np.array([start]), resolution=0.05)
        expected = bool(np.isfinite(near_value(field, target, radius=2)))
        assert window_connected(mask, start, target, radius=2) == expected, (trial, start, target)
        agree[expected] += 1
    assert min(agree.values()) > 30  # both outcomes occur often
    # A goal far off the grid is never near any cell (a window must not wrap round).
    open_grid = np.ones((10, 10), bool)
    field = distance_field(open_grid, np.array([(5, 5)]), resolution=0.05)
    for far in [(-4, 5), (-10, 5), (5, -6), (14, 5)]:
        assert not window_connected(open_grid, (5, 5), far, radius=2)
        assert near_value(field, far, radius=2) == float("inf")


def _reaches(occupancy, target_xz, *, unknown_is_free=False):
    """Whether the local planner from the robot finds a path to ``target_xz``."""
    local = LocalPlanner(resolution=GRID.resolution)
    local.act(occupancy, GRID, context(occupancy).position, 0.0, target_xz, unknown_is_free=unknown_is_free)
    return local.last_plan.status == "path"


def test_lsp_heads_for_the_reached_end_of_a_frontier_whose_subgoal_it_cannot_reach(stub):
    """Beyond the north opening a streak of floor seen far off runs away diagonally (cells
    (18 - k, 17 - k), corner to corner): one frontier with the opening, whose subgoal lies on
    the streak, where no path over cell edges through known space goes. LSP heads for the
    frontier cell the robot does reach that lies nearest the subgoal (gen-office-0063 #167
    turned in place for 400 steps at such a subgoal)."""
    from navkit.frontiers import entry_cell, free_component

    occupancy = world(east_open=False)
    for k in range(15):
        occupancy[18 - k, 17 - k] = FREE
    planner = LSPPlanner(model=object())
    ctx = context(occupancy)
    result = planner.estimate(ctx)
    (chosen,) = result["frontiers"]
    cells = set(map(tuple, chosen.cells))
    assert {(18 - k, 17 - k) for k in range(15)} <= cells
    assert not _reaches(occupancy, centre(chosen.subgoal_cell))  # the old target
    decision = planner.plan(ctx)
    target = tuple(int(v) for v in GRID.world_to_cell(*decision.target_xz))
    assert decision.info["entry"] is True and decision.unknown_is_free is False
    assert target in cells and _reaches(occupancy, decision.target_xz)
    # Among the frontier's cells the robot reaches through known free space, it is the one
    # nearest the subgoal (brute force over the cells the local planner gets to).
    own = free_component(occupancy, ROBOT_CELL)
    reached = [c for c in cells if own[c] and _reaches(occupancy, centre(c))]
    sub = np.asarray(chosen.subgoal_cell)
    best = min(((np.asarray(c) - sub) ** 2).sum() for c in reached)
    assert ((np.asarray(target) - sub) ** 2).sum() == best
    assert entry_cell(chosen, own) == target


def test_lsp_crosses_unknown_cells_to_a_frontier_reached_only_over_them(monkeypatch):
    """The north opening is seen as a one-cell strip of unknown (row 19) with floor beyond it
    (row 18): the frontier there is within the reach of the room, over that strip, yet no cell
    of it joins the room through known free space. Heading for it, the local planner is let
    through unknown cells; kept to known space it would find no path."""
    occupancy = world(east_open=False, north_open=False)
    occupancy[19, NORTH_COLS] = UNKNOWN
    occupancy[18, NORTH_COLS] = FREE
    far_props, near_props = dict(ps=0.99, rs=1.0, re=1.0), dict(ps=0.01, rs=50.0, re=50.0)

    def predictor(model, occ, semantic, goal_map, id_map, ids, **kwargs):
        """Favours the frontier on row 18 over the nearer room edge below the strip."""
        props = [far_props if np.argwhere(id_map == i)[:, 0].mean() < 18.5 else near_props for i in ids]
        return tuple(np.array([p[name] for p in props], float) for name in ("ps", "rs", "re"))

    monkeypatch.setattr(model_module, "predict_frontiers", predictor)
    planner = LSPPlanner(model=object())
    result = planner.estimate(context(occupancy))
    far = [f for f in result["frontiers"] if (np.asarray(f.cells)[:, 0] == 18).all()]
    assert len(far) == 1 and len(result["frontiers"]) > 1
    decision = planner.plan(context(occupancy))
    assert GRID.world_to_cell(*decision.target_xz) == far[0].subgoal_cell
    assert decision.unknown_is_free is True
    assert not _reaches(occupancy, decision.target_xz)
    assert _reaches(occupancy, decision.target_xz, unknown_is_free=True)


@pytest.mark.parametrize("truth", [("ps",), ("rs", "re")])
def test_lsp_truth_with_some_estimates_from_the_model(scene_and_renderer, monkeypatch, truth):
    """The named estimates are the labeller's (where it has one), the others the model's."""
    from navkit.closedloop import LoopOptions, run_episode
    from navkit.labels import beyond_known
    from navkit.planners import TruthLSPPlanner

    model_values = {"ps": 0.3, "rs": 7.25, "re": 3.5}  # values the labeller never gives

    def constant(model, occupancy, semantic, goal_map, frontier_id_map, frontier_ids, **kwargs):
        n = len(frontier_ids)
        return tuple(np.full(n, model_values[head]) for head in ("ps", "rs", "re"))

    monkeypatch.setattr(model_module, "predict_frontiers", constant)
    scene, renderer = scene_and_renderer
    planner = make_planner("lsp-truth", model=object(), truth=truth)
    full = TruthLSPPlanner()
    full.reset(gt=scene.gt)
    seen = []
    original = planner.predict

    def recording(context, frontiers, goal_map, frontier_set, ids):
        got = original(context, frontiers, goal_map, frontier_set, ids)
        labels = full._labeller.label(context.occupancy != 0, frontiers,
                                      tuple(int(v) for v in context.grid.world_to_cell(*context.goal_xz)),
                                      only_reachable=False,
                                      beyond=beyond_known(context.occupancy, frontier_set.reach_mask))
        seen.append((got, labels))
        return got

    planner.predict = recording
    episode = {"episode_id": "part", "scene_id": "small", "start_position": [4.6, 0.0, 4.0],
               "start_rotation": [0.0, 0.0, 0.0, 1.0], "goals": [{"position": [1.5, 0.0, 1.5], "radius": 0.2}]}
    row, _ = run_episode(scene, renderer, episode, planner, LoopOptions(max_steps=150, initial_scan=True))
    assert row["success"] == 1.0 and seen
    for (ps, rs, re), labels in seen:
        true = {"ps": labels.ps, "rs": labels.rs, "re": labels.re}
        for head, got in (("ps", ps), ("rs", rs), ("re", re)):
            if head in truth:
                has = np.isfinite(true[head])
                np.testing.assert_array_equal(got[has], true[head][has])
                assert np.all(got[~has] == model_values[head])
            else:
                assert np.all(got == model_values[head])
    # Both kinds of frontier turned up, so each branch above was checked.
    assert any((labels.ps == 1).any() for _, labels in seen) and any((labels.ps == 0).any() for _, labels in seen)


def test_lsp_truth_needs_a_model_for_the_estimates_it_does_not_take_true():
    with pytest.raises(NavkitError, match="pass model model.pt"):
        make_planner("lsp-truth", truth=("ps",))
    with pytest.raises(NavkitError, match="truth must name some of ps, rs, re"):
        make_planner("lsp-truth", model=object(), truth=("pq",))
    assert make_planner("lsp-truth", truth=("re", "ps", "rs")).truth == ("ps", "rs", "re")


def test_lsp_truth_counts_floor_seen_beyond_unknown_cells_as_a_way_to_the_goal():
    """East of the room's opening the map has seen a stretch of corridor floor past unknown
    cells; the corridor goes on, unknown, to the goal. The ground truth says the east
    frontier leads there, the closed north room does not."""
    from types import SimpleNamespace

    from navkit.planners import TruthLSPPlanner

    occupancy = world()
    occupancy[EAST_ROWS, 51:61] = FREE                     # seen beyond cols 42..50 (unknown)
    gt_free = occupancy == FREE
    gt_free[EAST_ROWS, 41:96] = True                       # the corridor on to the goal
    gt_free[8:19, 12:34] = True                            # a closed room north
    gt_free[19, NORTH_COLS] = True
    planner = TruthLSPPlanner()
    planner.reset(gt=SimpleNamespace(navigable=gt_free, occupancy=np.where(gt_free, FREE, OCCUPIED), grid=GRID))
    result = planner.estimate(context(occupancy))
    assert result["mode"] == "frontier"
    east = [k for k, f in enumerate(result["frontiers"]) if any(in_east_opening(c) for c in f.cells)]
    north = [k for k, f in enumerate(result["frontiers"]) if any(in_north_opening(c) for c in f.cells)]
    assert len(east) == 1 and len(north) == 1
    assert result["ps"][east[0]] == 1.0 and result["ps"][north[0]] == 0.0
    # Out of the opening (col 41), through the corridor to the goal at col 90.
    assert result["rs"][east[0]] == pytest.approx((90 - 41) * GRID.resolution, abs=0.1)
    assert in_east_opening(planner.target_cell(result)[0])


def test_large_map_estimates_from_crops_equal_whole_map_ones():
    """On a map of more than CROP_CELLS cells the network runs on a crop around the frontiers
    that need it (their receptive field around them, corners on the network's stride), and
    an estimate is kept while nothing within that field changes: both give what a pass over
    the whole map gives (to float rounding)."""
    import torch

    from navkit.frontiers import extract_frontiers
    from navkit.model_inputs import goal_offset_map
    from navkit.model import FrontierUNet, ModelConfig
    from navkit.model_inputs import predict_frontiers
    from navkit.prediction_cache import CROP_CELLS, receptive_radius

    torch.manual_seed(0)
    model = FrontierUNet(ModelConfig()).eval()
    grid = GridSpec(0.0, 0.0, 0.05, 700, 1100)
    assert grid.rows * grid.cols > CROP_CELLS
    rng = np.random.default_rng(0)
    occupancy = np.zeros(grid.shape, np.uint8)
    semantic = np.zeros(grid.shape, np.uint8)
    occupancy[100:620, 80:180] = FREE          # a long hall, seen
    occupancy[100:140, 180:600] = FREE         # and a corridor off it
    occupancy[300:310, 80:180] = OCCUPIED      # a wall across the hall with a gap
    occupancy[300:310, 120:140] = FREE
    semantic[occupancy == FREE] = 2
    semantic[occupancy == OCCUPIED] = 1
    noise = rng.random(grid.shape) < 0.002
    occupancy[noise & (occupancy == FREE)] = OCCUPIED
    goal = (30.0, 5.0)

    def step(planner, occupancy):
        x, z = grid.cell_centre(200, 130)
        context = PlanningContext(occupancy, semantic, grid, np.array([x, 0.0, z]), 0.0, goal, 0)
        fs = extract_frontiers(occupancy, robot_cell=(200, 130), min_size=3)
        frontiers = [f for f in fs.frontiers if f.reachable]
        goal_map = goal_offset_map(frontiers, goal, grid)
        ids = [f.id for f in frontiers]
        got = planner.predict(context, frontiers, goal_map, fs, ids)
        want = predict_frontiers(model, occupancy, semantic, goal_map, fs.id_map, ids, resolution=0.05)
        for a, b in zip(got, want):
            np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-4)
        return len(frontiers)

    planner = LSPPlanner(model)
    k = step(planner, occupancy)
    assert k >= 3 and planner.predictions.predicted == k and planner.predictions.reused == 0
    # The first step runs the encoder over the whole map (once an episode) and the decoder on
    # boxes round the frontiers.
    assert planner.predictions.unet is not None
    first = planner.predictions.cells
    # The far end of the corridor is seen further: frontiers more than the receptive field from
    # that change keep their estimates; the others are computed afresh, for less work than the
    # first step's (the encoder near the change, the decoder near the frontiers that need it).
    assert receptive_radius(model.config) * 4 * 0.05 < 10.5
    seen = occupancy.copy()
    seen[100:140, 600:640] = FREE
    before = planner.predictions.predicted
    step(planner, seen)
    assert planner.predictions.reused >= 1
    assert planner.predictions.predicted > before
    assert planner.predictions.cells - first < first
    # A step with nothing changed runs no network and reuses every estimate.
    cells, predicted = planner.predictions.cells, planner.predictions.predicted
    step(planner, seen)
    assert planner.predictions.cells == cells and planner.predictions.predicted == predicted

    # With test-time symmetries the estimates come from receptive crops (the kept encoder holds
    # one plain pass), and equal a whole-map pass's too.
    model.symmetries = 4
    try:
        planner = LSPPlanner(model)
        step(planner, occupancy)
        step(planner, seen)
        assert planner.predictions.unet is None and planner.predictions.reused >= 1
    finally:
        model.symmetries = 1


def test_estimate_once_keeps_each_frontier_estimate_while_its_cells_stay_the_same():
    """With estimate_once the network estimates a frontier when it appears and keeps that
    estimate while the frontier's cells stay the same, even where a whole-map pass would now
    say otherwise (the map near it changed); a frontier whose cells changed is estimated afresh,
    as a whole-map pass gives it, and a step with no such frontier runs no network. On a map
    below CROP_CELLS too."""
    import torch

    from navkit.frontiers import extract_frontiers
    from navkit.model import FrontierUNet, ModelConfig
    from navkit.model_inputs import goal_offset_map, predict_frontiers
    from navkit.prediction_cache import CROP_CELLS

    torch.manual_seed(0)
    model = FrontierUNet(ModelConfig()).eval()
    grid = GridSpec(0.0, 0.0, 0.05, 240, 400)
    assert grid.rows * grid.cols < CROP_CELLS
    occupancy = np.zeros(grid.shape, np.uint8)
    semantic = np.zeros(grid.shape, np.uint8)
    occupancy[38:202, 38:102] = OCCUPIED       # a walled hall with a door north and south,
    occupancy[40:200, 40:100] = FREE
    occupancy[38:40, 60:75] = FREE
    occupancy[200:202, 60:75] = FREE
    occupancy[98:132, 100:300] = OCCUPIED      # and a corridor east, seen to col 300
    occupancy[100:130, 100:300] = FREE
    semantic[occupancy == FREE] = 2
    semantic[occupancy == OCCUPIED] = 1
    goal = (18.0, 6.0)
    robot = (115, 150)

    def state(occupancy):
        x, z = grid.cell_centre(*robot)
        context = PlanningContext(occupancy, semantic, grid, np.array([x, 0.0, z]), 0.0, goal, 0)
        fs = extract_frontiers(occupancy, robot_cell=robot, min_size=3)
        frontiers = [f for f in fs.frontiers if f.reachable]
        goal_map = goal_offset_map(frontiers, goal, grid)
        ids = [f.id for f in frontiers]
        whole = np.stack(predict_frontiers(model, occupancy, semantic, goal_map, fs.id_map, ids, resolution=0.05))
        return context, frontiers, goal_map, fs, ids, whole

    def key(frontier):
        return np.asarray(frontier.cells).tobytes()

    planner = LSPPlanner(model, estimate_once=True)
    context, frontiers, goal_map, fs, ids, whole = state(occupancy)
    first = np.stack(planner.predict(context, frontiers, goal_map, fs, ids))
    np.testing.assert_allclose(first, whole, rtol=1e-4, atol=1e-4)  # the crop holds their whole view
    assert len(frontiers) == 3 and planner.predictions.predicted == 3
    before = {key(f): first[:, k] for k, f in enumerate(frontiers)}

    # Shelves fill the hall, ten cells from any unknown one: no frontier's cells change, but the
    # network's view does. The estimates stay those of the first step; the network does not run.
    pillars = occupancy.copy()
    pillars[50:190, 50:90] = OCCUPIED
    pillars[50:190, 50:90:6] = FREE
    context, frontiers2, goal_map, fs, ids, whole = state(pillars)
    assert sorted(map(key, frontiers2)) == sorted(before)
    calls = planner.predictions.predicted
    kept = np.stack(planner.predict(context, frontiers2, goal_map, fs, ids))
    assert planner.predictions.predicted == calls
    np.testing.assert_array_equal(kept, np.stack([before[key(f)] for f in frontiers2], axis=1))
    assert np.abs(kept - whole).max() > 1e-3  # what the exact planner would have said differs
    assert np.abs(np.stack(LSPPlanner(model).predict(context, frontiers2, goal_map, fs, ids)) - whole).max() < 1e-4

    # The corridor is seen further east: its end's frontier is new and estimated as a whole-map
    # pass does; the others keep their first estimates.
    further = pillars.copy()
    further[98:132, 300:320] = OCCUPIED
    further[100:130, 300:320] = FREE
    context, frontiers3, goal_map, fs, ids, whole = state(further)
    got = np.stack(planner.predict(context, frontiers3, goal_map, fs, ids))
    new = [k for k, f in enumerate(frontiers3) if key(f) not in before]
    old = [k for k, f in enumerate(frontiers3) if key(f) in before]
    assert len(new) == 1 and old
    assert np.asarray(frontiers3[new[0]].cells)[:, 1].min() >= 310
    np.testing.assert_allclose(got[:, new], whole[:, new], rtol=1e-4, atol=1e-4)
    np.testing.assert_array_equal(got[:, old], np.stack([before[key(frontiers3[k])] for k in old], axis=1))
    assert planner.predictions.predicted == calls + 1


# --------------------------------------------------------------------------- P_S noise


def _noise_context(goal_xz=(3.0, -4.0), position=(0.0, 0.0, 0.0), size=200.0, resolution=0.5):
    from navkit.grid import GridSpec
    from navkit.planners import PlanningContext

    grid = GridSpec.from_bounds(-size / 2, -size / 2, size / 2, size / 2, resolution=resolution)
    empty = np.zeros(grid.shape, np.uint8)
    return PlanningContext(occupancy=empty, semantic=empty, grid=grid, position=np.array(position, float), yaw=0.0,
                           goal_xz=goal_xz)


def test_ps_noise_field_has_unit_variance_and_its_correlation_length():
    """Over a 200 m floor, the field's values have mean about 0 and spread about 1; points 0.25 m
    apart agree (correlation above 0.95), points 30 m apart do not (below 0.15 in size)."""
    from navkit.planners import PSNoise

    rng = np.random.default_rng(0)
    values, near, far = [], [], []
    for k in range(4):
        noise = PSNoise(2.0, length=5.0)
        context = _noise_context(goal_xz=(float(k), 1.0))
        points = rng.uniform(-80, 80, size=(4000, 2))
        base = noise.field(context, points)
        values.append(base)
        angle = rng.uniform(0, 2 * np.pi, size=len(points))
        step = np.stack([np.cos(angle), np.sin(angle)], axis=1)
        near.append(np.stack([base, noise.field(context, points + 0.25 * step)]))
        far.append(np.stack([base, noise.field(context, np.clip(points + 30 * step, -99, 99))]))
    values = np.concatenate(values)
    assert abs(values.mean()) < 0.15 and 0.85 < values.std() < 1.15
    assert np.corrcoef(np.concatenate(near, axis=1))[0, 1] > 0.95
    assert abs(np.corrcoef(np.concatenate(far, axis=1))[0, 1]) < 0.15


def test_ps_noise_shifts_the_logit_by_sigma_times_the_field_and_is_fixed_per_episode():
    from navkit.frontiers import Frontier
    from navkit.planners import PSNoise

    context = _noise_context()
    cells = [(10, 20), (200, 210), (390, 5)]
    frontiers = [Frontier(id=k + 1, cells=np.array([c]), size=1, subgoal_cell=c, reachable=True)
                 for k, c in enumerate(cells)]
    noise = PSNoise(3.0)
    ps = np.array([1.0, 0.0, 0.5])
    got = noise.apply(ps, frontiers, context)
    xz = np.array([context.grid.cell_centre(*c) for c in cells])
    f = noise.field(context, xz)
    clipped = np.array([0.99, 0.01, 0.5])
    expected = 1 / (1 + np.exp(-(np.log(clipped / (1 - clipped)) + 3.0 * f)))
    np.testing.assert_allclose(got, expected)
    assert np.all(np.abs(f) > 0)
    # The same episode gets the same field, step after step (the robot has moved, the field stays) ...
    moved = _noise_context(position=(5.0, 0.0, 5.0))
    np.testing.assert_allclose(noise.apply(ps, frontiers, moved), got)
    # ... and a new episode (after reset) another one.
    noise.reset()
    assert not np.allclose(noise.apply(ps, frontiers, _noise_context(goal_xz=(-7.0, 2.0))), got)


def test_ps_noise_makes_a_true_one_wrong_as_often_as_the_normal_tail_says():
    """sigma 3: a true P_S of 1 reads below 1/2 where the field is below -logit(0.99) / 3, on
    Phi(-1.53) = 6.3 % of the floor (averaged over eight episodes' fields)."""
    from scipy.stats import norm

    from navkit.planners import PSNoise

    rng = np.random.default_rng(1)
    wrong = []
    for k in range(8):
        noise = PSNoise(3.0)
        context = _noise_context(goal_xz=(float(k), -2.0))
        f = noise.field(context, rng.uniform(-90, 90, size=(5000, 2)))
        p = 1 / (1 + np.exp(-(np.log(0.99 / 0.01) + 3.0 * f)))
        wrong.append((p < 0.5).mean())
    assert abs(np.mean(wrong) - norm.cdf(-np.log(99) / 3)) < 0.025


def test_ps_noise_bad_values_are_refused():
    from navkit.planners import PSNoise

    with pytest.raises(NavkitError, match="sigma >= 0 and length > 0"):
        PSNoise(-1.0)
    with pytest.raises(NavkitError, match="sigma >= 0 and length > 0"):
        PSNoise(1.0, length=0.0)
    assert LSPPlanner(model=object()).noise is None
    assert LSPPlanner(model=object(), ps_noise=1.5).noise.sigma == 1.5


# --------------------------------------------------------------------------- the detour bound


def test_max_detour_keeps_lsp_near_the_optimistic_route(stub, monkeypatch):
    """In the two-frontier world LSP takes the north corridor, whose optimistic route (known
    distance to the frontier plus straight line to the goal, computed here from the cells) is
    10 to 40 % longer than the east room's. A bound below that ratio sends it east, the way
    optimism goes; one above it leaves its choice alone."""
    import navkit.planners as planners

    monkeypatch.setattr(planners, "DETOUR_SLACK_M", 0.0)
    occupancy = world()
    passable = occupancy == FREE
    from_robot = distance_field(passable | (occupancy == UNKNOWN), np.array([ROBOT_CELL]),
                                resolution=GRID.resolution)
    gx, gz = centre(GOAL_CELL)

    def route(in_opening, cells):
        cells = np.array([c for c in cells if in_opening(c)])
        x, z = GRID.cell_centre(cells[:, 0], cells[:, 1])
        return (from_robot[tuple(cells.T)] + np.hypot(x - gx, z - gz)).min()

    east = route(in_east_opening, [(r, c) for r in range(60) for c in range(40, 43)])
    north = route(in_north_opening, [(r, c) for r in range(18, 21) for c in range(100)])
    assert 1.1 < north / east < 1.4, (north, east)
    for bound, goes_north in ((0.05, False), (0.6, True), (None, True)):
        decision = LSPPlanner(model=object(), max_detour=bound).plan(context(occupancy))
        chosen = GRID.world_to_cell(*decision.subgoal_xz)
        assert (in_north_opening(chosen) if goes_north else in_east_opening(chosen)), (bound, chosen)
    # The bounded search is still the expected-cost one: its cost is the east-first ordering's.
    bounded = LSPPlanner(model=object(), max_detour=0.05).estimate(context(occupancy), report=True)
    first = bounded["ordering"][0]
    assert in_east_opening(bounded["frontiers"][first].subgoal_cell)
    assert bounded["cost"] == pytest.approx(bounded["q"][first])
    with pytest.raises(NavkitError, match="max_detour must be >= 0"):
        LSPPlanner(model=object(), max_detour=-0.5)


# --------------------------------------------------------------------------- the travel budget


def test_travel_budget_turns_lsp_optimistic_for_the_rest_of_the_episode(stub):
    """Goal 65 cells (3.25 m) from the robot, budget 1.5 times that (4.875 m). The robot shuttles
    0.5 m between two cells of the room: nine legs (4.5 m) leave LSP heading for the north
    corridor, the tenth (5.0 m) spends the budget and from then on LSP heads for the goal over
    unknown space as optimism does, even standing still; a new episode starts a new budget."""
    occupancy = world()
    here, there = centre(ROBOT_CELL), centre((30, 35))
    assert np.hypot(here[0] - there[0], here[1] - there[1]) == pytest.approx(0.5)

    def at(xz):
        return PlanningContext(occupancy=occupancy, semantic=np.zeros(GRID.shape, np.uint8), grid=GRID,
                               position=np.array([xz[0], 0.0, xz[1]]), yaw=0.0, goal_xz=centre(GOAL_CELL))

    planner = LSPPlanner(model=object(), fallback_after=1.5)
    planner.reset()
    goal = centre(GOAL_CELL)
    for leg in range(10):
        decision = planner.plan(at(here if leg % 2 == 0 else there))
        assert "fallback" not in decision.info and decision.subgoal_xz is not None, leg
        assert in_north_opening(GRID.world_to_cell(*decision.subgoal_xz)), leg
    assert planner._travel.travelled == pytest.approx(4.5) and planner._travel.budget == pytest.approx(4.875)
    for xz in (here, here):  # the tenth leg, then standing still: the budget stays spent
        decision = planner.plan(at(xz))
        assert decision.info["fallback"] == "budget" and decision.unknown_is_free
        assert decision.target_xz == pytest.approx(goal) and decision.subgoal_xz is None
    planner.reset()
    assert "fallback" not in planner.plan(at(here)).info
    assert LSPPlanner(model=object())._travel is None
    with pytest.raises(NavkitError, match="fallback_after must be >= 1"):
        LSPPlanner(model=object(), fallback_after=0.5)


# --------------------------------------------------------------------------- the R_E cap


def test_ps_bias_shifts_each_logit_and_the_ordering_follows_eq1(stub, monkeypatch):
    """The room reads P_S 0.3, R_S 9 m and R_E 2 m, the corridor P_S 0.6, R_S 6 m and R_E 60 m:
    unshifted, a failed corridor costs so much that the room comes first. A P_S logit shift of
    b gives p / (p + (1 - p) e^-b) (0 and 1 clipped to 1e-6 and 1 - 1e-6 first), and the ordering
    is the brute-force best of Eq. 1 with those P_S: raised far enough, failures weigh little
    and the corridor, the shorter way on, comes first, as optimism would choose; lowered, the
    room stays first."""
    monkeypatch.setitem(globals(), "ROOM", dict(ps=0.3, rs=9.0, re=2.0))
    monkeypatch.setitem(globals(), "CORRIDOR", dict(ps=0.6, rs=6.0, re=60.0))
    firsts = {}
    for bias in (None, -2.0, 4.0):
        result = LSPPlanner(model=object(), ps_bias=bias).estimate(context(world()), report=True)
        kinds = ["room" if in_east_opening(f.subgoal_cell) else "corridor" for f in result["frontiers"]]
        props = [dict(globals()["ROOM" if k == "room" else "CORRIDOR"]) for k in kinds]
        for p in props:
            if bias is not None:
                p["ps"] = p["ps"] / (p["ps"] + (1 - p["ps"]) * np.exp(-bias))
        assert result["ps"] == pytest.approx([p["ps"] for p in props])
        costs = {order: expected_cost(order, result["robot_to"], result["between"], props)
                 for order in ((0, 1), (1, 0))}
        best = min(costs, key=costs.get)
        assert tuple(result["ordering"]) == best
        assert result["cost"] == pytest.approx(costs[best])
        firsts[bias] = kinds[best[0]]
    assert firsts == {None: "room", -2.0: "room", 4.0: "corridor"}
    # A P_S of 0 reads 1e-6 before the shift: e^2 / (999999 + e^2) with a shift of 2.
    monkeypatch.setitem(globals(), "ROOM", dict(ps=0.0, rs=3.0, re=0.5))
    result = LSPPlanner(model=object(), ps_bias=2.0).estimate(context(world()))
    room = [k for k, f in enumerate(result["frontiers"]) if in_east_opening(f.subgoal_cell)]
    assert result["ps"][room[0]] == pytest.approx(np.exp(2) / (999999 + np.exp(2)), rel=1e-6)
    with pytest.raises(NavkitError, match="ps_bias must be a finite"):
        LSPPlanner(model=object(), ps_bias=float("inf"))
    assert LSPPlanner(model=object()).ps_bias is None


def test_max_re_caps_the_exploration_cost_and_changes_the_ordering_as_eq1_says(stub, monkeypatch):
    """The corridor reads P_S 0.6 and R_E 60 m (a dead-end wing toured in full), the room P_S 0.3
    and R_E 2 m. Uncapped, a failed corridor costs so much that the room comes first; capped at
    3 m, the corridor does. Both orderings are the brute-force best of Eq. 1 over the planner's
    own distances, with the capped R_E. With P_S 1 or 0 no cap moves the frontier that leads to
    the goal from first place (the claim of the planner's docstring)."""
    monkeypatch.setitem(globals(), "ROOM", dict(ps=0.3, rs=3.0, re=2.0))
    monkeypatch.setitem(globals(), "CORRIDOR", dict(ps=0.6, rs=6.0, re=60.0))
    for cap, first in ((None, "room"), (3.0, "corridor"), (100.0, "room")):
        result = LSPPlanner(model=object(), max_re=cap).estimate(context(world()), report=True)
        kinds = ["room" if in_east_opening(f.subgoal_cell) else "corridor" for f in result["frontiers"]]
        props = [dict(globals()["ROOM" if k == "room" else "CORRIDOR"]) for k in kinds]
        for p in props:
            p["re"] = p["re"] if cap is None else min(p["re"], cap)
        assert result["re"] == pytest.approx([p["re"] for p in props])
        costs = {order: expected_cost(order, result["robot_to"], result["between"], props)
                 for order in ((0, 1), (1, 0))}
        best = min(costs, key=costs.get)
        assert kinds[best[0]] == first, (cap, costs)
        assert tuple(result["ordering"]) == best
        assert result["cost"] == pytest.approx(costs[best])
    # True estimates (P_S 1 or 0): the frontier that leads to the goal comes first whatever the cap.
    monkeypatch.setitem(globals(), "ROOM", dict(ps=0.0, rs=3.0, re=0.5))
    monkeypatch.setitem(globals(), "CORRIDOR", dict(ps=1.0, rs=6.0, re=60.0))
    for cap in (None, 0.0, 3.0):
        result = LSPPlanner(model=object(), max_re=cap).estimate(context(world()))
        assert in_north_opening(result["frontiers"][result["ordering"][0]].subgoal_cell), cap
    with pytest.raises(NavkitError, match="max_re must be >= 0"):
        LSPPlanner(model=object(), max_re=-1.0)
    assert LSPPlanner(model=object()).max_re is None


# --------------------------------------------------------------------------- a decision every N steps


def test_replan_every_keeps_a_frontier_decision_between_decisions(monkeypatch):
    """With ``replan_every=3`` a decision is made on steps 0, 3, 6; the two steps after each keep
    its target without estimating anything, though the estimates have changed meanwhile (from
    step 1 on the room reads as the way to the goal, and step 3's decision heads for it, as a
    fresh planner does)."""
    predictor = StubPredictor()
    swapped = {"on": False}

    def predict(model, occupancy, semantic, goal_map, frontier_id_map, frontier_ids, **kwargs):
        ps, rs, re = predictor(model, occupancy, semantic, goal_map, frontier_id_map, frontier_ids)
        return (1 - ps, rs, re) if swapped["on"] else (ps, rs, re)

    monkeypatch.setattr(model_module, "predict_frontiers", predict)
    planner = LSPPlanner(model=object(), replan_every=3)
    planner.reset()
    targets, calls = [], []
    for step in range(7):
        swapped["on"] = step >= 1
        ctx = context(world())
        ctx.step = step
        decision = planner.plan(ctx)
        targets.append(GRID.world_to_cell(*decision.target_xz))
        calls.append(len(predictor.calls))
        assert decision.info.get("held", False) == (step % 3 != 0), step
    assert calls == [1, 1, 1, 2, 2, 2, 3]  # the network ran on the deciding steps only
    assert all(in_north_opening(cell) for cell in targets[:3]), targets
    fresh = LSPPlanner(model=object()).plan(context(world()))
    east = GRID.world_to_cell(*fresh.target_xz)
    assert in_east_opening(east)
    assert targets[3:] == [east] * 4
    assert planner.held == 4
    planner.reset()  # a new episode decides afresh on its first step, whatever its number
    ctx = context(world())
    ctx.step = 1
    assert not planner.plan(ctx).info.get("held") and planner.held == 0


def test_replan_every_decides_again_once_the_kept_target_no_longer_borders_unknown_space(stub):
    """The north opening, where the kept decision heads, walled up at step 1 (its target cell
    occupied), or seen through (the unknown cells round it observed): the next step decides
    again, for the east opening."""
    for change in ("walled", "seen"):
        planner = LSPPlanner(model=object(), replan_every=5)
        first = planner.plan(context(world()))
        target = GRID.world_to_cell(*first.target_xz)
        assert in_north_opening(target)
        changed = world(north_open=change != "walled")
        if change == "seen":
            r, c = target
            changed[r - 1:r + 2, c - 1:c + 2] = np.where(changed[r - 1:r + 2, c - 1:c + 2] == UNKNOWN, FREE,
                                                         changed[r - 1:r + 2, c - 1:c + 2])
        ctx = context(changed)
        ctx.step = 1
        again = planner.plan(ctx)
        assert not again.info.get("held"), change
        if change == "walled":
            assert in_east_opening(GRID.world_to_cell(*again.target_xz))
        # Unchanged round the target: kept.
        ctx = context(world())
        ctx.step = 1
        kept = LSPPlanner(model=object(), replan_every=5)
        kept.plan(context(world()))
        assert kept.plan(ctx).info.get("held")


def test_replan_every_one_decides_every_step_and_goal_decisions_are_never_kept(stub, monkeypatch):
    planner = LSPPlanner(model=object())
    for step in range(3):
        ctx = context(world())
        ctx.step = step
        assert not planner.plan(ctx).info.get("held")
    assert len(stub.calls) == 3
    # The goal reachable through known space (the room opened to the goal's cell): that decision
    # is made again on every step, so the planner turns to frontiers the moment it is lost.
    reachable = world()
    reachable[25:36, 41:95] = FREE
    planner = LSPPlanner(model=object(), replan_every=4)
    estimates = []
    original = planner.estimate
    monkeypatch.setattr(planner, "estimate", lambda ctx, **kw: estimates.append(ctx.step) or original(ctx, **kw))
    for step in range(3):
        ctx = context(reachable)
        ctx.step = step
        decision = planner.plan(ctx)
        assert decision.reason == "goal reachable in known space" and not decision.info.get("held")
    assert estimates == [0, 1, 2]


@pytest.mark.parametrize("bad", [0, 0.5, 1.5, True, float("nan")])
def test_replan_every_bad_values_are_refused(bad):
    with pytest.raises(NavkitError, match="replan_every must be a whole number of steps"):
        LSPPlanner(model=object(), replan_every=bad)
