"""The skeleton of free space as a sparse graph, and its contraction to junctions and ends.

The frontier labeller's R_E (:mod:`navkit.labels`, docs/design.md section 4, "Labels") tours
the skeleton of the ground-truth free space. :func:`free_space_skeleton` computes it once per
scene: ``skimage.morphology.skeletonize`` of the free space, and a weighted pixel graph over
its pixels (:func:`skeleton_graph`) with *m-adjacency* (edge neighbours at one cell width,
diagonal neighbours at sqrt(2) cell widths only where the two pixels share no edge neighbour
on the skeleton). Plain 8-adjacency would close little triangles at every junction, so a
skeleton that is a tree would not give a tree graph (and a tour of it would not be the doubled
tree).

:meth:`SkeletonGraph.within` restricts the graph to some of its pixels; :func:`contract_chains`
then contracts the degree-2 chains between chosen nodes (edge weight = the chain's length), so
the shortest-path metric between nodes is a Dijkstra (``scipy.sparse.csgraph``) over a graph
of nodes only (:func:`graph_from_edges`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from skimage.morphology import skeletonize


@dataclass(frozen=True)
class SkeletonGraph:
    """A skeleton and its pixel graph, pixels numbered in row-major order.

    Attributes
    ----------
    mask : bool ndarray (R, C)
        The skeleton's pixels.
    graph : scipy.sparse.csr_matrix (P, P)
        :func:`skeleton_graph` of ``mask`` (metres).
    pixel_id : int64 ndarray (R, C)
        Each skeleton pixel's node number; -1 elsewhere.
    degree : int64 ndarray (P,)
        Each pixel's neighbours in ``graph``.
    edge_head, edge_tail : int64 ndarray (E,)
        Each undirected edge of ``graph`` once.
    edge_weight : float64 ndarray (E,)
        Its length, metres.
    """

    mask: np.ndarray
    graph: sparse.csr_matrix
    pixel_id: np.ndarray
    degree: np.ndarray
    edge_head: np.ndarray
    edge_tail: np.ndarray
    edge_weight: np.ndarray

    def within(self, rows, cols) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(ids, head, tail, weight)``: the node numbers of the skeleton pixels ``(rows, cols)``
        and the graph's edges with both ends among them, renumbered ``0 .. len(ids) - 1`` in
        the given order (cheaper than slicing a sparse matrix by rows and columns).

        >>> s = free_space_skeleton(np.ones((1, 4), dtype=bool), resolution=1.0)
        >>> ids, head, tail, weight = s.within(np.array([0, 0]), np.array([2, 1]))
        >>> ids.tolist(), head.tolist(), tail.tolist(), weight.tolist()
        ([2, 1], [1], [0], [1.0])
        """
        ids = self.pixel_id[rows, cols]
        local = np.full(self.degree.shape[0], -1, dtype=np.int64)
        local[ids] = np.arange(ids.shape[0])
        head, tail = local[self.edge_head], local[self.edge_tail]
        inside = (head >= 0) & (tail >= 0)
        return ids, head[inside], tail[inside], self.edge_weight[inside]


def free_space_skeleton(free, *, resolution: float) -> SkeletonGraph:
    """``skeletonize(free)`` and its :func:`skeleton_graph`.

    >>> s = free_space_skeleton(np.ones((1, 4), dtype=bool), resolution=0.5)
    >>> s.mask.astype(int).tolist(), s.degree.tolist(), float(s.edge_weight.sum())
    ([[1, 1, 1, 1]], [1, 2, 2, 1], 1.5)
    """
    mask = skeletonize(free)
    mask.setflags(write=False)
    pixel_id = np.full(mask.shape, -1, dtype=np.int64)
    pixel_id[mask] = np.arange(int(mask.sum()))
    graph = skeleton_graph(mask, resolution=resolution)
    upper = sparse.triu(graph, k=1).tocoo()
    return SkeletonGraph(mask=mask, graph=graph, pixel_id=pixel_id, degree=np.diff(graph.indptr),
                         edge_head=upper.row.astype(np.int64), edge_tail=upper.col.astype(np.int64),
                         edge_weight=upper.data)


def skeleton_graph(skeleton, *, resolution: float) -> sparse.csr_matrix:
    """Weighted m-adjacency graph over the pixels of a skeleton, in their row-major order.

    Edge neighbours weigh ``resolution``; diagonal neighbours ``sqrt(2) * resolution``, and
    only where the two share no edge neighbour on the skeleton (which would already link
    them), so a skeleton drawn as a tree gives a tree.

    Examples
    --------
    >>> s = np.zeros((3, 3), dtype=bool); s[1, :] = True; s[0, 1] = True   # a T
    >>> float(skeleton_graph(s, resolution=1.0).sum() / 2)   # three unit edges, no diagonals
    3.0
    """
    skeleton = np.asarray(skeleton, dtype=bool)
    rows, cols = skeleton.shape
    ids = np.full((rows + 2, cols + 2), -1, dtype=np.int64)
    ids[1:-1, 1:-1][skeleton] = np.arange(int(skeleton.sum()))
    on = ids >= 0
    heads, tails, weights = [], [], []
    core = (slice(1, -1), slice(1, -1))

    def shifted(dr, dc):
        return (slice(1 + dr, rows + 1 + dr), slice(1 + dc, cols + 1 + dc))

    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        pair = on[core] & on[shifted(dr, dc)]
        if dr and dc:
            # The two pixels sharing an edge with both ends of the diagonal.
            pair &= ~on[shifted(dr, 0)] & ~on[shifted(0, dc)]
        heads.append(ids[core][pair])
        tails.append(ids[shifted(dr, dc)][pair])
        weights.append(np.full(int(pair.sum()), resolution * (np.sqrt(2.0) if dr and dc else 1.0)))
    head, tail, weight = (np.concatenate(a) for a in (heads, tails, weights))
    return symmetric_graph(head, tail, weight, int(skeleton.sum()))


