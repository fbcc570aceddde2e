"""Geodesic distance fields on top-down grids (docs/design.md sections 2 and 4).

Distances are computed by the fast marching method (``skfmm.distance``, second-order
stencil) on a masked array: non-traversable cells are masked out, so the front flows only
through traversable cells and around obstacles. Fast marching solves the eikonal equation
``|grad d| = 1`` in continuous space, so unlike a Dijkstra on the 4- or 8-connected grid graph
(whose metric is Manhattan or octagonal: up to 8 % long on some angles) its distances are
Euclidean-like in every direction.

Error bound (measured in ``tests/test_geodesic.py`` against analytic shortest paths):

- open space, point source: the value is at most 0.35 cell widths above the Euclidean
  distance, at any range and angle (the excess comes from the first ring around a point
  source, where the front is not yet a circle, and stays roughly constant), and never below
  it by more than 0.05 cells;
- around obstacles the stencil is first order beside masked cells, which adds up to about
  1 % of the path length on top of that (the L-bend test bounds it).

Connectivity is through cell edges: two traversable cells that touch only at a corner do not
pass the front (a zero-width gap is no passage for a robot).
"""

import numpy as np
import skfmm

from navkit.errors import NavkitError
from navkit.grid import mask_window

#: Offsets (drow, dcol) of the 8 neighbours, and their step lengths in cells.
_NEIGHBOURS = np.array([(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)])
_STEP_LENGTHS = np.hypot(_NEIGHBOURS[:, 0], _NEIGHBOURS[:, 1])


def _source_cells(sources: np.ndarray, shape) -> np.ndarray:
    """Validated (n, 2) int64 (row, col) cells, on the grid, from an (n, 2) array (not a mask)."""
    if sources.size and (sources.ndim > 2 or sources.shape[-1] != 2):
        raise NavkitError(
            f"sources has shape {sources.shape}; pass an (n, 2) array of (row, col) cells or a bool mask")
    cells = sources.reshape(-1, 2) if sources.size else np.zeros((0, 2), np.int64)
    if not np.issubdtype(cells.dtype, np.integer):
        if not np.all(np.equal(np.mod(cells, 1), 0)):
            raise NavkitError("source cells must be integer (row, col) indices; round them first")
    # Signed and wide whatever they came as: unsigned cells would wrap round when shifted.
    cells = cells.astype(np.int64, copy=False)
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < shape[0]) & (cells[:, 1] >= 0) & (cells[:, 1] < shape[1])
    if not np.all(inside):
        bad = cells[~inside][0].tolist()
        raise NavkitError(f"source cell {bad} lies off the {shape[0]} x {shape[1]} grid; clip or drop it")
    return cells


def _source_mask(sources, shape) -> np.ndarray:
    """A bool (R, C) mask from a mask or an (n, 2) array of (row, col) cells."""
    sources = np.asarray(sources)
    if sources.dtype == bool:
        if sources.shape != shape:
            raise NavkitError(
                f"sources mask has shape {sources.shape} but the grid is {shape}; "
                "pass a mask of the grid's shape or an (n, 2) array of (row, col) cells")
        return sources
    cells = _source_cells(sources, shape)
    mask = np.zeros(shape, dtype=bool)
    mask[cells[:, 0], cells[:, 1]] = True
    return mask


def distance_field(traversable, sources, *, resolution: float, max_distance: float | None = None,
                   speed=None) -> np.ndarray:
    """Travel distance in metres from the nearest source through traversable cells.

    Parameters
    ----------
    traversable : bool ndarray (R, C)
        Cells the path may cross.
    sources : bool ndarray (R, C) or int ndarray (n, 2)
        Source cells, as a mask or as (row, col) rows. Sources on non-traversable cells are
        ignored.
    resolution : float
        Cell width in metres.
    max_distance : float, optional
        Stop marching beyond this distance (metres); cells farther away read ``inf``. Saves
        time when only the neighbourhood of the sources matters.
    speed : float ndarray (R, C), optional
        Relative speed (0 < speed <= 1 on traversable cells): the field is then a travel
        time, metres at unit speed, a cell of speed s costing 1/s per metre crossed (a
        planner's way to prefer clearance). Default: 1 everywhere, plain distance.

    Returns
    -------
    float64 ndarray (R, C)
        Distance in metres (0 on sources); ``inf`` on non-traversable cells and cells no
        source can reach. See the module docstring for the error bound.

    Examples
    --------
    >>> free = np.ones((5, 5), dtype=bool)
    >>> free[1:4, 2] = False
    >>> d = distance_field(free, [(2, 0)], resolution=1.0)
    >>> float(d[2, 1]), bool(np.isinf(d[2, 2])), float(d[2, 4]) > 4.0
    (1.0, True, True)
    """
    return FieldMarcher(traversable, resolution=resolution, speed=speed).field(sources, max_distance=max_distance)


