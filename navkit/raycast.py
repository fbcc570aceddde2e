"""Ray-casting renderer: RGB, planar depth and mpcat40 semantics of a :class:`SceneMesh`.

One ``open3d.t.geometry.RaycastingScene`` is built per mesh; :meth:`Renderer.render` casts
the rays of all requested frames in ONE batched ``cast_rays`` call, so Open3D's threads see
the whole batch. The camera follows ``navkit.geometry``: the camera of an agent at
``position`` sits ``camera_height`` above it, looks along its -z, x right, y up.

Rays are cast with the unnormalised directions of
:meth:`navkit.geometry.CameraIntrinsics.camera_rays` (camera-frame z = -1). Open3D reports
``t_hit`` in units of the direction's length, so ``t_hit`` *is* the planar (z) depth and
needs no per-pixel correction.

Everything per pixel after the cast is a table lookup: per-face shaded colours and per-face
categories are precomputed once, with one extra "no hit" row at the end of each table.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from navkit.errors import NavkitError
from navkit.geometry import CAMERA_HEIGHT, MAX_DEPTH, CameraIntrinsics
from navkit.scene.mesh import SceneMesh

#: Direction *towards* the light (world frame, normalised in use): from above, slightly off
#: axis so floors, and walls facing x and z, all get different shades.
LIGHT_DIRECTION = (0.3, 1.0, 0.5)
#: Fraction of the base colour every lit surface keeps (ambient term).
AMBIENT = 0.35


def rotation_matrices(rotations) -> np.ndarray:
    """(N, 3, 3) rotation matrices of (N, 4) quaternions ``[x, y, z, w]`` (normalised here)."""
    q = np.asarray(rotations, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def validate_poses(positions, rotations) -> tuple[np.ndarray, np.ndarray]:
    """Check (N, 3) positions and (N, 4) ``[x, y, z, w]`` rotations; return them as float64.

    A single pose ``(3,)`` / ``(4,)`` is accepted as N = 1. Raises :class:`NavkitError` on
    wrong shapes, non-finite values or a zero-norm quaternion.
    """
    positions = np.asarray(positions, dtype=np.float64)
    rotations = np.asarray(rotations, dtype=np.float64)
    if positions.ndim == 1:
        positions = positions[None]
    if rotations.ndim == 1:
        rotations = rotations[None]
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise NavkitError(f"positions must have shape (N, 3), got {positions.shape}; pass one [x, y, z] per frame")
    if rotations.ndim != 2 or rotations.shape[1] != 4:
        raise NavkitError(
            f"rotations must have shape (N, 4), got {rotations.shape}; pass one [x, y, z, w] quaternion per frame"
        )
    if len(positions) != len(rotations):
        raise NavkitError(f"got {len(positions)} positions but {len(rotations)} rotations; pass one of each per frame")
    if not np.isfinite(positions).all():
        bad = int(np.flatnonzero(~np.isfinite(positions).all(axis=1))[0])
        raise NavkitError(f"position {bad} is not finite ({positions[bad].tolist()}); fix the pose file")
    if not np.isfinite(rotations).all():
        bad = int(np.flatnonzero(~np.isfinite(rotations).all(axis=1))[0])
        raise NavkitError(f"rotation {bad} is not finite ({rotations[bad].tolist()}); fix the pose file")
    norms = np.linalg.norm(rotations, axis=1)
    if (norms < 1e-8).any():
        bad = int(np.flatnonzero(norms < 1e-8)[0])
        raise NavkitError(f"rotation {bad} is a zero quaternion; give a unit [x, y, z, w] (identity is [0, 0, 0, 1])")
    return positions, rotations


def face_shading(mesh: SceneMesh, light_direction=LIGHT_DIRECTION, ambient: float = AMBIENT) -> np.ndarray:
    """(M,) float32 Lambertian shade of every face: ``ambient + (1 - ambient) |n . l|``.

    The light is directional, so the shade depends only on the face normal, the same normal
    Open3D reports as ``primitive_normals``; computing it per face once replaces a per-pixel
    dot product. ``|n . l|`` makes faces two-sided (generated meshes need not be wound
    consistently). Degenerate faces get the ambient term only.
    """
    v = mesh.vertices[mesh.faces]  # (M, 3, 3)
    normals = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, lengths, out=np.zeros_like(normals), where=lengths > 0)
    light = np.asarray(light_direction, dtype=np.float32)
    light = light / np.linalg.norm(light)
    return (ambient + (1.0 - ambient) * np.abs(normals @ light)).astype(np.float32)


class Renderer:
    """Render RGB, planar depth and semantics of ``mesh`` by ray casting.

    Parameters
    ----------
    mesh : SceneMesh
        The scene, in Habitat's world frame.
    intrinsics : CameraIntrinsics
        Image size and field of view.
    camera_height : float
        Height of the camera above the agent's position, metres.
    max_depth : float
        Depth clip, metres. Returns farther than ``max_depth`` have depth 0 ("no valid
        return", docs/design.md section 2), as have rays that hit nothing.
    threads : int
        Threads of the ray cast; 0 lets Open3D use every core (pass 1 when many processes
        render side by side).

    Notes
    -----
    RGB is the face's colour (mean of its vertex colours; generated meshes colour each
    object uniformly) times a Lambertian shade against :data:`LIGHT_DIRECTION` plus
    :data:`AMBIENT`; rays that hit nothing are black. Semantic is the hit face's mpcat40
    category, 0 (void) where nothing is hit. RGB and semantic are *not* blanked beyond
    ``max_depth`` (like Habitat's colour and semantic sensors, only depth is clipped).
    """

    def __init__(
        self,
        mesh: SceneMesh,
        intrinsics: CameraIntrinsics = CameraIntrinsics(),
        *,
        camera_height: float = CAMERA_HEIGHT,
        max_depth: float = MAX_DEPTH,
        threads: int = 0,
    ):
        if len(mesh.faces) == 0:
            raise NavkitError("the scene mesh has no triangles; regenerate or re-import the scene")
        if not max_depth > 0:
            raise NavkitError(f"max_depth must be positive, got {max_depth}")
        self.mesh = mesh
        self.intrinsics = intrinsics
        self.camera_height = float(camera_height)
        self.max_depth = float(max_depth)
        self.threads = int(threads)

        self.scene = o3d.t.geometry.RaycastingScene()
        tmesh = o3d.t.geometry.TriangleMesh()
        tmesh.vertex.positions = o3d.core.Tensor(mesh.vertices)
        tmesh.triangle.indices = o3d.core.Tensor(mesh.faces)
        self.scene.add_triangles(tmesh)

        # Lookup tables with one extra row, index len(mesh.faces), for "no hit": np.take's
        # mode="clip" sends a missed ray's primitive id (INVALID_ID = 2**32 - 1) onto it, with
        # no separate clamping pass (and clip mode skips take's slower bounds check).
        face_colour = mesh.colors[mesh.faces].astype(np.float32).mean(axis=1)
        shaded = np.clip(face_colour * face_shading(mesh)[:, None] + 0.5, 0, 255).astype(np.uint8)
        self._face_rgb = np.concatenate([shaded, np.zeros((1, 3), np.uint8)])
        self._face_semantic = np.concatenate([mesh.face_category, np.zeros(1, np.uint8)])
        # Pinhole rays are separable: the camera-frame ray of pixel (v, u) is
        # (x_u, y_v, -1), so its world direction R c = (x_u R0 - R2) + y_v R1 is a column
        # term plus a row term (R0, R1, R2 the columns of R), one broadcast add per frame.
        rays = intrinsics.camera_rays()
        self._ray_x = np.ascontiguousarray(rays[0, :, 0], dtype=np.float32)  # (W,)
        self._ray_y = np.ascontiguousarray(rays[:, 0, 1], dtype=np.float32)  # (H,)
        # Scratch ray buffer of the last batch size, reused so that repeated batches do not
        # pay page faults on a fresh 24 bytes per ray (Open3D copies nothing back into it).
        self._ray_buffer = np.empty((0, 0, 6), np.float32)

    def rays(self, positions, rotations) -> np.ndarray:
        """(N, H, W, 6) float32 world rays ``[origin, direction]`` of the given poses (a new array)."""
        positions, rotations = validate_poses(positions, rotations)
        out = np.empty((len(positions), self.intrinsics.height * self.intrinsics.width, 6), np.float32)
        return self._fill_rays(positions, rotations, out)

    def _fill_rays(self, positions, rotations, out) -> np.ndarray:
        n = len(positions)
        h, w = self.intrinsics.height, self.intrinsics.width
        out = out.reshape(n, h, w, 6)
        rot = rotation_matrices(rotations).astype(np.float32)  # (N, 3, 3)
        # (N, W, 3) column terms and (N, H, 3) row terms, broadcast-added straight into the
        # direction slots. Deliberately no matmul: numpy hands that to multi-threaded BLAS,
        # whose workers, starved by Open3D's busy cast threads, made one render 2x slower.
        # Per component, so numpy's inner loop runs along an image row (W long), not along
        # the 3 components.
        origins = (positions + np.array([0.0, self.camera_height, 0.0])).astype(np.float32)
        for j in range(3):
            column_term = self._ray_x[None, :] * rot[:, j, 0, None] - rot[:, j, 2, None]  # (N, W)
            row_term = self._ray_y[None, :] * rot[:, j, 1, None]  # (N, H)
            np.add(column_term[:, None, :], row_term[:, :, None], out=out[..., 3 + j])
            out[..., j] = origins[:, j, None, None]
        return out

    def render(self, positions, rotations) -> dict[str, np.ndarray]:
        """Render N frames in one batched cast.

        Parameters
        ----------
        positions : (N, 3) array
            Agent positions ``[x, y, z]`` (the floor point under the camera).
        rotations : (N, 4) array
            Agent rotations ``[x, y, z, w]``.

        Returns
        -------
        dict
            ``rgb`` (N, H, W, 3) uint8, ``depth`` (N, H, W) float32 planar metres (0 = no
            return or beyond ``max_depth``), ``semantic`` (N, H, W) uint8 mpcat40.
        """
        positions, rotations = validate_poses(positions, rotations)
        n = len(positions)
        h, w = self.intrinsics.height, self.intrinsics.width
        if self._ray_buffer.shape != (n, h * w, 6):
            self._ray_buffer = np.empty((n, h * w, 6), np.float32)
        rays = self._fill_rays(positions, rotations, self._ray_buffer)
        hits = self.scene.cast_rays(o3d.core.Tensor.from_numpy(rays), nthreads=self.threads)
        depth = hits["t_hit"].numpy()  # float32 (N, H, W), a view of Open3D's fresh buffer
        np.putmask(depth, depth > self.max_depth, 0.0)  # misses (inf) and far returns -> 0
        face = hits["primitive_ids"].numpy()
        return {
            "rgb": np.take(self._face_rgb, face, axis=0, mode="clip"),
            "depth": depth,
            "semantic": np.take(self._face_semantic, face, mode="clip"),
        }
