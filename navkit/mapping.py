"""Top-down occupancy and semantic mapping from depth frames (docs/design.md section 2).

:class:`Mapper` builds the map an agent would have: every depth frame is back-projected to
world points, and each point votes on the 5 cm cell beneath it:

- a point whose height above the floor lies in ``(obstacle_min_height,
  obstacle_max_height]`` (by default the agent's band: above its 0.2 m climb, up to its
  1.5 m height) marks its cell **occupied**;
- a point within ``floor_tolerance`` of the floor marks its cell **free**;
- any other point (steps the agent can climb over, surfaces above its head, the ceiling)
  says nothing about occupancy; points off the grid are dropped.

Free-space carving: the camera cannot see the floor right in front of its feet (with a
90 degree field of view and the camera at 1.25 m, nothing nearer than 1.25 m), yet nothing can
stand there unseen that is tall enough to cut the column's view. So for every image column the
floor along that column's ground ray, from the camera's ground point up to the nearest
obstacle point of the column (or, with none, its farthest floor point), is marked free too.
This assumes an upright camera (no roll or pitch), where each image column is one vertical
plane through the camera; samples are spaced half a cell apart and their number is bounded by
the column's range.

Combining evidence: within a frame, occupied beats free. Across frames, **occupied is
sticky**: a cell once seen occupied stays occupied, and later free evidence only turns unknown
cells free. The scenes are static and depth is exact, so an obstacle point is never spurious,
whereas "free" can be wrong (carving runs over low obstacles in the blind zone) and a cell on
an obstacle's edge can show floor points beside the obstacle's.

Semantics: each cell holds the majority mpcat40 category of its *topmost* points. Per frame,
the points of a cell within ``semantic_band`` of the cell's highest point (ceiling and void
points ignored) vote, ties going to the lower category index; across frames the category of
the frame whose topmost point was highest wins, so a cell first seen as floor becomes "table"
once a table top over it is seen. Memory is a float32 top-height map beside the grid, no
per-category counts.

:class:`OracleMapper` observes the same cells (plus the ground-truth obstacles next to obstacle
hits, see :meth:`OracleMapper._occupied_neighbours`) but copies their values from the
ground-truth maps, for the "oracle map" ablation.

Every update costs in proportion to the frame's pixels, not the map: all work is on arrays of
points and on the cells they index (two map-sized scratch arrays are reset only where used).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from navkit.errors import NavkitError
from navkit.geometry import AGENT_HEIGHT, AGENT_MAX_CLIMB, CAMERA_HEIGHT, MAX_DEPTH, CameraIntrinsics
from navkit.grid import FREE, OCCUPIED, UNKNOWN, GridSpec
from navkit.raycast import rotation_matrices, validate_poses
from navkit.scene.mesh import GroundTruthMaps
from navkit.semantics import CEILING, NUM_CLASSES, VOID


@dataclass(frozen=True)
class MappingOptions:
    """What counts as obstacle, floor and top surface; heights are metres above ``floor_y``.

    Kept in map artifacts' attributes (``asdict``) so a map says how it was built.
    """

    floor_y: float = 0.0
    camera_height: float = CAMERA_HEIGHT
    obstacle_min_height: float = AGENT_MAX_CLIMB
    obstacle_max_height: float = AGENT_HEIGHT
    floor_tolerance: float = 0.1
    max_depth: float = MAX_DEPTH
    semantic_band: float = 0.1
    carve: bool = True

    def __post_init__(self):
        if not 0 <= self.floor_tolerance < self.obstacle_min_height < self.obstacle_max_height:
            raise NavkitError(
                "need 0 <= floor_tolerance < obstacle_min_height < obstacle_max_height, got "
                f"{self.floor_tolerance}, {self.obstacle_min_height}, {self.obstacle_max_height}"
            )
        if not self.max_depth > 0:
            raise NavkitError(f"max_depth must be positive, got {self.max_depth}")
        if not self.semantic_band >= 0:
            raise NavkitError(f"semantic_band must be >= 0, got {self.semantic_band}")

    def to_attrs(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class FrameEvidence:
    """What one depth frame says about the grid, as flat cell indices ``row * cols + col``.

    ``occupied``: cells of obstacle points; ``free``: cells of floor points and carved floor
    (may repeat, may include occupied cells: the caller applies the precedence rule).
    For the semantic pass, per valid pixel: ``pixels`` its flat pixel index, ``height`` the
    world y of its point and ``cell`` its flat cell (-1 off the grid).
    """

    occupied: np.ndarray
    free: np.ndarray
    pixels: np.ndarray
    height: np.ndarray
    cell: np.ndarray


class _Scratch:
    """Map-sized scratch arrays that every use restores, so per-frame work stays per-pixel."""

    def __init__(self, num_cells: int):
        self.top = np.full(num_cells, -np.inf, np.float32)
        self.ids = np.full(num_cells, -1, np.int64)


def topmost_categories(cells, heights, categories, *, num_cells: int, band: float = 0.1, scratch=None):
    """Majority category of the topmost points of every cell a point set touches.

    Parameters
    ----------
    cells : (n,) int
        Flat cell index of every point, in ``[0, num_cells)``.
    heights : (n,) float
        Point heights (any common datum).
    categories : (n,) int
        mpcat40 index of every point. Ceiling and void points are ignored.
    num_cells : int
        Size of the flat grid.
    band : float
        Points within ``band`` below their cell's topmost point vote.
    scratch : optional
        Reusable scratch of ``num_cells`` (internal; allocated when not given).

    Returns
    -------
    cells : (U,) int64
        The distinct cells holding at least one voting point.
    top : (U,) float32
        Height of each cell's topmost point.
    category : (U,) uint8
        Majority category of each cell's voters, ties to the lowest index.

    Examples
    --------
    >>> cells = np.array([4, 4, 4, 4, 4, 7])
    >>> heights = np.array([0.80, 0.78, 0.79, 0.75, 2.5, 0.0])
    >>> cats = np.array([3, 3, 5, 3, 17, 2])  # 3 chair, 1 table, a ceiling point, a floor cell
    >>> c, top, cat = topmost_categories(cells, heights, cats, num_cells=9)
    >>> sorted(zip(c.tolist(), cat.tolist()))
    [(4, 3), (7, 2)]
    """
    cells = np.asarray(cells, dtype=np.int64)
    heights = np.asarray(heights, dtype=np.float32)
    categories = np.asarray(categories, dtype=np.int64)
    keep = (categories != CEILING) & (categories != VOID)
    cells, heights, categories = cells[keep], heights[keep], categories[keep]
    if len(cells) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.float32), np.zeros(0, np.uint8)
    if scratch is None:
        scratch = _Scratch(num_cells)
    # Topmost height per cell by an unbuffered scatter-max, read back per point, then reset.
    np.maximum.at(scratch.top, cells, heights)
    point_top = scratch.top[cells]
    scratch.top[cells] = -np.inf
    voters = heights >= point_top - np.float32(band)
    cells, categories, point_top = cells[voters], categories[voters], point_top[voters]
    # Compact the voters' cells to 0..U-1 without sorting: every cell remembers the last voter
    # that wrote it; those representative positions, numbered in order, are the compact ids.
    scratch.ids[cells] = np.arange(len(cells))
    representative = scratch.ids[cells]
    scratch.ids[cells] = -1
    is_rep = np.zeros(len(cells), bool)
    is_rep[representative] = True
    compact = np.cumsum(is_rep) - 1
    local = compact[representative]
    count = int(compact[-1]) + 1
    votes = np.bincount(local * NUM_CLASSES + categories, minlength=count * NUM_CLASSES)
    majority = votes.reshape(count, NUM_CLASSES).argmax(axis=1).astype(np.uint8)
    return cells[is_rep], point_top[is_rep], majority


class Mapper:
    """Occupancy and semantic map built from depth + semantic frames.

    Parameters
    ----------
    grid : GridSpec
        The map's placement (share the scene's ground-truth grid to compare with it).
    intrinsics : CameraIntrinsics
        Of the frames to come.
    floor_y, camera_height, obstacle_min_height, obstacle_max_height, floor_tolerance,
    max_depth, semantic_band, carve
        See :class:`MappingOptions` and the module notes.

    Attributes
    ----------
    occupancy : (rows, cols) uint8
        0 unknown, 1 occupied, 2 free.
    semantic : (rows, cols) uint8
        mpcat40 of the cell's topmost surface, 0 = nothing seen.
    observed : (rows, cols) bool
        ``occupancy != 0``.
    grid : GridSpec

    Notes
    -----
    Depth pixels that are 0, negative, NaN, infinite or beyond ``max_depth`` are treated as
    "no return" and ignored (the renderer writes 0 for those; other sources may not).
    """

    def __init__(
        self,
        grid: GridSpec,
        intrinsics: CameraIntrinsics = CameraIntrinsics(),
        *,
        floor_y: float = 0.0,
        camera_height: float = CAMERA_HEIGHT,
        obstacle_min_height: float = AGENT_MAX_CLIMB,
        obstacle_max_height: float = AGENT_HEIGHT,
        floor_tolerance: float = 0.1,
        max_depth: float = MAX_DEPTH,
        semantic_band: float = 0.1,
        carve: bool = True,
    ):
        self.grid = grid
        self.intrinsics = intrinsics
        self.options = MappingOptions(
            floor_y=float(floor_y),
            camera_height=float(camera_height),
            obstacle_min_height=float(obstacle_min_height),
            obstacle_max_height=float(obstacle_max_height),
            floor_tolerance=float(floor_tolerance),
            max_depth=float(max_depth),
            semantic_band=float(semantic_band),
            carve=bool(carve),
        )
        self.occupancy = np.zeros(grid.shape, np.uint8)
        self.semantic = np.zeros(grid.shape, np.uint8)
        #: Height (world y) of the topmost point behind each cell's semantic; -inf = none.
        self.top_height = np.full(grid.shape, -np.inf, np.float32)
        rays = intrinsics.camera_rays()
        self._ray_x = rays[0, :, 0].astype(np.float32)  # (W,) camera-frame x of each column
        self._ray_y = rays[:, 0, 1].astype(np.float32)  # (H,) camera-frame y of each row
        # Camera-frame direction of each image column's plane: the ray through the column at
        # the horizon row (x = (u + 0.5 - cx) / fx, y = 0, z = -1).
        u = (np.arange(intrinsics.width) + 0.5 - intrinsics.cx) / intrinsics.fx
        self._column_rays = np.stack([u, np.zeros_like(u), -np.ones_like(u)], axis=1)
        self._scratch = _Scratch(grid.rows * grid.cols)

    @property
    def observed(self) -> np.ndarray:
        return self.occupancy != UNKNOWN

    def _check_frame(self, depth, semantic, position, rotation):
        shape = (self.intrinsics.height, self.intrinsics.width)
        depth = np.asarray(depth)
        if depth.shape != shape:
            raise NavkitError(f"depth has shape {depth.shape} but the intrinsics say {shape}; pass one (H, W) frame")
        if semantic is not None:
            semantic = np.asarray(semantic)
            if semantic.shape != shape:
                raise NavkitError(
                    f"semantic has shape {semantic.shape} but depth has {shape}; pass the frame's own semantic image"
                )
            if semantic.size and (semantic.min() < 0 or semantic.max() >= NUM_CLASSES):
                raise NavkitError(f"semantic holds values outside 0..{NUM_CLASSES - 1}; pass mpcat40 indices")
        positions, rotations = validate_poses(position, rotation)
        if len(positions) != 1:
            raise NavkitError(f"update takes one pose, got {len(positions)}; call it once per frame")
        return depth.astype(np.float32, copy=False), semantic, positions[0], rotations[0]

    def evidence(self, depth, position, rotation) -> FrameEvidence:
        """Per-frame evidence of a checked (H, W) float32 depth image (see :class:`FrameEvidence`)."""
        opts = self.options
        flat_depth = depth.reshape(-1)
        with np.errstate(invalid="ignore"):
            pixels = np.flatnonzero((flat_depth > 0) & (flat_depth <= opts.max_depth))
        rotation_m = rotation_matrices(rotation[None])[0].astype(np.float32)
        camera = (np.asarray(position, np.float64) + [0.0, opts.camera_height, 0.0]).astype(np.float32)
        # Structure of arrays, pinhole rays being separable: world direction component j of
        # pixel (v, u) is (x_u R[j, 0] - R[j, 2]) + y_v R[j, 1], one broadcast add per
        # component (no BLAS: its threads stall behind Open3D's right after a render). Then
        # 1-D gathers of the valid pixels (row gathers of (n, 3) arrays are much slower).
        d = flat_depth[pixels]
        x, y, z = (
            camera[j] + d * ((self._ray_x * rotation_m[j, 0] - rotation_m[j, 2])[None, :]
                             + (self._ray_y * rotation_m[j, 1])[:, None]).reshape(-1)[pixels]
            for j in range(3)
        )
        height = y - np.float32(opts.floor_y)
        is_obstacle = (height > opts.obstacle_min_height) & (height <= opts.obstacle_max_height)
        is_floor = np.abs(height) <= opts.floor_tolerance

        cell = self._cells(x, z)
        occupied = cell[is_obstacle]
        free = cell[is_floor]
        occupied, free = occupied[occupied >= 0], free[free >= 0]
        if opts.carve and len(pixels):
            carved = self._carve(x, z, pixels, is_obstacle, is_floor, camera, rotation_m)
            free = np.concatenate([free, carved[carved >= 0]])
        return FrameEvidence(occupied=occupied, free=free, pixels=pixels, height=y, cell=cell)

    def _cells(self, x, z) -> np.ndarray:
        """Flat indices of the cells under world points; -1 for points off the grid."""
        grid = self.grid
        inverse = 1.0 / grid.resolution
        col = (x - grid.origin_x) * inverse
        row = (z - grid.origin_z) * inverse
        inside = (row >= 0) & (row < grid.rows) & (col >= 0) & (col < grid.cols)
        # Truncation is floor on the non-negative values kept.
        return np.where(inside, row.astype(np.int64) * grid.cols + col.astype(np.int64), -1)

    def _carve(self, x, z, pixels, is_obstacle, is_floor, camera, rotation_m) -> np.ndarray:
        """Cells (-1 off the grid) of the floor along each column's ground ray to its first obstacle."""
        width = self.intrinsics.width
        column = pixels % width
        ground_range = np.hypot(x - camera[0], z - camera[2])
        nearest_obstacle = np.full(width, np.inf, np.float32)
        np.minimum.at(nearest_obstacle, column[is_obstacle], ground_range[is_obstacle])
        farthest_floor = np.zeros(width, np.float32)
        np.maximum.at(farthest_floor, column[is_floor], ground_range[is_floor])
        reach = np.where(np.isfinite(nearest_obstacle), nearest_obstacle, farthest_floor)
        # Horizontal direction of each column's vertical plane.
        direction = (self._column_rays @ rotation_m.T.astype(np.float64))[:, [0, 2]]
        norm = np.linalg.norm(direction, axis=1)
        reach[norm < 1e-6] = 0.0  # camera looking straight up or down: no column plane
        direction /= np.maximum(norm, 1e-6)[:, None]
        # Ragged samples k * step, k = 0 .. ceil(reach / step) - 1, all columns in one array:
        # their total is the carved length over step, bounded by width * range / step.
        step = 0.5 * self.grid.resolution
        counts = np.ceil(reach / step).astype(np.int64)
        total = int(counts.sum())
        if total == 0:
            return np.zeros(0, np.int64)
        sample_column = np.repeat(np.arange(width), counts)
        first = np.cumsum(counts) - counts
        distance = ((np.arange(total) - np.repeat(first, counts)) * step).astype(np.float32)
        direction = direction.astype(np.float32)
        return self._cells(camera[0] + distance * direction[sample_column, 0],
                           camera[2] + distance * direction[sample_column, 1])

    def update(self, depth, semantic, position, rotation) -> None:
        """Fuse one frame.

        Parameters
        ----------
        depth : (H, W) float
            Planar depth, metres; 0 / negative / NaN / inf / beyond ``max_depth`` = no return.
        semantic : (H, W) uint8
            mpcat40 index per pixel.
        position : (3,) array
            Agent position (the floor point under the camera).
        rotation : (4,) array
            Agent rotation ``[x, y, z, w]``.
        """
        depth, semantic, position, rotation = self._check_frame(depth, semantic, position, rotation)
        evidence = self.evidence(depth, position, rotation)
        self._fuse_occupancy(evidence)
        self._fuse_semantic(evidence, semantic)

    def _fuse_occupancy(self, evidence: FrameEvidence) -> None:
        occupancy = self.occupancy.reshape(-1)
        occupancy[evidence.occupied] = OCCUPIED
        free = evidence.free[occupancy[evidence.free] != OCCUPIED]
        occupancy[free] = FREE

    def _fuse_semantic(self, evidence: FrameEvidence, semantic) -> None:
        if semantic is None or len(evidence.pixels) == 0:
            return
        inside = evidence.cell >= 0
        cells, top, category = topmost_categories(
            evidence.cell[inside],
            evidence.height[inside],
            semantic.reshape(-1)[evidence.pixels[inside]],
            num_cells=self.grid.rows * self.grid.cols,
            band=self.options.semantic_band,
            scratch=self._scratch,
        )
        top_height = self.top_height.reshape(-1)
        higher = top > top_height[cells]
        top_height[cells[higher]] = top[higher]
        self.semantic.reshape(-1)[cells[higher]] = category[higher]