class FieldMarcher:
    """Distance fields from many source sets over one grid, as :func:`distance_field` computes
    them (it is one of these, used once), with the work that depends only on the grid done once:
    checking it, cropping to its traversable cells' bounding box, the mask and the speeds.

    A planner marching a field per frontier on the same grid saves about a tenth of each field.
    The marcher keeps views of ``traversable`` and what it derived from it when it was built:
    do not change the grid while using it; build a new one. It checks ``speed`` when built,
    so a bad speed is refused even where :func:`distance_field` has nothing to march.

    >>> free = np.ones((4, 6), dtype=bool)
    >>> marcher = FieldMarcher(free, resolution=0.5)
    >>> [round(float(marcher.field([(0, 0)])[0, 4]), 9), float(marcher.field([(0, 5)])[0, 4])]
    [2.0, 0.5]
    """

    def __init__(self, traversable, *, resolution: float, speed=None):
        traversable = np.asarray(traversable)
        if traversable.ndim != 2 or traversable.dtype != bool:
            raise NavkitError(
                f"traversable must be a 2-D bool grid, got {traversable.dtype} of shape {traversable.shape}")
        if not resolution > 0:
            raise NavkitError(f"resolution must be positive metres per cell, got {resolution}")
        self.traversable = traversable
        self.resolution = float(resolution)
        # March only over the bounding box of the traversable cells: partial maps are mostly
        # unknown margin, and the cost of fast marching grows with the cells it sees.
        self.box = mask_window(traversable)
        self.free = traversable[self.box] if self.box is not None else np.zeros((0, 0), bool)
        self.blocked = ~self.free
        self.count = int(np.count_nonzero(self.free))
        self.speed = None
        if speed is not None:
            speed = np.asarray(speed, dtype=float)
            if speed.shape != traversable.shape:
                raise NavkitError(f"speed has shape {speed.shape} but the grid is {traversable.shape}")
            if self.box is not None:
                # A copy, not a view: skfmm.travel_time reads the speed buffer as if C-contiguous,
                # so a crop of a larger grid gave travel times of the wrong cells' speeds.
                local_speed = np.ascontiguousarray(speed[self.box])
                if not np.all(local_speed[self.free] > 0):
                    raise NavkitError("speed must be positive on every traversable cell; clip it above 0")
                self.speed = np.ma.MaskedArray(local_speed, mask=self.blocked)

    def _local_sources(self, sources) -> np.ndarray | None:
        """Sources as a bool mask of the box, on traversable cells only; None when the grid has
        no traversable cell. Validated as :func:`distance_field` documents."""
        shape = self.traversable.shape
        sources = np.asarray(sources)
        if sources.dtype == bool:
            mask = _source_mask(sources, shape)
            return None if self.box is None else mask[self.box] & self.free
        cells = _source_cells(sources, shape)
        if self.box is None:
            return None
        local = np.zeros(self.free.shape, dtype=bool)
        rows, cols = cells[:, 0] - self.box[0].start, cells[:, 1] - self.box[1].start
        # Cells outside the box are not traversable, so no sources.
        within = (rows >= 0) & (rows < local.shape[0]) & (cols >= 0) & (cols < local.shape[1])
        local[rows[within], cols[within]] = True
        return local & self.free

    def field(self, sources, *, max_distance: float | None = None) -> np.ndarray:
        """The field from ``sources`` (a bool mask or (n, 2) cells; those on non-traversable
        cells are ignored): :func:`distance_field`'s result on this grid."""
        out = np.full(self.traversable.shape, np.inf)
        local = self.box_field(sources, max_distance=max_distance)
        if local is not None:
            out[self.box] = local
        return out

    def box_field(self, sources, *, max_distance: float | None = None) -> np.ndarray | None:
        """:meth:`field` on :attr:`box`, the traversable cells' bounding box, only (every value
        outside it is ``inf``); None when the grid has no traversable cell. A caller that reads a
        field at a few cells saves allocating and filling the whole grid."""
        source = self._local_sources(sources)
        if source is None:
            return None
        n_sources = int(np.count_nonzero(source))
        if not n_sources:
            return np.full(self.free.shape, np.inf)
        if n_sources == self.count:  # every traversable cell is a source: nothing to march
            return np.where(source, 0.0, np.inf)
        # Zero exactly on the sources, positive elsewhere: skfmm freezes zero cells at distance 0
        # and marches outwards from them; masked cells neither hold nor pass the front.
        phi = np.ma.MaskedArray(np.where(source, 0.0, 1.0), mask=self.blocked)
        narrow = 0.0 if max_distance is None else float(max_distance) / self.resolution + 1.0
        if self.speed is None:
            dist = skfmm.distance(phi, dx=1.0, order=2, narrow=narrow)
        else:
            dist = skfmm.travel_time(phi, self.speed, dx=1.0, order=2, narrow=narrow)
        # Cells the front never reached (other components, beyond the narrow band) come back masked.
        reached = ~np.ma.getmaskarray(dist) & self.free
        local = np.where(reached, np.abs(np.ma.getdata(dist)) * self.resolution, np.inf)
        if max_distance is not None:
            local[local > max_distance] = np.inf
        return local


