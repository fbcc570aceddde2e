import numpy as np
import pytest

from navkit.simulator import (ACTIONS, MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT, WALL_CLEARANCE, Agent,
                          add_depth_noise, free_distance)
from navkit.errors import NavkitError
from navkit.grid import GridSpec

RES = 0.05


def open_grid(rows=40, cols=40):
    return np.ones((rows, cols), bool), GridSpec(0.0, 0.0, RES, rows, cols)


def test_actions_are_habitat_strings():
    assert ACTIONS == ("STOP", "MOVE_FORWARD", "TURN_LEFT", "TURN_RIGHT")


def test_heading_conventions():
    nav, grid = open_grid()
    agent = Agent(nav, grid, [1.0, 0.3, 1.0], 0.0)
    assert agent.step(MOVE_FORWARD) is False
    np.testing.assert_allclose(agent.position, [1.0, 0.3, 0.75], atol=1e-12)  # yaw 0 moves -z
    # TURN_LEFT three times = +90 degrees: forward is then -x.
    for _ in range(3):
        agent.step(TURN_LEFT)
    assert agent.yaw == pytest.approx(np.pi / 2)
    agent.step(MOVE_FORWARD)
    np.testing.assert_allclose(agent.position, [0.75, 0.3, 0.75], atol=1e-12)
    # One TURN_LEFT from yaw 0 then forward: 0.25 m at 30 degrees left of -z.
    agent = Agent(nav, grid, [1.0, 0.0, 1.0], 0.0)
    agent.step(TURN_LEFT)
    agent.step(MOVE_FORWARD)
    np.testing.assert_allclose(agent.position, [1.0 - 0.25 * 0.5, 0.0, 1.0 - 0.25 * np.sqrt(3) / 2], atol=1e-12)
    # TURN_RIGHT subtracts: forward moves +x after three of them.
    agent = Agent(nav, grid, [1.0, 0.0, 1.0], 0.0)
    for _ in range(3):
        agent.step(TURN_RIGHT)
    agent.step(MOVE_FORWARD)
    np.testing.assert_allclose(agent.position, [1.25, 0.0, 1.0], atol=1e-12)


def test_quaternion_convention_and_yaw_input():
    nav, grid = open_grid()
    agent = Agent(nav, grid, [1.0, 0.0, 1.0], [0.0, 0.7071, 0.0, 0.7071])
    assert agent.yaw == pytest.approx(np.pi / 2, abs=1e-4)
    agent = Agent(nav, grid, [1.0, 0.0, 1.0], 0.0)
    agent.step(TURN_LEFT)
    t = np.deg2rad(30)
    np.testing.assert_allclose(agent.rotation, [0, np.sin(t / 2), 0, np.cos(t / 2)], atol=1e-12)
    # Twelve left turns come back to the start heading (wrapped yaw).
    for _ in range(11):
        agent.step(TURN_LEFT)
    assert abs(np.sin(agent.yaw)) < 1e-9 and np.cos(agent.yaw) == pytest.approx(1.0)
    assert -np.pi <= agent.yaw < np.pi


def test_stop_does_nothing():
    nav, grid = open_grid()
    agent = Agent(nav, grid, [1.0, 0.0, 1.0], 0.4)
    before = agent.position, agent.yaw
    assert agent.step(STOP) is False
    np.testing.assert_array_equal(agent.position, before[0])
    assert agent.yaw == before[1]


def wall_grid():
    # A one-cell (5 cm) wall across row 10: its near face (seen from larger z) is at z = 0.55.
    nav, grid = open_grid()
    nav[10, :] = False
    return nav, grid


def test_long_step_does_not_pass_through_thin_wall():
    nav, grid = wall_grid()
    # Centre 0.1 m beyond the wall face; a 1 m step would land far past the 5 cm wall.
    agent = Agent(nav, grid, [1.0, 0.0, 0.65], 0.0, forward_step=1.0)
    assert agent.step(MOVE_FORWARD) is True
    x, _, z = agent.position
    assert x == pytest.approx(1.0)
    assert z == pytest.approx(0.55 + WALL_CLEARANCE, abs=1e-9)
    assert nav[agent.cell]
    # Pushing again makes no progress and still collides.
    assert agent.step(MOVE_FORWARD) is True
    assert agent.position[2] >= 0.55


def test_partial_step_stops_at_wall():
    nav, grid = wall_grid()
    agent = Agent(nav, grid, [1.0, 0.0, 0.70], 0.0)  # 0.15 m from the face, step 0.25 m
    assert agent.step(MOVE_FORWARD) is True
    moved = 0.70 - agent.position[2]
    assert moved == pytest.approx(0.15 - WALL_CLEARANCE, abs=1e-9)
    # A step that ends just short of the wall is no collision.
    agent = Agent(nav, grid, [1.0, 0.0, 0.81], 0.0)
    assert agent.step(MOVE_FORWARD) is False
    assert agent.position[2] == pytest.approx(0.56)


def test_no_squeeze_between_diagonal_cells():
    # Blocked cells (5, 4) and (4, 5) touch only at the corner (x, z) = (0.25, 0.25). A
    # 45-degree ray from (0.45, 0.45) towards -x, -z passes exactly through that corner
    # (0.28 m away), and a 0.35 m step would end beyond it, in the free cell (4, 4).
    nav, grid = open_grid(10, 10)
    nav[5, 4] = False
    nav[4, 5] = False
    agent = Agent(nav, grid, [0.45, 0.0, 0.45], np.pi / 4, forward_step=0.35)
    assert agent.step(MOVE_FORWARD) is True
    assert agent.position[0] > 0.25 and agent.position[2] > 0.25
    assert nav[agent.cell]


