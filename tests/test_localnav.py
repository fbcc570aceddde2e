"""The local planner in hand-made worlds, driven by a small kinematic simulator."""


import numpy as np
import pytest

from navkit.errors import NavkitError
from navkit.grid import inflate
from navkit.grid import GridSpec
from navkit.localnav import MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, LocalPlanner, heading_error

RES = 0.05
U, O, F = 0, 1, 2


class Sim:
    """Point robot of radius 0.1 m on a grid: its centre must stay on navigable cells.

    ``MOVE_FORWARD`` advances 0.25 m in 1 cm sub-steps and stops before the first
    non-navigable cell (a collision); turns change the heading by 30 degrees.
    """

    def __init__(self, occupancy, grid, position, yaw):
        self.grid = grid
        self.occupied = occupancy == O
        self.navigable = (occupancy == F) & ~inflate(self.occupied, 2)
        self.position = np.array([position[0], 0.0, position[1]], dtype=float)
        self.yaw = float(yaw)
        assert self.ok(self.position)

    def ok(self, p):
        r, c = self.grid.world_to_cell(p[0], p[2])
        return bool(self.grid.contains(r, c) and self.navigable[r, c])

    def step(self, action) -> bool:
        if action == TURN_LEFT:
            self.yaw += np.deg2rad(30)
            return False
        if action == TURN_RIGHT:
            self.yaw -= np.deg2rad(30)
            return False
        assert action == MOVE_FORWARD
        direction = np.array([-np.sin(self.yaw), 0.0, -np.cos(self.yaw)])
        for _ in range(25):
            nxt = self.position + 0.01 * direction
            if not self.ok(nxt):
                return True
            self.position = nxt
        return False


def run(planner, occupancy_seen, sim, target_xz, *, steps=300, unknown_is_free=False, reveal=None):
    """Drive until within 0.2 m of the target; returns (reached, trajectory, collisions)."""
    trajectory, collisions = [sim.position.copy()], 0
    for _ in range(steps):
        if np.hypot(sim.position[0] - target_xz[0], sim.position[2] - target_xz[1]) < 0.2:
            return True, np.array(trajectory), collisions
        seen = occupancy_seen if reveal is None else reveal(sim.position)
        action = planner.act(seen, sim.grid, sim.position, sim.yaw, target_xz,
                             unknown_is_free=unknown_is_free)
        assert action in (MOVE_FORWARD, TURN_LEFT, TURN_RIGHT)
        if sim.step(action):
            collisions += 1
            planner.record_collision(sim.position, sim.yaw)
        trajectory.append(sim.position.copy())
    return False, np.array(trajectory), collisions


def two_rooms(door=0.8, wall=0.2):
    """8 m x 4 m, split at x = 4 by a wall with a door centred at z = 3."""
    grid = GridSpec(0.0, 0.0, RES, 80, 160)
    occ = np.full(grid.shape, F, dtype=np.uint8)
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = O, O, O, O
    half = int(round(wall / RES / 2))
    occ[:, 80 - half:80 + half] = O
    d = int(round(door / RES / 2))
    occ[60 - d:60 + d, 80 - half:80 + half] = F
    return occ, grid


def assert_never_in_walls(trajectory, occ, grid):
    rows, cols = grid.world_to_cell(trajectory[:, 0], trajectory[:, 2])
    assert not (occ[rows, cols] == O).any()
    # And the robot's body (radius 0.1 m) stays off the walls: centre >= 0.1 m from them.
    near = inflate(occ == O, 1)
    assert not near[rows, cols].any()


@pytest.mark.parametrize("door,wall", [(0.8, 0.2), (0.8, 0.4), (1.0, 0.1)])
def test_goes_through_the_door(door, wall):
    occ, grid = two_rooms(door, wall)
    sim = Sim(occ, grid, (1.0, 1.0), yaw=0.0)
    target = (7.0, 1.0)
    planner = LocalPlanner(resolution=RES)
    reached, trajectory, collisions = run(planner, occ, sim, target)
    assert reached
    assert collisions == 0
    assert_never_in_walls(trajectory, occ, grid)
    # It crossed x = 4 only through the door (2.6 < z < 3.4).
    crossing = np.flatnonzero(np.diff(np.sign(trajectory[:, 0] - 4.0)) != 0)
    assert len(crossing) >= 1
    z = trajectory[crossing, 2]
    assert np.all((z > 3.0 - door / 2) & (z < 3.0 + door / 2))
    # Reasonably direct: the geodesic is about 7.6 m; allow 30 % more.
    length = np.linalg.norm(np.diff(trajectory, axis=0), axis=1).sum()
    assert length < 1.3 * 7.6


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_door_from_random_starts(seed):
    rng = np.random.default_rng(seed)
    occ, grid = two_rooms(0.8, 0.2)
    start = (rng.uniform(0.5, 3.5), rng.uniform(0.5, 3.5))
    target = (rng.uniform(4.5, 7.5), rng.uniform(0.5, 3.5))
    sim = Sim(occ, grid, start, yaw=rng.uniform(-np.pi, np.pi))
    reached, trajectory, _ = run(LocalPlanner(resolution=RES), occ, sim, target)
    assert reached
    assert_never_in_walls(trajectory, occ, grid)


