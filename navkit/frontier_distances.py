"""Known-space distances on the partial map between the robot, the frontiers and the goal: the
D(q, a_i) and D(a_i, a_j) of the expected-cost recursion (docs/design.md section 4, Expected
cost), marched on a coarse grid and kept from step to step where still exact
(:class:`FrontierFieldCache`), and whether the goal itself is reachable through known space.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from navkit.grid import edge_components, mask_window


#: How many times coarser than the map the LSP planner's distance fields march (coarse_passable).
FIELD_FACTOR = 2


def coarse_passable(passable: np.ndarray, frontiers, factor: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """The grid the frontier-to-frontier fields march on, ``factor`` times coarser, and each
    frontier's coarse cells.

    A coarse cell is passable when any of its fine cells is (and every frontier's coarse cells
    are). So two fine cells that share an edge fall in coarse cells that are equal or share an
    edge, and whatever is connected on the fine grid stays connected on the coarse one: a
    one-cell-wide passage (a door seen through a gap, a frontier reached past a corner) keeps
    its finite distance. Requiring all fine cells, the earlier rule, cut about one frontier pair
    in seven of an office episode off (distance 1e6 in the planner's programme).

    The price is the opposite error where the non-passable band between two passable cells is
    thin. A straight axis-aligned wall holds: a band of at least ``2 factor - 1`` cells holds a
    whole line of coarse cells, and the planner's inflation gives every occupied cell a band
    of ``2 inflation + 1`` (5 by default). But the coarse grid can cross a gap that the
    inflation seals with a thinner band (a hole narrower than the robot), a thin sloped wall,
    or a one- or two-cell strip of unknown cells; a distance through one reads short. On the
    frontier pairs of an office episode that cost at most 0.72 m (1st percentile 0.41 m short,
    99th 0.08 m long, against fine fields). The robot is unaffected: the local planner moves
    on the fine grid, so such an error can mislead a choice but never opens a path.
    """
    rows, cols = passable.shape
    pad_r, pad_c = (-rows) % factor, (-cols) % factor
    padded = np.pad(passable, ((0, pad_r), (0, pad_c)), constant_values=False)
    # OR of the factor^2 strided views: a reduction over the reshaped block axes is ten
    # times slower (numpy reduces non-contiguous axes element by element).
    coarse = padded[::factor, ::factor].copy()
    for dr in range(factor):
        for dc in range(factor):
            if dr or dc:
                coarse |= padded[dr::factor, dc::factor]
    width = coarse.shape[1]
    coarse_cells = []
    for f in frontiers:
        cells = np.asarray(f.cells) // factor
        # Distinct cells in row-major order (np.unique over flat indices: much faster than axis=0).
        coarse_cells.append(np.stack(np.divmod(np.unique(cells[:, 0] * width + cells[:, 1]), width), axis=1))
    for cells in coarse_cells:
        coarse[cells[:, 0], cells[:, 1]] = True
    return coarse, coarse_cells


def robot_distances(frontiers, passable: np.ndarray, robot_cell, *, resolution: float, factor: int = FIELD_FACTOR,
                    coarse: tuple | None = None) -> np.ndarray:
    """(K,) known-space travel distances (metres) from the robot's cell to each frontier's
    nearest cell: one field, marched on the same coarse grid as :func:`frontier_distances`
    (the robot's coarse cell counts as passable), so both terms of the expected cost carry the
    same error of about a coarse cell, for a quarter of the fine field's cost. ``coarse``:
    :func:`coarse_passable`'s result for these arguments, when the caller has it already."""
    from navkit.geodesic import distance_field

    coarse, coarse_cells = coarse or coarse_passable(passable, frontiers, factor)
    robot = (int(robot_cell[0]) // factor, int(robot_cell[1]) // factor)
    if not coarse[robot]:
        coarse = coarse.copy()  # the caller's grid stays as it is
        coarse[robot] = True
    field = distance_field(coarse, np.array([robot]), resolution=resolution * factor)
    return _per_frontier_min(coarse_cells)(field)



class FrontierFieldCache:
    """Distance fields of frontiers, kept from step to step and reused where still exact.

    Fast marching is causal: a cell's value depends only on cells of smaller value. So when the
    grid changes between two steps, a field marched from frontier i keeps every value below
    ``m_i``, the least old value within two cells of a changed cell (the reach of the
    second-order stencil); and a new path that uses a changed cell is at least ``m_i`` long. A distance from i to frontier j read off the old
    field is therefore exact whenever it is below ``m_i`` (and i's cells are the same). The
    planner looks up each pair in either direction and marches a fresh field only for the
    frontiers it still needs; fields of frontiers away from what the robot just saw survive.
    """

    def __init__(self):
        # key -> (field on its grid's box, that box, the grid it was marched on)
        self.entries: dict[bytes, tuple[np.ndarray, tuple[slice, slice], np.ndarray]] = {}
        self.marched = 0
        self.reused = 0

    def clear(self) -> None:
        self.entries.clear()

    @staticmethod
    def key(cells: np.ndarray) -> bytes:
        return np.ascontiguousarray(cells, dtype=np.int32).tobytes()


def _near_changes(old: np.ndarray, new: np.ndarray) -> tuple | None:
    """Cells within two of a cell that differs between grids ``old`` and ``new`` (the reach of
    fast marching's second-order stencil), as (window, mask within it); None when none differs.
    The dilation runs on the changes' bounding box only (two cells wider): changes are local."""
    changed = old != new
    window = mask_window(changed, margin=2)
    if window is None:
        return None
    return window, ndimage.binary_dilation(changed[window], structure=np.ones((5, 5), bool))


def frontier_distances(frontiers, passable: np.ndarray, *, resolution: float, factor: int = FIELD_FACTOR,
                       cache: FrontierFieldCache | None = None, coarse: tuple | None = None) -> np.ndarray:
    """(K, K) known-space travel distances (metres) between frontiers: from each frontier's cells
    to the nearest cell of every other, one multi-source field per frontier.

    The fields march on a grid ``factor`` times coarser (:func:`coarse_passable`: what is
    connected stays connected; straight walls hold while obstacles are inflated by at least
    ``factor - 1`` cells, but thin seals can be crossed); this costs about a coarse cell of
    accuracy (on an office episode's pairs, 0.4 m shorter to 0.1 m longer than fine fields,
    1st to 99th percentile, at most 0.72 m short) and is
    ``factor ** 2`` times cheaper, which keeps an LSP step near twice an optimistic one. Travel distance between
    two cell sets is symmetric, so K - 1 fields suffice. With a ``cache``
    (:class:`FrontierFieldCache`) fields of earlier steps are reused where exact: every entry
    then equals what a fresh field from one of the two frontiers gives (the fields agree with
    each other to about a coarse cell, so the direction used may differ from the uncached call).
    ``coarse``: :func:`coarse_passable`'s result for these arguments, when the caller has it.
    """
    from navkit.geodesic import FieldMarcher

    k = len(frontiers)
    out = np.zeros((k, k))
    if k < 2:
        return out
    coarse, coarse_cells = coarse or coarse_passable(passable, frontiers, factor)
    nearest = _per_frontier_min(coarse_cells)
    done = np.eye(k, dtype=bool)
    fields: dict[int, tuple[np.ndarray, tuple[slice, slice]]] = {}  # this step's, on the grid's box
    if cache is not None:
        keys = [cache.key(cells) for cells in coarse_cells]
        limits: dict[int, tuple[np.ndarray, float]] = {}
        near_changes: dict[int, tuple | None] = {}  # per grid (fields of one step share it)
        for i, key in enumerate(keys):
            entry = cache.entries.get(key)
            if entry is None or entry[2].shape != coarse.shape:
                continue
            field, box, grid = entry
            if id(grid) not in near_changes:
                near_changes[id(grid)] = _near_changes(grid, coarse)
            limits[i] = (field, box, _least_near(field, box, near_changes[id(grid)]))
        for i, (field, box, limit) in limits.items():
            values = nearest(field, box)
            for j in np.flatnonzero(~done[i] & (values < limit)):
                out[i, j] = out[j, i] = values[j]
                done[i, j] = done[j, i] = True
    # March the frontier with the most missing pairs first (a greedy vertex cover of them):
    # when the missing pairs all touch one frontier, that is one field, not one per partner.
    marcher = None  # built on the first field this step needs: the grid's share of each field, once
    while not done.all():
        i = int(np.argmax((~done).sum(axis=1)))
        if marcher is None:
            marcher = FieldMarcher(coarse, resolution=resolution * factor)
        field = marcher.box_field(coarse_cells[i])  # (the frontiers' cells are passable: in the box)
        fields[i] = (field, marcher.box)
        values = nearest(field, marcher.box)
        for j in np.flatnonzero(~done[i]):
            out[i, j] = out[j, i] = values[j]
        done[i, :] = done[:, i] = True
    if cache is not None:
        cache.marched += len(fields)
        cache.reused += (k - 1) - min(len(fields), k - 1)
        # Keep this step's fields (fresh ones, and reused ones for what they still hold exactly:
        # a reused field stays valid against its own grid, so it is kept with that grid).
        kept = {keys[i]: (field, box, coarse) for i, (field, box) in fields.items()}
        for i, key in enumerate(keys):
            if key not in kept and key in cache.entries:
                kept[key] = cache.entries[key]
        cache.entries = kept
    return out


def _per_frontier_min(cell_sets):
    """A function of a field giving, in one pass, its least value over each of ``cell_sets``
    ((n_i, 2) arrays of (row, col), none empty). The field may cover a box of the grid only
    (``box``, a (row slice, col slice) holding every cell of the sets)."""
    cells = np.concatenate(cell_sets)
    starts = np.cumsum([0] + [len(c) for c in cell_sets[:-1]])
    rows, cols = cells[:, 0], cells[:, 1]

    def least(field, box=None):
        if box is None:
            return np.minimum.reduceat(field[rows, cols], starts)
        r, c = rows - box[0].start, cols - box[1].start
        # A field kept from an earlier step covers that step's box, which new cells may lie beyond.
        inside = (r >= 0) & (r < field.shape[0]) & (c >= 0) & (c < field.shape[1])
        values = np.full(len(rows), np.inf)
        values[inside] = field[r[inside], c[inside]]
        return np.minimum.reduceat(values, starts)

    return least


def _least_near(field, box, near) -> float:
    """The least value of ``field`` (on ``box`` of its grid; inf outside it) over the cells of
    ``near`` (:func:`_near_changes`: a window of the grid and a mask within it); inf for none."""
    if near is None:
        return np.inf
    window, mask = near
    rows = slice(max(window[0].start, box[0].start), min(window[0].stop, box[0].stop))
    cols = slice(max(window[1].start, box[1].start), min(window[1].stop, box[1].stop))
    if rows.start >= rows.stop or cols.start >= cols.stop:
        return np.inf
    values = field[rows.start - box[0].start:rows.stop - box[0].start, cols.start - box[1].start:cols.stop - box[1].start]
    within = mask[rows.start - window[0].start:rows.stop - window[0].start,
                  cols.start - window[1].start:cols.stop - window[1].start]
    return float(values[within].min()) if within.any() else np.inf


def near_value(field: np.ndarray, cell, *, radius: int) -> float:
    """Smallest finite value of ``field`` within ``radius`` cells of ``cell`` (inf if none or off the grid)."""
    window = field[_window(cell, radius)]
    return float(window.min()) if window.size else float("inf")


def _window(cell, radius: int) -> tuple[slice, slice]:
    """The cells within ``radius`` of ``cell``, clipped to the grid (empty when all lie off it;
    both ends are clipped at 0 so that a far off-grid cell never wraps round)."""
    row, col = int(cell[0]), int(cell[1])
    return (slice(max(0, row - radius), max(0, row + radius + 1)),
            slice(max(0, col - radius), max(0, col + radius + 1)))


def window_connected(mask: np.ndarray, cell, target, *, radius: int) -> bool:
    """Whether a cell of ``mask`` within ``radius`` cells of ``target`` is 4-connected to ``cell``
    through ``mask``: exactly where :func:`navkit.geodesic.distance_field` from ``cell`` is finite
    in that window, since fast marching passes the front through cell edges only."""
    window = _window(target, radius)
    if not mask[window].any():
        return False
    labels, _ = edge_components(mask)
    own = labels[int(cell[0]), int(cell[1])]
    return bool(own) and bool(np.any(labels[window] == own))

