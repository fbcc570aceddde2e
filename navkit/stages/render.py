"""The render stage: a poses file in, a ``frames`` artifact out (rgb, depth, semantic, pose)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navkit.artifacts import ARTIFACT_SUFFIXES, check_output, describe_input, open_artifact, read_json, write_artifact
from navkit.errors import NavkitError
from navkit.geometry import AgentSpec, CameraIntrinsics, yaw_to_quat


def parse_poses(data, *, source="poses") -> tuple[np.ndarray, np.ndarray]:
    """Parse a JSON list of ``{"position": [x, y, z], "rotation": [x, y, z, w]}`` (or ``"yaw"``).

    Returns positions (N, 3) and rotations (N, 4) as float64; raises NavkitError naming the
    first bad entry.
    """
    if not isinstance(data, list) or not data:
        raise NavkitError(f"{source}: expected a non-empty JSON list of poses "
                          '({"position": [x, y, z], "rotation": [x, y, z, w]} or "yaw")')
    positions, rotations = [], []
    for i, pose in enumerate(data):
        where = f"{source}: pose {i}"
        if not isinstance(pose, dict) or "position" not in pose:
            raise NavkitError(f"{where} has no 'position'; each pose needs position and rotation (or yaw)")
        position = np.asarray(pose["position"], dtype=float)
        if "rotation" in pose:
            rotation = np.asarray(pose["rotation"], dtype=float)
        elif "yaw" in pose:
            rotation = yaw_to_quat(float(pose["yaw"]))
        else:
            raise NavkitError(f"{where} has neither 'rotation' [x, y, z, w] nor 'yaw' (radians)")
        if position.shape != (3,) or rotation.shape != (4,):
            raise NavkitError(f"{where}: position must have 3 numbers and rotation 4 ([x, y, z, w])")
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(rotation))):
            raise NavkitError(f"{where} contains NaN or infinite values")
        norm = np.linalg.norm(rotation)
        if norm < 1e-6:
            raise NavkitError(f"{where}: rotation quaternion has zero length")
        positions.append(position)
        rotations.append(rotation / norm)
    return np.array(positions), np.array(rotations)


def read_poses(path) -> tuple[np.ndarray, np.ndarray]:
    return parse_poses(read_json(path), source=str(path))


def check_poses_in_scene(scene, positions) -> None:
    """Every pose must stand inside the scene: on its grid, over a cell with geometry (floor or an obstacle)."""
    gt = scene.gt
    rows, cols = gt.grid.world_to_cell(positions[:, 0], positions[:, 2])
    inside = gt.grid.contains(rows, cols)
    inside[inside] = gt.occupancy[rows[inside], cols[inside]] != 0  # 0: no geometry, outside the building
    if not inside.all():
        i = int(np.flatnonzero(~inside)[0])
        raise NavkitError(f"pose {i} at x={positions[i, 0]:.2f}, z={positions[i, 2]:.2f} is outside the scene "
                          f"{scene.name}; poses must lie within its bounds")


def write_frames(path, frames: dict, positions, rotations, *, intrinsics: CameraIntrinsics, params=None,
                 inputs=None, overwrite=False) -> None:
    """Write a ``frames`` artifact from arrays already in memory."""
    n = len(positions)
    pose = np.concatenate([np.asarray(positions, np.float32), np.asarray(rotations, np.float32)], axis=1)
    h, w = intrinsics.height, intrinsics.width
    with write_artifact(path, "frames", params=params, inputs=inputs, overwrite=overwrite) as out:
        out.create_array("rgb", frames["rgb"], chunks=(1, h, w, 3))
        out.create_array("depth", frames["depth"], chunks=(1, h, w))
        out.create_array("semantic", frames["semantic"], chunks=(1, h, w))
        out.create_array("pose", pose, chunks=(max(n, 1), 7))
        out.set_attrs(intrinsics=intrinsics_attrs(intrinsics), num_frames=n)


def intrinsics_attrs(intrinsics: CameraIntrinsics) -> dict:
    return {"width": intrinsics.width, "height": intrinsics.height, "hfov_deg": intrinsics.hfov_deg,
            "fx": intrinsics.fx, "fy": intrinsics.fy, "cx": intrinsics.cx, "cy": intrinsics.cy}


def render_poses(scene, positions, rotations, out, *, intrinsics=CameraIntrinsics(), batch_size=64,
                 overwrite=False, poses_path=None, progress=True) -> None:
    """Render every pose of ``scene`` and write the frames artifact at ``out``."""
    from tqdm import tqdm

    from navkit.raycast import Renderer

    check_output(out, overwrite, suffixes=ARTIFACT_SUFFIXES, what="a frames artifact",  # before rendering, not after
                 inputs=(scene.path, poses_path))
    check_poses_in_scene(scene, positions)
    renderer = Renderer(scene.mesh, intrinsics, camera_height=AgentSpec.from_scene(scene).camera_height)
    n = len(positions)
    h, w = intrinsics.height, intrinsics.width
    frames = {"rgb": np.zeros((n, h, w, 3), np.uint8), "depth": np.zeros((n, h, w), np.float32),
              "semantic": np.zeros((n, h, w), np.uint8)}
    for start in tqdm(range(0, n, batch_size), desc="render", unit="batch", disable=not progress):
        stop = min(n, start + batch_size)
        batch = renderer.render(positions[start:stop], rotations[start:stop])
        for key in frames:
            frames[key][start:stop] = batch[key]
    inputs = [describe_input(Path(scene.path) / "scene.json")]
    if poses_path is not None:
        inputs.append(describe_input(poses_path))
    params = {"batch_size": batch_size, "scene": str(scene.path)}
    write_frames(out, frames, positions, rotations, intrinsics=intrinsics, params=params, inputs=inputs,
                 overwrite=overwrite)


def render_frames(scene_dir, poses_path, out, *, width: int = 256, height: int = 256, hfov: float = 90.0,
                  batch_size: int = 64, overwrite: bool = False, progress: bool = True) -> int:
    """``navkit render``: render the scene directory ``scene_dir`` at every pose of the poses file
    ``poses_path`` (:func:`read_poses`) into the frames artifact ``out``; return the frame count."""
    from navkit.scene.io import load_scene

    scene = load_scene(scene_dir)
    positions, rotations = read_poses(poses_path)
    render_poses(scene, positions, rotations, out, intrinsics=CameraIntrinsics(width, height, hfov),
                 batch_size=batch_size, overwrite=overwrite, poses_path=poses_path, progress=progress)
    return len(positions)


def load_frames(path):
    """Open a frames artifact, checking it has what the mapper needs."""
    artifact = open_artifact(path, "frames")
    for name in ("depth", "semantic", "pose"):
        if name not in artifact:
            artifact.close()
            raise NavkitError(f"{path} has no '{name}' array; frames need depth, semantic and pose (re-render them)")
    n = artifact["depth"].shape[0]
    if artifact["semantic"].shape != artifact["depth"].shape or artifact["pose"].shape != (n, 7):
        artifact.close()
        raise NavkitError(f"{path}: depth {artifact['depth'].shape}, semantic {artifact['semantic'].shape} and pose "
                          f"{artifact['pose'].shape} do not match; re-render the frames")
    return artifact


def frames_intrinsics(artifact) -> CameraIntrinsics:
    attrs = artifact.attrs.get("intrinsics", {})
    h, w = artifact["depth"].shape[1:]
    return CameraIntrinsics(width=int(attrs.get("width", w)), height=int(attrs.get("height", h)),
                            hfov_deg=float(attrs.get("hfov_deg", 90.0)))
