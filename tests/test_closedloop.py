"""The closed PointNav loop on the small hand-made scene (tests/conftest.py).

Layout (metres): room A x 0..3, z 0..3 (table at x 0.5..1, z 0.5..1); room B x 3.1..6.1,
z 0..3; the A-B wall x 3..3.1 has a door at z 1..2; dead-end room C x 3.6..5.6, z 3.1..4.6
behind a door at x 4.1..5.1. A (1.5, 1.5) and B (4.6, 1.5) see each other straight through
the door, so the geodesic between them is the Euclidean 3.1 m.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from conftest import FACING_MINUS_X, FACING_MINUS_Z, FACING_PLUS_X, FACING_PLUS_Z, ROOM_CENTRES, pointnav_episode
from navkit import simulator as actions
from navkit.simulator import Agent
from navkit.closedloop import InvalidEpisode, LoopOptions, prepare_episode, run_episode, scan_turns
from navkit.geometry import CameraIntrinsics, yaw_to_quat
from navkit.grid import FREE, OCCUPIED, UNKNOWN, GridSpec
from navkit.planners import KnownMapPlanner, OptimisticPlanner
from navkit.raycast import Renderer
from navkit.scene.io import load_scene
from navkit.scene.mesh import GroundTruthMaps

A, B, C = ROOM_CENTRES["A"], ROOM_CENTRES["B"], ROOM_CENTRES["C"]

#: Every field the per-episode metrics row must carry.
ROW_FIELDS = ("episode_id", "scene_id", "success", "spl", "softspl", "steps", "path_length", "d0", "d_final",
              "collisions", "end_reason", "wall_time_s")


@pytest.fixture(scope="module")
def scene(small_scene):
    return load_scene(small_scene)


@pytest.fixture(scope="module")
def renderer(scene):
    return Renderer(scene.mesh)


def navigable_at(gt, xz):
    xz = np.asarray(xz, float).reshape(-1, 2)
    rows, cols = gt.grid.world_to_cell(xz[:, 0], xz[:, 1])
    inside = gt.grid.contains(rows, cols)
    ok = np.zeros(len(xz), bool)
    ok[inside] = gt.navigable[rows[inside], cols[inside]]
    return ok


def assert_path_stays_navigable(gt, positions):
    """Every recorded position, and every point of every step between two of them, is navigable."""
    positions = np.asarray(positions, float)
    assert navigable_at(gt, positions).all(), "a recorded position lies off navigable space"
    s = np.linspace(0.0, 1.0, 101)[:, None]
    for p, q in zip(positions[:-1], positions[1:]):
        assert navigable_at(gt, p + s * (q - p)).all(), f"step {p} -> {q} crosses a non-navigable cell"


def assert_row_consistent(row, record):
    """The row's bookkeeping agrees with the recorded path and with habitat-lab's formulas."""
    for name in ROW_FIELDS:
        assert name in row, f"row lacks {name}"
    positions = np.asarray(record.positions)
    steps = np.hypot(*np.diff(positions, axis=0).T)
    # Positions are stored to 0.1 mm, so their summed steps agree with L to that order.
    assert row["path_length"] == pytest.approx(steps.sum(), abs=1e-3 * (len(steps) + 1))
    assert row["steps"] == len(record.actions)
    d0, length, d = row["d0"], row["path_length"], row["d_final"]
    success = float(record.actions[-1] == actions.STOP and d < 0.2)
    assert row["success"] == success
    assert row["spl"] == pytest.approx(success * d0 / max(d0, length), abs=1e-3)
    assert row["softspl"] == pytest.approx(max(0.0, 1 - d / d0) * d0 / max(d0, length), abs=1e-3)
    assert row["wall_time_s"] > 0


# --------------------------------------------------------------------------- reaching the goal


@pytest.mark.parametrize("oracle_map, start, goal", [
    (False, C, A),  # through both doors, on the map the agent builds
    (True, A, C),  # the other way, on the oracle map
])
def test_optimistic_reaches_goal(scene, renderer, oracle_map, start, goal):
    ep = pointnav_episode("0", start, goal, FACING_MINUS_Z)
    row, record = run_episode(scene, renderer, ep, OptimisticPlanner(),
                              LoopOptions(max_steps=150, oracle_map=oracle_map))
    assert row["valid"] is True
    assert row["success"] == 1.0
    assert row["end_reason"] == "stopped"
    assert record.actions[-1] == actions.STOP and actions.STOP not in record.actions[:-1]
    assert row["d_final"] < 0.2
    final = record.positions[-1]
    assert np.hypot(final[0] - goal[0], final[1] - goal[2]) < 0.2
    # Geodesic triangle inequality: the agent cannot have covered less than d0 - d_final.
    assert row["path_length"] >= row["d0"] - row["d_final"] - 1e-6
    # A -> C is at least the Euclidean distance and no more than the L1 detour via the doors.
    euclid = np.hypot(goal[0] - start[0], goal[2] - start[2])
    assert euclid <= row["d0"] <= abs(goal[0] - start[0]) + abs(goal[2] - start[2]) + 0.1
    assert row["spl"] > 0.8  # an easy two-door episode: no long detour
    assert row["episode_id"] == "0" and row["scene_id"] == "small"
    assert_row_consistent(row, record)
    assert_path_stays_navigable(scene.gt, record.positions)


def test_heading_convention_in_the_loop(scene, renderer):
    """yaw +90 deg ([0, .7071068, 0, .7071068]) faces -x: from B the goal A lies straight ahead
    through the door, so the agent walks 12 steps of -0.25 m in x without a turn and stops."""
    ep = pointnav_episode("0", B, A, FACING_MINUS_X)
    assert prepare_episode(scene, ep).yaw == pytest.approx(np.pi / 2)
    first_map = {}

    def on_step(step, mapper, agent, setup):
        if step == 0:
            first_map["occupancy"] = mapper.occupancy.copy()

    row, record = run_episode(scene, renderer, ep, OptimisticPlanner(), LoopOptions(max_steps=60), on_step=on_step)
    grid = scene.gt.grid
    # The first frame saw the floor ahead (-x) and nothing behind (+x).
    ahead = grid.world_to_cell(B[0] - 1.0, B[2])
    behind = grid.world_to_cell(B[0] + 1.0, B[2])
    assert first_map["occupancy"][ahead] == FREE
    assert first_map["occupancy"][behind] == UNKNOWN
    positions = np.asarray(record.positions)
    assert record.actions[0] == actions.MOVE_FORWARD
    assert positions[1][0] == pytest.approx(B[0] - 0.25, abs=1e-3)
    assert positions[1][1] == pytest.approx(B[2], abs=1e-3)
    assert set(record.actions) == {actions.MOVE_FORWARD, actions.STOP}
    assert row["d0"] == pytest.approx(3.1, abs=1e-3)
    assert row["path_length"] == pytest.approx(3.0, abs=1e-3)
    assert row["steps"] == 13 and row["collisions"] == 0
    assert row["success"] == 1.0 and row["spl"] == pytest.approx(1.0)
    assert row["d_final"] == pytest.approx(0.1, abs=1e-3)
    assert row["softspl"] == pytest.approx(1 - 0.1 / 3.1, abs=1e-3)
    assert_row_consistent(row, record)


def test_scan_turns_cover_the_circle():
    assert scan_turns(90.0) == 9  # 9 x 30 = 270 degrees plus the 90 degree view
    assert scan_turns(120.0) == 8
    assert scan_turns(79.0) == 10  # 10 x 30 + 79 >= 360, 9 x 30 + 79 < 360
    assert scan_turns(360.0) == 0


def test_initial_scan_turns_in_place_then_walks_the_same_straight_path(scene, renderer):
    """The B -> A episode above, with the scan: 9 left turns (no path length, seeing behind the
    agent too), then the same 3 m walk; SPL is unchanged because turns cost no distance."""
    ep = pointnav_episode("0", B, A, FACING_MINUS_X)
    first_map = {}

    def on_step(step, mapper, agent, setup):
        if step == 9:
            first_map["occupancy"] = mapper.occupancy.copy()

    row, record = run_episode(scene, renderer, ep, OptimisticPlanner(), LoopOptions(max_steps=80, initial_scan=True),
                              on_step=on_step)
    assert record.actions[:9] == [actions.TURN_LEFT] * 9
    positions = np.asarray(record.positions)
    np.testing.assert_allclose(positions[:10], np.tile([B[0], B[2]], (10, 1)), atol=1e-4)
    grid = scene.gt.grid
    behind = grid.world_to_cell(B[0] + 1.0, B[2])
    assert first_map["occupancy"][behind] == FREE  # the scan saw behind the start pose
    assert row["success"] == 1.0 and row["collisions"] == 0
    assert row["path_length"] == pytest.approx(3.0, abs=0.3)
    assert row["spl"] == pytest.approx(row["d0"] / max(row["d0"], row["path_length"]))
    assert_row_consistent(row, record)


@pytest.mark.parametrize("rotation, step", [
    (FACING_MINUS_Z, (0.0, -0.25)),
    (FACING_MINUS_X, (-0.25, 0.0)),
    (FACING_PLUS_X, (0.25, 0.0)),
    (FACING_PLUS_Z, (0.0, 0.25)),
])
def test_agent_quaternion_convention(rotation, step):
    grid = GridSpec(0.0, 0.0, 0.05, 40, 40)
    agent = Agent(np.ones(grid.shape, bool), grid, [1.0, 0.3, 1.0], rotation)
    assert agent.step(actions.MOVE_FORWARD) is False
    assert agent.position == pytest.approx([1.0 + step[0], 0.3, 1.0 + step[1]], abs=1e-6)


def test_turn_left_adds_thirty_degrees():
    grid = GridSpec(0.0, 0.0, 0.05, 40, 40)
    agent = Agent(np.ones(grid.shape, bool), grid, [1.0, 0.0, 1.0], FACING_MINUS_Z)
    agent.step(actions.TURN_LEFT)
    assert agent.yaw == pytest.approx(np.deg2rad(30))
    assert agent.rotation == pytest.approx(yaw_to_quat(np.deg2rad(30)))
    agent.step(actions.MOVE_FORWARD)
    # Left of -z is -x: forward is (-sin 30, -cos 30).
    assert agent.position[[0, 2]] == pytest.approx([1.0 - 0.125, 1.0 - 0.25 * np.cos(np.deg2rad(30))])


def test_oracle_map_keeps_a_wall_seen_from_its_far_side(scene, renderer):
    from navkit.mapping import OracleMapper

    position, rotation = np.array([4.0, 0.0, 0.5]), yaw_to_quat(np.pi / 2)  # in B, facing the A-B wall
    frame = renderer.render(position[None], rotation[None])
    oracle = OracleMapper(scene.gt, renderer.intrinsics, floor_y=0.0)
    oracle.update(frame["depth"][0], frame["semantic"][0], position, rotation)
    row = scene.gt.grid.world_to_cell(0.0, 0.5)[0]
    cols = np.arange(scene.gt.grid.world_to_cell(2.95, 0.0)[1], scene.gt.grid.world_to_cell(3.2, 0.0)[1])
    assert (scene.gt.occupancy[row, cols] == OCCUPIED).any()  # the wall is in the ground truth
    assert (oracle.occupancy[row, cols] == OCCUPIED).any()  # ... and should be in the oracle map


# --------------------------------------------------------------------------- collisions


def test_collisions_never_cross_a_wall(scene, monkeypatch):
    """A local planner that only ever says MOVE_FORWARD drives the agent from A straight at the
    A-B wall (x = 3, solid for z < 1): it stops short of it, counts every blocked step, and no
    recorded position or step leaves navigable space."""
    from navkit import localnav

    monkeypatch.setattr(localnav.LocalPlanner, "act", lambda self, *a, **k: actions.MOVE_FORWARD)
    small = Renderer(scene.mesh, CameraIntrinsics(width=64, height=64))  # the map is not what is tested
    start = (1.5, 0.0, 0.5)
    row, record = run_episode(scene, small, pointnav_episode("0", start, C, FACING_PLUS_X), OptimisticPlanner(),
                              LoopOptions(max_steps=12))
    positions = np.asarray(record.positions)
    moves = np.hypot(*np.diff(positions, axis=0).T)
    assert_path_stays_navigable(scene.gt, positions)
    assert (positions[:, 0] < 3.0 - 0.1 + 1e-3).all()  # never closer to the wall than the body radius
    assert positions[:, 1] == pytest.approx(start[2], abs=1e-9)  # no sliding along the wall
    # 1.5 -> 2.75 in five free steps; the sixth stops at the wall, the rest cannot move.
    assert moves[:5] == pytest.approx(0.25, abs=1e-3)
    assert (moves[5:] < 0.25 - 1e-3).all()
    assert positions[-1][0] > 2.75
    assert row["collisions"] == 7 == int((moves < 0.25 - 1e-3).sum())
    assert row["end_reason"] == "max_steps" and row["success"] == 0.0 and row["spl"] == 0.0
    assert actions.STOP not in record.actions
    assert row["steps"] == 12
    assert_row_consistent(row, record)


def test_a_collision_is_remembered_where_the_step_stopped(scene, monkeypatch):
    """Driven straight at the A-B wall (x 3..3.1), every remembered collision point lies at the
    wall's face: it is taken 0.15 m ahead of where the blocked step stopped (x = 2.85, the
    edge of navigable space on 5 cm cells), not of where it began (x = 2.75, which would mark
    free floor at 2.9, right beside the robot, and box it in)."""
    from navkit import localnav

    marks = []
    monkeypatch.setattr(localnav.LocalPlanner, "act", lambda self, *a, **k: actions.MOVE_FORWARD)
    original = localnav.LocalPlanner.record_collision

    def spy(self, position, yaw):
        marks.append(np.asarray(position, float).copy())
        original(self, position, yaw)

    monkeypatch.setattr(localnav.LocalPlanner, "record_collision", spy)
    small = Renderer(scene.mesh, CameraIntrinsics(width=64, height=64))
    row, record = run_episode(scene, small, pointnav_episode("0", (1.5, 0.0, 0.5), C, FACING_PLUS_X),
                              OptimisticPlanner(), LoopOptions(max_steps=8))
    assert row["collisions"] == len(marks) == 3
    for position in marks:
        assert position[0] == pytest.approx(2.85, abs=1e-3)  # where the body touches the wall
        ahead = position[0] + 0.1 + 0.05  # record_collision marks agent radius + one cell ahead
        assert 3.0 - 0.005 <= ahead <= 3.1  # at the wall's face or inside it


def test_endgame_keeps_the_body_off_a_remembered_collision():
    """Beside the straight step to the goal lies one remembered collision cell: the step would
    pass 0.05 m from it, inside the body, so the endgame does not take it."""
    from navkit.closedloop import endgame_action

    grid = GridSpec(0.0, 0.0, 0.05, 40, 40)
    occupancy = np.full(grid.shape, FREE, dtype=np.uint8)
    x, z = grid.cell_centre(20, 20)
    goal = (x, z - 0.25)  # one forward step ahead (facing -z)
    assert endgame_action(occupancy, grid, (x, 0.0, z), 0.0, goal, stop_distance=0.1) == actions.MOVE_FORWARD
    blocked = np.zeros(grid.shape, bool)
    blocked[17, 21] = True  # 0.15 m ahead, one cell to the side of the step's line
    assert endgame_action(occupancy, grid, (x, 0.0, z), 0.0, goal, stop_distance=0.1,
                          blocked=blocked) != actions.MOVE_FORWARD



def test_the_high_level_planner_sees_remembered_collisions_as_obstacles(scene, monkeypatch):
    """Whatever the local planner remembers as a collision, the planner's map shows as occupied
    from the next step on (and not before), so LSP never keeps choosing a subgoal that the
    remembered collisions have sealed off. The collision is planted at (1.5, 2.5) in room A,
    floor the map never marks occupied, so the occupied cell there can only come from the
    memory."""
    from navkit import localnav

    monkeypatch.setattr(localnav.LocalPlanner, "act", lambda self, *a, **k: actions.MOVE_FORWARD)
    original = localnav.LocalPlanner.record_collision
    # A step that stopped at (1.5, 2.65) facing -z remembers the cell 0.15 m ahead: (1.5, 2.5).
    monkeypatch.setattr(localnav.LocalPlanner, "record_collision",
                        lambda self, position, yaw: original(self, np.array([1.5, 0.0, 2.65]), 0.0))

    class Recording(OptimisticPlanner):
        seen = []

        def plan(self, context):
            self.seen.append(context.occupancy.copy())
            return super().plan(context)

    planner = Recording()
    small = Renderer(scene.mesh, CameraIntrinsics(width=64, height=64))
    row, record = run_episode(scene, small, pointnav_episode("0", (1.5, 0.0, 0.5), C, FACING_PLUS_X), planner,
                              LoopOptions(max_steps=8))
    cell = scene.gt.grid.world_to_cell(1.5, 2.5)
    assert record.final_occupancy[cell] != OCCUPIED  # the built map does not hold it
    assert row["collisions"] == 3
    first = 5  # five free steps to the A-B wall; the sixth (index 5) is the first blocked one
    assert all(seen[cell] != OCCUPIED for seen in planner.seen[:first + 1])
    assert all(seen[cell] == OCCUPIED for seen in planner.seen[first + 1:])
    assert len(planner.seen) == 8


# --------------------------------------------------------------------------- invalid episodes


@pytest.mark.parametrize("start, match", [
    ((3.05, 0.0, 0.5), "not navigable"),  # inside the A-B wall
    ((0.75, 0.0, 0.75), "not navigable"),  # on the table
    ((-20.0, 0.0, 0.0), "not navigable"),  # off the map
])
def test_start_not_navigable_is_invalid(scene, start, match):
    with pytest.raises(InvalidEpisode, match=match):
        run_episode(scene, None, pointnav_episode("0", start, A, FACING_MINUS_Z), OptimisticPlanner())


@pytest.mark.parametrize("goal, match", [
    ((0.75, 0.0, 0.75), "not reachable"),  # on the table
    ((3.05, 0.0, 2.5), "not reachable"),  # inside a wall
    ((50.0, 0.0, 0.0), "outside"),
])
def test_unreachable_goal_is_invalid(scene, goal, match):
    with pytest.raises(InvalidEpisode, match=match):
        run_episode(scene, None, pointnav_episode("0", B, goal, FACING_MINUS_Z), OptimisticPlanner())


def test_goal_on_another_island_is_invalid():
    """Two navigable islands with a wall between them: a goal on the other island is unreachable."""
    grid = GridSpec(0.0, 0.0, 0.05, 20, 40)
    navigable = np.zeros(grid.shape, bool)
    navigable[2:18, 2:18] = True
    navigable[2:18, 22:38] = True
    occupancy = np.where(navigable, FREE, OCCUPIED).astype(np.uint8)
    gt = GroundTruthMaps(grid, occupancy, np.zeros(grid.shape, np.uint8), navigable)
    fake = SimpleNamespace(gt=gt, name="islands", floor_y=0.0)
    near = pointnav_episode("0", (0.5, 0.0, 0.5), (0.7, 0.0, 0.5), FACING_MINUS_Z)
    setup = prepare_episode(fake, near)  # same island: fine, and d0 is the straight segment
    assert setup.d0 == pytest.approx(0.2, abs=1e-9)
    with pytest.raises(InvalidEpisode, match="not reachable"):
        run_episode(fake, None, pointnav_episode("0", (0.5, 0.0, 0.5), (1.5, 0.0, 0.5), FACING_MINUS_Z),
                    OptimisticPlanner())


def test_an_episode_whose_recorded_distance_the_scene_does_not_have_is_invalid():
    """Episodes run on another scene of the same name (a wrong --scenes-dir) start and end on
    free cells, but their recorded geodesic distance is not the scene's: beyond a quarter (and
    1 m) they are invalid, saying so; within it, as a navmesh's measure may differ, they run."""
    grid = GridSpec(0.0, 0.0, 0.05, 20, 300)  # a straight corridor, 1 x 15 m: d0 is the segment
    navigable = np.zeros(grid.shape, bool)
    navigable[2:18, 2:298] = True
    gt = GroundTruthMaps(grid, np.where(navigable, FREE, OCCUPIED).astype(np.uint8),
                         np.zeros(grid.shape, np.uint8), navigable)
    corridor = SimpleNamespace(gt=gt, name="corridor", floor_y=0.0)

    def episode(recorded, goal_x=12.5):
        ep = pointnav_episode("0", (0.5, 0.0, 0.5), (goal_x, 0.0, 0.5), FACING_MINUS_Z)
        ep["info"] = {} if recorded is None else {"geodesic_distance": recorded}
        return ep

    for recorded in (None, 12.0, 14.9, 9.7):  # 2.9 < 14.9 / 4; 2.3 < 9.7 / 4
        assert prepare_episode(corridor, episode(recorded)).d0 == pytest.approx(12.0, abs=1e-6)
    for recorded in (16.5, 9.26):  # 4.5 > 16.5 / 4; 2.74 > max(1, 9.26 / 4)
        with pytest.raises(InvalidEpisode, match=rf"recorded geodesic distance {recorded:.2f} m is 12.00 m in scene "
                                                 "corridor: the episode was made on another scene.*--scenes-dir"):
            prepare_episode(corridor, episode(recorded))
    two_goals = episode(1.2)  # Habitat records the distance to the nearest goal; navkit heads for the first
    two_goals["goals"].append({"position": [1.7, 0.0, 0.5], "radius": 0.2})
    assert prepare_episode(corridor, two_goals).d0 == pytest.approx(12.0, abs=1e-6)
    assert prepare_episode(corridor, episode(1.1, goal_x=0.7)).d0 == pytest.approx(0.2)  # short: 1 m slack
    with pytest.raises(InvalidEpisode, match="recorded geodesic distance 1.30 m is 0.20 m"):
        prepare_episode(corridor, episode(1.3, goal_x=0.7))


def test_start_equal_to_goal_is_invalid(scene):
    with pytest.raises(InvalidEpisode, match="coincide"):
        prepare_episode(scene, pointnav_episode("0", A, A, FACING_MINUS_Z))


def test_known_map_planner_needs_ground_truth():
    from navkit.errors import NavkitError

    with pytest.raises(NavkitError, match="ground-truth"):
        KnownMapPlanner().reset(gt=None)