def test_explores_through_unknown_when_unknown_is_free():
    occ, grid = two_rooms(0.8, 0.2)
    rows, cols = np.mgrid[:grid.rows, :grid.cols]
    xs, zs = grid.cell_centre(rows, cols)
    seen = np.zeros(grid.shape, dtype=bool)

    def reveal(position):
        # A crude mapper: everything within 1.5 m is observed (no occlusion).
        seen[:] |= np.hypot(xs - position[0], zs - position[2]) < 1.5
        return np.where(seen, occ, U).astype(np.uint8)

    sim = Sim(occ, grid, (1.0, 1.0), yaw=0.0)
    reached, trajectory, _ = run(LocalPlanner(resolution=RES), None, sim, (7.0, 1.0),
                                 unknown_is_free=True, reveal=reveal, steps=400)
    assert reached
    assert_never_in_walls(trajectory, occ, grid)


def test_turn_direction():
    grid = GridSpec(-5.0, -5.0, RES, 200, 200)
    occ = np.full(grid.shape, F, dtype=np.uint8)
    planner = LocalPlanner(resolution=RES)
    here = np.array([0.0, 0.0, 0.0])
    # Yaw 0 faces -z; the left is -x.
    assert planner.act(occ, grid, here, 0.0, (0.0, -3.0)) == MOVE_FORWARD
    assert planner.act(occ, grid, here, 0.0, (-3.0, 0.0)) == TURN_LEFT
    assert planner.act(occ, grid, here, 0.0, (3.0, 0.0)) == TURN_RIGHT
    # Behind, slightly to the left / right.
    assert planner.act(occ, grid, here, 0.0, (-0.5, 3.0)) == TURN_LEFT
    assert planner.act(occ, grid, here, 0.0, (0.5, 3.0)) == TURN_RIGHT
    # Facing +x (yaw -90 deg): a target at -z is to the left.
    assert planner.act(occ, grid, here, -np.pi / 2, (0.0, -3.0)) == TURN_LEFT
    # Within the tolerance (15 deg) it goes forward: 10 deg off to the right.
    off = np.deg2rad(-10)
    assert planner.act(occ, grid, here, 0.0, (-3 * np.sin(off), -3 * np.cos(off))) == MOVE_FORWARD
    assert heading_error((0, 0), 0.0, (3.0, 0.0)) == pytest.approx(-np.pi / 2)


def test_turns_toward_a_target_behind_and_reaches_it():
    grid = GridSpec(-3.0, -3.0, RES, 120, 120)
    occ = np.full(grid.shape, F, dtype=np.uint8)
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = O, O, O, O
    sim = Sim(occ, grid, (0.0, 0.0), yaw=0.0)
    planner = LocalPlanner(resolution=RES)
    first = planner.act(occ, grid, sim.position, sim.yaw, (-0.6, 2.0))
    assert first == TURN_LEFT
    reached, _, _ = run(planner, occ, sim, (-0.6, 2.0))
    assert reached


def test_record_collision_marks_the_cell_ahead():
    grid = GridSpec(0.0, 0.0, RES, 40, 40)
    planner = LocalPlanner(resolution=RES, agent_radius=0.1)
    # At (1.025, 1.025), cell (20, 20); facing -z the cell ahead by 0.15 m is row 17.
    planner.record_collision([1.025, 0.0, 1.025], 0.0)
    assert np.argwhere(planner.collision_mask(grid)).tolist() == [[17, 20]]
    # Facing +x (yaw -90 deg): col 23.
    planner.record_collision([1.025, 0.0, 1.025], -np.pi / 2)
    assert np.argwhere(planner.collision_mask(grid)).tolist() == [[17, 20], [20, 23]]
    planner.reset()
    assert not planner.collision_mask(grid).any()


