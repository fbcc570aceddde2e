"""Top-down grids (docs/design.md section 2).

Cell ``(row, col)`` has its centre at ``x = origin_x + (col + 0.5) * res`` and
``z = origin_z + (row + 0.5) * res``. Rows grow with +z, so a grid drawn as an image (row 0 at
the top) is the floor seen from above with forward (-z) pointing up the page.
Occupancy values: 0 unknown, 1 occupied, 2 free.

Besides the convention, this module holds the grid operations every stage shares (windows,
inflation, nearest cells, block pooling, components), so that no feature module keeps its own copy.
"""

from dataclasses import dataclass

import cv2
import numpy as np
from skimage.morphology import disk

from navkit.geometry import AGENT

UNKNOWN = 0
OCCUPIED = 1
FREE = 2

#: Cell side (metres) of every grid navkit builds; a scene's ground-truth grid carries its own
#: (``gt.grid.resolution``), which every stage working on that scene reads instead.
RESOLUTION = 0.05
#: Obstacle inflation (cells) of the default agent on the default grid: AGENT.inflation_cells(RESOLUTION),
#: 2. The default of functions that take an inflation without a grid or a scene to derive it from.
INFLATION_CELLS = AGENT.inflation_cells(RESOLUTION)


@dataclass(frozen=True)
class GridSpec:
    """Placement of a top-down grid in the world: origin (x, z) of cell (0, 0)'s corner."""

    origin_x: float
    origin_z: float
    resolution: float
    rows: int
    cols: int

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    @classmethod
    def from_bounds(cls, min_x, min_z, max_x, max_z, resolution=RESOLUTION, margin=0.0) -> "GridSpec":
        """The grid of ``resolution`` cells covering [min, max] plus ``margin`` metres each side."""
        origin_x = min_x - margin
        origin_z = min_z - margin
        cols = int(np.ceil((max_x + margin - origin_x) / resolution))
        rows = int(np.ceil((max_z + margin - origin_z) / resolution))
        return cls(float(origin_x), float(origin_z), float(resolution), rows, cols)

    def cell_centre(self, row, col):
        """World (x, z) of cell centres; accepts scalars or arrays."""
        x = self.origin_x + (np.asarray(col) + 0.5) * self.resolution
        z = self.origin_z + (np.asarray(row) + 0.5) * self.resolution
        return x, z

    def world_to_cell(self, x, z):
        """(row, col) integer indices of the cells holding world points (may lie off the grid)."""
        col = np.floor((np.asarray(x) - self.origin_x) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(z) - self.origin_z) / self.resolution).astype(np.int64)
        return row, col

    def contains(self, row, col):
        row, col = np.asarray(row), np.asarray(col)
        return (row >= 0) & (row < self.rows) & (col >= 0) & (col < self.cols)

    def to_attrs(self) -> dict:
        return {"origin": [self.origin_x, self.origin_z], "resolution": self.resolution,
                "shape": [self.rows, self.cols]}

    @classmethod
    def from_attrs(cls, attrs: dict) -> "GridSpec":
        (ox, oz), (rows, cols) = attrs["origin"], attrs["shape"]
        return cls(float(ox), float(oz), float(attrs["resolution"]), int(rows), int(cols))


def mask_window(mask: np.ndarray, margin: int = 0) -> tuple[slice, slice] | None:
    """The bounding box of ``mask``'s true cells, ``margin`` cells wider on every side and
    clipped to the grid, as (row slice, col slice); None when no cell is true.

    >>> m = np.zeros((5, 6), bool); m[2, 3] = m[3, 4] = True
    >>> mask_window(m)
    (slice(2, 4, None), slice(3, 5, None))
    >>> mask_window(m, margin=2)
    (slice(0, 5, None), slice(1, 6, None))
    """
    rows = np.flatnonzero(mask.any(axis=1))
    if not rows.size:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return (slice(max(int(rows[0]) - margin, 0), min(int(rows[-1]) + margin + 1, mask.shape[0])),
            slice(max(int(cols[0]) - margin, 0), min(int(cols[-1]) + margin + 1, mask.shape[1])))


def inflate(obstacles, radius_cells: int) -> np.ndarray:
    """Bool (R, C): cells within ``radius_cells`` (a digital disk) of an obstacle cell."""
    obstacles = np.asarray(obstacles, dtype=bool)
    if radius_cells <= 0:
        return obstacles.copy()
    kernel = disk(int(radius_cells)).astype(np.uint8)
    return cv2.dilate(np.ascontiguousarray(obstacles, dtype=np.uint8), kernel, borderType=cv2.BORDER_CONSTANT,
                      borderValue=0).astype(bool)


def known_traversable(occupancy: np.ndarray, inflation_cells: int) -> np.ndarray:
    """Known free cells clear of occupied cells by a disk of ``inflation_cells``."""
    return (occupancy == FREE) & ~inflate(occupancy == OCCUPIED, inflation_cells)


