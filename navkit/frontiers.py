"""Frontiers of a partial occupancy map (docs/design.md section 4).

A frontier cell is a free cell (occupancy 2) with an unknown cell (0) among its 8
neighbours; cells beyond the grid's edge count as known (the grid covers the whole scene,
so there is nothing to explore out there). Frontier cells are grouped into 8-connected
components, one :class:`Frontier` each, numbered 1..K in the row-major order of their first
cell. A frontier's subgoal cell is the frontier cell nearest the mean of its cells.

Reachability. The robot moves through known free space kept ``inflation_cells`` away from
occupied cells (occupied cells dilated by a disk of that radius); call the edge-connected
component of that space holding the robot its *reachable region*. A frontier is reachable if
one of its cells lies within ``reach_cells`` (default ``inflation_cells``) of the reachable
region, through free cells: a frontier cell hugging a wall sits inside the inflation, but a
robot standing on the region's edge touches it. The reach cannot cross a wall: every region
cell is more than ``inflation_cells`` from any occupied cell, so a disk of that radius around
it holds free or unknown cells only (a ``reach_cells`` above ``inflation_cells`` gives up
that guarantee).

Where the robot stands matters: off the grid or on an occupied cell is an error. In a tight
spot (its cell is free but inside the inflation) the region grows from the nearest
non-inflated cell of the robot's own free component; if that component has none, the
component itself (uninflated) is the region. On an unknown cell (the mapper may not see the
floor under the camera) the robot stands in for the nearest free cell.
"""

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage

from navkit.errors import NavkitError
from navkit.grid import FREE, INFLATION_CELLS, OCCUPIED, UNKNOWN, edge_components, inflate, mask_window, nearest_cell

_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True, eq=False)
class Frontier:
    """One 8-connected group of frontier cells.

    Attributes
    ----------
    id : int
        1..K; the value of its cells in :attr:`FrontierSet.id_map`.
    cells : int64 ndarray (n, 2)
        (row, col) of its cells, row-major order.
    size : int
        Number of cells, ``n``.
    subgoal_cell : tuple[int, int]
        The frontier cell nearest the mean of ``cells``.
    reachable : bool
        Whether the robot can get to it through known free space (module docstring).
    """

    id: int
    cells: np.ndarray
    size: int
    subgoal_cell: tuple[int, int]
    reachable: bool


@dataclass(frozen=True, eq=False)
class FrontierSet:
    """The frontiers of one map, and what they were computed against.

    Attributes
    ----------
    frontiers : list[Frontier]
        All frontiers of at least ``min_size`` cells, ``frontiers[k].id == k + 1``.
    id_map : int32 ndarray (R, C)
        Frontier id of every cell, 0 where there is none.
    reachable_mask : bool ndarray (R, C)
        The robot's reachable region (module docstring).
    robot_cell : tuple[int, int]
        The cell the region was grown from (the robot's, or its stand-in).
    free_mask : bool ndarray (R, C)
        The free cells edge-connected to the robot's (or its stand-in's) through free cells
        (:func:`free_component`): where a local planner kept to known space gets to.
    reach_mask : bool ndarray (R, C)
        The free cells within reach of the reachable region (a frontier is reachable when one
        of its cells lies here): where the robot gets to through known space at its
        inflation. Free cells outside it are seen but not yet got to
        (:func:`navkit.labels.beyond_known`).
    cramped : bool
        Whether the inflation left no cell of the robot's free space clear of obstacles, so that
        the reachable region is all of ``free_mask`` (:func:`reachable_region`).
    """

    frontiers: list = field(default_factory=list)
    id_map: np.ndarray | None = None
    reachable_mask: np.ndarray | None = None
    robot_cell: tuple[int, int] | None = None
    free_mask: np.ndarray | None = None
    reach_mask: np.ndarray | None = None
    cramped: bool = False

    @property
    def reachable_frontiers(self) -> list:
        """The frontiers the robot can reach."""
        return [f for f in self.frontiers if f.reachable]

    def __len__(self) -> int:
        return len(self.frontiers)