def test_collision_memory_routes_around_an_unmapped_obstacle():
    grid = GridSpec(0.0, 0.0, RES, 80, 80)
    truth = np.full(grid.shape, F, dtype=np.uint8)
    truth[:2], truth[-2:], truth[:, :2], truth[:, -2:] = O, O, O, O
    truth[38:42, 30:50] = O          # a 1 m bench the map does not show
    seen = truth.copy()
    seen[38:42, 30:50] = F
    sim = Sim(truth, grid, (2.0, 3.2), yaw=0.0)
    planner = LocalPlanner(resolution=RES)
    reached, trajectory, collisions = run(planner, seen, sim, (2.0, 0.8), steps=200)
    assert reached
    assert collisions >= 1
    memory = np.argwhere(planner.collision_mask(grid))
    # Each remembered cell lies within 0.2 m of the bench (rows 38..41, cols 30..49): the
    # robot stops 0.1-0.15 m short of it and marks the cell 0.15 m ahead, obliquely at its ends.
    assert len(memory)
    assert np.all((memory[:, 0] >= 34) & (memory[:, 0] <= 45))
    assert np.all((memory[:, 1] >= 26) & (memory[:, 1] <= 53))
    assert collisions <= 12
    # The remembered obstacle changes the plan: a fresh planner would go straight again.
    planner2 = LocalPlanner(resolution=RES)
    sim2 = Sim(truth, grid, (2.0, 2.5), yaw=0.0)
    assert planner2.act(seen, grid, sim2.position, 0.0, (2.0, 0.8)) == MOVE_FORWARD
    assert planner.act(seen, grid, sim2.position, 0.0, (2.0, 0.8)) in (TURN_LEFT, TURN_RIGHT)


def test_recovery_after_repeated_collisions():
    grid = GridSpec(0.0, 0.0, RES, 60, 60)
    occ = np.full(grid.shape, F, dtype=np.uint8)
    planner = LocalPlanner(resolution=RES, stuck_collisions=3, recovery_turns=3, recovery_forward=2)
    here = np.array([1.5, 0.0, 1.5])
    # Pretend three forward steps in a row collided, each at a different heading so the
    # memory alone does not explain them.
    for yaw in (0.0, 0.3, -0.3):
        assert planner.act(occ, grid, here, 0.0, (1.5, 0.2)) == MOVE_FORWARD
        planner.record_collision(here, yaw + np.pi)  # behind: leaves the path open
    actions = [planner.act(occ, grid, here, 0.0, (1.5, 0.2)) for _ in range(5)]
    assert actions == [TURN_LEFT] * 3 + [MOVE_FORWARD] * 2
    assert planner.last_plan.status == "recovery"
    # The next recovery turns the other way.
    for _ in range(3):
        planner.act(occ, grid, here, 0.0, (1.5, 0.2))
        planner.record_collision(here, np.pi)
    assert planner.act(occ, grid, here, 0.0, (1.5, 0.2)) == TURN_RIGHT


def test_a_blocked_heading_is_dodged_without_looping():
    """A remembered collision on the robot's front-right diagonal blocks its step straight at
    the target and every heading to its right; the first clear heading lies far to the left.
    The dodge steps out that way (a sideways step loses no ground) and goes on, where turning
    back toward the blocked heading would loop in place until the stuck recovery."""
    grid = GridSpec(0.0, 0.0, RES, 40, 40)
    occ = np.full(grid.shape, F, dtype=np.uint8)
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = O, O, O, O
    sim = Sim(occ, grid, grid.cell_centre(20, 20), yaw=0.0)
    planner = LocalPlanner(resolution=RES)
    mark_x, mark_z = grid.cell_centre(19, 21)
    # Facing -z, record_collision marks the cell 0.15 m ahead: (19, 21) from 0.15 m behind it.
    planner.record_collision([mark_x, 0.0, mark_z + 0.15], 0.0)
    assert np.argwhere(planner.collision_mask(grid)).tolist() == [[19, 21]]
    statuses = []
    act = planner.act

    def act_and_log(*args, **kwargs):
        action = act(*args, **kwargs)
        statuses.append(planner.last_plan.status)
        return action

    planner.act = act_and_log
    reached, trajectory, collisions = run(planner, occ, sim, grid.cell_centre(6, 20), steps=40)
    assert reached and collisions == 0
    assert "recovery" not in statuses
    # 0.7 m straight: three forward steps and the turns of one dodge, with a little to spare.
    assert len(trajectory) <= 12


