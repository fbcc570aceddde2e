"""The simulated agent: discrete PointNav actions moving a point on a navigable grid.

Actions are Habitat's (docs/design.md section 2): ``STOP``, ``MOVE_FORWARD`` (0.25 m along the
heading), ``TURN_LEFT`` (+30 degrees) and ``TURN_RIGHT`` (-30 degrees). The turn is the
agent's ``turn_angle`` (30 degrees, the paper's agent, by default; habitat-lab's PointNav
configs turn 10, ``navkit eval --turn-angle 10``). ``STOP`` changes nothing; the caller ends
the episode.

Collision model. The agent is its centre point; ``navigable`` is free space already eroded
by the agent radius, so the body clears obstacles exactly when the centre lies in a
navigable cell. A forward step is traced through the grid cell by cell (exact traversal,
not sampling, so no wall however thin is skipped). If the segment reaches a cell that is not
navigable, or leaves the grid, the agent stops :data:`WALL_CLEARANCE` short of the first
blocked point along the segment and the step reports a collision. A point exactly on the
border of a blocked cell counts as blocked, and a segment through the exact corner of two
cells checks both of them, so the agent never squeezes diagonally between two blocked cells.
Unlike habitat-sim there is no sliding along walls: the blocked part of the step is lost,
and the heading never changes on contact. Depth noise is the simple Gaussian of
:func:`add_depth_noise`; habitat-sim's Redwood depth-noise model is out of scope.
"""

from __future__ import annotations

import numpy as np

from navkit.errors import NavkitError
from navkit.geometry import FORWARD_STEP, MAX_DEPTH, TURN_ANGLE, heading_vector, quat_to_yaw, wrap_angle, yaw_to_quat
from navkit.grid import GridSpec

STOP = "STOP"
MOVE_FORWARD = "MOVE_FORWARD"
TURN_LEFT = "TURN_LEFT"
TURN_RIGHT = "TURN_RIGHT"
#: Every action, in Habitat's index order (0 = STOP).
ACTIONS = (STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT)

#: How far (metres) a blocked step stops short of the first blocked point: far above float
#: rounding at scene scale, far below anything a 5 cm map can resolve.
WALL_CLEARANCE = 1e-4


def free_distance(navigable: np.ndarray, grid: GridSpec, start_xz, direction_xz, length: float) -> tuple[float, bool]:
    """Distance along a ray before it first touches a non-navigable or off-grid cell.

    Exact grid traversal (Amanatides and Woo): every cell the closed segment
    ``start + s * direction``, ``0 <= s <= length``, touches is visited in order.

    Parameters
    ----------
    navigable : (R, C) bool array
    grid : GridSpec of ``navigable``
    start_xz : (2,) world (x, z) of the start, inside a navigable cell
    direction_xz : (2,) unit direction in the (x, z) plane
    length : float, metres

    Returns
    -------
    distance : float
        ``length`` when the whole segment is navigable, else the distance to the first
        blocked point.
    blocked : bool
        Whether a blocked point lies on the segment.

    Examples
    --------
    >>> nav = np.ones((1, 5), bool); nav[0, 3] = False
    >>> g = GridSpec(0.0, 0.0, 1.0, 1, 5)
    >>> free_distance(nav, g, (0.5, 0.5), (1.0, 0.0), 4.0)
    (2.5, True)
    """
    def is_blocked(r, c):
        return not (0 <= r < grid.rows and 0 <= c < grid.cols and navigable[r, c])

    return _trace(is_blocked, grid, start_xz, direction_xz, length)


def sweep_blocked(obstacles: np.ndarray, grid: GridSpec, start_xz, direction_xz, length: float) -> bool:
    """Whether the segment from ``start_xz`` touches an ``obstacles`` cell or leaves the grid.

    The same exact traversal as :func:`free_distance` (and so as the agent's own motion), over
    a grid of obstacle cells rather than navigable ones: a planner that checks its step with
    it never takes a step the agent would find blocked on the same cells. Sampling points
    along the step instead can pass a blocked cell's corner between two samples.

    Examples
    --------
    A step 40 degrees off the +x axis from the centre of cell (0, 0) cuts the corner of cell
    (0, 1) for a tenth of a cell; points sampled every half cell along it miss that cell:

    >>> obstacles = np.zeros((3, 3), bool); obstacles[0, 1] = True
    >>> g = GridSpec(0.0, 0.0, 0.1, 3, 3)
    >>> direction = (np.cos(np.radians(40)), np.sin(np.radians(40)))
    >>> sweep_blocked(obstacles, g, (0.05, 0.05), direction, 0.2)
    True
    >>> sweep_blocked(obstacles, g, (0.05, 0.05), (0.0, 1.0), 0.2)
    False
    """
    def is_blocked(r, c):
        return not (0 <= r < grid.rows and 0 <= c < grid.cols) or bool(obstacles[r, c])

    return _trace(is_blocked, grid, start_xz, direction_xz, length)[1]


