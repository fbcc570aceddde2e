"""Training labels for frontiers (docs/design.md section 4, "Labels"; the paper's Section 5.1).

For a partial map (the cells it has ``observed``), a goal cell and the partial map's
frontiers, each frontier f gets three labels computed from the ground truth:

- the *unknown region* is ground-truth free space the partial map has not observed,
  ``gt_free & ~observed``, together with the ground-truth free cells of ``beyond`` when it is
  given: observed free floor the robot cannot get to through known space (floor seen past
  a strip of unknown cells, or a sliver of a corridor seen past a corner, too narrow for
  the robot as the map stands; :func:`beyond_known`). The robot gets there only once more
  of the map is known, so a path to the goal or an exploration tour may cross it. Without
  it, unknown pockets joined only through such floor split in two (a frontier that leads to
  the goal that way read P_S = 0), and a way to the goal down a seen sliver read as the
  long way round through unknown cells alone. f's *unknown components* are the
  edge-connected (4-connected) components of that region that touch one of f's cells
  through a cell edge;
- ``P_S`` = 1 if the goal cell lies in, or shares an edge with, one of f's components;
- ``R_S`` (only where P_S = 1) = travel distance from f to the goal through the goal's
  components: one step over a cell edge from one of f's cells into them, then the distance
  of :func:`navkit.geodesic.distance_field` marched from the goal through those components
  (one field per partial map, shared by all frontiers; fast marching is as accurate from
  either end, to about 0.35 cells);
- ``R_E`` (only where P_S = 0) = the length of a closed tour that starts at f's subgoal
  cell, visits every node of the skeleton of the ground-truth free space inside f's
  components and comes back (a TSP over the skeleton's shortest-path metric).

Which free space. ``gt_free`` should be the scene's *navigable* map (free space eroded by the
agent radius, ``GroundTruthMaps.navigable``): the unknown region is then where the robot
could go, and the skeleton runs where it would drive. Raw floor (``occupancy == 2``) works
too but lets paths and tours squeeze through gaps narrower than the robot.

Why edge connectivity (not 8). Distances come from ``navkit.geodesic``, whose fast marching
front passes only through cell edges (a corner-only contact is no passage). Components and
adjacency use the same rule, so P_S = 1 always comes with a finite R_S.

The skeleton and its graph are computed once per scene (:class:`SceneLabeller`), by
:func:`navkit.skeleton.free_space_skeleton` of ``gt_free``: ``skeletonize`` and a weighted
pixel graph with m-adjacency, so that a skeleton that is a tree gives a tree graph (and the
doubled-tree identity below holds).

R_E, per frontier (only the restricted subgraph is touched):

1. the skeleton pixels inside f's components and the pixel graph restricted to them; its
   connected pieces;
2. the nodes to visit: pixels that are junctions or endpoints of the whole skeleton, pixels
   whose degree inside the components is not 2 (where the skeleton leaves the components:
   its ends as seen from f), one pixel of any piece that is a pure cycle, and each piece's
   attachment pixel (below);
3. the start node (f's subgoal cell) joins each piece at the piece's pixel nearest to it
   through the components (fast marching from the subgoal through the components and f's
   cells); the edge's weight is that distance. A piece the subgoal cannot reach that way is
   joined by its distance from f's nearest cell; a piece unreachable even so is left out;
4. degree-2 chains between nodes are contracted (:func:`navkit.skeleton.contract_chains`;
   edge weight = the chain's length), so the shortest-path metric between nodes is a
   Dijkstra (``scipy.sparse.csgraph``) over a graph of nodes only;
5. at most ``max_tsp_nodes`` nodes (start included) enter the TSP: beyond that, the start and
   then repeatedly the node farthest (in the metric) from those already chosen
   (farthest-point sampling, deterministic); the far ends of the skeleton are kept, nodes in
   between dropped (a tour of a subset, shortcutting the full tour, is never longer);
6. the tour: :func:`navkit.tsp.solve_closed_tour`, exact up to ``exact_tsp_max_nodes`` nodes,
   beyond that the preorder walk of the metric's minimum spanning tree (a 2-approximation,
   and optimal when the skeleton is a tree) improved by iterated 2-opt. Quality is bounded
   by the MST weight, a lower bound on any tour; ``FrontierLabels.tour_to_mst`` holds the
   ratio (between 1 and 2 by construction; exactly 2 on a tree, where the optimum is the
   doubled tree).

Special cases: a component of a single cell costs two cell widths (``2 * resolution``); a
component holding no skeleton pixel costs twice the farthest travel distance from the
subgoal into it (there and back to its far end); a frontier with no unknown component has
P_S = 0 and R_E = 0 (nothing lies behind it). Costs of several components add up (tours of
separate components meet only at the start).

Key property (tested): where f's components hold a skeleton that is a tree, R_E equals twice
the sum of its edge lengths plus twice the subgoal's distance to the skeleton.

Caps, so no sample stalls: ``max_tsp_nodes`` (default :data:`MAX_TSP_NODES`), the exact
solver's size (default :data:`navkit.tsp.EXACT_TSP_MAX_NODES`) and 2-opt's moves (both in
:mod:`navkit.tsp`). Everything is deterministic for a given ``seed``.
:meth:`SceneLabeller.attrs` lists the parameters for the dataset's attributes.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.sparse import csgraph

from navkit.errors import NavkitError
from navkit.geodesic import distance_field
from navkit.frontiers import frontier_cells
from navkit.grid import FREE, block_any, edge_components
from navkit.skeleton import contract_chains, free_space_skeleton, graph_from_edges, symmetric_graph
from navkit.tsp import EXACT_TSP_MAX_NODES, TOUR_KICKS, solve_closed_tour

#: Most nodes (start included) a frontier's TSP sees; more are farthest-point subsampled.
MAX_TSP_NODES = 60
#: Maps of more cells than this (larger than any generated apartment or office) march the
#: goal's field for R_S, and the unbounded attachment fields of R_E, on cells
#: COARSE_GOAL_FACTOR times wider.
COARSE_GOAL_CELLS = 400_000
COARSE_GOAL_FACTOR = 3
#: Metres the first, windowed, fast-marching pass looks for attachment pixels (nearly all lie
#: within it); pieces it misses lie far off, and one unbounded pass attaches them.
ATTACH_SEARCH_RADIUS = 2.0

_EDGE_OFFSETS = np.array([(-1, 0), (1, 0), (0, -1), (0, 1)])


@dataclass(frozen=True)
class FrontierLabels:
    """Labels of K frontiers, in the order they were given.

    Attributes
    ----------
    ps : float64 (K,)
        1.0 or 0.0; ``nan`` for frontiers that were not labelled (unreachable).
    rs : float64 (K,)
        Metres; ``nan`` where ``ps != 1``.
    re : float64 (K,)
        Metres; ``nan`` where ``ps != 0``.
    tsp_nodes : int64 (K,)
        Nodes (start included) the exploration tour had to visit before the cap; 0 where no
        tour was solved.
    tsp_capped : bool (K,)
        Whether those nodes were subsampled to ``max_tsp_nodes``.
    tsp_exact : bool (K,)
        Whether the tour came from the exact solver (trivial tours of <= 3 nodes count).
    tour_to_mst : float64 (K,)
        Tour length / MST weight of its metric (lower bound); ``nan`` where no tour.
    """

    ps: np.ndarray
    rs: np.ndarray
    re: np.ndarray
    tsp_nodes: np.ndarray
    tsp_capped: np.ndarray
    tsp_exact: np.ndarray
    tour_to_mst: np.ndarray

    def __len__(self) -> int:
        return int(self.ps.shape[0])


class SceneLabeller:
    """Labels frontiers of partial maps of one scene; holds the scene's skeleton and graph.

    Parameters
    ----------
    gt_free : bool ndarray (R, C)
        Ground-truth free space; pass the navigable map (module docstring).
    resolution : float
        Metres per cell.
    max_tsp_nodes : int
        Cap on a tour's nodes (start included); see the module docstring, step 5.
    exact_tsp_max_nodes : int
        Largest tour solved exactly.
    seed : int
        Seed of the double-bridge kicks of the heuristic tour search.

    Attributes
    ----------
    skeleton : bool ndarray (R, C)
        ``skeletonize(gt_free)``.
    graph : scipy.sparse.csr_matrix
        :func:`navkit.skeleton.skeleton_graph` of it (metres), nodes = skeleton pixels in
        row-major order.
    """

    def __init__(self, gt_free, *, resolution: float, max_tsp_nodes: int = MAX_TSP_NODES,
                 exact_tsp_max_nodes: int = EXACT_TSP_MAX_NODES, seed: int = 0):
        gt_free = np.asarray(gt_free)
        if gt_free.ndim != 2 or gt_free.dtype != bool:
            raise NavkitError(f"gt_free must be a 2-D bool grid (e.g. gt.navigable), got "
                              f"{gt_free.dtype} of shape {gt_free.shape}")
        if not resolution > 0:
            raise NavkitError(f"resolution must be positive metres per cell, got {resolution}")
        if int(max_tsp_nodes) < 2:
            raise NavkitError(f"max_tsp_nodes must be at least 2 (the start and one node), got {max_tsp_nodes}")
        self.gt_free = gt_free.copy()
        self.gt_free.setflags(write=False)
        self.resolution = float(resolution)
        self.max_tsp_nodes = int(max_tsp_nodes)
        self.exact_tsp_max_nodes = int(exact_tsp_max_nodes)
        self.seed = int(seed)
        self._skeleton = free_space_skeleton(gt_free, resolution=self.resolution)
        self.skeleton = self._skeleton.mask
        self.graph = self._skeleton.graph
        #: The skeleton pixels' cells, in the order of their node numbers (row-major).
        self._skeleton_cells = np.nonzero(self.skeleton)
        #: Exploration tours of the last labelled map, by frontier and the cells of its
        #: components; how many were solved and how many reused.
        self._tours: dict = {}
        self.tours_solved = 0
        self.tours_reused = 0
        #: R_S of the last labelled map's frontiers, by goal and frontier cells: how far the
        #: goal's field is marched next time.
        self._rs_hints: tuple = (None, {})

    @property
    def shape(self) -> tuple[int, int]:
        return self.gt_free.shape

    def attrs(self) -> dict:
        """The labelling parameters, for a dataset's attributes."""
        return {"connectivity": 4, "region": "unknown and observed free beyond the robot's reach in known space",
                "max_tsp_nodes": self.max_tsp_nodes,
                "exact_tsp_max_nodes": self.exact_tsp_max_nodes, "seed": self.seed,
                "tour_kicks": TOUR_KICKS,
                "single_cell_cost": "2 * resolution",
                "no_skeleton_cost": "2 * farthest travel distance from the subgoal",
                "coarse_fields": {"above_cells": COARSE_GOAL_CELLS, "factor": COARSE_GOAL_FACTOR,
                                  "attach_window_m": ATTACH_SEARCH_RADIUS}}

    # ------------------------------------------------------------------ public entry point

    def label(self, observed, frontiers, goal_cell, *, only_reachable: bool = True,
              beyond=None) -> FrontierLabels:
        """Labels of each frontier of a partial map.

        Parameters
        ----------
        observed : bool ndarray (R, C)
            Cells the partial map has observed (``occupancy != 0``).
        frontiers : sequence of Frontier
            Objects with ``cells`` (n, 2), ``subgoal_cell`` and ``reachable``
            (``FrontierSet.frontiers``).
        goal_cell : (row, col)
        only_reachable : bool
            Leave frontiers with ``reachable=False`` unlabelled (all ``nan``): the planner never
            picks them, and labelling costs time.
        beyond : bool ndarray (R, C), optional
            Observed cells that count with the unknown region (module docstring): pass
            :func:`beyond_known` of the partial map and its frontier set.

        Returns
        -------
        FrontierLabels
        """
        observed = np.asarray(observed)
        if observed.shape != self.shape or observed.dtype != bool:
            raise NavkitError(f"observed must be a bool grid of the scene's shape {self.shape}, got "
                              f"{observed.dtype} of shape {observed.shape}")
        goal = _cell(goal_cell, self.shape, "goal_cell")
        if beyond is not None:
            beyond = np.asarray(beyond)
            if beyond.shape != self.shape or beyond.dtype != bool:
                raise NavkitError(f"beyond must be a bool grid of the scene's shape {self.shape}, got "
                                  f"{beyond.dtype} of shape {beyond.shape}")
            observed = observed & ~beyond  # observed floor beyond the robot's reach counts as unknown
        unknown = self.gt_free & ~observed
        components, _ = edge_components(unknown)
        scene = _Scratch(components=components, region=np.ascontiguousarray(unknown).view(np.uint8),
                         skeleton_labels=components[self._skeleton_cells])
        goal_components = set(scene.touching(goal[None]).tolist())
        if components[goal[0], goal[1]]:
            goal_components.add(int(components[goal[0], goal[1]]))
            scene.seeds.setdefault(int(components[goal[0], goal[1]]), (int(goal[0]), int(goal[1])))

        k = len(frontiers)
        kept, success = {}, []
        ps, rs, re = np.full(k, np.nan), np.full(k, np.nan), np.full(k, np.nan)
        nodes, capped, exact = np.zeros(k, np.int64), np.zeros(k, bool), np.zeros(k, bool)
        ratio = np.full(k, np.nan)
        for i, frontier in enumerate(frontiers):
            if only_reachable and not frontier.reachable:
                continue
            cells = frontier_cells(frontier.cells, self.shape)
            subgoal = _cell(frontier.subgoal_cell, self.shape, "subgoal_cell")
            touched = [int(c) for c in scene.touching(cells)]
            if goal_components.intersection(touched):
                ps[i] = 1.0
                success.append((i, cells))
            else:
                ps[i] = 0.0
                # R_E is a function of the frontier's cells, its subgoal and the cells of the
                # components it touches alone: a frontier whose pockets did not change since
                # an earlier map (one far from where the robot looked) keeps its tour.
                key = (cells.tobytes(), tuple(subgoal.tolist()), tuple(scene.digest(c) for c in touched))
                found = self._tours.get(key)
                if found is None:
                    cost, tour, n_nodes = self._exploration_cost(scene, touched, cells, subgoal)
                    found = (cost, 0, False, False, np.nan)
                    if tour is not None:
                        found = (cost, n_nodes, n_nodes > self.max_tsp_nodes, tour.exact,
                                 tour.length / tour.mst_weight if tour.mst_weight > 0 else np.nan)
                    self.tours_solved += 1
                else:
                    self.tours_reused += 1
                kept[key] = found
                re[i], nodes[i], capped[i], exact[i], ratio[i] = found
        self._tours = kept
        if success:
            # The goal's field is needed only as far as the farthest R_S. When every frontier had
            # an R_S on the last map, it is marched that far and 2 m more, and again in full
            # when some frontier's cells lie beyond (values within the bound are those of a full
            # march). A frontier without one is marched to in full at once: no guess from the
            # straight line holds (on a campus floor R_S is 1.8 times it at the median, 4.8 at
            # the 95th percentile), and a march that falls short costs a second one.
            hints = self._rs_hints[1] if self._rs_hints[0] == tuple(goal.tolist()) else {}
            bound = 0.0
            for _, cells in success:
                hint = hints.get(cells.tobytes())
                if hint is None:
                    bound = None
                    break
                bound = max(bound, hint + 2.0)
            scene.goal_limit = bound
            values = [self._success_cost(scene, goal_components, cells, goal) for _, cells in success]
            if bound is not None and not np.all(np.isfinite(values)):
                scene.goal_field, scene.goal_limit = None, None
                values = [self._success_cost(scene, goal_components, cells, goal) for _, cells in success]
            for (i, _), value in zip(success, values):
                rs[i] = value
            self._rs_hints = (tuple(goal.tolist()), {cells.tobytes(): v for (_, cells), v in zip(success, values)})
        return FrontierLabels(ps, rs, re, nodes, capped, exact, ratio)

    # ------------------------------------------------------------------ the two costs

    def _success_cost(self, scene, goal_components, cells, goal) -> float:
        if (cells == goal).all(axis=1).any():
            return 0.0
        factor = COARSE_GOAL_FACTOR if self.gt_free.size > COARSE_GOAL_CELLS else 1
        if scene.goal_field is None:
            # One field from the goal through its components serves every frontier: geodesic
            # distance is symmetric, and on a large map one march per frontier would dominate.
            box = _union_box([scene.box(c) for c in goal_components], goal[None], self.shape)
            offset = np.array([box[0].start, box[1].start])
            passable = _member(scene.components[box], sorted(goal_components))
            passable[goal[0] - offset[0], goal[1] - offset[1]] = True
            source = goal - offset
            if factor > 1:
                # A large map's field marches on cells three times as wide (a coarse cell
                # passable when one of its cells is; a wall at least 2 * 3 - 1 = 5 cells thick,
                # as the navigable map's are, always holds a whole block, so none is crossed):
                # a ninth of the cells, R_S about a coarse cell (15 cm) off.
                passable = block_any(passable, factor)
                source = source // factor
            local = distance_field(passable, [source], resolution=self.resolution * factor,
                                   max_distance=scene.goal_limit)
            scene.goal_field = (offset, local)
        # One step from a frontier cell over a cell edge, then the field to the goal.
        rows, cols = self.shape
        around = (cells[:, None, :] + _EDGE_OFFSETS[None]).reshape(-1, 2)
        ok = (around[:, 0] >= 0) & (around[:, 0] < rows) & (around[:, 1] >= 0) & (around[:, 1] < cols)
        offset, local = scene.goal_field
        around = around[ok]
        if factor > 1:
            # Only cells of the goal's components (a coarse cell also holds cells outside them).
            member = _member(scene.components[around[:, 0], around[:, 1]], sorted(goal_components))
            around = around[member | (around == goal).all(axis=1)]
        at = (around - offset) // factor
        inside = (at[:, 0] >= 0) & (at[:, 0] < local.shape[0]) & (at[:, 1] >= 0) & (at[:, 1] < local.shape[1])
        at = at[inside]
        if not len(at):
            return float("inf")
        return float(local[at[:, 0], at[:, 1]].min()) + self.resolution

    def _exploration_cost(self, scene, touched, cells, subgoal):
        """(R_E, the Tour or None, nodes before the cap)."""
        res = self.resolution
        single = [c for c in touched if scene.single(c)]
        cost = 2.0 * res * len(single)
        rest = [c for c in touched if not scene.single(c)]
        if not rest:
            return cost, None, 0
        box = _union_box([scene.box(c) for c in rest], np.vstack([cells, subgoal]), self.shape)
        offset = np.array([box[0].start, box[1].start])
        comp = scene.components[box]
        inside = _member(comp, rest)
        local_cells, local_subgoal = cells - offset, np.asarray(subgoal) - offset
        passable = inside.copy()
        passable[local_cells[:, 0], local_cells[:, 1]] = True
        passable[local_subgoal[0], local_subgoal[1]] = True
        # The skeleton pixels inside (found from the skeleton's pixels, not by scanning the box).
        pixels = np.flatnonzero(_member(scene.skeleton_labels, rest))
        with_skeleton = set(np.unique(scene.skeleton_labels[pixels]).tolist())
        bare = [c for c in rest if c not in with_skeleton]
        if bare:
            # No skeleton to follow: walk to the component's far end and back.
            field = distance_field(passable & (_member(comp, bare) | ~inside), [local_subgoal],
                                   resolution=res)
            # Each bare component's farthest reached cell, read on its own box only.
            far = []
            for c in bare:
                own = tuple(slice(b.start - o, b.stop - o) for b, o in zip(scene.box(c), offset))
                values = field[own][comp[own] == c]
                values = values[np.isfinite(values)]
                far.append(float(values.max()) if values.size else 0.0)
            cost += 2.0 * float(np.sum(far))
        if not with_skeleton:
            return cost, None, 0
        rows, cols = self._skeleton_cells[0][pixels], self._skeleton_cells[1][pixels]
        tour, n_nodes = self._skeleton_tour(rows - offset[0], cols - offset[1], passable, local_cells,
                                            local_subgoal, offset)
        return cost + (tour.length if tour is not None else 0.0), tour, n_nodes

    def _skeleton_tour(self, rr, cc, passable, cells, subgoal, offset):
        """The tour over the skeleton pixels ``(rr, cc)`` (row-major, box coordinates)."""
        # The scene graph's edges with both ends inside, renumbered.
        ids, head, tail, weight = self._skeleton.within(rr + offset[0], cc + offset[1])
        _, piece = csgraph.connected_components(symmetric_graph(head, tail, weight, ids.shape[0]),
                                                directed=False)

        # Attach each piece to the start at its pixel nearest the subgoal (module docstring).
        reach = np.full(ids.shape[0], np.inf)
        # A march over a window round the subgoal first (exact as far as it goes; a piece is
        # attached once its nearest pixel is reached), then without bound for the pieces it
        # missed: those lie far off (on a campus floor, passes of 6 and 18 m between the two
        # attached the pieces of only 5 of the 65 tours that needed more than the first, each
        # at the cost of a march over much of the component).
        for sources, limit in (([subgoal], ATTACH_SEARCH_RADIUS), ([subgoal], None), (cells, None)):
            missing = ~_member(piece, piece[np.isfinite(reach)])
            if not missing.any():
                break
            reach = np.where(missing, self._reach(passable, np.asarray(sources), limit, rr, cc), reach)
        order = np.lexsort((reach, piece))
        first = order[np.r_[0, np.flatnonzero(np.diff(piece[order])) + 1]]
        first = first[np.isfinite(reach[first])]
        if first.size == 0:
            return None, 0
        keep = _member(piece, piece[first])

        degree_inside = np.bincount(head, minlength=ids.shape[0]) + np.bincount(tail, minlength=ids.shape[0])
        is_node = (self._skeleton.degree[ids] != 2) | (degree_inside != 2)
        is_node[first] = True
        is_node &= keep
        # A piece that is a bare cycle has no junction or end: its attachment pixel stands in.
        node_index = np.full(ids.shape[0], -1, dtype=np.int64)
        node_index[is_node] = np.arange(int(is_node.sum()))
        graph = contract_chains(head, tail, weight, is_node, node_index, keep)
        n = int(is_node.sum())
        start = n
        edges = graph + [(np.full(first.size, start), node_index[first], reach[first])]
        metric_graph = graph_from_edges(edges, n + 1)
        chosen, distance = self._choose_nodes(metric_graph, start, n + 1)
        tour = solve_closed_tour(distance, exact_max_nodes=self.exact_tsp_max_nodes, seed=self.seed)
        return tour, n + 1

    def _reach(self, passable, sources, limit, rr, cc):
        """Travel distance from the sources to the cells (rr, cc); ``inf`` beyond ``limit``."""
        if limit is None:
            if self.gt_free.size > COARSE_GOAL_CELLS:
                # On a large map the unbounded march (the whole of a component, a wing of a
                # building) runs on coarse cells, as the goal's field does: an attachment edge
                # about a coarse cell off, for a ninth of the cells.
                f = COARSE_GOAL_FACTOR
                sources = np.unique(np.asarray(sources) // f, axis=0)
                field = distance_field(block_any(passable, f), sources, resolution=self.resolution * f)
                return field[rr // f, cc // f]
            return distance_field(passable, sources, resolution=self.resolution)[rr, cc]
        # A path no longer than the limit stays within that Euclidean radius of its source, so
        # marching over that window alone is exact, and far cheaper than the whole box.
        pad = int(np.ceil(limit / self.resolution)) + 1
        r0, c0 = np.maximum(sources.min(axis=0) - pad, 0)
        r1, c1 = np.minimum(sources.max(axis=0) + pad + 1, passable.shape)
        field = distance_field(passable[r0:r1, c0:c1], sources - [r0, c0], resolution=self.resolution,
                               max_distance=limit)
        out = np.full(rr.shape, np.inf)
        inside = (rr >= r0) & (rr < r1) & (cc >= c0) & (cc < c1)
        out[inside] = field[rr[inside] - r0, cc[inside] - c0]
        return out

    def _choose_nodes(self, metric_graph, start, n):
        """Indices of the nodes entering the TSP (start first) and their distance matrix."""
        # Both directions are stored once, so that Dijkstra reads the graph as it is
        # (``directed=False`` builds its transpose each call). Not as ``graph + graph.T``: sparse
        # addition drops stored zeros, and an attachment edge weighs 0 where a piece's nearest
        # pixel is the subgoal itself.
        edges = metric_graph.tocoo()
        graph = symmetric_graph(edges.row, edges.col, edges.data, n)
        if n <= self.max_tsp_nodes:
            # One call from every node: nodes are junctions and ends only, so the full matrix is
            # cheap, cheaper than one call a node (each costs about 50 us before it starts).
            distance = csgraph.dijkstra(graph, directed=True)
            order = np.r_[start, np.arange(start)]
            return order, distance[np.ix_(order, order)]
        # Farthest-point sampling needs the distances from the chosen nodes only: one call for
        # each, against the whole matrix of a few hundred nodes (a fifth less time).
        chosen = [start]
        rows = [csgraph.dijkstra(graph, directed=True, indices=start)]
        nearest = rows[0].copy()
        while len(chosen) < self.max_tsp_nodes:
            chosen.append(int(np.argmax(nearest)))
            rows.append(csgraph.dijkstra(graph, directed=True, indices=chosen[-1]))
            nearest = np.minimum(nearest, rows[-1])
        chosen = np.asarray(chosen)
        return chosen, np.array(rows)[:, chosen]


@dataclass
class _Scratch:
    """What one partial map's frontiers share."""

    components: np.ndarray
    region: np.ndarray  # uint8 (R, C): the unknown region the components label, 1 on it
    skeleton_labels: np.ndarray  # the component of each skeleton pixel (0: none)
    goal_field: np.ndarray | None = None
    goal_limit: float | None = None  # metres the goal field was marched (None: all the way)
    digests: dict = field(default_factory=dict)
    seeds: dict = field(default_factory=dict)  # a cell of each component met so far
    boxes: dict = field(default_factory=dict)
    _filled: np.ndarray | None = None

    def touching(self, cells) -> np.ndarray:
        """Labels (> 0) of components sharing an edge with any of ``cells``; a cell of each is
        kept, to find the component's box from."""
        rows, cols = self.components.shape
        around = (cells[:, None, :] + _EDGE_OFFSETS[None]).reshape(-1, 2)
        around = around[(around[:, 0] >= 0) & (around[:, 0] < rows) & (around[:, 1] >= 0) & (around[:, 1] < cols)]
        labels = self.components[around[:, 0], around[:, 1]]
        found, first = np.unique(labels, return_index=True)
        for label, k in zip(found.tolist(), first.tolist()):
            if label > 0 and label not in self.seeds:
                self.seeds[label] = (int(around[k, 0]), int(around[k, 1]))
        return found[found > 0]

    def box(self, label: int) -> tuple[slice, slice]:
        """The bounding box of component ``label`` (one the frontiers or the goal touch), as
        ``ndimage.find_objects`` gives it: by a flood fill of the component from a cell of it,
        which costs the component's cells only (the frontiers touch few of a map's components,
        and ``find_objects`` scans every cell of the map)."""
        if label not in self.boxes:
            if self._filled is None:
                self._filled = np.zeros((self.region.shape[0] + 2, self.region.shape[1] + 2), np.uint8)
            row, col = self.seeds[label]
            # Edge-connected (4), cells of the seed's value only, marking the fill mask alone.
            flags = 4 | cv2.FLOODFILL_MASK_ONLY | cv2.FLOODFILL_FIXED_RANGE | (1 << 8)
            _, _, _, (x, y, w, h) = cv2.floodFill(self.region, self._filled, (col, row), 0, 0, 0, flags)
            self.boxes[label] = (slice(y, y + h), slice(x, x + w))
        return self.boxes[label]

    def single(self, label: int) -> bool:
        """Whether component ``label`` is a single cell (its box is one cell)."""
        box = self.box(label)
        return box[0].stop - box[0].start == 1 and box[1].stop - box[1].start == 1

    def digest(self, label: int) -> bytes:
        """A digest of component ``label``'s cells (equal digests: the same cells)."""
        if label not in self.digests:
            box = self.box(label)
            # The component's mask over its box, a bit a cell, defines its cells exactly.
            cells = np.packbits(self.components[box] == label)
            shape = (box[0].start, box[1].start, box[0].stop - box[0].start, box[1].stop - box[1].start)
            self.digests[label] = hashlib.blake2b(np.asarray(shape, np.int64).tobytes() + cells.tobytes(),
                                                  digest_size=16).digest()
        return self.digests[label]


def _member(labels, wanted) -> np.ndarray:
    """``np.isin(labels, wanted)`` for non-negative integer labels: by comparisons for a few
    labels, else by a lookup table (both far faster than ``np.isin``)."""
    wanted = np.unique(np.asarray(wanted, dtype=np.int64))
    if wanted.size <= 3:
        out = np.zeros(np.shape(labels), dtype=bool)
        for value in wanted.tolist():
            out |= labels == value
        return out
    table = np.zeros(int(labels.max(initial=0)) + 1, dtype=bool)
    table[wanted[wanted < table.size]] = True
    return table[labels]


def _union_box(boxes, cells, shape):
    """Slices covering the component boxes and the given cells, one cell of margin."""
    r0 = min([b[0].start for b in boxes] + [int(cells[:, 0].min())])
    r1 = max([b[0].stop for b in boxes] + [int(cells[:, 0].max()) + 1])
    c0 = min([b[1].start for b in boxes] + [int(cells[:, 1].min())])
    c1 = max([b[1].stop for b in boxes] + [int(cells[:, 1].max()) + 1])
    return (slice(max(r0 - 1, 0), min(r1 + 1, shape[0])), slice(max(c0 - 1, 0), min(c1 + 1, shape[1])))


def _cell(cell, shape, what) -> np.ndarray:
    cell = np.asarray(cell).reshape(-1)
    if cell.size != 2:
        raise NavkitError(f"{what} must be one (row, col) pair, got {cell.tolist()}")
    row, col = int(cell[0]), int(cell[1])
    if not (0 <= row < shape[0] and 0 <= col < shape[1]):
        raise NavkitError(f"{what} ({row}, {col}) lies off the {shape[0]} x {shape[1]} grid; "
                          "convert world points with the map's GridSpec")
    return np.array([row, col], dtype=np.int64)


def beyond_known(occupancy, reach_mask) -> np.ndarray:
    """Bool (R, C): free cells of ``occupancy`` outside ``reach_mask``, where the robot gets to
    through known space (``FrontierSet.reach_mask``): floor the map has seen but the robot
    cannot get to yet. Pass it to :meth:`SceneLabeller.label`.

    >>> occ = np.array([[2, 2, 0, 2, 2]], dtype=np.uint8)   # floor seen past an unknown cell
    >>> beyond_known(occ, occ == 9).astype(int).tolist()     # (no known free space at all)
    [[1, 1, 0, 1, 1]]
    >>> beyond_known(occ, np.array([[True, True, False, False, False]])).astype(int).tolist()
    [[0, 0, 0, 1, 1]]
    """
    occupancy = np.asarray(occupancy)
    reach_mask = np.asarray(reach_mask, dtype=bool)
    if reach_mask.shape != occupancy.shape:
        raise NavkitError(f"reach_mask has shape {reach_mask.shape}, the map {occupancy.shape}")
    return (occupancy == FREE) & ~reach_mask


def label_frontiers(*, gt_free, observed, frontiers, goal_cell, resolution, cache: SceneLabeller | None = None,
                    beyond=None):
    """``(ps, rs, re)`` of each frontier (see :class:`SceneLabeller`; pass ``cache`` to reuse it).

    Examples
    --------
    >>> from types import SimpleNamespace as F
    >>> free = np.ones((1, 6), dtype=bool)
    >>> seen = np.zeros((1, 6), dtype=bool); seen[0, :2] = True
    >>> f = F(cells=np.array([[0, 1]]), subgoal_cell=(0, 1), reachable=True)
    >>> ps, rs, re = label_frontiers(gt_free=free, observed=seen, frontiers=[f], goal_cell=(0, 5),
    ...                              resolution=1.0)
    >>> float(ps[0]), round(float(rs[0]), 6)
    (1.0, 4.0)
    """
    if cache is None:
        cache = SceneLabeller(gt_free, resolution=resolution)
    elif cache.shape != np.shape(gt_free) or cache.resolution != float(resolution):
        raise NavkitError("cache was built for another grid; build a SceneLabeller from this gt_free")
    labels = cache.label(observed, frontiers, goal_cell, beyond=beyond)
    return labels.ps, labels.rs, labels.re