def test_never_plans_through_a_wall():
    grid = GridSpec(0.0, 0.0, RES, 40, 80)
    occ = np.full(grid.shape, F, dtype=np.uint8)
    occ[:, 40] = O                    # a one-cell wall ...
    occ[10, 40] = F                   # ... with holes no robot fits through
    occ[20:22, 40] = F
    planner = LocalPlanner(resolution=RES)
    planner.act(occ, grid, [1.0, 0.0, 1.0], 0.0, (3.0, 1.0))
    assert planner.last_plan.status == "path"  # level 0 squeezes through the 2-cell hole ...
    assert planner.last_plan.level == 0
    # ... but a wall with only corner contacts blocks every level.
    occ2 = np.full(grid.shape, F, dtype=np.uint8)
    for r in range(40):
        occ2[r, 40 + (r % 2)] = O  # a zig-zag wall, diagonal gaps only
    planner.reset()
    planner.act(occ2, grid, [1.0, 0.0, 1.0], 0.0, (3.0, 1.0))
    assert planner.last_plan.status == "no_path"


def test_bad_inputs_raise():
    grid = GridSpec(0.0, 0.0, RES, 40, 40)
    occ = np.full(grid.shape, F, dtype=np.uint8)
    planner = LocalPlanner(resolution=RES)
    with pytest.raises(NavkitError, match="off the map"):
        planner.act(occ, grid, [5.0, 0.0, 0.5], 0.0, (1.0, 1.0))
    with pytest.raises(NavkitError, match="shape"):
        planner.act(occ[:10], grid, [0.5, 0.0, 0.5], 0.0, (1.0, 1.0))
    with pytest.raises(NavkitError, match="resolution"):
        LocalPlanner(resolution=0.1).act(occ, grid, [0.5, 0.0, 0.5], 0.0, (1.0, 1.0))


def _rooms_400(rng):
    occ = np.full((400, 400), F, dtype=np.uint8)
    occ[:3], occ[-3:], occ[:, :3], occ[:, -3:] = O, O, O, O
    for k in range(80, 400, 80):
        occ[k:k + 4, :] = O
        occ[:, k:k + 4] = O
        for j in range(0, 400, 80):
            occ[k:k + 4, j + 30:j + 48] = F
            occ[j + 30:j + 48, k:k + 4] = F
    return occ


def test_cache_and_speed_on_a_400_map():
    grid = GridSpec(0.0, 0.0, RES, 400, 400)
    occ = _rooms_400(np.random.default_rng(0))
    planner = LocalPlanner(resolution=RES)
    here, target = [5.0, 0.0, 5.0], (8.0, 7.0)
    planner.act(occ, grid, here, 0.0, target)
    assert not planner.last_plan.cached
    planner.act(occ, grid, here, 0.0, target)
    assert planner.last_plan.cached
    changed = occ.copy()
    changed[390, 390] = U
    planner.act(changed, grid, here, 0.0, target)
    assert not planner.last_plan.cached


# --------------------------------------------------------------------------- the step check


def test_a_step_that_cuts_a_wall_corner_is_not_taken():
    """The step 40 degrees off the +x axis from a cell centre touches the corner cell of an
    inflated wall for a tenth of a cell: points sampled every half cell along the step miss it,
    the agent's exact traversal does not, so the planner must not step forward."""
    from navkit.simulator import Agent

    grid = GridSpec(0.0, 0.0, RES, 40, 40)
    occupancy = np.full(grid.shape, F, np.uint8)
    occupancy[:, 0] = occupancy[:, -1] = occupancy[0, :] = occupancy[-1, :] = O
    planner = LocalPlanner(resolution=RES, agent_radius=0.10)
    # Robot at the centre of cell (20, 10); yaw for a step along (cos 40, sin 40) in (x, z).
    robot_xz = grid.cell_centre(20, 10)
    yaw = float(np.arctan2(-np.cos(np.radians(40)), -np.sin(np.radians(40))))
    # The obstacle cell that, once inflated by the body (2 cells), just reaches cell (20, 11)
    # ahead-and-aside: the inflated corner is cell (20, 11) itself, entered for 0.1 cell.
    inflated_corner = (20, 11)
    wall = (inflated_corner[0] - 2, inflated_corner[1])  # inflation of 2 cells reaches down to row 20
    occupancy[wall] = O
    planner.act(occupancy, grid, [robot_xz[0], 0.0, robot_xz[1]], yaw, (1.5, 1.5))
    blocked = inflate(occupancy == O, 2)
    assert blocked[inflated_corner] and not blocked[20, 10]
    t = np.arange(1, 11) * RES / 2  # the old sampled sweep's points
    rows, cols = grid.world_to_cell(robot_xz[0] + np.cos(np.radians(40)) * t, robot_xz[1] + np.sin(np.radians(40)) * t)
    assert not blocked[rows, cols].any()  # sampling would call the step clear
    assert not planner._step_clear(grid, (20, 10), robot_xz, yaw, planner.agent_cells)
    agent = Agent(~blocked & (occupancy == F), grid, [robot_xz[0], 0.0, robot_xz[1]], yaw)
    assert agent.step(MOVE_FORWARD)  # and the agent would have collided


