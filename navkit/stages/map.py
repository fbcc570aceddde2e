"""The map stage: a ``frames`` artifact in, a ``maps`` artifact out; and reading one step of a
maps artifact back (:func:`load_map`), which the frontiers, plan and show stages share."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navkit.artifacts import ARTIFACT_SUFFIXES, check_output, describe_input, open_artifact, write_artifact
from navkit.errors import NavkitError
from navkit.geometry import MAX_DEPTH, AgentSpec
from navkit.grid import FREE, OCCUPIED, RESOLUTION, UNKNOWN, GridSpec, nearest_cell

# A robot position given on unknown ground farther than this from free space is refused: the
# robot's own cell may be unseen, but not a metre round it.
UNSEEN_ROBOT_CELL_M = 1.0


@dataclass
class MapState:
    """One top-down map on its grid (what a maps artifact holds for one step)."""

    grid: GridSpec
    occupancy: np.ndarray
    semantic: np.ndarray
    observed: np.ndarray
    #: The robot the map was built for (its scene's; the defaults for maps without a scene), which
    #: the frontiers and plan stages inflate obstacles by.
    agent: AgentSpec = AgentSpec()


def grid_for_frames(positions, *, scene=None, max_depth=MAX_DEPTH, resolution=RESOLUTION) -> GridSpec:
    """The scene's ground-truth grid when the scene is known (so built and oracle maps share
    one grid), else a grid covering every pose plus the sensor range."""
    if scene is not None:
        return scene.gt.grid
    lo = positions[:, [0, 2]].min(axis=0) - max_depth
    hi = positions[:, [0, 2]].max(axis=0) + max_depth
    return GridSpec.from_bounds(lo[0], lo[1], hi[0], hi[1], resolution=resolution)


def _open_scene(scene):
    """A loaded scene as it is; a scene directory loaded."""
    from navkit.scene.io import Scene, load_scene

    return scene if isinstance(scene, Scene) else load_scene(scene)


def recorded_scene(frames_path, *, missing: bool = False) -> str | None:
    """The scene directory the frames were rendered from, where it still holds a scene (with
    ``missing``: the one they record where it no longer does, else None)."""
    with open_artifact(frames_path, "frames") as artifact:
        recorded = artifact.attrs.get("params", {}).get("scene")
    there = bool(recorded) and (Path(recorded) / "scene.json").exists()
    if missing:
        return recorded if recorded and not there else None
    return recorded if there else None


def _refuse_another_scene(frames, frames_path, scene) -> None:
    """Refuse mapping frames on a scene other than the one they were rendered in (their
    recorded scene.json differs): its grid and ground truth would give a wrong map silently."""
    recorded = next((entry for entry in frames.attrs.get("inputs") or []
                     if isinstance(entry, dict) and str(entry.get("path", "")).endswith("scene.json")), None)
    if not recorded or "sha256" not in recorded:
        return  # frames written without provenance (or by hand): nothing to compare
    now = describe_input(Path(scene.path) / "scene.json").get("sha256")
    if now is not None and now != recorded["sha256"]:
        raise NavkitError(f"{frames_path} was rendered in another scene ({Path(recorded['path']).parent}) than "
                          f"{scene.path}; map it with that scene, or render the poses in this one")


def build_maps(frames_path, out, *, oracle=None, scene=None, every_step=False, overwrite=False,
               progress=True) -> MapState:
    """Map every frame of ``frames_path`` in order; write the final map (or every step's).

    Parameters
    ----------
    oracle : scene directory or Scene, optional, keyword-only
        Oracle mapping: this scene supplies the ground truth (and the grid), and depth only
        decides which cells are observed.
    scene : scene directory or Scene, optional, keyword-only
        Map on this scene's grid, with its robot; default (without ``oracle``): the scene
        recorded in the frames (:func:`recorded_scene`), else a grid around the poses.

    Returns the final :class:`MapState`.
    """
    from tqdm import tqdm

    from navkit.mapping import Mapper, OracleMapper
    from navkit.stages.render import frames_intrinsics, intrinsics_attrs, load_frames

    if oracle is not None:
        scene = oracle
    elif scene is None:
        scene = recorded_scene(frames_path)
    scene = _open_scene(scene) if scene is not None else None
    oracle = oracle is not None
    check_output(out, overwrite, suffixes=ARTIFACT_SUFFIXES, what="a maps artifact",  # before mapping, not after
                 inputs=(frames_path, scene.path if scene is not None else None))
    frames = load_frames(frames_path)
    with frames:
        poses = frames.read("pose").astype(np.float64)
        n = len(poses)
        if n == 0:
            raise NavkitError(f"{frames_path} holds no frames; render some poses first")
        if not np.all(np.isfinite(poses)):
            raise NavkitError(f"{frames_path} has NaN poses; re-render the frames")
        intrinsics = frames_intrinsics(frames)
        if scene is not None:
            _refuse_another_scene(frames, frames_path, scene)
        grid = grid_for_frames(poses[:, :3], scene=scene)
        floor_y = float(scene.floor_y) if scene is not None else float(np.median(poses[:, 1]))
        # The scene's robot (its camera height and obstacle band) where the scene is known.
        spec = AgentSpec.from_scene(scene)
        body = {"camera_height": spec.camera_height, "obstacle_min_height": spec.max_climb,
                "obstacle_max_height": spec.height}
        if oracle:
            mapper = OracleMapper(scene.gt, intrinsics, floor_y=floor_y, **body)
        else:
            mapper = Mapper(grid, intrinsics, floor_y=floor_y, **body)
        history = []
        for i in tqdm(range(n), desc="map", unit="frame", disable=not progress):
            mapper.update(frames.read("depth", i), frames.read("semantic", i), poses[i, :3], poses[i, 3:])
            if every_step:
                history.append((mapper.occupancy.copy(), mapper.semantic.copy(), mapper.observed.copy()))
    inputs = [describe_input(frames_path)]
    if scene is not None:
        inputs.append(describe_input(Path(scene.path) / "scene.json"))
    params = {"oracle": bool(oracle), "every_step": bool(every_step), "scene": str(scene.path) if scene else None,
              "agent": spec.to_dict()}
    with write_artifact(out, "maps", params=params, inputs=inputs, overwrite=overwrite) as artifact:
        r, c = grid.shape
        if every_step:
            for index, name in enumerate(("occupancy", "semantic", "observed")):
                artifact.create_array(name, np.stack([h[index] for h in history]), chunks=(1, r, c))
        else:
            artifact.create_array("occupancy", mapper.occupancy)
            artifact.create_array("semantic", mapper.semantic)
            artifact.create_array("observed", mapper.observed)
        artifact.create_array("pose", poses.astype(np.float32))
        artifact.set_attrs(grid=grid.to_attrs(), floor_y=floor_y, num_steps=n, oracle=bool(oracle),
                           mapping=mapper.options.to_attrs(), intrinsics=intrinsics_attrs(intrinsics))
    return MapState(grid, mapper.occupancy, mapper.semantic, mapper.observed)


def load_map(path, *, step=-1) -> tuple[MapState, dict]:
    """Read one step (default: the last) of a maps artifact and its attributes."""
    with open_artifact(path, "maps") as artifact:
        attrs = artifact.attrs
        grid = GridSpec.from_attrs(attrs["grid"])
        arrays = []
        pose = artifact.read("pose")
        for name in ("occupancy", "semantic", "observed"):
            array = artifact[name]
            if array.ndim == 2 and step not in (-1, len(pose) - 1):
                raise NavkitError(f"{path} keeps only its last step's map (built without --every-step); drop "
                                  f"{{step}} to use it, or rebuild the map with --every-step", options=["step"])
            if array.ndim == 3:
                if not -array.shape[0] <= step < array.shape[0]:
                    raise NavkitError(f"{path} has {array.shape[0]} steps; {{step}} {step} is out of range "
                                      f"(0 to {array.shape[0] - 1}, or -1 to -{array.shape[0]} from the last)",
                                      options=["step"])
                arrays.append(artifact.read(name, step))
            else:
                arrays.append(artifact.read(name))
    occupancy, semantic, observed = arrays
    if occupancy.shape != grid.shape:
        raise NavkitError(f"{path}: occupancy {occupancy.shape} does not match its grid {grid.shape}; regenerate it")
    attrs["last_pose"] = pose[step].tolist() if len(pose) else None
    agent = AgentSpec.from_dict(attrs.get("params", {}).get("agent"))  # maps written before it: defaults
    return MapState(grid, occupancy, semantic, observed.astype(bool), agent), attrs


def robot_cell_on_map(state: MapState, robot_xz, *, argument="robot") -> tuple[int, int]:
    """The robot's cell, refusing positions off the map or inside an obstacle (the error names
    the parameter ``argument`` as its field)."""
    row, col = state.grid.world_to_cell(robot_xz[0], robot_xz[1])
    where = f"{{{argument}}} {robot_xz[0]:.2f},{robot_xz[1]:.2f}"
    if not state.grid.contains(row, col):
        raise NavkitError(f"{where} is off the map "
                          f"(x from {state.grid.origin_x:.2f}, z from {state.grid.origin_z:.2f}, "
                          f"{state.grid.cols} x {state.grid.rows} cells of {state.grid.resolution} m)",
                          options=[argument])
    if state.occupancy[row, col] == OCCUPIED:
        raise NavkitError(f"{where} lies inside an obstacle on the map; give the robot's position on free space",
                          options=[argument])
    if state.occupancy[row, col] == UNKNOWN:
        # The planners start from the nearest free cell (the robot's own may be unseen).
        free = nearest_cell(state.occupancy == FREE, (row, col))
        away = None if free is None else float(np.hypot(free[0] - row, free[1] - col)) * state.grid.resolution
        if away is None or away > UNSEEN_ROBOT_CELL_M:
            distance = "with no free cell on the map" if away is None else f"{away:.2f} m from the nearest free cell"
            raise NavkitError(f"{where} lies in unknown space on the map, {distance}; give the robot's position "
                              "on free space (navkit show draws the map)", options=[argument])
    return int(row), int(col)
