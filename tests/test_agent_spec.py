"""One robot, one grid: every stage follows the scene's agent (scene.json ``agent``) and grid.

The small hand-made world of conftest.py, built on 10 cm cells (not 5) for a robot of radius
0.25 m (not 0.10) that climbs 0.9 m (not 0.2: the 0.8 m table becomes a step), carries its
camera 1.1 m up (not 1.25) and steps 0.3 m (not 0.25). The expected numbers are worked out by
hand in each test.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from conftest import SMALL_SCENE_BOXES, box_mesh
from navkit import simulator as actions
from navkit.geometry import AGENT, AgentSpec, yaw_to_quat
from navkit.grid import FREE, INFLATION_CELLS, OCCUPIED, RESOLUTION, UNKNOWN, GridSpec

AGENT_JSON = {"radius": 0.25, "max_climb": 0.9, "camera_height": 1.1, "forward_step": 0.3}
CELL = 0.1
#: The table's footprint (x 0.5..1.0, z 0.5..1.0), well inside its edges.
TABLE_XZ = (0.75, 0.75)


@pytest.fixture(scope="module")
def wide_scene(tmp_path_factory):
    """The small scene on 10 cm cells with the robot of AGENT_JSON in its scene.json."""
    from navkit.scene.gtmaps import compute_gt_maps
    from navkit.scene.io import load_scene, save_scene

    spec = AgentSpec.from_dict(AGENT_JSON)
    mesh = box_mesh(SMALL_SCENE_BOXES)
    gt = compute_gt_maps(mesh, floor_y=0.0, resolution=CELL, agent_radius=spec.radius, agent_height=spec.height,
                         max_climb=spec.max_climb)
    path = save_scene(tmp_path_factory.mktemp("agent") / "wide", mesh,
                      {"floor_y": 0.0, "name": "wide", "agent": AGENT_JSON}, gt)
    return load_scene(path)


def _door_cells(gt) -> int:
    """Navigable cells across the 1 m door between rooms A and B (the wall column x 3..3.1)."""
    col = gt.grid.world_to_cell(3.05, 0.0)[1]
    return int(gt.navigable[:, col].sum())


def test_a_scene_without_agent_gets_habitat_defaults(small_scene, tmp_path):
    from navkit.stages.label import LabelOptions
    from navkit.planners import LSPPlanner
    from navkit.scene.io import load_scene

    path = tmp_path / "bare"
    shutil.copytree(small_scene, path)
    document = json.loads((path / "scene.json").read_text())
    document.pop("agent")
    (path / "scene.json").write_text(json.dumps(document))
    scene = load_scene(path)
    assert "agent" not in scene.meta
    assert AgentSpec.from_scene(scene) == scene.agent_spec == AgentSpec() == AGENT
    assert (AGENT.radius, AGENT.height, AGENT.max_climb, AGENT.camera_height, AGENT.forward_step,
            AGENT.turn_angle_deg) == (0.10, 1.5, 0.2, 1.25, 0.25, 30.0)
    # 0.10 m on 5 cm cells: 2 cells, the inflation every stage used to write as a literal.
    assert scene.gt.grid.resolution == RESOLUTION == 0.05
    assert AGENT.inflation_cells(RESOLUTION) == INFLATION_CELLS == 2
    assert LabelOptions().for_scene(scene).inflation_cells == 2
    assert LabelOptions(inflation_cells=4).for_scene(scene).inflation_cells == 4  # given: kept
    assert LSPPlanner(model=object()).inflation_for(scene.gt.grid.resolution) == 2
    # Missing keys fall back one by one; unknown keys are ignored.
    partial = AgentSpec.from_dict({"radius": 0.2, "colour": "red"})
    assert partial == AgentSpec(radius=0.2) and partial.camera_height == 1.25
    assert AgentSpec.from_dict(None) == AgentSpec.from_scene(None) == AGENT


def test_the_scene_agent_is_the_spec_and_sets_the_inflation(wide_scene):
    spec = AgentSpec.from_scene(wide_scene)
    assert spec == wide_scene.agent_spec == AgentSpec(radius=0.25, max_climb=0.9, camera_height=1.1,
                                                      forward_step=0.3)
    assert wide_scene.gt.grid.resolution == CELL
    # ceil(0.25 / 0.1) = 3 cells; the default robot would get ceil(0.1 / 0.1) = 1 here.
    assert spec.inflation_cells(CELL) == 3
    assert AGENT.inflation_cells(CELL) == 1
    assert spec.inflation_cells(0.05) == 5
    assert spec.with_turn_angle(10.0).turn_angle == pytest.approx(np.deg2rad(10.0))
    assert spec.with_turn_angle(None) is spec


def test_the_labeller_reads_the_scene_navigable_space(wide_scene):
    """The 1 m door spans N = 10 cells at 0.1 m between its jambs' cells: cell i (1..9) lies i
    cells from one jamb and 10 - i from the other, and is navigable where both exceed the
    radius in cells, 0.25 / 0.1 = 2.5: i = 3..7, 5 cells (with the default 0.10 m, i = 2..8,
    7 cells). The table (0.8 m tall) is a step for a robot climbing 0.9 m: navigable."""
    from navkit.stages import label
    from navkit.stages.label import LabelOptions
    from navkit.scene.gtmaps import compute_gt_maps

    gt = wide_scene.gt
    assert _door_cells(gt) == 5
    default = compute_gt_maps(wide_scene.mesh, floor_y=0.0, resolution=CELL)
    assert _door_cells(default) == 7
    table = gt.grid.world_to_cell(*TABLE_XZ)
    assert gt.navigable[table] and not default.navigable[table]
    try:
        label._init_worker(str(wide_scene.path), LabelOptions())
        worker = dict(label._WORKER)
    finally:
        label._WORKER.clear()
    assert np.array_equal(worker["labeller"].gt_free, gt.navigable)
    assert worker["labeller"].resolution == CELL
    assert worker["options"].inflation_cells == 3
    assert worker["renderer"].camera_height == pytest.approx(1.1)


def _tunnel_map():
    """15 x 15 cells of 0.1 m: known free on the left (columns 0..4), a wall block over
    columns 5..9 pierced by a tunnel of rows 5..9 (5 cells wide), unknown beyond (10..14).
    The tunnel's middle row lies 3 cells from its walls (rows 4 and 10): clear at an inflation
    of 2 cells, sealed at 3 (a disk of radius 3 reaches it)."""
    occupancy = np.full((15, 15), FREE, np.uint8)
    occupancy[:, 5:10] = OCCUPIED
    occupancy[5:10, 5:10] = FREE
    occupancy[:, 10:] = UNKNOWN
    return occupancy


def test_frontiers_and_planners_inflate_by_the_scene_radius(wide_scene):
    from navkit.frontiers import extract_frontiers
    from navkit.planners import LSPPlanner, PlanningContext

    spec = wide_scene.agent_spec
    occupancy = _tunnel_map()
    robot = (7, 1)
    # The frontier at the tunnel's end (column 9) is 5 cells beyond the last cell an inflation
    # of 3 lets the robot reach (column 4), more than reach_cells = 3: unreachable.
    sealed = extract_frontiers(occupancy, robot_cell=robot, inflation_cells=spec.inflation_cells(CELL))
    clear = extract_frontiers(occupancy, robot_cell=robot, inflation_cells=INFLATION_CELLS)
    assert [f.reachable for f in sealed.frontiers] == [False]
    assert [f.reachable for f in clear.frontiers] == [True]
    assert not sealed.reachable_mask[7, 6] and clear.reachable_mask[7, 6]

    planner = LSPPlanner(model=object())  # never asked: no frontier is reachable
    assert planner.inflation_for(CELL) == 1  # Habitat's robot before the scene is known
    planner.reset(gt=wide_scene.gt, agent=spec)
    assert planner.inflation_for(CELL) == 3
    grid = GridSpec(0.0, 0.0, CELL, 15, 15)
    goal = grid.cell_centre(7, 13)
    x, z = grid.cell_centre(*robot)
    context = PlanningContext(occupancy, np.zeros_like(occupancy), grid, np.array([x, 0.0, z]), 0.0,
                              (float(goal[0]), float(goal[1])), 0)
    assert planner.estimate(context)["mode"] == "none"
    assert LSPPlanner(model=object(), inflation_cells=2).inflation_for(CELL) == 2  # given: kept


def test_mapping_follows_the_grid_and_the_obstacle_band(wide_scene):
    """One frame from room A's centre looking at the table: Habitat's band (0.2, 1.5] m maps
    the 0.8 m table as an obstacle, the scene's (0.9, 1.5] does not; both on the scene's 10 cm
    grid, the camera 1.1 m up."""
    from navkit.mapping import Mapper
    from navkit.raycast import Renderer

    spec = wide_scene.agent_spec
    renderer = Renderer(wide_scene.mesh, camera_height=spec.camera_height)
    position, rotation = np.array([1.5, 0.0, 1.5]), yaw_to_quat(np.pi / 4)  # facing -x, -z
    frame = renderer.render(position[None], rotation[None])
    grid = wide_scene.gt.grid
    r0, c0 = grid.world_to_cell(0.55, 0.55)
    r1, c1 = grid.world_to_cell(0.95, 0.95)
    maps = {}
    for name, body in (("habitat", AGENT), ("scene", spec)):
        mapper = Mapper(grid, renderer.intrinsics, floor_y=0.0, camera_height=spec.camera_height,
                        obstacle_min_height=body.max_climb, obstacle_max_height=body.height)
        mapper.update(frame["depth"][0], frame["semantic"][0], position, rotation)
        maps[name] = mapper.occupancy[r0:r1 + 1, c0:c1 + 1]
    assert (maps["habitat"] == OCCUPIED).sum() > 0
    assert (maps["scene"] == OCCUPIED).sum() == 0


def test_the_closed_loop_runs_the_scene_robot(wide_scene, monkeypatch):
    """run_episode builds the simulator, the mapper and the local planner from the scene's
    agent: 0.3 m forward steps, the mapper on the 10 cm grid with the scene's camera height and
    band, and a local planner whose body is ceil(0.25 / 0.1) = 3 cells (ladder 3, 2, 1, 0)."""
    from navkit import localnav
    from navkit.closedloop import LoopOptions, run_episode
    from navkit.pointnav import make_episode
    from navkit.planners import OptimisticPlanner
    from navkit.raycast import Renderer

    built = []

    class RecordingLocalPlanner(localnav.LocalPlanner):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            built.append(self)

    monkeypatch.setattr(localnav, "LocalPlanner", RecordingLocalPlanner)
    seen = {}

    def on_step(step, mapper, agent, setup):
        seen.update(mapper=mapper, agent=agent)

    episode = make_episode(episode_id="0", scene_id="wide", start_position=[1.5, 0.0, 1.5], start_yaw=np.pi / 2,
                           goal_position=[2.7, 0.0, 1.5], geodesic=1.2)
    spec = wide_scene.agent_spec
    row, record = run_episode(wide_scene, Renderer(wide_scene.mesh, camera_height=spec.camera_height), episode,
                              OptimisticPlanner(), LoopOptions(max_steps=12), on_step=on_step)
    (local,) = built
    assert (local.resolution, local.agent_radius, local.agent_cells, local.levels) == (CELL, 0.25, 3, (3, 2, 1, 0))
    assert local.forward_step == pytest.approx(0.3)
    mapper, agent = seen["mapper"], seen["agent"]
    assert mapper.grid == wide_scene.gt.grid and mapper.grid.resolution == CELL
    options = mapper.options
    assert (options.camera_height, options.obstacle_min_height, options.obstacle_max_height) == (1.1, 0.9, 1.5)
    assert agent.forward_step == pytest.approx(0.3)
    assert agent.turn_angle == pytest.approx(np.deg2rad(30.0))
    positions = np.asarray(record.positions)
    moves = [float(np.hypot(*(positions[i + 1] - positions[i])))
             for i, a in enumerate(record.actions) if a == actions.MOVE_FORWARD and i + 1 < len(positions)]
    assert moves and row["collisions"] == 0
    assert max(moves) == pytest.approx(0.3, abs=2e-4)
    # eval --turn-angle overrides the scene's turn angle.
    built.clear()
    run_episode(wide_scene, Renderer(wide_scene.mesh, camera_height=spec.camera_height), episode,
                OptimisticPlanner(), LoopOptions(max_steps=2, turn_angle_deg=10.0), on_step=on_step)
    assert seen["agent"].turn_angle == pytest.approx(np.deg2rad(10.0))
    assert built[0].turn_angle == pytest.approx(np.deg2rad(10.0)) and built[0].recovery_turns == 9


def test_maps_carry_the_scene_robot_to_frontiers_and_plan(wide_scene, tmp_path):
    """A map built from the scene's frames records its robot; the frontiers stage then inflates
    by 0.25 m on 10 cm cells (3 cells), not Habitat's 2, unless told otherwise."""
    from navkit.artifacts import open_artifact
    from navkit.geometry import CameraIntrinsics
    from navkit.stages.frontiers import compute_frontiers
    from navkit.stages.map import build_maps, load_map
    from navkit.stages.render import render_poses

    positions = np.array([[1.5, 0.0, 1.5]] * 4)
    rotations = np.stack([yaw_to_quat(a) for a in (0.0, np.pi / 2, np.pi, -np.pi / 2)])
    render_poses(wide_scene, positions, rotations, tmp_path / "frames.zarr", intrinsics=CameraIntrinsics(32, 32),
                 progress=False)
    build_maps(tmp_path / "frames.zarr", tmp_path / "maps.zarr", scene=wide_scene, progress=False)
    state, _ = load_map(tmp_path / "maps.zarr")
    assert state.agent == wide_scene.agent_spec and state.agent.radius == 0.25
    compute_frontiers(tmp_path / "maps.zarr", tmp_path / "f.zarr", robot=(1.5, 1.5))
    compute_frontiers(tmp_path / "maps.zarr", tmp_path / "g.zarr", robot=(1.5, 1.5), inflation_cells=1)
    with open_artifact(tmp_path / "f.zarr", "frontiers") as f, open_artifact(tmp_path / "g.zarr", "frontiers") as g:
        assert (f.attrs["params"]["inflation_cells"], g.attrs["params"]["inflation_cells"]) == (3, 1)