def test_a_step_judged_clear_is_clear_for_the_agent():
    """On random cluttered rooms, from random poses clear of the inflated obstacles and random
    headings, every step the planner's check calls clear the agent (same cells: free space
    minus the 2-cell inflation) moves whole, without a collision; and most blocked ones do
    collide (the check is not merely timid)."""
    from navkit.simulator import Agent

    rng = np.random.default_rng(0)
    grid = GridSpec(0.0, 0.0, RES, 60, 60)
    planner = LocalPlanner(resolution=RES, agent_radius=0.10)
    clear_steps = blocked_steps = blocked_collide = 0
    for _ in range(10):
        occupancy = np.full(grid.shape, F, np.uint8)
        occupancy[:, :2] = occupancy[:, -2:] = occupancy[:2, :] = occupancy[-2:, :] = O
        for _ in range(14):
            r, c = rng.integers(4, 56, size=2)
            h, w = rng.integers(1, 5, size=2)
            occupancy[r:r + h, c:c + w] = O
        navigable = (occupancy == F) & ~inflate(occupancy == O, 2)
        planner.act(occupancy, grid, [1.5, 0.0, 1.5], 0.0, (1.0, 1.0))  # load this map
        cells = np.argwhere(navigable)
        for _ in range(200):
            cell = cells[rng.integers(len(cells))]
            xz = np.array(grid.cell_centre(*cell)) + rng.uniform(-0.0249, 0.0249, 2)
            yaw = float(rng.uniform(-np.pi, np.pi))
            clear = planner._step_clear(grid, tuple(int(v) for v in cell), tuple(xz), yaw, planner.agent_cells)
            collided = Agent(navigable, grid, [xz[0], 0.0, xz[1]], yaw).step(MOVE_FORWARD)
            if clear:
                clear_steps += 1
                assert not collided, (xz.tolist(), yaw)
            else:
                blocked_steps += 1
                blocked_collide += collided
    assert clear_steps > 500 and blocked_steps > 100
    assert blocked_collide == blocked_steps  # same cells, same traversal: exactly the agent's test


def _building_700():
    """35 x 35 m of 5 x 5 m rooms (walls 0.2 m) with one 0.9 m door in each wall, placed at
    random along it: a far target is reached only through a chain of doors."""
    rng = np.random.default_rng(3)
    occ = np.full((700, 700), F, dtype=np.uint8)
    occ[:4], occ[-4:], occ[:, :4], occ[:, -4:] = O, O, O, O
    for k in range(100, 700, 100):
        occ[k - 2:k + 2, :] = O
        occ[:, k - 2:k + 2] = O
    for k in range(100, 700, 100):
        for j in range(0, 700, 100):
            a, b = rng.integers(j + 10, j + 72, 2)
            occ[k - 2:k + 2, a:a + 18] = F
            occ[b:b + 18, k - 2:k + 2] = F
    return occ


