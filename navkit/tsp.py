"""Closed tours over a distance matrix (a travelling-salesman problem from node 0).

The frontier labeller's R_E (:mod:`navkit.labels`, docs/design.md section 4, "Labels") is
the length of such a tour over the shortest-path metric of a skeleton graph.

:func:`solve_closed_tour` is exact (python-tsp's Held-Karp programme, :func:`_held_karp`) up
to ``exact_max_nodes`` nodes (default :data:`EXACT_TSP_MAX_NODES`; python-tsp's Held-Karp takes
about 12 ms at 10 nodes but 90 ms at 12 and triples per node); beyond that, it is the preorder
walk of the metric's minimum spanning tree (a 2-approximation, and optimal when the metric is
a tree's) improved by iterated 2-opt: best-improvement 2-opt, then :data:`TOUR_KICKS` seeded
double-bridge restarts, keeping the best (vectorised here: python-tsp's own local search
spends about 0.15 s per 60-node tour re-summing tours in Python). 2-opt makes at most n^2
moves per run, each strictly shortening the tour. Quality is bounded by the MST weight, a
lower bound on any tour; ``Tour.mst_weight`` holds it, so tour length / MST weight lies
between 1 and 2 by construction (exactly 2 on a tree, where the optimum is the doubled
tree). Everything is deterministic for a given ``seed``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from navkit.errors import NavkitError

#: Largest TSP solved exactly (python-tsp's dynamic programme); larger ones use 2-opt.
EXACT_TSP_MAX_NODES = 10
#: Double-bridge restarts of the iterated 2-opt used beyond the exact solver's size.
TOUR_KICKS = 8


@dataclass(frozen=True)
class Tour:
    """A closed tour: its length, node order (starting at node 0) and how it was found."""

    length: float
    order: tuple[int, ...]
    exact: bool
    mst_weight: float


def solve_closed_tour(distance, *, exact_max_nodes: int = EXACT_TSP_MAX_NODES, seed: int = 0,
                      kicks: int = TOUR_KICKS) -> Tour:
    """Shortest closed tour through all nodes of a symmetric metric (a TSP), from node 0.

    Parameters
    ----------
    distance : float ndarray (n, n)
        Symmetric, finite, zero diagonal (a shortest-path metric).
    exact_max_nodes : int
        Up to this many nodes the tour is exact (python-tsp's dynamic programme); beyond,
        an iterated 2-opt from the MST preorder walk (module docstring).
    seed : int
        Seeds the random double-bridge kicks of the iterated 2-opt.
    kicks : int
        Restarts of 2-opt from a kicked copy of the best tour (0: plain 2-opt).

    Examples
    --------
    >>> d = np.array([[0., 1., 2.], [1., 0., 1.], [2., 1., 0.]])
    >>> solve_closed_tour(d).length
    4.0
    """
    distance = np.asarray(distance, dtype=np.float64)
    n = distance.shape[0]
    if distance.shape != (n, n) or not np.all(np.isfinite(distance)):
        raise NavkitError(f"distance must be a finite square matrix, got shape {distance.shape}")
    if n <= 1:
        return Tour(0.0, tuple(range(n)), True, 0.0)
    mst = _mst(distance)
    mst_weight = float(mst.sum())
    if n <= 3:
        order = tuple(range(n))
        return Tour(_tour_length(distance, order), order, True, mst_weight)
    if n <= exact_max_nodes:
        order, length = _held_karp(distance)
        return Tour(float(length), order, True, mst_weight)
    # The MST's preorder walk shortcuts the doubled MST: at most 2x optimal, and exactly
    # optimal on a tree metric, which is what most skeleton pieces give.
    start = csgraph.depth_first_order(mst, 0, directed=False, return_predecessors=False)
    best, best_length = _two_opt(distance, np.asarray(start, dtype=np.int64))
    rng = np.random.default_rng(seed)
    for _ in range(kicks):
        # Double bridge: A B C D -> A C B D, a move 2-opt cannot undo in one step.
        cut = np.sort(rng.choice(np.arange(1, n), 3, replace=False))
        kicked = np.concatenate([best[:cut[0]], best[cut[1]:cut[2]], best[cut[0]:cut[1]], best[cut[2]:]])
        kicked, length = _two_opt(distance, kicked)
        if length < best_length - 1e-12:
            best, best_length = kicked, length
    return Tour(best_length, tuple(int(i) for i in best), False, mst_weight)


def _held_karp(distance: np.ndarray) -> tuple[tuple[int, ...], float]:
    """The shortest closed tour from node 0 by the Held-Karp programme of python-tsp's
    ``solve_tsp_dynamic_programming`` (the same recursion, ``dist(i, N) = min over j in N of
    d[i, j] + dist(j, N - {j})``, so the same length to the last bit), evaluated a subset size
    at a time over arrays instead of by recursion in Python (about 6 ms at 10 nodes there).
    Ties between tours go to the lowest node; python-tsp may pick another tour of that length."""
    n = distance.shape[0]
    m = n - 1  # nodes 1..n-1 as bits 0..m-1
    masks = np.arange(1 << m)
    popcount = np.array([bin(int(x)).count("1") for x in masks])
    value = np.empty((1 << m, n))
    value[0] = distance[:, 0]  # dist(i, {}) = d[i, 0]
    choice = np.zeros((1 << m, n), dtype=np.int64)
    for size in range(1, m + 1):
        layer = masks[popcount == size]
        bits = (layer[:, None] >> np.arange(m)[None, :]) & 1
        members = np.nonzero(bits)[1].reshape(len(layer), size) + 1  # node ids, ascending
        before = layer[:, None] ^ (1 << (members - 1))
        # total[k, s, i] = d[i, j] + dist(j, N - {j}) for j = members[k, s]
        total = distance[:, members].transpose(1, 2, 0) + value[before, members][:, :, None]
        best = np.argmin(total, axis=1)  # first (lowest) j on ties
        value[layer] = np.take_along_axis(total, best[:, None, :], axis=1)[:, 0, :]
        choice[layer] = np.take_along_axis(members, best, axis=1)
    order, here, left = [0], 0, (1 << m) - 1
    while left:
        here = int(choice[left, here])
        order.append(here)
        left &= ~(1 << (here - 1))
    return tuple(order), float(value[(1 << m) - 1, 0])


def _two_opt(distance: np.ndarray, order: np.ndarray) -> tuple[np.ndarray, float]:
    """Best-improvement 2-opt, every move's gain evaluated at once; node ``order[0]`` stays first.
    Returns the tour and its length.

    Written out because python-tsp's ``solve_tsp_local_search`` re-sums the whole tour for
    each of its O(n^2) neighbours in Python (about 0.15 s per 60-node tour here), while the
    gains of all 2-opt moves are one vectorised expression. It reads the distance matrix in
    tour order (row and column k for the k-th node of the tour), so a move's four distances
    are gathers from one flat array at positions fixed for the tour's size, and a move
    reverses a block of rows and columns of it.
    """
    n = order.size
    i, j, ab, ce, ac, be = _two_opt_moves(n)
    order = order.copy()
    tour = distance[np.ix_(order, order)].ravel()
    for _ in range(n * n):                      # each move shortens the tour; bound the loop anyway
        # Move (i, j) replaces edges (i, i+1) and (j, j+1) with (i, j) and (i+1, j+1).
        gain = tour[ab] + tour[ce] - tour[ac] - tour[be]
        k = int(np.argmax(gain))
        if not gain[k] > 1e-12:
            break
        lo, hi = i[k] + 1, j[k] + 1
        order[lo:hi] = order[lo:hi][::-1].copy()
        square = tour.reshape(n, n)
        square[lo:hi] = square[lo:hi][::-1].copy()
        square[:, lo:hi] = square[:, lo:hi][:, ::-1].copy()
    return order, float(tour[_tour_edges(n)].sum())


@functools.lru_cache(maxsize=64)
def _tour_edges(n: int) -> np.ndarray:
    """Flat positions of the tour's edges (k, k + 1), round the tour, in a tour-ordered matrix."""
    k = np.arange(n)
    edges = k * n + (k + 1) % n
    edges.setflags(write=False)
    return edges


@functools.lru_cache(maxsize=64)
def _two_opt_moves(n: int) -> tuple:
    """The 2-opt moves (i, j) of an n-node tour with node 0 kept first, and the flat positions
    in a tour-ordered n x n matrix of the distances each move reads: (i, i + 1), (j, j + 1),
    (i, j) and (i + 1, j + 1), positions taken round the tour."""
    i, j = np.triu_indices(n, 2)
    keep = ~((i == 0) & (j == n - 1))          # those two edges are adjacent (they share order[0])
    i, j = i[keep], j[keep]
    after = (j + 1) % n
    moves = (i, j, i * n + i + 1, j * n + after, i * n + j, (i + 1) * n + after)
    for array in moves:
        array.setflags(write=False)
    return moves


def _mst(distance: np.ndarray) -> sparse.csr_matrix:
    # csgraph reads 0 as "no edge": distinct nodes at zero distance still need an edge.
    tiny = np.where(np.eye(distance.shape[0], dtype=bool), 0.0, np.maximum(distance, 1e-12))
    return csgraph.minimum_spanning_tree(tiny)


def _tour_length(distance: np.ndarray, order) -> float:
    order = np.asarray(order)
    return float(distance[order, np.roll(order, -1)].sum())