def frontier_mask(occupancy) -> np.ndarray:
    """Bool (R, C): free cells with an unknown cell among their 8 neighbours.

    Examples
    --------
    >>> occ = np.full((3, 4), 2, dtype=np.uint8)
    >>> occ[:, 3] = 0
    >>> frontier_mask(occ).astype(int).tolist()
    [[0, 0, 1, 0], [0, 0, 1, 0], [0, 0, 1, 0]]
    """
    occupancy = np.asarray(occupancy)
    unknown = (occupancy == UNKNOWN).view(np.uint8)
    # 3x3 max filter = "some 8-neighbour (or the cell) is unknown"; off-grid counts as known.
    near_unknown = cv2.dilate(unknown, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT,
                              borderValue=0).astype(bool)
    return (occupancy == FREE) & near_unknown


def _validate(occupancy, robot_cell, inflation_cells, min_size):
    occupancy = np.asarray(occupancy)
    if occupancy.ndim != 2:
        raise NavkitError(f"occupancy must be a 2-D grid, got shape {occupancy.shape}")
    if not np.issubdtype(occupancy.dtype, np.integer):
        raise NavkitError(f"occupancy must hold integer codes 0/1/2, got dtype {occupancy.dtype}")
    if occupancy.dtype != np.uint8:
        occupancy = occupancy.astype(np.uint8)
    cell = np.asarray(robot_cell).reshape(-1)
    if cell.size != 2:
        raise NavkitError(f"robot_cell must be one (row, col) pair, got {cell.tolist()}")
    row, col = int(cell[0]), int(cell[1])
    rows, cols = occupancy.shape
    if not (0 <= row < rows and 0 <= col < cols):
        raise NavkitError(f"robot_cell ({row}, {col}) lies off the {rows} x {cols} map; "
                          "convert the robot's position with the map's GridSpec")
    if occupancy[row, col] == OCCUPIED:
        raise NavkitError(f"robot_cell ({row}, {col}) is an occupied cell; the robot cannot stand "
                          "there (check the pose or the map's GridSpec)")
    if int(inflation_cells) < 0 or int(min_size) < 1:
        raise NavkitError(f"inflation_cells must be >= 0 and min_size >= 1, got "
                          f"{inflation_cells} and {min_size}")
    return occupancy, (row, col)


def reachable_region(occupancy, *, robot_cell, inflation_cells: int = INFLATION_CELLS,
                     reach_cells: int | None = None) -> tuple[np.ndarray, np.ndarray, tuple[int, int], np.ndarray, bool]:
    """The robot's reachable region, the cells it can touch from there, and its free space.

    Returns
    -------
    region : bool ndarray (R, C)
        Edge-connected non-inflated free space holding the robot (module docstring).
    reach : bool ndarray (R, C)
        Free cells within ``reach_cells`` of ``region`` (``region`` included).
    seed : (row, col)
        The cell the region was grown from.
    own : bool ndarray (R, C)
        The robot's edge-connected free space (:func:`free_component`), which holds ``region``.
    cramped : bool
        Whether the inflation left no cell of ``own`` clear of obstacles, so that ``region``
        is the whole of ``own`` (the robot still stands somewhere free).
    """
    occupancy, robot = _validate(occupancy, robot_cell, inflation_cells, 1)
    free = occupancy == FREE
    reach_cells = int(inflation_cells if reach_cells is None else reach_cells)
    empty = np.zeros(occupancy.shape, dtype=bool)
    if not free[robot]:
        # Unknown cell under the robot: stand in the nearest free cell.
        stand_in = nearest_cell(free, robot)
        if stand_in is None:
            return empty, empty.copy(), robot, empty.copy(), False
        robot = stand_in
    own = free_component(occupancy, robot)
    traversable = own & ~inflate(occupancy == OCCUPIED, int(inflation_cells))
    seed = robot if traversable[robot] else nearest_cell(traversable, robot)
    cramped = seed is None
    if cramped:
        # Everything around is inside the inflation: the robot still stands somewhere free.
        region, seed = own, robot
    else:
        labels, _ = edge_components(traversable)
        region = labels == labels[seed]
    reach = inflate(region, reach_cells) & free
    return region, reach, seed, own, cramped