class OracleMapper(Mapper):
    """Mapper whose observed cells take the ground truth's values.

    Observes the cells :class:`Mapper` would (obstacle points, floor points, carved floor) and
    the ground-truth obstacles next to obstacle hits, so the two maps of one walk cover the
    same region; there, ``occupancy`` and
    ``semantic`` are copied from ``gt``. Ground-truth cells without geometry (occupancy 0)
    stay unknown. The semantic frame is not needed and may be ``None``.
    """

    def __init__(self, gt: GroundTruthMaps, intrinsics: CameraIntrinsics = CameraIntrinsics(), **options):
        super().__init__(gt.grid, intrinsics, **options)
        self.gt = gt
        self._gt_occupancy = np.ascontiguousarray(gt.occupancy, dtype=np.uint8).reshape(-1)
        self._gt_semantic = np.ascontiguousarray(gt.semantic, dtype=np.uint8).reshape(-1)
        if self._gt_occupancy.size != gt.grid.rows * gt.grid.cols or self._gt_semantic.size != self._gt_occupancy.size:
            raise NavkitError(f"ground-truth maps do not match their grid shape {gt.grid.shape}; recompute them")

    def _occupied_neighbours(self, hit_cells: np.ndarray) -> np.ndarray:
        """Ground-truth occupied cells among the 8 neighbours of obstacle-hit cells.

        A surface lying on a cell border puts its hits in the free cell in front of it when it is
        seen from its +x or +z side; without this the obstacle itself would never be observed.
        """
        if hit_cells.size == 0:
            return hit_cells
        rows, cols = self.grid.rows, self.grid.cols
        r, c = np.divmod(np.unique(hit_cells), cols)
        dr, dc = np.mgrid[-1:2, -1:2]
        nr = (r[:, None] + dr.ravel()[None, :]).ravel()
        nc = (c[:, None] + dc.ravel()[None, :]).ravel()
        inside = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
        flat = nr[inside] * cols + nc[inside]
        return flat[self._gt_occupancy[flat] == OCCUPIED]

    def update(self, depth, semantic, position, rotation) -> None:
        """Fuse one frame; see :meth:`Mapper.update` (``semantic`` is ignored)."""
        depth, _, position, rotation = self._check_frame(depth, None, position, rotation)
        evidence = self.evidence(depth, position, rotation)
        touched = np.concatenate([evidence.occupied, evidence.free, self._occupied_neighbours(evidence.occupied)])
        self.occupancy.reshape(-1)[touched] = self._gt_occupancy[touched]
        self.semantic.reshape(-1)[touched] = self._gt_semantic[touched]