def symmetric_graph(head, tail, weight, n) -> sparse.csr_matrix:
    """The (n, n) undirected graph of edges ``head[k] -- tail[k]`` weighing ``weight[k]``, each given once."""
    return sparse.coo_matrix((np.r_[weight, weight], (np.r_[head, tail], np.r_[tail, head])),
                             shape=(n, n)).tocsr()


def contract_chains(head, tail, weight, is_node, node_index, keep):
    """Edges (a, b, w) between nodes, degree-2 chains between them summed into one edge.

    ``head``, ``tail``, ``weight``: each undirected pixel edge once. ``is_node`` (bool per
    pixel): the pixels that stay nodes, numbered ``node_index`` (-1 elsewhere); ``keep`` (bool
    per pixel): the pixels taken into account, edges with an end outside dropped. Every kept
    pixel that is no node must lie on a chain with a node at each end (give a pure cycle a
    node of its own). Returns a list of ``(a, b, w)`` arrays for :func:`graph_from_edges`.

    >>> head, tail, weight = np.array([0, 1, 2]), np.array([1, 2, 3]), np.ones(3)   # a path
    >>> ends = np.array([True, False, False, True])
    >>> edges = contract_chains(head, tail, weight, ends, np.array([0, -1, -1, 1]), np.ones(4, bool))
    >>> graph_from_edges(edges, 2).toarray().tolist()
    [[0.0, 3.0], [0.0, 0.0]]
    """
    live = keep[head] & keep[tail]
    head, tail, weight = head[live], tail[live], weight[live]
    chain = ~is_node & keep
    label = np.full(is_node.shape[0], -1, dtype=np.int64)
    if chain.any():
        chain_id = np.cumsum(chain) - 1
        on_chain = chain[head] & chain[tail]
        graph = symmetric_graph(chain_id[head[on_chain]], chain_id[tail[on_chain]], weight[on_chain],
                                int(chain.sum()))
        label[chain] = csgraph.connected_components(graph, directed=False)[1]
    both_nodes = is_node[head] & is_node[tail]
    both_chain = chain[head] & chain[tail]
    mixed = ~both_nodes & ~both_chain
    edges = [(node_index[head[both_nodes]], node_index[tail[both_nodes]], weight[both_nodes])]
    if mixed.any():
        n_chains = int(label.max()) + 1
        length = np.bincount(label[head[both_chain]], weights=weight[both_chain], minlength=n_chains)
        h, t, w = head[mixed], tail[mixed], weight[mixed]
        chain_end = np.where(chain[h], h, t)
        node_end = np.where(chain[h], t, h)
        which = label[chain_end]
        order = np.argsort(which, kind="stable")
        which, node_end, w = which[order], node_end[order], w[order]
        # Every chain is a path with exactly two ends, each next to a node (pure cycles got a
        # node of their own), so its mixed edges come in pairs.
        counts = np.bincount(which, minlength=n_chains)
        pairs = np.flatnonzero(counts == 2)
        starts = np.searchsorted(which, pairs)
        a, b = node_index[node_end[starts]], node_index[node_end[starts + 1]]
        total = length[pairs] + w[starts] + w[starts + 1]
        loop = a == b
        edges.append((a[~loop], b[~loop], total[~loop]))
    return edges


def graph_from_edges(edges, n) -> sparse.csr_matrix:
    """The (n, n) graph (upper triangle) of edge lists ``[(a, b, w), ...]``, parallel edges
    kept at their shortest; read it with ``directed=False``."""
    head = np.concatenate([e[0] for e in edges]).astype(np.int64)
    tail = np.concatenate([e[1] for e in edges]).astype(np.int64)
    weight = np.concatenate([e[2] for e in edges]).astype(np.float64)
    lo, hi = np.minimum(head, tail), np.maximum(head, tail)
    # Parallel chains between two nodes: keep the shortest (a sparse matrix would add them).
    order = np.lexsort((weight, hi, lo))
    lo, hi, weight = lo[order], hi[order], weight[order]
    first = np.r_[True, (np.diff(lo) != 0) | (np.diff(hi) != 0)]
    lo, hi, weight = lo[first], hi[first], weight[first]
    return sparse.coo_matrix((weight, (lo, hi)), shape=(n, n)).tocsr()