def entry_cell(frontier, reachable) -> tuple[int, int] | None:
    """The cell to head for to visit ``frontier`` when the robot can get to the cells of the
    bool grid ``reachable`` (for a local planner kept to known space, :func:`free_component`).

    That is the frontier's subgoal cell when it is reachable, else the reachable cell of the
    frontier nearest the subgoal cell; None when no cell of the frontier is reachable. A
    frontier is an 8-connected group and counts as reachable when one cell lies within reach
    of the robot's region, so a long thin one (a streak of floor seen far off through a gap)
    can be reached at one end while its subgoal lies past a corner-only link or a strip of
    unknown cells that no path over cell edges through known free space crosses.

    >>> occ = np.zeros((5, 9), dtype=np.uint8)
    >>> occ[2, :3] = FREE; occ[3, 3:] = FREE    # two streaks that touch at a corner only
    >>> fs = extract_frontiers(occ, robot_cell=(2, 0), inflation_cells=0)
    >>> f = fs.frontiers[0]; f.subgoal_cell, f.reachable
    ((3, 4), True)
    >>> entry_cell(f, free_component(occ, (2, 0)))
    (2, 2)
    """
    cells = np.asarray(frontier.cells)
    subgoal = tuple(int(v) for v in frontier.subgoal_cell)
    if reachable[subgoal]:
        return subgoal
    hits = cells[reachable[cells[:, 0], cells[:, 1]]]
    if not len(hits):
        return None
    k = int(np.argmin(((hits - np.asarray(subgoal)) ** 2).sum(axis=1)))
    return int(hits[k, 0]), int(hits[k, 1])


def free_component(occupancy, cell) -> np.ndarray:
    """Bool (R, C): the free cells edge-connected to ``cell`` through free cells (empty when
    ``cell`` is not free). The local planner, given known space only, reaches exactly these.

    >>> occ = np.array([[2, 2, 1, 2], [1, 2, 0, 2]], dtype=np.uint8)
    >>> free_component(occ, (0, 0)).astype(int).tolist()
    [[1, 1, 0, 0], [0, 1, 0, 0]]
    """
    occupancy = np.asarray(occupancy)
    row, col = int(cell[0]), int(cell[1])
    if occupancy[row, col] != FREE:
        return np.zeros(occupancy.shape, dtype=bool)
    labels, _ = edge_components(occupancy == FREE)
    return labels == labels[row, col]


