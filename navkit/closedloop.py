"""The closed PointNav loop: render -> map -> plan -> act, one episode at a time.

Used by ``navkit eval`` (every planner) and by ``navkit label`` (the optimistic planner, with a
callback at the steps whose partial map becomes a training sample).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from navkit import simulator as actions
from navkit.errors import NavkitError
from navkit.geometry import AGENT, AgentSpec, heading_vector, quat_to_yaw
from navkit.grid import FREE, INFLATION_CELLS, OCCUPIED, UNKNOWN
from navkit.metrics import MAX_STEPS, SUCCESS_DISTANCE, episode_metrics
from navkit.grid import known_traversable
from navkit.planners import PlanningContext


class InvalidEpisode(Exception):
    """The episode cannot be run on its scene (recorded as invalid, not failed)."""


@dataclass(frozen=True)
class LoopOptions:
    """Parameters of one closed-loop run (Habitat's PointNav defaults)."""

    max_steps: int = MAX_STEPS
    success_distance: float = SUCCESS_DISTANCE
    #: The agent calls STOP when its own estimate of the distance to the goal falls below this.
    stop_distance: float = 0.15
    #: Within this distance of the goal the agent searches short action sequences that end within
    #: ``stop_distance`` (the discrete 25 cm / 30 degree moves make a plain path follower overshoot).
    endgame_distance: float = 0.8
    oracle_map: bool = False
    depth_noise: float = 0.0
    record_video: bool = False
    seed: int = 0
    #: Turn in place before planning until the camera has swept the full circle
    #: (:func:`scan_turns`). Turns add no path length, so this costs steps but no SPL.
    initial_scan: bool = False
    #: Degrees per TURN_LEFT / TURN_RIGHT: 30 as the paper's agent (docs/design.md), 10 as
    #: habitat-lab's PointNav configs. None: the scene's agent's (``turn_angle_deg`` in
    #: scene.json's ``agent``, 30 by default); a value overrides it (``eval --turn-angle``).
    turn_angle_deg: float | None = None


def scan_turns(hfov_deg: float, turn_angle_deg: float = AGENT.turn_angle_deg) -> int:
    """TURN_LEFT actions after which a camera of ``hfov_deg`` has seen every heading once:
    ceil((360 - hfov) / turn), e.g. 9 for Habitat's 90 degree camera turning 30 degrees, 27
    turning 10."""
    return max(0, math.ceil((360.0 - float(hfov_deg)) / float(turn_angle_deg) - 1e-9))


#: How far (relative, and at least in metres) the start-goal distance measured on the scene may
#: differ from the episode's recorded ``info.geodesic_distance`` before the episode is invalid:
#: it was sampled on another scene. navkit's own episodes agree exactly (100 of 100 on four
#: generated floors); the margin is wide so that episodes measured on another navigation mesh
#: (Habitat's) still run. Episodes of several goals, whose recorded distance is to the nearest
#: while navkit heads for the first, are not compared.
GEODESIC_AGREEMENT = 0.25
GEODESIC_AGREEMENT_M = 1.0


@dataclass
class EpisodeSetup:
    start: np.ndarray
    yaw: float
    goal: np.ndarray
    d0: float
    goal_field: np.ndarray  # geodesic distance to the goal on the scene's navigable grid


def prepare_episode(scene, episode) -> EpisodeSetup:
    """Check an episode against its scene; raise :class:`InvalidEpisode` saying why it cannot run."""
    from navkit.geodesic import distance_field

    gt = scene.gt
    start = np.asarray(episode["start_position"], float)
    goal = np.asarray(episode["goals"][0]["position"], float)
    rotation = np.asarray(episode["start_rotation"], float)
    if not (np.all(np.isfinite(start)) and np.all(np.isfinite(goal)) and np.all(np.isfinite(rotation))):
        raise InvalidEpisode("non-finite start, goal or rotation")
    start_cell = gt.grid.world_to_cell(start[0], start[2])
    goal_cell = gt.grid.world_to_cell(goal[0], goal[2])
    if not gt.grid.contains(*start_cell) or not gt.navigable[start_cell]:
        raise InvalidEpisode(f"start {start.round(2).tolist()} is not navigable in scene {scene.name}")
    if not gt.grid.contains(*goal_cell):
        raise InvalidEpisode(f"goal {goal.round(2).tolist()} lies outside scene {scene.name}")
    goal_field = distance_field(gt.navigable, np.array([goal_cell]), resolution=gt.grid.resolution)
    if not gt.navigable[goal_cell] or not np.isfinite(goal_field[start_cell]):
        raise InvalidEpisode(f"goal {goal.round(2).tolist()} is not reachable from the start in scene {scene.name}")
    d0 = geodesic_to_goal(goal_field, gt.grid, start, goal, gt.navigable)
    if d0 <= 0:
        raise InvalidEpisode("start and goal coincide")
    recorded = (episode.get("info") or {}).get("geodesic_distance")
    if len(episode["goals"]) == 1 and isinstance(recorded, (int, float)) and not isinstance(recorded, bool) and math.isfinite(recorded) \
            and abs(d0 - recorded) > max(GEODESIC_AGREEMENT_M, GEODESIC_AGREEMENT * recorded):
        raise InvalidEpisode(f"the recorded geodesic distance {recorded:.2f} m is {d0:.2f} m in scene {scene.name}: "
                             "the episode was made on another scene of that name (or before the scene changed); "
                             "pass the --scenes-dir it was made with, or make the episodes again")
    return EpisodeSetup(start, quat_to_yaw(rotation), goal, d0, goal_field)


def geodesic_to_goal(goal_field, grid, position, goal, navigable=None) -> float:
    """Geodesic distance from ``position`` to ``goal`` (d0 and d of the metrics).

    With ``navigable``: the exact shortest path through the navigable cells
    (:mod:`navkit.shortest_path`, guided by the fast-marching ``goal_field``), as Habitat
    measures on its navmesh. Without it: the field's value at the position's cell, which runs
    up to about 0.35 cells plus a few per cent long (see :mod:`navkit.geodesic`).
    """
    cell = grid.world_to_cell(position[0], position[2])
    if not grid.contains(*cell) or not np.isfinite(goal_field[cell]):
        return float("inf")
    offset = np.array([goal[0] - position[0], goal[2] - position[2]])
    euclid = float(np.hypot(*offset))
    if euclid < 1e-9:
        return 0.0
    if navigable is not None:
        from navkit.shortest_path import shortest_paths

        return shortest_paths(navigable, grid).distance((position[0], position[2]), (goal[0], goal[2]),
                                                        field=goal_field)
    return float(max(goal_field[cell], euclid))


@dataclass
class StepRecord:
    positions: list = field(default_factory=list)
    actions: list = field(default_factory=list)
    subgoals: list = field(default_factory=list)
    planning_ms: list = field(default_factory=list)
    frames: list = field(default_factory=list)
    maps: list = field(default_factory=list)
    final_occupancy: np.ndarray | None = None


def endgame_action(occupancy, grid, position, yaw, goal_xz, *, stop_distance, depth=4, blocked=None,
                   inflation_cells=INFLATION_CELLS, turn_angle=AGENT.turn_angle, forward_step=AGENT.forward_step):
    """First action of the shortest sequence of at most ``depth`` moves that ends within
    ``stop_distance`` of the goal; None if none. Turns are ``turn_angle`` radians, moves
    ``forward_step`` metres.

    The moves stay on known free cells clear of obstacles by the agent radius
    (``inflation_cells``) and off ``blocked`` cells (the local planner's collision memory), so a
    sequence the agent cannot drive is not chosen again and again.
    """
    if blocked is not None:
        # A remembered collision is an obstacle like any other: the body keeps clear of it too.
        occupancy = np.where(blocked, OCCUPIED, occupancy)
    traversable = known_traversable(occupancy, inflation_cells)
    # Samples half a cell apart along each step, so no single blocked cell slips between two.
    samples = int(np.ceil(2 * forward_step / grid.resolution))
    fractions = np.arange(1, samples + 1) / samples
    best = None
    for length in range(1, depth + 1):
        for sequence in itertools.product((actions.MOVE_FORWARD, actions.TURN_LEFT, actions.TURN_RIGHT), repeat=length):
            if sequence[-1] != actions.MOVE_FORWARD:
                continue  # a sequence that ends in a turn gains nothing over a shorter one
            x, z, heading = float(position[0]), float(position[2]), float(yaw)
            ok = True
            for action in sequence:
                if action == actions.TURN_LEFT:
                    heading += turn_angle
                elif action == actions.TURN_RIGHT:
                    heading -= turn_angle
                else:
                    v = heading_vector(heading)
                    for s in fractions:
                        r, c = grid.world_to_cell(x + v[0] * forward_step * s, z + v[2] * forward_step * s)
                        if not (grid.contains(r, c) and traversable[r, c]):
                            ok = False
                            break
                    x, z = x + v[0] * forward_step, z + v[2] * forward_step
                if not ok:
                    break
            if ok and np.hypot(x - goal_xz[0], z - goal_xz[1]) < stop_distance:
                best = sequence[0]
                break
        if best is not None:
            return best
    return None


def first_frontier_on_path(occupancy, path) -> tuple[int, int] | None:
    """The first cell of ``path`` (cells from the robot on) that borders unknown space."""
    if path is None or len(path) == 0:
        return None
    r, c = np.asarray(path).T
    for i in range(len(r)):
        r0, c0 = int(r[i]), int(c[i])
        window = occupancy[max(0, r0 - 1):r0 + 2, max(0, c0 - 1):c0 + 2]
        if occupancy[r0, c0] == FREE and (window == UNKNOWN).any():
            return r0, c0
        if occupancy[r0, c0] == UNKNOWN:
            return r0, c0
    return None


def run_episode(scene, renderer, episode, planner, options: LoopOptions = LoopOptions(), *, setup=None,
                on_step=None, agent_spec: AgentSpec | None = None) -> tuple[dict, StepRecord]:
    """Run one episode; return its result row (metrics and bookkeeping) and the step record.

    The robot is ``agent_spec`` (default: the scene's, :meth:`AgentSpec.from_scene`), turning
    ``options.turn_angle_deg`` where that is set: the simulator's step and turn, the mapper's
    camera height and obstacle band, the local planner's body and the endgame's inflation all
    come from it, on the scene's ground-truth grid.

    ``on_step(step, mapper, agent, setup)`` is called after every map update (the label stage
    saves training samples there). Raises :class:`InvalidEpisode` when the episode cannot run.
    """
    from navkit.simulator import Agent, add_depth_noise
    from navkit.localnav import LocalPlanner
    from navkit.mapping import Mapper, OracleMapper

    started = time.perf_counter()
    setup = setup or prepare_episode(scene, episode)
    gt = scene.gt
    grid = gt.grid
    spec = (agent_spec or AgentSpec.from_scene(scene)).with_turn_angle(options.turn_angle_deg)
    turn = spec.turn_angle
    inflation = spec.inflation_cells(grid.resolution)
    agent = Agent(gt.navigable, grid, setup.start, setup.yaw, forward_step=spec.forward_step, turn_angle=turn)
    intrinsics = renderer.intrinsics
    body = {"camera_height": spec.camera_height, "obstacle_min_height": spec.max_climb,
            "obstacle_max_height": spec.height}
    if options.oracle_map:
        mapper = OracleMapper(gt, intrinsics, floor_y=scene.floor_y, **body)
    else:
        mapper = Mapper(grid, intrinsics, floor_y=scene.floor_y, **body)
    # A recovery turns away by about 90 degrees whatever the turn angle.
    local = LocalPlanner(resolution=grid.resolution, agent_radius=spec.radius, forward_step=spec.forward_step,
                         turn_angle=turn, recovery_turns=max(1, round(90.0 / spec.turn_angle_deg)))
    planner.reset(gt=gt, agent=spec)
    rng = np.random.default_rng(options.seed)
    goal_xz = (float(setup.goal[0]), float(setup.goal[2]))
    record = StepRecord()
    path_length = 0.0
    collisions = 0
    called_stop = False
    end_reason = "max_steps"
    fallbacks = 0
    scan = scan_turns(intrinsics.hfov_deg, spec.turn_angle_deg) if options.initial_scan else 0
    for step in range(options.max_steps):
        frame = renderer.render(agent.position[None], agent.rotation[None])
        depth = frame["depth"][0]
        if options.depth_noise > 0:
            depth = add_depth_noise(depth, sigma=options.depth_noise, rng=rng)
        mapper.update(depth, frame["semantic"][0], agent.position, agent.rotation)
        if on_step is not None:
            on_step(step, mapper, agent, setup)
        if options.record_video:
            record.frames.append(frame["rgb"][0])
            record.maps.append(mapper.occupancy.copy())
        position = agent.position
        distance = float(np.hypot(position[0] - goal_xz[0], position[2] - goal_xz[1]))
        if distance < options.stop_distance:
            called_stop = True
            end_reason = "stopped"
            record.actions.append(actions.STOP)
            break
        if step < scan:
            record.subgoals.append(None)
            record.positions.append([round(float(position[0]), 4), round(float(position[2]), 4)])
            record.actions.append(actions.TURN_LEFT)
            agent.step(actions.TURN_LEFT)
            continue
        # The high-level planner sees the local planner's collision memory as obstacles, so it
        # never keeps choosing a subgoal that remembered collisions have sealed off.
        blocked = local.collision_mask(grid) if collisions else None
        seen = mapper.occupancy if blocked is None else np.where(blocked, OCCUPIED, mapper.occupancy).astype(np.uint8)
        context = PlanningContext(seen, mapper.semantic, grid, position, agent.yaw, goal_xz, step)
        t0 = time.perf_counter()
        decision = planner.plan(context)
        if decision.info.get("fallback"):
            fallbacks += 1
        occupancy = decision.occupancy if decision.occupancy is not None else mapper.occupancy
        action = None
        if distance < options.endgame_distance:
            action = endgame_action(occupancy, grid, position, agent.yaw, goal_xz, stop_distance=options.stop_distance,
                                    blocked=blocked, inflation_cells=inflation, turn_angle=turn,
                                    forward_step=spec.forward_step)
            if action is None and distance < options.success_distance - 0.02:
                # Within the success radius by the agent's own estimate and no short sequence
                # gets closer: stop here rather than wear against an obstacle.
                called_stop = True
                end_reason = "stopped"
                record.actions.append(actions.STOP)
                break
        if action is None:
            try:
                action = local.act(occupancy, grid, position, agent.yaw, decision.target_xz,
                                   unknown_is_free=decision.unknown_is_free,
                                   static_map=decision.occupancy is not None and blocked is None)
            except NavkitError:
                end_reason = "no_path"
                break
        record.planning_ms.append(round(1000 * (time.perf_counter() - t0), 2))
        subgoal = decision.subgoal_xz
        if subgoal is None and decision.unknown_is_free:
            cell = first_frontier_on_path(occupancy, local.last_plan.path)
            if cell is not None:
                x, z = grid.cell_centre(*cell)
                subgoal = (float(x), float(z))
        record.subgoals.append(None if subgoal is None else [round(subgoal[0], 3), round(subgoal[1], 3)])
        record.positions.append([round(float(position[0]), 4), round(float(position[2]), 4)])
        record.actions.append(action)
        collided = agent.step(action)
        if collided:
            collisions += 1
            # Where the step stopped, not where it began: the obstacle lies just ahead of that.
            local.record_collision(agent.position, agent.yaw)
        path_length += float(np.hypot(*(agent.position - position)[[0, 2]]))
    final = agent.position
    record.final_occupancy = mapper.occupancy.copy()
    record.positions.append([round(float(final[0]), 4), round(float(final[2]), 4)])
    d_final = geodesic_to_goal(setup.goal_field, grid, final, setup.goal, gt.navigable)
    metrics = episode_metrics(called_stop=called_stop, d0=setup.d0, path_length=path_length, d_final=d_final,
                              success_distance=options.success_distance)
    row = {
        "episode_id": str(episode["episode_id"]),
        "scene_id": str(episode["scene_id"]),
        "valid": True,
        **metrics,
        "steps": len(record.actions),
        "path_length": round(path_length, 4),
        "d0": round(setup.d0, 4),
        "d_final": round(d_final, 4) if np.isfinite(d_final) else None,
        "collisions": collisions,
        "end_reason": end_reason,
        "fallbacks": fallbacks,
        "wall_time_s": round(time.perf_counter() - started, 3),
    }
    return row, record