def _check_cell(cell, shape, what: str) -> tuple[int, int]:
    cell = np.asarray(cell).reshape(-1)
    if cell.size != 2:
        raise NavkitError(f"{what} must be one (row, col) pair, got {cell.tolist()}")
    row, col = int(cell[0]), int(cell[1])
    if not (0 <= row < shape[0] and 0 <= col < shape[1]):
        raise NavkitError(f"{what} ({row}, {col}) lies off the {shape[0]} x {shape[1]} grid")
    return row, col


def geodesic_distance(traversable, start_cell, goal_cell, *, resolution: float) -> float:
    """Travel distance in metres between two cells through traversable cells (``inf`` if none).

    Examples
    --------
    >>> free = np.ones((5, 5), dtype=bool)
    >>> round(geodesic_distance(free, (0, 0), (0, 4), resolution=0.5), 9)
    2.0
    """
    traversable = np.asarray(traversable)
    start = _check_cell(start_cell, traversable.shape, "start_cell")
    goal = _check_cell(goal_cell, traversable.shape, "goal_cell")
    if not (traversable[start] and traversable[goal]):
        return float("inf")
    field = distance_field(traversable, np.array([goal]), resolution=resolution)
    return float(field[start])


def descend(distance, start_cell, *, max_steps: int | None = None) -> np.ndarray:
    """Follow a distance field downhill from ``start_cell`` to a source (distance 0).

    Each step moves to the 8-neighbour with the steepest descent (drop in distance per unit
    step length). A diagonal step is allowed only when both cells it brushes are finite, so the
    path never cuts the corner of an obstacle. The walk stops at a source, or where no
    neighbour is lower (a plateau; does not happen on fields from :func:`distance_field`,
    where every non-source cell has a lower edge neighbour upwind).

    Parameters
    ----------
    distance : float ndarray (R, C)
        A field such as :func:`distance_field` returns (``inf`` = not traversable).
    start_cell : (row, col)
    max_steps : int, optional
        Stop after this many steps (a local planner needs only the first few).

    Returns
    -------
    int64 ndarray (n, 2)
        The cells visited, ``start_cell`` first.

    Examples
    --------
    >>> d = distance_field(np.ones((5, 5), dtype=bool), [(0, 0)], resolution=1.0)
    >>> descend(d, (2, 2)).tolist()
    [[2, 2], [1, 1], [0, 0]]
    """
    distance = np.asarray(distance, dtype=float)
    rows, cols = distance.shape
    row, col = _check_cell(start_cell, distance.shape, "start_cell")
    if not np.isfinite(distance[row, col]):
        raise NavkitError(
            f"start_cell ({row}, {col}) has no finite distance: it is not traversable or no "
            "source can be reached from it")
    # Pad with inf so neighbours of border cells need no bounds checks.
    padded = np.pad(distance, 1, constant_values=np.inf)
    path = [(row, col)]
    r, c = row + 1, col + 1
    limit = distance.size if max_steps is None else int(max_steps)
    for _ in range(limit):
        here = padded[r, c]
        if here <= 0.0:
            break
        around = padded[r + _NEIGHBOURS[:, 0], c + _NEIGHBOURS[:, 1]]
        slope = (here - around) / _STEP_LENGTHS
        # A diagonal (indices 4..7) needs both of its edge neighbours finite.
        finite = np.isfinite(around)
        edge_ok = np.array([finite[0] and finite[2], finite[0] and finite[3],
                            finite[1] and finite[2], finite[1] and finite[3]])
        slope[4:][~edge_ok] = -np.inf
        slope[~finite] = -np.inf
        best = int(np.argmax(slope))
        if not slope[best] > 0.0:
            break
        r, c = r + _NEIGHBOURS[best, 0], c + _NEIGHBOURS[best, 1]
        path.append((r - 1, c - 1))
    return np.asarray(path, dtype=np.int64).reshape(-1, 2)
