"""Local navigation: one discrete action at a time toward a target point.

The planner computes the geodesic travel-time field to the target (:mod:`navkit.geodesic`)
over traversable cells: free cells (and unknown ones when ``unknown_is_free``) kept clear of
obstacles by an inflation of ``agent_radius`` (the body: a hard constraint). Clearance beyond
the body is a soft preference: within ``clearance`` metres of the inflated obstacles cells
are slower (down to ``min_speed``), so paths run down the middle of doors and corridors yet
still take a narrow passage when going round would cost more. It walks a short ``lookahead``
down the field, aims at the farthest point of that stretch it can see along a clear chord,
and turns when the heading error exceeds half the turn angle, else moves forward. The
caller decides when to ``STOP``.

Narrow passages are where local planners fail (the paper's failures were mostly there), so
the inflation is a ladder: when the robot or the target lies inside the inflated space, or
no path exists at one level, the next smaller inflation is tried, down to 0 cells. A door of
0.8 m (16 cells) stays 12 cells open at the top rung; at every rung the front never crosses an
obstacle cell nor squeezes through a corner-only gap, so no path goes through a wall.

Collisions the caller reports (:meth:`LocalPlanner.record_collision`) leave an obstacle in
the cell just ahead of the robot, for all later planning until :meth:`LocalPlanner.reset`.
When stuck (several collisions in a row, or no progress toward the target for many steps)
the planner runs a recovery: turn away by about 90 degrees (alternating sides) and step
forward, then plans afresh.

The field is cached while the map, the collision memory and the target are unchanged, and
is computed on a window around robot and target, falling back to the whole map only when
the window holds no path (a cheap connectivity check rules out hopeless full-map marches).

Large maps (more than ``guide_cells``, 400k cells: a real or campus floor, never a generated
apartment or office) cannot afford a fine field of a far target every step: it covers every
cell nearer the target than the robot, a second of marching on a 60 x 120 m floor. There a
far target (a window of more than ``guide_window_cells``), or one whose window holds no path,
is planned through a coarse guide field (:meth:`LocalPlanner._guide`: 40 cm cells kept 35 cm
off obstacles, so no straight wall is crossed and every door wider than 0.7 m stays open):
the robot heads for the point 3 m along the guide's path, planned exactly as a near target
is, and the plan's distance adds the guide's distance from there. Where that guide has no way
(a passage under 0.7 m) a finer one takes over (20 cm cells kept 20 cm off obstacles). The
route is the guide's where it chooses another way round than the fine field would (a near
tie); the last metres to the target are planned exactly. Only when no guide gives a path is
the whole map marched. A map that does not change (``act(static_map=True)``, the known-map
planner's) is marched whole once and planned on exactly.

Headings follow docs/design.md section 2: yaw 0 faces -z, positive yaw turns left, ``TURN_LEFT`` adds the
turn angle; forward is ``(-sin yaw, -cos yaw)`` in (x, z), so facing -z means rows decreasing.
"""

from dataclasses import dataclass, field

import cv2
import numpy as np

from navkit.simulator import sweep_blocked
from navkit.errors import NavkitError
from navkit.geodesic import descend, distance_field
from navkit.geometry import AGENT, radius_cells, wrap_angle
from navkit.grid import FREE, OCCUPIED, RESOLUTION, UNKNOWN, GridSpec, block_any, edge_components, inflate

MOVE_FORWARD = "MOVE_FORWARD"
TURN_LEFT = "TURN_LEFT"
TURN_RIGHT = "TURN_RIGHT"

#: Maps of more cells than this (1,000 m2 at 5 cm: larger than any generated apartment or
#: office) are not marched whole at every step (LocalPlanner's guide_cells) ...
GUIDE_CELLS = 400_000
#: ... and on them a window of more cells than this (10 x 10 m) is planned through the guide.
GUIDE_WINDOW_CELLS = 40_000
#: Metres beyond the robot's guide distance that the guide's field is marched.
GUIDE_SLACK = 5.0


def heading_error(position_xz, yaw: float, point_xz) -> float:
    """Signed angle (radians, positive = to the left) from heading ``yaw`` to ``point_xz``.

    >>> round(float(np.degrees(heading_error((0, 0), 0.0, (-1.0, 0.0)))), 6)
    90.0
    """
    dx = float(point_xz[0]) - float(position_xz[0])
    dz = float(point_xz[1]) - float(position_xz[1])
    # Forward is (-sin t, -cos t), so the heading of direction (dx, dz) is atan2(-dx, -dz).
    return float(wrap_angle(np.arctan2(-dx, -dz) - yaw))