def test_leaving_the_grid_is_a_collision():
    nav, grid = open_grid(10, 10)
    agent = Agent(nav, grid, [0.25, 0.0, 0.1], 0.0)
    assert agent.step(MOVE_FORWARD) is True
    assert agent.position[2] == pytest.approx(WALL_CLEARANCE, abs=1e-9)
    assert grid.contains(*agent.cell)


def test_free_distance_matches_fine_sampling():
    # Independent check: march along the ray in 0.1 mm steps and find the first sample in a
    # blocked cell; the exact traversal must agree to within the sampling step.
    rng = np.random.default_rng(3)
    rows = cols = 30
    grid = GridSpec(-0.3, 0.2, RES, rows, cols)
    nav = rng.random((rows, cols)) > 0.25
    free_cells = np.argwhere(nav)
    checked = blocked_seen = 0
    for _ in range(150):
        r, c = free_cells[rng.integers(len(free_cells))]
        x0, z0 = grid.cell_centre(r, c)
        start = np.array([x0, z0]) + rng.uniform(-0.02, 0.02, 2)
        angle = rng.uniform(0, 2 * np.pi)
        direction = np.array([np.cos(angle), np.sin(angle)])
        length = 0.4
        distance, blocked = free_distance(nav, grid, start, direction, length)
        s = np.arange(0.0, length + 1e-12, 1e-4)
        pts = start + s[:, None] * direction
        pr, pc = grid.world_to_cell(pts[:, 0], pts[:, 1])
        inside = grid.contains(pr, pc)
        ok = np.zeros(len(s), bool)
        ok[inside] = nav[pr[inside], pc[inside]]
        if ok.all():
            assert not blocked and distance == length
        else:
            blocked_seen += 1
            first = s[np.argmin(ok)]
            assert blocked
            assert first - 1e-4 - 1e-9 <= distance <= first + 1e-9
        checked += 1
    assert blocked_seen > 20 and checked == 150


def test_random_walk_stays_navigable():
    rng = np.random.default_rng(0)
    nav, grid = open_grid(40, 40)
    nav[rng.random(nav.shape) < 0.15] = False
    r, c = np.argwhere(nav)[0]
    x, z = grid.cell_centre(r, c)
    agent = Agent(nav, grid, [x, 0.1, z], 0.3)
    collisions = 0
    for action in rng.choice(ACTIONS[1:], size=400, p=[0.6, 0.2, 0.2]):
        before = agent.position
        collided = agent.step(action)
        collisions += collided
        assert nav[agent.cell]
        assert agent.position[1] == 0.1
        step = np.linalg.norm(agent.position - before)
        assert step <= 0.25 + 1e-12
        if action == MOVE_FORWARD and not collided:
            assert step == pytest.approx(0.25)
    assert collisions > 0


def test_validation():
    nav, grid = wall_grid()
    with pytest.raises(NavkitError, match="off the map"):
        Agent(nav, grid, [-1.0, 0.0, 0.5], 0.0)
    with pytest.raises(NavkitError, match="not navigable"):
        Agent(nav, grid, [1.0, 0.0, 0.52], 0.0)
    with pytest.raises(NavkitError, match="bool array"):
        Agent(nav.astype(np.uint8), grid, [1.0, 0.0, 1.0], 0.0)
    with pytest.raises(NavkitError, match="quaternion"):
        Agent(nav, grid, [1.0, 0.0, 1.0], [0.0, 1.0])
    agent = Agent(nav, grid, [1.0, 0.0, 1.0], 0.0)
    with pytest.raises(NavkitError, match="unknown action"):
        agent.step("JUMP")


def test_depth_noise():
    rng = np.random.default_rng(0)
    depth = np.full((200, 200), 2.0, np.float32)
    depth[:10] = 0.0
    noisy = add_depth_noise(depth, sigma=0.05, rng=rng)
    assert noisy.dtype == np.float32
    assert np.all(noisy[:10] == 0)
    assert np.std(noisy[10:] - 2.0) == pytest.approx(0.05, rel=0.05)
    assert abs(np.mean(noisy[10:] - 2.0)) < 0.005
    mult = add_depth_noise(depth, sigma=0.1, rng=np.random.default_rng(1), multiplicative=True)
    assert np.std(mult[10:] / 2.0 - 1.0) == pytest.approx(0.1, rel=0.05)
    np.testing.assert_array_equal(add_depth_noise(depth, sigma=0.05, rng=np.random.default_rng(5)),
                                  add_depth_noise(depth, sigma=0.05, rng=np.random.default_rng(5)))
    np.testing.assert_array_equal(add_depth_noise(depth, sigma=0.0, rng=rng), depth)
    far = add_depth_noise(np.full((50, 50), 9.99, np.float32), sigma=1.0, rng=rng, max_depth=10.0)
    assert far.max() <= 10.0 and far.min() >= 0.0


def test_a_diagonal_step_brushing_one_blocked_corner_counts_as_a_collision():
    # With only one of the two cells blocked the corner is open on one side; the ray brushes
    # the blocked cell's corner point, which counts as touching it (conservative).
    nav, grid = open_grid(10, 10)
    nav[5, 4] = False
    agent = Agent(nav, grid, [0.45, 0.0, 0.45], np.pi / 4, forward_step=0.35)
    assert agent.step(MOVE_FORWARD) is True
    # Well away from any blocked cell the same heading moves the full step.
    nav, grid = open_grid(10, 10)
    agent = Agent(nav, grid, [0.45, 0.0, 0.45], np.pi / 4, forward_step=0.35)
    assert agent.step(MOVE_FORWARD) is False
    np.testing.assert_allclose(agent.position[[0, 2]], 0.45 - 0.35 / np.sqrt(2), atol=1e-12)