def traversable_start(occupancy: np.ndarray, cell, inflation_cells: int) -> tuple[int, int] | None:
    """``nearest_cell(known_traversable(occupancy, inflation_cells), cell)``, without the whole
    map's inflation when ``cell`` itself is traversable (nearly every step of a robot that
    drives on traversable cells): then only the disk around it is looked at.

    >>> occ = np.full((5, 7), FREE, np.uint8); occ[:, 0] = OCCUPIED
    >>> traversable_start(occ, (2, 4), 2), traversable_start(occ, (2, 1), 2)
    ((2, 4), (2, 3))
    """
    row, col = int(cell[0]), int(cell[1])
    r = max(int(inflation_cells), 0)
    rows, cols = occupancy.shape
    if 0 <= row < rows and 0 <= col < cols and occupancy[row, col] == FREE:
        r0, c0 = max(row - r, 0), max(col - r, 0)
        near = occupancy[r0:row + r + 1, c0:col + r + 1] == OCCUPIED
        kernel = disk(r).astype(bool)[r0 - (row - r):, c0 - (col - r):][:near.shape[0], :near.shape[1]]
        if not (near & kernel).any():
            return row, col
    return nearest_cell(known_traversable(occupancy, inflation_cells), (row, col))


def nearest_cell(mask, cell) -> tuple[int, int] | None:
    """The cell of ``mask`` nearest ``cell`` (Euclidean; ``cell`` itself when set), or None if
    the mask is empty.

    >>> m = np.zeros((3, 4), bool); m[0, 3] = m[2, 0] = True
    >>> nearest_cell(m, (0, 1)), nearest_cell(m, (2, 0)), nearest_cell(m * False, (0, 0))
    ((0, 3), (2, 0), None)
    """
    row, col = int(cell[0]), int(cell[1])
    if 0 <= row < mask.shape[0] and 0 <= col < mask.shape[1] and mask[row, col]:
        return row, col
    where = np.flatnonzero(mask)
    if where.size == 0:
        return None
    rows, cols = np.divmod(where, mask.shape[1])
    k = int(np.argmin((rows - row) ** 2 + (cols - col) ** 2))
    return int(rows[k]), int(cols[k])


def block_any(mask: np.ndarray, factor: int) -> np.ndarray:
    """Bool (ceil(R / factor), ceil(C / factor)): whether any cell of each factor x factor block is set.

    >>> block_any(np.eye(4, dtype=bool), 3).astype(int).tolist()
    [[1, 0], [0, 1]]
    """
    rows, cols = mask.shape
    padded = np.pad(np.asarray(mask, dtype=bool), ((0, (-rows) % factor), (0, (-cols) % factor)))
    if factor <= 15:
        # Area averaging of 0 / 255 is positive exactly where a block holds a set cell (at
        # least 255 / factor^2 >= 1 before rounding); far cheaper than a reduction over blocks.
        small = cv2.resize(padded.view(np.uint8) * np.uint8(255), (padded.shape[1] // factor, padded.shape[0] // factor),
                           interpolation=cv2.INTER_AREA)
        return small > 0
    return padded.reshape(padded.shape[0] // factor, factor, padded.shape[1] // factor, factor).any(axis=(1, 3))


def edge_components(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """``(labels, count)`` of the edge-connected (4-connected) components of a 2-D bool mask:
    int32 labels 1..count numbered in raster order of each component's first cell, 0 off the
    mask, as ``scipy.ndimage.label`` gives them (tested), by OpenCV's labelling in about half the
    time.

    >>> labels, count = edge_components(np.array([[1, 0, 1], [1, 0, 0], [0, 1, 1]], bool))
    >>> labels.tolist(), count
    ([[1, 0, 2], [1, 0, 0], [0, 3, 3]], 3)
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 2:
        raise ValueError(f"edge_components takes a 2-D mask, got shape {mask.shape}")
    if mask.size == 0:
        return np.zeros(mask.shape, np.int32), 0
    count, labels = cv2.connectedComponents(np.ascontiguousarray(mask).view(np.uint8), connectivity=4,
                                            ltype=cv2.CV_32S)
    return labels, int(count) - 1


def largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 4-connected component of ``mask`` (an empty mask if none).

    >>> m = np.array([[1, 0, 1, 1], [0, 0, 0, 1]], bool)
    >>> largest_component(m).astype(int).tolist()
    [[0, 0, 1, 1], [0, 0, 0, 1]]
    """
    labels, count = edge_components(mask)
    if count == 0:
        return np.zeros_like(mask, dtype=bool)
    sizes = np.bincount(labels.ravel())[1:]
    return labels == (1 + int(np.argmax(sizes)))