def _disk_offsets(radius: int) -> np.ndarray:
    r = int(radius)
    dr, dc = np.mgrid[-r:r + 1, -r:r + 1]
    keep = dr ** 2 + dc ** 2 <= r * r
    return np.stack([dr[keep], dc[keep]], axis=1)


@dataclass
class _Plan:
    """What one call decided, kept on the planner as ``last_plan`` for callers and plots."""

    status: str = "none"                # "path", "no_path", "recovery"
    level: int | None = None            # inflation (cells) the path was planned with
    path: np.ndarray | None = None      # (n, 2) float (row, col) down the field, lookahead long
    aim_xz: tuple | None = None         # the point steered at
    distance: float = float("inf")      # field value at the robot (travel time, metres at unit speed)
    cached: bool = False
    window: tuple | None = None         # (row0, row1, col0, col1) of the field's window
    extra: dict = field(default_factory=dict)


class LocalPlanner:
    """Turn a target point into the next discrete action.

    Parameters
    ----------
    resolution : float
        Map cell width in metres (must match the grid passed to :meth:`act`).
    agent_radius : float
        Metres; obstacles are inflated by it (rounded up to cells) at the top rung.
    forward_step, turn_angle : float
        The action sizes (metres, radians).
    clearance : float
        Metres beyond the body over which cells are slowed, so paths keep away from walls
        when there is room.
    min_speed : float
        Relative speed (0, 1] right at the edge of the inflated obstacles.
    lookahead : float
        Metres along the path to aim at.
    heading_tolerance : float, optional
        Radians; turn when the heading error exceeds it. Defaults to half the turn angle.
    window_margin : float
        Metres added around the robot-target box for the windowed field.
    stuck_collisions, stuck_steps : int
        Recovery after this many collisions in a row, or this many calls without getting
        ``progress`` metres closer to the target.
    progress : float
        Metres of field distance that count as progress.
    recovery_turns, recovery_forward : int
        Turns, then forward steps, of a recovery.
    guide_cells, guide_window_cells : int
        On a map of more than ``guide_cells`` cells, a robot-target window of more than
        ``guide_window_cells`` cells (a far target) or one that holds no path is not marched,
        nor the whole map: the robot heads for a point ``guide_lookahead`` metres along a
        coarse guide path instead (:meth:`_guide`). ``guide_cells=0``: always march.
    guide_factor, guide_clearance, guide_lookahead
        The guide's cell size (map cells per side), the clearance (metres) it keeps from
        obstacles, and how far along it (metres) the intermediate target lies.
    """

    def __init__(self, *, resolution: float = RESOLUTION, agent_radius: float = AGENT.radius,
                 forward_step: float = AGENT.forward_step, turn_angle: float = AGENT.turn_angle,
                 clearance: float = 0.15, min_speed: float = 0.25, lookahead: float = 0.4,
                 heading_tolerance: float | None = None, window_margin: float = 1.5,
                 stuck_collisions: int = 3, stuck_steps: int = 30, progress: float = 0.1,
                 recovery_turns: int = 3, recovery_forward: int = 2, guide_cells: int = GUIDE_CELLS,
                 guide_window_cells: int = GUIDE_WINDOW_CELLS, guide_factor: int = 8, guide_clearance: float = 0.35, guide_lookahead: float = 3.0):
        if not 0 < min_speed <= 1:
            raise NavkitError(f"min_speed must lie in (0, 1], got {min_speed}")
        if not resolution > 0 or agent_radius < 0 or clearance < 0 or not lookahead > 0:
            raise NavkitError("LocalPlanner needs resolution > 0, agent_radius >= 0, clearance >= 0 "
                              f"and lookahead > 0; got {resolution}, {agent_radius}, {clearance}, {lookahead}")
        self.resolution = float(resolution)
        self.agent_radius = float(agent_radius)
        self.forward_step = float(forward_step)
        self.turn_angle = float(turn_angle)
        self.lookahead = float(lookahead)
        self.heading_tolerance = float(turn_angle / 2.0 if heading_tolerance is None else heading_tolerance)
        self.window_margin = float(window_margin)
        self.stuck_collisions = int(stuck_collisions)
        self.stuck_steps = int(stuck_steps)
        self.progress = float(progress)
        self.recovery_turns = int(recovery_turns)
        self.recovery_forward = int(recovery_forward)
        self.guide_cells = int(guide_cells)
        self.guide_window_cells = int(guide_window_cells)
        self.guide_factor = int(guide_factor)
        self.guide_inflation = int(np.ceil(float(guide_clearance) / self.resolution - 1e-9))
        self.guide_lookahead = float(guide_lookahead)
        if self.guide_factor < 1 or self.guide_lookahead <= 0:
            raise NavkitError(f"guide_factor must be >= 1 and guide_lookahead > 0, got {guide_factor}, "
                              f"{guide_lookahead}")
        #: Cells of body clearance the robot needs (chord checks) and the inflation ladder.
        self.agent_cells = radius_cells(self.agent_radius, self.resolution)
        self.levels = tuple(range(self.agent_cells, -1, -1))
        #: (coarse cell size, clearance in cells) of each guide, coarsest first: the second,
        #: half as coarse with the clearance the agent needs plus two cells, where the first
        #: closes the way (a door narrower than twice its clearance).
        fine_factor = max(self.guide_factor // 2, 1)
        self.guide_rungs = ((self.guide_factor, self.guide_inflation),
                            (fine_factor, max(self.agent_cells + 2, fine_factor)))
        self.clearance_cells = float(clearance) / self.resolution
        self.min_speed = float(min_speed)
        self.reset()

    # ------------------------------------------------------------------ state

    def reset(self) -> None:
        """Forget collisions, cached fields, progress and any recovery in progress."""
        self._collision_xz = np.zeros((0, 2))
        self._cache_key = None
        self._fields = {}
        self._inflated = {}
        self._guides = {}
        self._guide_value = {}
        self._recovery = []
        self._recoveries = 0
        self._collisions_in_a_row = 0
        self._last_action = None
        self._dodge = None
        self._collided_since_last = False
        self._target_key = None
        self._best = np.inf
        self._previous = np.inf
        self._since_progress = 0
        self.last_plan = _Plan()

    def record_collision(self, position, yaw: float) -> None:
        """Remember that the last forward step collided: the cell just ahead is an obstacle.

        ``position`` is where the blocked step stopped (the body touching the obstacle), not
        where it began: the cell ``agent_radius`` plus one cell ahead of it along ``yaw`` is
        marked. From the step's start that cell would lie on free floor beside the robot.
        """
        position = np.asarray(position, dtype=float).reshape(-1)
        ahead = self.agent_radius + self.resolution
        point = (position[0] - np.sin(yaw) * ahead, position[2] - np.cos(yaw) * ahead)
        self._collision_xz = np.vstack([self._collision_xz, point])
        self._collisions_in_a_row += 1
        self._collided_since_last = True

    def collision_mask(self, grid: GridSpec) -> np.ndarray:
        """Bool grid of the cells the collision memory marks as obstacles."""
        mask = np.zeros(grid.shape, dtype=bool)
        if len(self._collision_xz):
            rows, cols = grid.world_to_cell(self._collision_xz[:, 0], self._collision_xz[:, 1])
            inside = grid.contains(rows, cols)
            mask[rows[inside], cols[inside]] = True
        return mask

    # ------------------------------------------------------------------ acting

    def act(self, occupancy, grid: GridSpec, position, yaw: float, target_xz, *,
            unknown_is_free: bool = False, static_map: bool = False) -> str:
        """The next action toward ``target_xz``: ``MOVE_FORWARD``, ``TURN_LEFT`` or ``TURN_RIGHT``.

        Parameters
        ----------
        occupancy : uint8 ndarray (R, C)
            0 unknown, 1 occupied, 2 free, on ``grid``.
        grid : GridSpec
        position : (3,) world position [x, y, z]
        yaw : float
            Heading in radians (0 faces -z, positive to the left).
        target_xz : (2,) world (x, z) of the target; off the grid it is clipped onto it.
        unknown_is_free : bool
            Plan through unknown cells too (optimistic exploration).
        static_map : bool
            The map does not change from call to call (the known-map planner's ground truth):
            the whole map's field to the target is then marched once and planned on exactly,
            rather than on a window around robot and target (or, on a large map, through the guide).
        """
        occupancy = np.asarray(occupancy)
        if occupancy.shape != grid.shape:
            raise NavkitError(f"occupancy has shape {occupancy.shape} but the grid is {grid.shape}; "
                              "pass the map that goes with this GridSpec")
        if abs(grid.resolution - self.resolution) > 1e-9:
            raise NavkitError(f"the grid's resolution {grid.resolution} differs from the planner's "
                              f"{self.resolution}; build LocalPlanner(resolution=grid.resolution)")
        position = np.asarray(position, dtype=float).reshape(-1)
        if position.size != 3:
            raise NavkitError(f"position must be [x, y, z], got {position.tolist()}")
        robot_xz = (position[0], position[2])
        r, c = grid.world_to_cell(*robot_xz)
        if not grid.contains(r, c):
            raise NavkitError(f"the robot at x={robot_xz[0]:.2f}, z={robot_xz[1]:.2f} is off the map; "
                              "check the pose or grow the map's bounds")
        robot = (int(r), int(c))
        tr, tc = grid.world_to_cell(float(target_xz[0]), float(target_xz[1]))
        target = (int(np.clip(tr, 0, grid.rows - 1)), int(np.clip(tc, 0, grid.cols - 1)))
        target_xz = (float(target_xz[0]), float(target_xz[1]))

        # A forward step that brought no collision report ends a run of collisions.
        if self._last_action == MOVE_FORWARD and not self._collided_since_last:
            self._collisions_in_a_row = 0
        self._collided_since_last = False
        if self._target_key != target:
            self._target_key = target
            self._best, self._previous, self._since_progress = np.inf, np.inf, 0

        if self._recovery:
            return self._emit(self._recovery.pop(0), _Plan(status="recovery"))

        map_changed = self._refresh_cache(occupancy, grid, target, unknown_is_free)
        plan = self._plan(grid, robot, robot_xz, target, target_xz, static_map=static_map)
        if plan.status == "path":
            aim = plan.aim_xz
        else:
            aim = target_xz  # no path known: head straight for it and let collisions teach us
            plan.aim_xz = aim

        if self._stuck(plan.distance, map_changed=map_changed):
            side = TURN_LEFT if self._recoveries % 2 == 0 else TURN_RIGHT
            self._recoveries += 1
            self._recovery = [side] * self.recovery_turns + [MOVE_FORWARD] * self.recovery_forward
            self._collisions_in_a_row, self._since_progress = 0, 0
            self._best = np.inf
            self._dodge = None
            return self._emit(self._recovery.pop(0), _Plan(status="recovery", extra={"stuck": True}))

        error = heading_error(robot_xz, yaw, aim)
        plan.extra["heading_error"] = error
        action = self._steer(grid, robot, robot_xz, yaw, error, plan)
        return self._emit(action, plan)

    def _steer(self, grid, robot, robot_xz, yaw, error, plan) -> str:
        """Turn toward the aim beyond the tolerance, else step forward if the step is clear.

        A step is clear when its straight sweep stays off obstacles inflated by the body. When
        the robot faces its aim but the step is blocked (cutting a door's corner), it dodges:
        it turns to the side whose step is clear and closer to the aim, and steps forward on
        the first clear heading up to 90 degrees off the aim, rather than turning straight back
        into the blocked heading (that would loop): a sideways step still loses no ground.
        """
        level = plan.level if plan.level is not None else self.agent_cells
        clear = self._step_clear(grid, robot, robot_xz, yaw, level)
        plan.extra["step_clear"] = clear
        tolerance = np.pi / 2 if self._dodge else self.heading_tolerance
        if abs(error) <= tolerance and clear:
            self._dodge = None
            return MOVE_FORWARD
        if self._dodge is not None and abs(error) <= np.pi / 2:
            return self._dodge  # keep turning the same way until a heading is clear
        if abs(error) <= self.heading_tolerance:
            options = []
            for action, sign in ((TURN_LEFT, 1.0), (TURN_RIGHT, -1.0)):
                after = float(wrap_angle(error - sign * self.turn_angle))
                ok = self._step_clear(grid, robot, robot_xz, yaw + sign * self.turn_angle, level)
                options.append((not ok, abs(after), action))
            self._dodge = min(options)[2]
            return self._dodge
        self._dodge = None
        return TURN_LEFT if error > 0 else TURN_RIGHT

    def _step_clear(self, grid, robot, robot_xz, yaw, level) -> bool:
        """Whether a forward step from here along ``yaw`` keeps the body off obstacles."""
        check = min(self.agent_cells, level)
        while check > 0 and self._inflated_obstacles(check)[robot]:
            check -= 1
        blocked = self._inflated_obstacles(check) if check > 0 else self._obstacles
        # The agent's own exact traversal of the step, not points sampled along it: a sampled
        # sweep can slip past the corner of a blocked cell that the agent then bumps into.
        # The robot's own cell is not judged (at check 0 it may stand on a mapped obstacle).
        direction = (-np.sin(yaw), -np.cos(yaw))
        if blocked[robot]:
            blocked = blocked.copy()
            blocked[robot] = False
        return not sweep_blocked(blocked, grid, robot_xz, direction, self.forward_step)

    def _emit(self, action: str, plan: _Plan) -> str:
        self._last_action = action
        self.last_plan = plan
        return action

    def _stuck(self, distance: float, *, map_changed: bool) -> bool:
        """Update progress bookkeeping with this call's field distance (``map_changed``: the
        map, collisions or target changed since the last call); True when stuck."""
        if np.isfinite(distance):
            if distance > self._previous + 0.5 and map_changed:
                # The map changed and the path with it: measure progress afresh (a jump on an
                # unchanged map is the robot's own doing, say stepping into a pocket: no excuse).
                self._best, self._since_progress = distance, 0
            elif distance < self._best - self.progress:
                self._best, self._since_progress = distance, 0
            else:
                self._since_progress += 1
            self._previous = distance
        else:
            self._since_progress += 1
        return (self._collisions_in_a_row >= self.stuck_collisions
                or self._since_progress >= self.stuck_steps)

    # ------------------------------------------------------------------ planning

    def _refresh_cache(self, occupancy, grid, target, unknown_is_free) -> bool:
        """Drop the fields when the map, the collision memory or the target changed; True then."""
        key = (grid, target, bool(unknown_is_free), len(self._collision_xz))
        if (self._cache_key is not None and self._cache_key[0] == key
                and np.array_equal(self._cache_key[1], occupancy)):
            return False
        self._cache_key = (key, occupancy.copy())
        self._fields = {}
        self._inflated = {}
        self._speed_maps = {}
        self._guide_free = {}
        self._obstacles = (occupancy == OCCUPIED) | self.collision_mask(grid)
        base = occupancy == FREE
        if unknown_is_free:
            base = base | (occupancy == UNKNOWN)
        self._base = base & ~self._obstacles
        return True

    def _speed(self, window) -> np.ndarray:
        """Relative speed per cell of ``window``: min_speed at the body's edge, 1 past the clearance."""
        if window not in self._speed_maps:
            r0, r1, c0, c1 = window
            # Obstacles farther than the clearance ramp cannot change a window cell's speed,
            # so a crop padded by the ramp's reach gives the same distances as the whole map.
            pad = int(np.ceil(self.agent_cells + self.clearance_cells)) + 2
            R0, C0 = max(r0 - pad, 0), max(c0 - pad, 0)
            R1, C1 = min(r1 + pad, self._obstacles.shape[0]), min(c1 + pad, self._obstacles.shape[1])
            crop = np.ascontiguousarray(~self._obstacles[R0:R1, C0:C1], dtype=np.uint8)
            # Euclidean distance (cells) from each cell centre to the nearest obstacle centre.
            room = cv2.distanceTransform(crop, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[r0 - R0:r1 - R0, c0 - C0:c1 - C0]
            if self.clearance_cells > 0:
                ramp = np.clip((room - self.agent_cells) / self.clearance_cells, 0.0, 1.0)
            else:
                ramp = np.ones_like(room)
            self._speed_maps[window] = self.min_speed + (1.0 - self.min_speed) * ramp
        return self._speed_maps[window]

    def _inflated_obstacles(self, level: int) -> np.ndarray:
        if level not in self._inflated:
            self._inflated[level] = inflate(self._obstacles, level)
        return self._inflated[level]

    def _traversable(self, level: int) -> np.ndarray:
        return self._base & ~self._inflated_obstacles(level)

    def _sources(self, traversable, target, level) -> np.ndarray:
        """Target cell, or (inside the inflation) the traversable cells within level + 1 of it."""
        if traversable[target]:
            return np.array([target])
        cells = np.array(target) + _disk_offsets(level + 1)
        rows, cols = traversable.shape
        cells = cells[(cells[:, 0] >= 0) & (cells[:, 0] < rows) & (cells[:, 1] >= 0) & (cells[:, 1] < cols)]
        return cells[traversable[cells[:, 0], cells[:, 1]]]

    def _window(self, grid, robot, target):
        m = int(np.ceil(self.window_margin / self.resolution))
        r0 = max(min(robot[0], target[0]) - m, 0)
        r1 = min(max(robot[0], target[0]) + m + 1, grid.rows)
        c0 = max(min(robot[1], target[1]) - m, 0)
        c1 = min(max(robot[1], target[1]) + m + 1, grid.cols)
        return (r0, r1, c0, c1)

    def _field(self, level, window, target):
        """Distance field (window-sized) at ``level``, cached; None when the target has no source."""
        key = (level, window, target)
        if key in self._fields:
            return self._fields[key], True
        r0, r1, c0, c1 = window
        trav = self._traversable(level)[r0:r1, c0:c1]
        local_target = (target[0] - r0, target[1] - c0)
        sources = self._sources(trav, local_target, level)
        field_ = None
        if len(sources):
            field_ = distance_field(trav, sources, resolution=self.resolution,
                                    speed=self._speed(window))
        self._fields[key] = field_
        return field_, False

    def _attach(self, field_, robot_local, level):
        """Cell where the robot joins the field: its own, or a clear one within level + 1."""
        if np.isfinite(field_[robot_local]):
            return robot_local
        cells = np.array(robot_local) + _disk_offsets(level + 1)
        rows, cols = field_.shape
        cells = cells[(cells[:, 0] >= 0) & (cells[:, 0] < rows) & (cells[:, 1] >= 0) & (cells[:, 1] < cols)]
        values = field_[cells[:, 0], cells[:, 1]]
        finite = np.isfinite(values)
        if not finite.any():
            return None
        cells, values = cells[finite], values[finite]
        cost = values + np.hypot(*(cells - np.array(robot_local)).T) * self.resolution
        for k in np.argsort(cost, kind="stable"):
            if self._clear_cells(robot_local, tuple(cells[k]), self._local_obstacles):
                return tuple(int(v) for v in cells[k])
        return None

    @staticmethod
    def _clear_cells(a, b, blocked) -> bool:
        """True when no cell of ``blocked`` lies on the segment between cell centres a and b."""
        n = int(np.ceil(2 * max(abs(b[0] - a[0]), abs(b[1] - a[1])))) + 1
        t = np.linspace(0.0, 1.0, n + 1)
        rows = np.rint(a[0] + t * (b[0] - a[0])).astype(int)
        cols = np.rint(a[1] + t * (b[1] - a[1])).astype(int)
        return not blocked[rows, cols].any()

    def _connected(self, level, robot, target) -> bool:
        """Cheap full-map check that robot's neighbourhood and the target share a component."""
        trav = self._traversable(level)
        labels, _ = edge_components(trav)
        sources = self._sources(trav, target, level)
        if not len(sources):
            return False
        near = np.array(robot) + _disk_offsets(level + 1)
        near = near[(near[:, 0] >= 0) & (near[:, 0] < trav.shape[0]) & (near[:, 1] >= 0) & (near[:, 1] < trav.shape[1])]
        robot_labels = set(labels[near[:, 0], near[:, 1]].tolist()) - {0}
        return bool(robot_labels & set(labels[sources[:, 0], sources[:, 1]].tolist()))

    def _plan(self, grid, robot, robot_xz, target, target_xz, *, static_map=False) -> _Plan:
        window = self._window(grid, robot, target)
        full = (0, grid.rows, 0, grid.cols)
        if static_map:
            # A map that never changes: the whole map's fields are marched once (kept while the
            # map and target stay) and give the exact shortest way at every step. A window's
            # field would not: where one window holds a longer way round and the next step's
            # holds none, the two plans point back at each other and the robot shuttles.
            return self._ladder(grid, robot, robot_xz, target, target_xz, full, full)
        if not self.guide_cells or grid.rows * grid.cols <= self.guide_cells:
            return self._ladder(grid, robot, robot_xz, target, target_xz, window, full)
        # A large map: a large window is not marched, nor the whole map while the guide's
        # window holds a path (_guide); the order of the ladder is kept.
        small = (window[1] - window[0]) * (window[3] - window[2]) <= self.guide_window_cells
        guides = {}  # rung -> the guide's intermediate target, computed when first needed
        for level in self.levels:
            if small:
                plan = self._try(grid, robot, robot_xz, target, target_xz, level, window)
                if plan is not None:
                    return plan
            # The coarse guide first; where it has no path (a passage narrower than its
            # clearance) or its window none at this level, the finer one.
            for rung in range(len(self.guide_rungs)):
                if rung not in guides:
                    guides[rung] = self._guide(grid, robot, target, rung) or ()
                if not guides[rung]:
                    continue
                carrot, remaining, guide_window = guides[rung]
                carrot_xz = tuple(float(v) for v in grid.cell_centre(*carrot))
                plan = self._try(grid, robot, robot_xz, carrot, carrot_xz, level, guide_window)
                if plan is not None:
                    plan.distance += remaining
                    plan.extra["guide"] = carrot_xz
                    plan.extra["guide_rung"] = rung
                    return plan
            # Neither holds a path at this level (the guide misled, or there is none): the whole
            # map, as on a small one, where the robot has a cell to start from.
            near = np.array(robot) + _disk_offsets(level + 1)
            near = near[(near[:, 0] >= 0) & (near[:, 0] < grid.rows) & (near[:, 1] >= 0) & (near[:, 1] < grid.cols)]
            if self._traversable(level)[near[:, 0], near[:, 1]].any() and self._connected(level, robot, target):
                plan = self._try(grid, robot, robot_xz, target, target_xz, level, full)
                if plan is not None:
                    return plan
        return _Plan(status="no_path")

    def _ladder(self, grid, robot, robot_xz, target, target_xz, window, full) -> _Plan:
        """At each rung of the inflation ladder, the field to ``target`` on ``window``, then on
        the whole map (``full``) where the window holds no path and the two are connected."""
        for level in self.levels:
            for win in ((window, full) if window != full else (full,)):
                if win is full and win != window and not self._connected(level, robot, target):
                    continue
                plan = self._try(grid, robot, robot_xz, target, target_xz, level, win)
                if plan is not None:
                    return plan
        return _Plan(status="no_path")

    def _try(self, grid, robot, robot_xz, target, target_xz, level, win) -> _Plan | None:
        """The plan along the field to ``target`` on window ``win`` at ``level``; None when the
        target has no source there or the robot cannot join the field."""
        field_, cached = self._field(level, win, target)
        if field_ is None:
            return None
        r0, r1, c0, c1 = win
        self._local_obstacles = self._obstacles[r0:r1, c0:c1]
        robot_local = (robot[0] - r0, robot[1] - c0)
        start = self._attach(field_, robot_local, level)
        if start is None:
            return None
        # Continuous robot position in window cell coordinates (centres at integers).
        here = ((robot_xz[1] - grid.origin_z) / self.resolution - 0.5 - r0,
                (robot_xz[0] - grid.origin_x) / self.resolution - 0.5 - c0)
        if start != robot_local:
            here = start
        line = _streamline(field_, here, self.lookahead / self.resolution)
        distance = float(field_[start]) + self.resolution * float(
            np.hypot(start[0] - robot_local[0], start[1] - robot_local[1]))
        path = line + np.array([r0, c0])
        aim = self._aim(grid, robot, robot_xz, path, level, distance, target_xz)
        return _Plan(status="path", level=level, path=path, aim_xz=aim, distance=distance,
                     cached=cached, window=win)

    def _guide(self, grid, robot, target, rung: int = 0):
        """The intermediate target for a far ``target``: (fine cell, guide distance from it to
        the target in metres), or None.

        The guide marches on cells ``guide_factor`` map cells wide, a coarse cell passable
        when one of its map cells is clear of obstacles by ``guide_clearance`` (and the
        target's own coarse cell). Whatever is connected at that clearance stays connected
        (any door wider than twice the clearance), and an obstacle band at least that wide on
        each side of a wall (a straight wall of one cell or more) holds a whole line of blocked
        coarse cells, so the guide does not pass through walls. Its field is kept while the
        coarse grid stays the same. From the robot's coarse cell (or the best finite one within
        two) the guide path descends the field; the intermediate target is its first cell
        ``guide_lookahead`` metres along, at that cell's clear map cell nearest its centre.
        """
        f, inflation = self.guide_rungs[rung]
        if rung not in self._guide_free:
            # A square of obstacle cells, not a disk: the same band beside a straight wall, and a
            # tenth of the cost on a large map.
            side = 2 * inflation + 1
            grown = cv2.dilate(self._obstacles.view(np.uint8), np.ones((side, side), np.uint8),
                               borderType=cv2.BORDER_CONSTANT, borderValue=0)
            self._guide_free[rung] = self._base & ~grown.view(bool)
        free = self._guide_free[rung]
        coarse = block_any(free, f)
        goal = (target[0] // f, target[1] // f)
        coarse[goal] = True
        here = (robot[0] // f, robot[1] // f)
        near = np.array(here) + _disk_offsets(2)
        near = near[(near[:, 0] >= 0) & (near[:, 0] < coarse.shape[0]) & (near[:, 1] >= 0)
                    & (near[:, 1] < coarse.shape[1])]
        step_m = self.resolution * f
        cached = self._guides.get((target, rung))
        field_ = start = None
        for attempt in range(2):
            limit = None
            if attempt == 0 and cached is not None and np.array_equal(cached[0], coarse):
                field_, limit = cached[1], cached[2]
            else:
                # Cells farther from the target than the robot by more than a few metres play no
                # part: the march stops there (beyond the last step's robot value; not on the
                # first march, nor after one that left the robot outside).
                if attempt == 0 and cached is not None and np.isfinite(self._guide_value.get(rung, np.inf)):
                    limit = self._guide_value[rung] + GUIDE_SLACK
                field_ = distance_field(coarse, np.array([goal]), resolution=step_m, max_distance=limit)
                self._guides = {key: value for key, value in self._guides.items() if key[0] == target}
                self._guides[target, rung] = (coarse, field_, limit)
            start, value = self._guide_start(field_, free, robot, here, near, step_m)
            if start is not None or limit is None:
                break
            cached = None  # the robot lies outside a bounded march: march the whole grid
        if start is None:
            return None
        self._guide_value[rung] = value
        steps = int(np.ceil(self.guide_lookahead / (self.resolution * f))) + 1
        path = descend(field_, start, max_steps=2 * steps)
        length = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path, axis=0).T))] * self.resolution * f
        ahead = np.flatnonzero(length >= self.guide_lookahead)
        if not ahead.size:
            return None  # the target is near along the guide: plan to it directly
        cell = tuple(int(v) for v in path[ahead[0]])
        carrot = self._clear_point(free, cell, f)
        if carrot is None:
            return None
        # The fine window holds the guide path to the intermediate target, with the margin.
        span = np.vstack([path[:ahead[0] + 1] * f + f // 2, [robot], [carrot]])
        m = int(np.ceil(self.window_margin / self.resolution))
        window = (max(int(span[:, 0].min()) - m, 0), min(int(span[:, 0].max()) + m + 1, grid.rows),
                  max(int(span[:, 1].min()) - m, 0), min(int(span[:, 1].max()) + m + 1, grid.cols))
        return carrot, float(field_[cell]), window

    def _guide_start(self, field_, free, robot, here, near, step_m):
        """Where the robot joins the guide: the cheapest coarse cell of ``near`` (field value
        plus the step to it) that a straight segment through traversable map cells reaches
        (not one behind a wall beside the robot), and its cost; (None, inf) when none."""
        cost = field_[near[:, 0], near[:, 1]] + step_m * np.hypot(*(near - np.array(here)).T)
        blocked = ~self._base
        for k in np.argsort(cost, kind="stable"):
            if not np.isfinite(cost[k]):
                break
            cell = tuple(int(v) for v in near[k])
            point = self._clear_point(free, cell, int(round(step_m / self.resolution)))  # f map cells
            if point is not None and self._clear_cells(robot, point, blocked):
                return cell, float(cost[k])
        return None, float("inf")

    def _clear_point(self, free, cell, f):
        """The cell of ``free`` in coarse cell ``cell`` (``f`` map cells wide) nearest its centre
        (map cells), or None."""
        block = free[cell[0] * f:(cell[0] + 1) * f, cell[1] * f:(cell[1] + 1) * f]
        clear = np.argwhere(block)
        if not len(clear):
            return None
        k = int(np.argmin(((clear - (f - 1) / 2.0) ** 2).sum(axis=1)))
        return cell[0] * f + int(clear[k, 0]), cell[1] * f + int(clear[k, 1])

    def _aim(self, grid, robot_cell, robot_xz, path, level, distance, target_xz):
        """The farthest point of the lookahead ``path`` (float cells) seen along a clear chord."""
        check = min(self.agent_cells, level)
        # Judge chords against obstacles inflated by the body, relaxed where the robot
        # already stands inside that inflation (it got there; it must be able to leave).
        while check > 0 and self._inflated_obstacles(check)[robot_cell]:
            check -= 1
        blocked = self._inflated_obstacles(check) if check > 0 else self._obstacles
        if distance <= self.lookahead:
            tr, tc = grid.world_to_cell(*target_xz)
            if grid.contains(tr, tc) and self._clear_cells(robot_cell, (int(tr), int(tc)), blocked):
                return target_xz
        if len(path) < 2:
            return target_xz
        best = 1  # the first streamline point, half a cell ahead: the fallback
        for k in range(len(path) - 1, 1, -1):
            if self._clear_cells(robot_cell, tuple(np.rint(path[k]).astype(int)), blocked):
                best = k
                break
        z = grid.origin_z + (path[best, 0] + 0.5) * self.resolution
        x = grid.origin_x + (path[best, 1] + 0.5) * self.resolution
        return (float(x), float(z))


def _streamline(field_, start, length_cells: float, step: float = 0.5) -> np.ndarray:
    """Points (float row, col) from ``start`` down the field's upwind gradient, ``length_cells`` long.

    A greedy walk over the 8 neighbours only moves in 45 degree steps, so a target 10 degrees
    off a grid axis would be approached straight along the axis, and aiming at its cells
    could even turn the robot the wrong way. The upwind gradient (the one-sided difference
    toward the lower neighbour on each axis, as fast marching builds the field) points along
    the true shortest path, and stays defined beside obstacles, whose ``inf`` is never lower.
    """
    rows, cols = field_.shape
    padded = np.pad(field_, 1, constant_values=np.inf)
    point = np.array(start, dtype=float)
    points = [point.copy()]
    for _ in range(int(np.ceil(length_cells / step))):
        r, c = int(np.rint(point[0])) + 1, int(np.rint(point[1])) + 1
        here = padded[r, c]
        if not np.isfinite(here) or here <= 0.0:
            break
        direction = np.zeros(2)
        for axis, (minus, plus) in enumerate(((padded[r - 1, c], padded[r + 1, c]),
                                              (padded[r, c - 1], padded[r, c + 1]))):
            if min(minus, plus) < here:
                direction[axis] = (here - plus) if plus < minus else -(here - minus)
        norm = np.hypot(*direction)
        if norm == 0.0:
            break
        nxt = point + step * direction / norm
        rr, cc = int(np.rint(nxt[0])), int(np.rint(nxt[1]))
        if not (0 <= rr < rows and 0 <= cc < cols and np.isfinite(field_[rr, cc])):
            break
        point = nxt
        points.append(point.copy())
    return np.asarray(points)