def extract_frontiers(occupancy, *, robot_cell, inflation_cells: int = INFLATION_CELLS, min_size: int = 1,
                      reach_cells: int | None = None) -> FrontierSet:
    """Find the frontiers of a partial map and which of them the robot can reach.

    Parameters
    ----------
    occupancy : uint8 ndarray (R, C)
        0 unknown, 1 occupied, 2 free.
    robot_cell : (row, col)
        The robot's cell. Off the map or on an occupied cell raises :class:`NavkitError`.
    inflation_cells : int
        Obstacle inflation (agent radius in cells) for reachability; default
        :data:`navkit.grid.INFLATION_CELLS`, Habitat's agent on 5 cm cells. Callers with a
        scene pass ``AgentSpec.inflation_cells(grid.resolution)``.
    min_size : int
        Drop frontiers of fewer cells (noise along the map's ragged edge).
    reach_cells : int, optional
        How far outside the reachable region a frontier cell still counts as reached;
        defaults to ``inflation_cells``.

    Returns
    -------
    FrontierSet

    Examples
    --------
    >>> occ = np.full((5, 6), 2, dtype=np.uint8)
    >>> occ[:, 5] = 0
    >>> fs = extract_frontiers(occ, robot_cell=(2, 0), inflation_cells=0)
    >>> [(f.id, f.size, f.subgoal_cell, f.reachable) for f in fs.frontiers]
    [(1, 5, (2, 4), True)]
    """
    occupancy, robot = _validate(occupancy, robot_cell, inflation_cells, min_size)
    # Work on the known part of the map only: every free, occupied and frontier cell lies in the
    # bounding box of the known cells (and the robot), and a margin wider than the inflation
    # and the reach keeps each filter's result inside it as on the whole grid (the box's border
    # cells are unknown, as the cells beyond it are). Same frontiers, same order, same ids.
    margin = max(int(inflation_cells), int(inflation_cells if reach_cells is None else reach_cells)) + 2
    known = occupancy != UNKNOWN
    known[robot] = True
    window = mask_window(known, margin)
    (r0, r1), (c0, c1) = (window[0].start, window[0].stop), (window[1].start, window[1].stop)
    if (r1 - r0) * (c1 - c0) < 0.8 * occupancy.size:
        inner = _extract_frontiers(occupancy[window], (robot[0] - r0, robot[1] - c0), inflation_cells,
                                   min_size, reach_cells, offset=(r0, c0))
        id_map = np.zeros(occupancy.shape, np.int32)
        id_map[window] = inner.id_map
        region = np.zeros(occupancy.shape, bool)
        region[window] = inner.reachable_mask
        own = np.zeros(occupancy.shape, bool)
        own[window] = inner.free_mask  # every free cell lies in the window
        reach = np.zeros(occupancy.shape, bool)
        reach[window] = inner.reach_mask
        return FrontierSet(frontiers=inner.frontiers, id_map=id_map, reachable_mask=region,
                           robot_cell=inner.robot_cell, free_mask=own, reach_mask=reach, cramped=inner.cramped)
    return _extract_frontiers(occupancy, robot, inflation_cells, min_size, reach_cells)


def _extract_frontiers(occupancy, robot, inflation_cells, min_size, reach_cells, offset=(0, 0)) -> FrontierSet:
    """:func:`extract_frontiers` on validated arguments, over the whole of ``occupancy``, a
    window at ``offset`` of the map: frontier cells, subgoals and the seed are given in the
    map's cells (the subgoal's mean and ties are computed there), the id map, region and free
    mask in the window's."""
    mask = frontier_mask(occupancy)
    labels, count = ndimage.label(mask, structure=_EIGHT)
    id_map = np.zeros(occupancy.shape, dtype=np.int32)
    region, reach, seed, own, cramped = reachable_region(occupancy, robot_cell=robot, inflation_cells=inflation_cells,
                                                         reach_cells=reach_cells)
    frontiers = []
    if count:
        # value_indices gives each label's cells in row-major order in one pass.
        groups = ndimage.value_indices(labels, ignore_value=0)
        for label in sorted(groups):
            rows, cols = groups[label]
            if rows.size < min_size:
                continue
            cells = np.stack([rows + offset[0], cols + offset[1]], axis=1).astype(np.int64)
            mean = cells.mean(axis=0)
            k = int(np.argmin(((cells - mean) ** 2).sum(axis=1)))
            fid = len(frontiers) + 1
            id_map[rows, cols] = fid
            frontiers.append(Frontier(id=fid, cells=cells, size=int(rows.size),
                                      subgoal_cell=(int(cells[k, 0]), int(cells[k, 1])),
                                      reachable=bool(reach[rows, cols].any())))
    return FrontierSet(frontiers=frontiers, id_map=id_map, reachable_mask=region,
                       robot_cell=(int(seed[0]) + offset[0], int(seed[1]) + offset[1]), free_mask=own,
                       reach_mask=reach, cramped=cramped)


def frontier_cells(cells, shape) -> np.ndarray:
    """int64 (N, 2): a frontier's (row, col) cells, checked to lie on a grid of ``shape``."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if cells.shape[0] == 0:
        raise NavkitError("a frontier has no cells; build frontiers with navkit.frontiers.extract_frontiers")
    if (cells < 0).any() or (cells[:, 0] >= shape[0]).any() or (cells[:, 1] >= shape[1]).any():
        raise NavkitError(f"a frontier has cells off the {shape[0]} x {shape[1]} grid; "
                          "were the frontiers extracted from a map of this scene?")
    return cells