def _trace(is_blocked, grid: GridSpec, start_xz, direction_xz, length: float) -> tuple[float, bool]:
    """Amanatides-Woo traversal of a segment, stopping at the first cell ``is_blocked(r, c)``."""
    res = grid.resolution
    # Work in cell units so that cell borders are the integers.
    gx = (float(start_xz[0]) - grid.origin_x) / res
    gz = (float(start_xz[1]) - grid.origin_z) / res
    dx, dz = float(direction_xz[0]), float(direction_xz[1])
    length_cells = length / res
    col, row = int(np.floor(gx)), int(np.floor(gz))

    if is_blocked(row, col):
        return 0.0, True

    def first_crossing(g, d, cell):
        # Parameter (in cell units along the ray) of the next border crossing, and the step
        # between crossings; a border the ray starts on counts when moving away from the cell.
        if d > 0:
            return (cell + 1 - g) / d, 1.0 / d, 1
        if d < 0:
            return (g - cell) / -d, 1.0 / -d, -1
        return np.inf, np.inf, 0

    t_col, dt_col, step_col = first_crossing(gx, dx, col)
    t_row, dt_row, step_row = first_crossing(gz, dz, row)
    # A ray starting exactly on the lower border of its cell while moving in -x/-z touches
    # the neighbour at once (t = 0): the closed segment includes that border point.
    # Crossings closer than 1e-9 cells count as one corner crossing.
    while True:
        t = min(t_col, t_row)
        if t > length_cells:
            return length, False
        if abs(t_col - t_row) < 1e-9:
            # Through a corner (to rounding): the two side cells and the diagonal one all touch the point.
            if is_blocked(row, col + step_col) or is_blocked(row + step_row, col) or \
                    is_blocked(row + step_row, col + step_col):
                return t * res, True
            col += step_col
            row += step_row
            t_col += dt_col
            t_row += dt_row
        elif t_col < t_row:
            col += step_col
            t_col += dt_col
            if is_blocked(row, col):
                return t * res, True
        else:
            row += step_row
            t_row += dt_row
            if is_blocked(row, col):
                return t * res, True


