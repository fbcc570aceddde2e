"""Exact any-angle shortest paths through a navigable grid (the distances the metrics use).

The navigable region is the union of the navigable cells, each a closed square of the grid
(docs/design.md section 2: cell ``(row, col)`` spans ``x`` in ``[origin_x + col res, origin_x +
(col + 1) res]``, likewise ``z`` with ``row``). A point may travel along any path inside the
region; two cells that touch only at a corner do not connect (a zero-width gap is no passage,
as :mod:`navkit.geodesic` and the agent's :func:`navkit.simulator.free_distance` hold too).

The shortest path between two points of such a polygonal region is a polyline whose inner
vertices are *reflex corners* of the region: grid vertices where three of the four cells
around are navigable and one is not. So the exact distance is a shortest path in the
visibility graph over the two points and those corners, and :class:`ShortestPaths` finds it
by A* with the straight-line heuristic (admissible and consistent, so the first time the goal
is taken from the queue its distance is exact). Two things keep it fast on large floors
(1200 x 2400 cells and ten thousand corners):

- only *tangent* edges are tried: a shortest path turns at a corner round the corner's
  blocked cell, so an edge whose line would cut into that cell on either side of the corner
  is never part of one (this drops about three quarters of the corner pairs);
- edges that cannot lie on a path shorter than a bound are not tried: from a corner ``u``
  reached at distance ``g``, a corner ``c`` is a candidate only when
  ``g + |u c| + |c goal| <= bound``. The bound comes from an estimate the caller already has
  (the fast-marching distance, a little long; 10 % plus a cell is added) and is doubled
  until a path within it is found, so an estimate that is too short costs time, never
  exactness.

The per-floor work (finding the corners, labelling the connected parts) is done once per
:class:`ShortestPaths`; :func:`shortest_paths` keeps the last few per navigable map.

Line of sight is exact, not sampled (:func:`segments_clear`): a segment is clear when every
point of it lies in the closed region and it never passes diagonally through a grid vertex
between two blocked cells. A clear segment may run along a wall or graze a corner (a taut
path does); moved inwards by any small amount it passes the agent's own straight-line motion
test, which counts a point on a blocked cell's border as blocked.

Fast marching (:mod:`navkit.geodesic`) stays where a whole field is needed (planners, the
goal-distance field of an episode); this module gives single distances exactly. On 40
episodes of two generated scenes the fast-marching start-goal distance ran 0.3 to 3.6 %
(mean 1.2 %) longer than the exact one (docs/habitat.md).
"""

from __future__ import annotations

import hashlib
import heapq
import math
from collections import OrderedDict

import numpy as np
from scipy import ndimage

from navkit.errors import NavkitError
from navkit.grid import GridSpec

#: Coordinates (cell units) closer than this to a grid line count as on it.
_EPS = 1e-7
#: Elements (grid-line crossings) handled per chunk of segments in :func:`segments_clear`.
_CHUNK_ELEMENTS = 2_000_000
_FOUR = ndimage.generate_binary_structure(2, 1)


def reflex_corners(navigable) -> tuple[np.ndarray, np.ndarray]:
    """The reflex corners of the navigable region and the side of each one's blocked cell.

    Parameters
    ----------
    navigable : bool ndarray (R, C)

    Returns
    -------
    corners : int64 ndarray (n, 2)
        ``(row, col)`` of each grid vertex with exactly three navigable cells around it
        (vertex ``(i, j)`` is the corner shared by cells ``(i - 1, j - 1)`` to ``(i, j)``;
        cells off the grid count as blocked).
    blocked_side : int64 ndarray (n, 2)
        ``(drow, dcol)``, each -1 or +1: the blocked cell lies towards smaller (-1) or larger
        (+1) rows and columns from the vertex.

    Examples
    --------
    >>> nav = np.ones((3, 3), bool); nav[0, 0] = False
    >>> corners, side = reflex_corners(nav)
    >>> corners.tolist(), side.tolist()
    ([[1, 1]], [[-1, -1]])
    """
    navigable = np.asarray(navigable, dtype=bool)
    pad = np.pad(navigable, 1)
    quads = np.stack([pad[:-1, :-1], pad[:-1, 1:], pad[1:, :-1], pad[1:, 1:]])  # NW, NE, SW, SE of each vertex
    reflex = quads.sum(axis=0) == 3
    corners = np.argwhere(reflex)
    blocked = np.argmin(quads[:, reflex], axis=0)  # index of the one blocked quadrant
    side = np.stack([np.where(blocked >= 2, 1, -1), np.where(blocked % 2 == 1, 1, -1)], axis=1)
    return corners.astype(np.int64), side.astype(np.int64)


