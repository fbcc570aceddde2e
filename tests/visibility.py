"""A brute-force shortest path for the tests, independent of navkit.shortest_path.

Every pair of points among the two end points and the reflex corners of the navigable cells
(found here by a plain loop) is joined when the agent's own straight-line motion test,
:func:`navkit.simulator.free_distance`, lets the segment through; corners are moved 1e-6 cells
into their free diagonal cell first, since that test counts a point on a blocked cell's
border as blocked. Dijkstra (networkx) over that graph gives the shortest path, at most
about 1e-5 cells off the true one.
"""

import itertools

import networkx as nx
import numpy as np

from navkit.simulator import free_distance
from navkit.grid import GridSpec

NUDGE = 1e-6


def corner_points(navigable) -> list:
    """Reflex corners (x, z) in cell units, each nudged into its free diagonal cell."""
    rows, cols = navigable.shape

    def nav(r, c):
        return 0 <= r < rows and 0 <= c < cols and bool(navigable[r, c])

    points = []
    for i in range(rows + 1):
        for j in range(cols + 1):
            around = {(dr, dc): nav(i + dr, j + dc) for dr in (-1, 0) for dc in (-1, 0)}
            blocked = [key for key, free in around.items() if not free]
            if len(blocked) == 1:
                dr, dc = blocked[0]
                # The blocked cell lies towards (dc, dr) = (-1 or 0, -1 or 0) from the vertex:
                # step away from it.
                sx = NUDGE if dc == -1 else -NUDGE
                sz = NUDGE if dr == -1 else -NUDGE
                points.append((j + sx, i + sz))
    return points


def brute_force_distance(navigable, grid: GridSpec, a_xz, b_xz) -> float:
    """Shortest distance (metres) between two world points (x, z) through ``navigable``."""
    res = grid.resolution
    unit = GridSpec(0.0, 0.0, 1.0, grid.rows, grid.cols)
    local = [((a_xz[0] - grid.origin_x) / res, (a_xz[1] - grid.origin_z) / res),
             ((b_xz[0] - grid.origin_x) / res, (b_xz[1] - grid.origin_z) / res)]
    points = [np.array(p, float) for p in local + corner_points(navigable)]
    graph = nx.Graph()
    graph.add_nodes_from(range(len(points)))
    for i, j in itertools.combinations(range(len(points)), 2):
        offset = points[j] - points[i]
        length = float(np.hypot(*offset))
        if length == 0.0:
            continue
        _, blocked = free_distance(navigable, unit, points[i], offset / length, length)
        if not blocked:
            graph.add_edge(i, j, weight=length)
    try:
        return res * nx.dijkstra_path_length(graph, 0, 1)
    except nx.NetworkXNoPath:
        return float("inf")