class Agent:
    """A point agent on a navigable grid, moved by the discrete PointNav actions.

    Parameters
    ----------
    navigable : (R, C) bool array
        Cells the agent's centre may occupy (free space eroded by the agent radius).
    grid : GridSpec
        Placement of ``navigable`` in the world.
    position : (3,) array_like
        Start ``[x, y, z]``; ``y`` (the floor height) is kept for the whole episode.
    rotation : (4,) array_like or float
        Start rotation as a quaternion ``[x, y, z, w]`` (only its yaw is used) or a yaw in
        radians (0 faces -z, positive turns left).
    forward_step : float, keyword-only
        Metres per ``MOVE_FORWARD`` (Habitat: 0.25).
    turn_angle : float, keyword-only
        Radians per ``TURN_LEFT`` / ``TURN_RIGHT``, in (0, pi] (default 30 degrees, the
        paper's; habitat-lab's PointNav configs use 10).

    Examples
    --------
    >>> nav = np.ones((5, 5), bool)
    >>> agent = Agent(nav, GridSpec(0.0, 0.0, 0.1, 5, 5), [0.25, 0.0, 0.45], 0.0, forward_step=0.1)
    >>> agent.step(MOVE_FORWARD), np.round(agent.position, 6).tolist()
    (False, [0.25, 0.0, 0.35])
    """

    def __init__(self, navigable, grid: GridSpec, position, rotation, *, forward_step: float = FORWARD_STEP,
                 turn_angle: float = TURN_ANGLE):
        navigable = np.asarray(navigable)
        if navigable.dtype != bool or navigable.shape != grid.shape:
            raise NavkitError(f"navigable must be a bool array of the grid's shape {grid.shape}, "
                              f"got {navigable.dtype} {navigable.shape}; pass the scene's navigable map")
        position = np.asarray(position, dtype=float)
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise NavkitError(f"start position must be three finite numbers [x, y, z], got {position.tolist()}")
        if not (forward_step > 0 and np.isfinite(forward_step)):
            raise NavkitError(f"forward_step must be a positive number of metres, got {forward_step}")
        if not (np.isfinite(turn_angle) and 0 < turn_angle <= np.pi):
            raise NavkitError(f"turn_angle must be an angle in radians in (0, pi], got {turn_angle}; "
                              "pass e.g. np.deg2rad(10)")
        row, col = grid.world_to_cell(position[0], position[2])
        if not grid.contains(row, col):
            raise NavkitError(f"start position {position.tolist()} lies off the map (cell ({row}, {col}) outside "
                              f"{grid.shape}); check the episode belongs to this scene")
        if not navigable[row, col]:
            raise NavkitError(f"start position {position.tolist()} is in cell ({row}, {col}), which is not "
                              "navigable; check the episode belongs to this scene")
        self.navigable = navigable
        self.grid = grid
        self.forward_step = float(forward_step)
        self.turn_angle = float(turn_angle)
        self._position = position.copy()
        self._yaw = float(wrap_angle(_as_yaw(rotation)))

    @property
    def position(self) -> np.ndarray:
        """Current ``[x, y, z]`` (a copy)."""
        return self._position.copy()

    @property
    def yaw(self) -> float:
        """Current heading in radians, wrapped to [-pi, pi)."""
        return self._yaw

    @property
    def rotation(self) -> np.ndarray:
        """Current rotation ``[0, sin(yaw/2), 0, cos(yaw/2)]``."""
        return yaw_to_quat(self._yaw)

    @property
    def cell(self) -> tuple[int, int]:
        """(row, col) of the cell holding the agent's centre."""
        row, col = self.grid.world_to_cell(self._position[0], self._position[2])
        return int(row), int(col)

    def step(self, action: str) -> bool:
        """Apply one action; return whether it collided (only ``MOVE_FORWARD`` can).

        Raises
        ------
        NavkitError
            For an action not in :data:`ACTIONS`.
        """
        if action == MOVE_FORWARD:
            return self._move_forward()
        if action == TURN_LEFT:
            self._yaw = float(wrap_angle(self._yaw + self.turn_angle))
        elif action == TURN_RIGHT:
            self._yaw = float(wrap_angle(self._yaw - self.turn_angle))
        elif action != STOP:
            raise NavkitError(f"unknown action {action!r}; use one of {', '.join(ACTIONS)}")
        return False

    def _move_forward(self) -> bool:
        heading = heading_vector(self._yaw)
        direction = np.array([heading[0], heading[2]])
        start = self._position[[0, 2]]
        distance, blocked = free_distance(self.navigable, self.grid, start, direction, self.forward_step)
        if blocked:
            distance = max(0.0, distance - WALL_CLEARANCE)
        end = start + distance * direction
        row, col = self.grid.world_to_cell(end[0], end[1])
        if not (self.grid.contains(row, col) and self.navigable[row, col]):
            # Only reachable through rounding at a cell corner: stay put rather than leave
            # navigable space.
            return True
        self._position[0], self._position[2] = end
        return blocked


def _as_yaw(rotation) -> float:
    rotation = np.asarray(rotation, dtype=float)
    if rotation.ndim == 0:
        if not np.isfinite(rotation):
            raise NavkitError(f"start yaw must be a finite angle in radians, got {float(rotation)}")
        return float(rotation)
    if rotation.shape != (4,) or not np.all(np.isfinite(rotation)) or np.linalg.norm(rotation) < 1e-6:
        raise NavkitError(f"start rotation must be a quaternion [x, y, z, w] or a yaw angle, got {rotation.tolist()}")
    return quat_to_yaw(rotation)


def add_depth_noise(depth, *, sigma: float, rng: np.random.Generator, multiplicative: bool = False,
                    max_depth: float = MAX_DEPTH) -> np.ndarray:
    """Gaussian depth noise for robustness studies (not habitat-sim's Redwood noise model).

    Parameters
    ----------
    depth : array of float, metres, 0 = no return
    sigma : float, keyword-only
        Standard deviation: metres when additive, a fraction of the depth when
        ``multiplicative`` (``depth * (1 + sigma * n)``).
    rng : numpy.random.Generator, keyword-only
        Source of the noise; pass a seeded one for reproducible runs.
    max_depth : float, keyword-only
        Noisy depths are clipped to at most this.

    Returns
    -------
    float32 array like ``depth``. Pixels without a return stay 0; a pixel whose noisy depth
    falls to 0 or below becomes 0 (no return) rather than a negative range.
    """
    if not (sigma >= 0 and np.isfinite(sigma)):
        raise NavkitError(f"depth noise sigma must be a non-negative number, got {sigma}")
    depth = np.asarray(depth, dtype=np.float32)
    noise = rng.standard_normal(depth.shape).astype(np.float32) * np.float32(sigma)
    noisy = depth * (1 + noise) if multiplicative else depth + noise
    noisy = np.minimum(noisy, np.float32(max_depth))
    valid = (depth > 0) & (noisy > 0)
    return np.where(valid, noisy, np.float32(0.0)).astype(np.float32)