def test_far_target_on_a_large_map_is_reached_through_the_guide():
    """On a map of more than GUIDE_CELLS cells a far target is planned through the coarse guide
    (the whole map is never marched), and the robot still gets there along about the shortest
    way: within 15 % (and a metre) of the geodesic distance, with no collision."""
    from navkit.geodesic import distance_field
    from navkit.localnav import GUIDE_CELLS

    occ = _building_700()
    assert occ.size > GUIDE_CELLS
    grid = GridSpec(0.0, 0.0, RES, *occ.shape)
    start, target = (1.0, 1.5), (33.5, 32.0)
    sim = Sim(occ, grid, start, 0.0)
    planner = LocalPlanner(resolution=RES)
    guided, windows = 0, []
    trajectory, reached = [sim.position.copy()], False
    for _ in range(900):
        if np.hypot(sim.position[0] - target[0], sim.position[2] - target[1]) < 0.2:
            reached = True
            break
        action = planner.act(occ, grid, sim.position, sim.yaw, target)
        plan = planner.last_plan
        guided += "guide" in plan.extra
        if plan.window is not None:
            windows.append((plan.window[1] - plan.window[0]) * (plan.window[3] - plan.window[2]))
        assert not sim.step(action)
        trajectory.append(sim.position.copy())
    assert reached
    assert guided > 100
    assert max(windows) < occ.size / 4  # never the whole map
    navigable = sim.navigable
    goal_field = distance_field(navigable, np.array([grid.world_to_cell(*target)]), resolution=RES)
    geodesic = goal_field[grid.world_to_cell(*start)]
    length = np.hypot(*np.diff(np.array(trajectory)[:, [0, 2]], axis=0).T).sum()
    assert length <= 1.15 * geodesic + 1.0, (length, geodesic)


def test_guide_off_plans_as_before_on_a_large_map():
    """guide_cells=0 marches the robot-target window (and the map where it holds no path) as on
    a small map; with the guide on, a near target on a large map gets the very same plan."""
    occ = _building_700()
    grid = GridSpec(0.0, 0.0, RES, *occ.shape)
    here, target = [2.0, 0.0, 2.0], (3.5, 4.0)
    plain = LocalPlanner(resolution=RES, guide_cells=0)
    guided = LocalPlanner(resolution=RES)
    assert plain.act(occ, grid, here, 0.3, target) == guided.act(occ, grid, here, 0.3, target)
    assert "guide" not in guided.last_plan.extra
    assert np.array_equal(plain.last_plan.path, guided.last_plan.path)
    assert plain.last_plan.distance == guided.last_plan.distance


def test_a_static_map_is_planned_on_the_whole_map():
    """The known-map planner's map never changes: its field is the whole map's, marched once,
    never a window's (a window holding only a longer way round, and the next step's window
    none, sent a robot on a real floor back and forth for 500 steps)."""
    occupancy = np.full((120, 90), F, np.uint8)
    occupancy[:, 45] = O
    occupancy[100:108, 45] = F  # the one door, outside the window around robot and target
    grid = GridSpec(0.0, 0.0, RES, *occupancy.shape)
    robot, target = grid.cell_centre(40, 20), grid.cell_centre(40, 70)
    static = LocalPlanner()
    static.act(occupancy, grid, [robot[0], 0.0, robot[1]], 0.0, target, static_map=True)
    changing = LocalPlanner()
    changing.act(occupancy, grid, [robot[0], 0.0, robot[1]], 0.0, target)
    assert static.last_plan.window == (0, 120, 0, 90)
    assert changing.last_plan.window == (0, 120, 0, 90)  # its window has no way: the whole map
    occupancy[30:38, 45] = F  # a second door, inside the window
    static.reset(), changing.reset()
    static.act(occupancy, grid, [robot[0], 0.0, robot[1]], 0.0, target, static_map=True)
    changing.act(occupancy, grid, [robot[0], 0.0, robot[1]], 0.0, target)
    assert static.last_plan.window == (0, 120, 0, 90)
    assert changing.last_plan.window != (0, 120, 0, 90)
    assert static.last_plan.distance == pytest.approx(changing.last_plan.distance, abs=1e-9)


def test_a_jump_on_an_unchanged_map_does_not_excuse_a_lack_of_progress():
    """Distances that jump by metres while the map stays the same (the robot shuttling between
    two plans) still count as no progress, so the recovery starts after ``stuck_steps``."""
    planner = LocalPlanner(stuck_steps=10)
    stuck = [planner._stuck(d, map_changed=False) for d in [14.9, 19.9] * 10]
    assert not any(stuck[:10]) and stuck[10]
    planner = LocalPlanner(stuck_steps=10)  # a map that changes: a longer way is news, counted afresh
    assert not any(planner._stuck(d, map_changed=True) for d in [14.9, 19.9] * 10)