def _ranges(lo, hi):
    """Ragged integer ranges lo..hi (inclusive; empty where hi < lo): (owner index, value)."""
    counts = np.maximum(hi - lo + 1, 0).astype(np.int64)
    owner = np.repeat(np.arange(len(lo)), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    values = np.repeat(lo, counts) + (np.arange(counts.sum()) - first)
    return owner, values


def _cells_ok(pad, rows, cols):
    """Navigable flags of cells (row, col), the one-cell pad reading blocked. Every point a
    segment passes lies in the grid's box (its end points do), so a cell it touches is at
    most one cell off the grid: inside the pad."""
    return pad[rows + 1, cols + 1]


def _line_crossings(pad, p, q, axis, t0, t1):
    """Check the crossings of a batch of segments with the grid lines ``coord[axis] = k``.

    ``p``, ``q`` are (n, 2) (u, v) points in cell units (u = column, v = row); only the
    crossings of the stretch from parameter ``t0`` to ``t1`` (arrays, 0 at ``p``, 1 at ``q``;
    a crossing on their border may be checked twice, which is harmless) are checked. Returns
    the owner segment of every failed check. Crossings at grid vertices are checked only for
    ``axis = 0`` (the vertical lines), so each is checked once.
    """
    other = 1 - axis
    d = q - p
    moving = np.abs(d[:, axis]) >= _EPS
    idx = np.flatnonzero(moving)
    if not len(idx):
        return np.zeros(0, np.int64)
    a, b, dd = p[idx], q[idx], d[idx]
    lo = np.ceil(np.minimum(a[:, axis], b[:, axis]) - _EPS).astype(np.int64)
    hi = np.floor(np.maximum(a[:, axis], b[:, axis]) + _EPS).astype(np.int64)
    c0 = a[:, axis] + t0[idx] * dd[:, axis]
    c1 = a[:, axis] + t1[idx] * dd[:, axis]
    lo = np.maximum(lo, np.ceil(np.minimum(c0, c1) - _EPS).astype(np.int64))
    hi = np.minimum(hi, np.floor(np.maximum(c0, c1) + _EPS).astype(np.int64))
    owner, k = _ranges(lo, hi)
    a, b, dd = a[owner], b[owner], dd[owner]
    t = (k - a[:, axis]) / dd[:, axis]
    w = a[:, other] + t * dd[:, other]
    at_start = np.abs(k - a[:, axis]) < _EPS
    at_end = np.abs(k - b[:, axis]) < _EPS
    step = np.sign(dd[:, axis]).astype(np.int64)
    before_k = np.where(step > 0, k - 1, k)
    after_k = np.where(step > 0, k, k - 1)
    w_round = np.rint(w)
    vertex = np.abs(w - w_round) < _EPS
    failed = []
    # Crossing through the inside of an edge: the cells on both sides must be navigable.
    edge = ~vertex
    line = np.floor(w).astype(np.int64)
    for side_k, skip in ((before_k, at_start), (after_k, at_end)):
        sel = edge & ~skip
        if axis == 0:
            ok = _cells_ok(pad, line[sel], side_k[sel])
        else:
            ok = _cells_ok(pad, side_k[sel], line[sel])
        failed.append(owner[sel][~ok])
    if axis == 0 and vertex.any():
        # Through a grid vertex (the segment is not along a grid line here): the cell it
        # leaves and the one it enters must be navigable, and, inside the segment, one of the
        # two cells beside the vertex too, or the vertex is a pinch between two blocked cells.
        sel = np.flatnonzero(vertex)
        m = w_round[sel].astype(np.int64)
        sv = np.sign(dd[sel, 1]).astype(np.int64)
        row_before = np.where(sv > 0, m - 1, m)
        row_after = np.where(sv > 0, m, m - 1)
        col_before, col_after = before_k[sel], after_k[sel]
        start, end = at_start[sel], at_end[sel]
        ok_before = start | _cells_ok(pad, row_before, col_before)
        ok_after = end | _cells_ok(pad, row_after, col_after)
        side = _cells_ok(pad, row_before, col_after) | _cells_ok(pad, row_after, col_before)
        ok = ok_before & ok_after & (start | end | side)
        failed.append(owner[sel][~ok])
    return idx[np.concatenate(failed)] if failed else np.zeros(0, np.int64)


def _grid_line_clear(pad, k, a, b):
    """Clear flags of segments along the vertical grid lines u = k, from v = a to v = b (a < b).

    Each unit piece needs a navigable cell on one side; at a vertex inside the segment the
    path must not switch sides through a pinch (blocked cells diagonally across it).
    """
    ok = np.ones(len(k), bool)
    lo = np.floor(a + _EPS).astype(np.int64)
    hi = np.ceil(b - _EPS).astype(np.int64) - 1
    owner, m = _ranges(lo, hi)
    left = _cells_ok(pad, m, k[owner] - 1)
    right = _cells_ok(pad, m, k[owner])
    ok[owner[~(left | right)]] = False
    # Inner vertices v = m, a < m < b.
    owner, m = _ranges(np.floor(a + _EPS).astype(np.int64) + 1, np.ceil(b - _EPS).astype(np.int64) - 1)
    kk = k[owner]
    nw, ne = _cells_ok(pad, m - 1, kk - 1), _cells_ok(pad, m - 1, kk)
    sw, se = _cells_ok(pad, m, kk - 1), _cells_ok(pad, m, kk)
    pinch = (nw & se & ~ne & ~sw) | (ne & sw & ~nw & ~se)
    ok[owner[pinch]] = False
    return ok


def segments_clear(navigable, p, q) -> np.ndarray:
    """Whether each straight segment ``p[i] -> q[i]`` stays in the navigable region.

    Parameters
    ----------
    navigable : bool ndarray (R, C), or that array padded by one blocked cell on every side
        (``np.pad(navigable, 1)``, what :class:`ShortestPaths` keeps) when ``padded``.
    p, q : float ndarray (n, 2)
        End points in *cell units*: ``(u, v)`` = ``((x - origin_x) / res, (z - origin_z) / res)``,
        so cell ``(row, col)`` is the square ``[col, col + 1] x [row, row + 1]``.

    Returns
    -------
    bool ndarray (n,)
        True where every point of the segment lies in the union of the navigable (closed)
        cells and the segment passes no grid vertex diagonally between two blocked cells.
        Exact (up to 1e-7 cells of rounding), not sampled.

    Examples
    --------
    >>> nav = np.ones((3, 3), bool); nav[1, 1] = False
    >>> segments_clear(nav, np.array([[0.5, 0.5], [0.5, 0.5], [0.0, 1.0]]),
    ...                np.array([[2.5, 0.5], [2.5, 2.5], [3.0, 1.0]])).tolist()
    [True, False, True]
    """
    navigable = np.asarray(navigable, dtype=bool)
    pad = np.pad(navigable, 1)
    p, q = np.asarray(p, float).reshape(-1, 2), np.asarray(q, float).reshape(-1, 2)
    box = np.array([navigable.shape[1], navigable.shape[0]])
    inside = np.all((p >= 0) & (p <= box) & (q >= 0) & (q <= box), axis=1)
    out = np.zeros(len(p), bool)
    out[inside] = _segments_clear(pad, p[inside], q[inside])
    return out


def _segments_clear(pad, p, q) -> np.ndarray:
    n = len(p)
    out = np.ones(n, bool)
    if n == 0:
        return out
    # Chunk so that the ragged crossing arrays stay a few million elements.
    work = np.abs(q - p).sum(axis=1) + 4
    bounds = np.searchsorted(np.cumsum(work), np.arange(1, int(work.sum() // _CHUNK_ELEMENTS) + 1) * _CHUNK_ELEMENTS)
    for chunk in np.split(np.arange(n), np.unique(bounds[(bounds > 0) & (bounds < n)])):
        out[chunk] = _clear_chunk(pad, p[chunk], q[chunk])
    return out


#: Length (cells) of the first stretch of every segment checked; each next stretch doubles.
_FIRST_STRETCH = 16.0
#: Distances (cells) from a segment's start of the points :func:`_no_sample_blocked` tests:
#: every half cell up to 24 cells, then 15 % farther each.
_SAMPLES = np.concatenate([np.arange(0.5, 24.0, 0.5), 24.0 * 1.15 ** np.arange(1, 48)])


def _no_sample_blocked(pad, p, q) -> np.ndarray:
    """False for segments one of whose sample points lies strictly inside a blocked cell
    (those are certainly not clear); True for the rest, which need the exact test."""
    keep = np.ones(len(p), bool)
    d = q - p
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), _EPS)
    # The nearest samples first: most blocked segments fail there, and the rest are few.
    for samples in (_SAMPLES[:8], _SAMPLES[8:24], _SAMPLES[24:48], _SAMPLES[48:]):
        todo = np.flatnonzero(keep & (length > samples[0]))
        for chunk in np.array_split(todo, max(1, len(todo) * len(samples) // _CHUNK_ELEMENTS)):
            t = samples[None, :] / length[chunk, None]
            valid = t < 1.0
            points = p[chunk, None, :] + np.minimum(t, 1.0)[..., None] * d[chunk, None, :]
            inside = valid & (np.abs(points - np.rint(points)) >= _EPS).all(axis=-1)
            cells = np.floor(points).astype(np.int64)
            blocked = inside & ~pad[cells[..., 1] + 1, cells[..., 0] + 1]
            keep[chunk[blocked.any(axis=1)]] = False
    return keep


def _clear_chunk(pad, p, q) -> np.ndarray:
    ok = np.ones(len(p), bool)
    d = q - p
    on_line = np.zeros((len(p), 2), bool)
    for axis in (0, 1):
        # Along a grid line u = k (axis 0) or v = k (axis 1).
        on_line[:, axis] = (np.abs(d[:, axis]) < _EPS) & (np.abs(p[:, axis] - np.rint(p[:, axis])) < _EPS)
    # End points inside a cell: that cell must be navigable.
    for point in (p, q):
        inside = (np.abs(point - np.rint(point)) >= _EPS).all(axis=1)
        cells = np.floor(point[inside]).astype(np.int64)
        ok[np.flatnonzero(inside)[~_cells_ok(pad, cells[:, 1], cells[:, 0])]] = False
    for axis, grid in ((0, pad), (1, pad.T)):
        li = np.flatnonzero(on_line[:, axis] & ~on_line[:, 1 - axis] & ok)
        if len(li):
            other = 1 - axis
            k = np.rint(p[li, axis]).astype(np.int64)
            a = np.minimum(p[li, other], q[li, other])
            b = np.maximum(p[li, other], q[li, other])
            ok[li] &= _grid_line_clear(grid, k, a, b)
    todo = np.flatnonzero(~on_line.any(axis=1) & ok)
    # Most segments a search asks about are blocked, usually near their start (they leave the
    # room): a point of the segment strictly inside a blocked cell rejects it at once.
    sampled_ok = _no_sample_blocked(pad, p[todo], q[todo])
    ok[todo[~sampled_ok]] = False
    todo = todo[sampled_ok]
    # The rest exactly, stretch by stretch from p (one stretch when they are few and short).
    length = np.maximum(np.abs(d).sum(axis=1), _EPS)
    start, stretch = 0.0, _FIRST_STRETCH
    if length[todo].sum() < _CHUNK_ELEMENTS / 8:
        stretch = np.inf
    while len(todo):
        t0 = np.minimum(start / length[todo], 1.0)
        t1 = np.minimum((start + stretch) / length[todo], 1.0)
        for axis in (0, 1):
            failed = _line_crossings(pad, p[todo], q[todo], axis, t0, t1)
            ok[todo[failed]] = False
        todo = todo[ok[todo] & (t1 < 1.0)]
        start, stretch = start + stretch, 2.0 * stretch
    return ok


class ShortestPaths:
    """Exact shortest distances between points of one navigable map (see the module docstring).

    Parameters
    ----------
    navigable : bool ndarray (R, C)
        Cells the agent's centre may occupy.
    grid : GridSpec
        Placement of ``navigable`` in the world.

    Examples
    --------
    >>> nav = np.ones((6, 6), bool); nav[:4, 2:4] = False   # a wall hanging from the top
    >>> paths = ShortestPaths(nav, GridSpec(0.0, 0.0, 1.0, 6, 6))
    >>> d = paths.distance((0.5, 0.5), (5.5, 0.5))   # round the wall's two corners at z = 4
    >>> bool(abs(d - (2 * np.hypot(1.5, 3.5) + 2.0)) < 1e-12)
    True
    >>> paths.path((0.5, 0.5), (5.5, 0.5)).tolist()
    [[0.5, 0.5], [2.0, 4.0], [4.0, 4.0], [5.5, 0.5]]
    """

    def __init__(self, navigable, grid: GridSpec):
        navigable = np.asarray(navigable)
        if navigable.dtype != bool or navigable.shape != grid.shape:
            raise NavkitError(f"navigable must be a bool array of the grid's shape {grid.shape}, got "
                              f"{navigable.dtype} {navigable.shape}; pass the scene's navigable map")
        self.grid = grid
        self.navigable = navigable
        self._pad = np.pad(navigable, 1)
        corners, side = reflex_corners(navigable)
        #: (n, 2) reflex corners as (u, v) cell-unit points, and their blocked sides (du, dv).
        self.corners = corners[:, ::-1].astype(float)
        self.blocked_side = side[:, ::-1].astype(float)
        self._labels, _ = ndimage.label(navigable, structure=_FOUR)

    # ------------------------------------------------------------------ points

    def _local(self, xz) -> np.ndarray:
        xz = np.asarray(xz, dtype=float).reshape(-1)
        if xz.size != 2 or not np.all(np.isfinite(xz)):
            raise NavkitError(f"a point must be two finite numbers (x, z), got {xz.tolist()}")
        return np.array([(xz[0] - self.grid.origin_x) / self.grid.resolution,
                         (xz[1] - self.grid.origin_z) / self.grid.resolution])

    def _component(self, point) -> int:
        """Label of the navigable component holding a point (0 if none)."""
        row, col = int(math.floor(point[1])), int(math.floor(point[0]))
        if 0 <= row < self.grid.rows and 0 <= col < self.grid.cols:
            return int(self._labels[row, col])
        return 0

    def clear(self, a_xz, b_xz) -> bool:
        """Whether the straight segment between two world points (x, z) stays in the region."""
        a, b = self._local(a_xz), self._local(b_xz)
        if not (self._component(a) and self._component(b)):
            return False  # an end point in no navigable cell
        return bool(_segments_clear(self._pad, a[None], b[None])[0])

    # ------------------------------------------------------------------ queries

    def distance(self, a_xz, b_xz, *, field=None, estimate: float | None = None) -> float:
        """Shortest distance in metres from world point ``a_xz`` to ``b_xz`` (``inf`` when no path).

        Parameters
        ----------
        a_xz, b_xz : (2,) world (x, z)
            Each should lie in a navigable cell; a point in no navigable cell gets ``inf``.
        field : float ndarray (R, C), optional
            Distances in metres to ``b_xz`` over the grid, such as fast marching gives
            (``navkit.geodesic.distance_field(navigable, [b's cell])``; ``inf`` where unknown).
            It guides the search to the corners near the shortest route (see
            :meth:`_heuristic`), which on a large floor is many times faster.
        estimate : float, optional
            A distance close to the answer (metres); by default the field's value at ``a``.
            It only bounds the search (see the module docstring).
        """
        length, _ = self._solve(self._local(a_xz), self._local(b_xz), field, estimate)
        return length * self.grid.resolution

    def path(self, a_xz, b_xz, *, field=None, estimate: float | None = None) -> np.ndarray:
        """The shortest path's vertices as world (x, z) rows, ``a_xz`` first and ``b_xz`` last
        ((0, 2) when there is no path). ``field`` and ``estimate`` as for :meth:`distance`."""
        a, b = self._local(a_xz), self._local(b_xz)
        length, nodes = self._solve(a, b, field, estimate)
        if not np.isfinite(length):
            return np.zeros((0, 2))
        local = np.array(nodes)
        return np.stack([self.grid.origin_x + local[:, 0] * self.grid.resolution,
                         self.grid.origin_z + local[:, 1] * self.grid.resolution], axis=1)

    #: The field-based heuristic takes the field to be at most this much too long (relative)
    #: plus :attr:`FIELD_SLACK_CELLS`. Measured at 1851 corners of three generated scenes,
    #: fast marching (less the 0.71 cells from a cell centre to a corner) was never more than
    #: 5 % plus 0.32 cells, nor 3 % plus 1.34 cells, too long; so with 5 % plus 2 cells the
    #: heuristic stays below the true distance and A* exact.
    FIELD_SLACK = 0.05
    FIELD_SLACK_CELLS = 2.0

    def _heuristic(self, b, field):
        """Lower bounds (cells) of the distance from every corner to ``b``.

        The straight line, or, where a fast-marching ``field`` to ``b`` is given and larger,
        that field's value at the corner (the least of its navigable cells', less the 0.71
        cells from a cell centre to its corner) shrunk by :attr:`FIELD_SLACK` and
        :attr:`FIELD_SLACK_CELLS`. Fast marching is never that far too long, so the bound
        holds and A* stays exact.
        """
        corners = self.corners
        h = np.hypot(corners[:, 0] - b[0], corners[:, 1] - b[1])
        if field is None or not len(corners):
            return h
        field = np.asarray(field, dtype=float)
        if field.shape != self.grid.shape:
            raise NavkitError(f"field has shape {field.shape} but the grid is {self.grid.shape}; "
                              "pass a distance field of the same navigable map")
        pad = np.pad(field, 1, constant_values=np.inf)
        i, j = corners[:, 1].astype(np.int64), corners[:, 0].astype(np.int64)
        around = np.minimum(np.minimum(pad[i, j], pad[i, j + 1]), np.minimum(pad[i + 1, j], pad[i + 1, j + 1]))
        guided = (around / self.grid.resolution - math.sqrt(0.5) - self.FIELD_SLACK_CELLS) / (1.0 + self.FIELD_SLACK)
        return np.where(np.isfinite(guided), np.maximum(h, guided), h)

    def _solve(self, a, b, field, estimate):
        """(length in cells, list of (u, v) path vertices) from cell-unit points a to b."""
        label = self._component(a)
        if label == 0 or label != self._component(b):
            return math.inf, []
        euclid = float(math.hypot(*(b - a)))
        if euclid < _EPS:
            return 0.0, [a, b]
        if _segments_clear(self._pad, a[None], b[None])[0]:
            return euclid, [a, b]
        heuristic = self._heuristic(b, field)  # checks the field first
        if estimate is None and field is not None:
            estimate = float(np.asarray(field)[int(math.floor(a[1])), int(math.floor(a[0]))])
        if estimate is not None and np.isfinite(estimate) and estimate > 0:
            bound = 1.1 * float(estimate) / self.grid.resolution + 1.0
        else:
            bound = 1.5 * euclid + 10.0
        while True:
            bound = max(bound, euclid + 1.0)
            length, nodes = self._astar(a, b, bound, heuristic)
            if np.isfinite(length):
                return length, nodes
            if not np.isfinite(bound):
                raise AssertionError("no path between two points of one component; please report this bug")
            # A path exists (same component) but is longer than the bound: widen it.
            bound = 2.0 * bound if bound < 4.0 * (self.grid.rows + self.grid.cols) else math.inf

    def _astar(self, a, b, bound, to_goal):
        """A* from a to b over the corners; ``to_goal`` holds the corners' lower bounds."""
        corners, side = self.corners, self.blocked_side
        n = len(corners)
        goal = n
        best = np.full(n + 1, math.inf)
        parent = np.full(n + 1, -1, dtype=np.int64)  # -1: the start
        queue = [(float(math.hypot(*(b - a))), 0.0, -1)]
        while queue:
            _, g, u = heapq.heappop(queue)
            if u == goal:
                return g, self._trace(parent, a, b)
            if u >= 0:
                if g > best[u]:
                    continue  # a stale entry: u was reached shorter since
                here = corners[u]
            else:
                here = a
            # The goal, straight from here.
            reach = g + float(math.hypot(*(b - here)))
            if reach < best[goal] and _segments_clear(self._pad, here[None], b[None])[0]:
                best[goal], parent[goal] = reach, u
                heapq.heappush(queue, (reach, reach, goal))
            if not n:
                continue
            offset = corners - here
            step = np.hypot(offset[:, 0], offset[:, 1])
            cost = g + step
            # A corner is worth a visibility test when reaching it this way is shorter than
            # known, can still lead to a path within the bound, and the edge is tangent at it
            # (its line does not cut the corner's blocked cell) and at the corner left.
            candidate = (cost < best[:n] - 1e-9) & (cost + to_goal <= bound) & (step > _EPS)
            candidate &= offset[:, 0] * offset[:, 1] * side[:, 0] * side[:, 1] <= 0
            if u >= 0:
                candidate &= offset[:, 0] * offset[:, 1] * side[u, 0] * side[u, 1] <= 0
            idx = np.flatnonzero(candidate)
            if not len(idx):
                continue
            visible = idx[_segments_clear(self._pad, np.broadcast_to(here, (len(idx), 2)), corners[idx])]
            best[visible] = cost[visible]
            parent[visible] = u
            for v in visible.tolist():
                heapq.heappush(queue, (float(cost[v] + to_goal[v]), float(cost[v]), v))
        return math.inf, []

    def _trace(self, parent, a, b):
        nodes, u = [b], parent[len(self.corners)]
        while u >= 0:
            nodes.append(self.corners[u])
            u = parent[u]
        nodes.append(a)
        return nodes[::-1]


_CACHE: OrderedDict = OrderedDict()
_CACHE_SIZE = 4


def shortest_paths(navigable, grid: GridSpec) -> ShortestPaths:
    """The :class:`ShortestPaths` of a navigable map, reused while the map's content is the same.

    The last few maps are kept (keyed by a hash of the map and its grid), so the episodes of
    one scene share the corner search.
    """
    navigable = np.asarray(navigable)
    if navigable.dtype != bool:
        raise NavkitError(f"navigable must be a bool array, got {navigable.dtype}")
    key = (grid, navigable.shape, hashlib.blake2b(np.packbits(navigable).tobytes(), digest_size=16).hexdigest())
    found = _CACHE.get(key)
    if found is None:
        found = ShortestPaths(navigable, grid)
        _CACHE[key] = found
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return found


def shortest_distance(navigable, grid: GridSpec, a_xz, b_xz, *, field=None, estimate: float | None = None) -> float:
    """Exact shortest distance in metres between two world points (x, z) through ``navigable``.

    ``inf`` when either point lies in no navigable cell or no path joins them. ``field`` (a
    fast-marching distance field to ``b_xz``) and ``estimate`` (metres) only speed the search
    up; see :meth:`ShortestPaths.distance`.

    Examples
    --------
    >>> nav = np.ones((5, 5), bool); nav[1:, 2] = False            # a wall open at the top row
    >>> g = GridSpec(0.0, 0.0, 1.0, 5, 5)
    >>> d = shortest_distance(nav, g, (0.5, 4.5), (4.5, 4.5))  # up to the gap, across, down
    >>> bool(abs(d - (2 * np.hypot(1.5, 3.5) + 1.0)) < 1e-12)
    True
    """
    return shortest_paths(navigable, grid).distance(a_xz, b_xz, field=field, estimate=estimate)
