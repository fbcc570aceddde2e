"""What the U-Net sees: the input channels built from a partial map, its frontiers and the goal.

The labeller's training samples and the planner's inference build their inputs here, so the two
cannot drift apart (docs/design.md section 4).
"""

from __future__ import annotations

import numpy as np

from navkit.frontiers import frontier_cells
from navkit.grid import GridSpec


def goal_offset_map(frontiers, goal_xz, grid: GridSpec, *, only_reachable: bool = True) -> np.ndarray:
    """float32 (2, R, C): goal x - subgoal x and goal z - subgoal z (metres) on each frontier's
    cells, 0 elsewhere: the U-Net's goal channels (docs/design.md section 4). The planner must build
    its input with this same function."""
    out = np.zeros((2, grid.rows, grid.cols), dtype=np.float32)
    gx, gz = float(goal_xz[0]), float(goal_xz[1])
    for frontier in frontiers:
        if only_reachable and not frontier.reachable:
            continue
        cells = frontier_cells(frontier.cells, grid.shape)
        sx, sz = grid.cell_centre(*frontier.subgoal_cell)
        out[0, cells[:, 0], cells[:, 1]] = gx - float(sx)
        out[1, cells[:, 0], cells[:, 1]] = gz - float(sz)
    return out
