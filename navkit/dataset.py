"""The dataset artifact's training samples (docs/artifacts.md, section 8).

One sample is a partial map, the goal channels and the frontier labels (P_S, R_S, R_E) on
frontier cells, with the masks that say where each label holds.
"""

from __future__ import annotations

import numpy as np

from navkit.errors import NavkitError
from navkit.frontiers import frontier_cells
from navkit.grid import GridSpec
from navkit.labels import FrontierLabels
from navkit.model_inputs import goal_offset_map


def make_sample(*, occupancy, semantic, frontier_set, labels: FrontierLabels, goal_xz, grid: GridSpec) -> dict:
    """The arrays of one training tuple (docs/artifacts.md, section 8), without the
    per-sample scalars (``robot``, ``goal``, ``episode``, ``step``) the caller adds.

    Parameters
    ----------
    occupancy, semantic : uint8 (R, C)
        The partial map.
    frontier_set : FrontierSet
        Its frontiers; ``labels`` must follow the order of ``frontier_set.frontiers``.
    labels : FrontierLabels
        From :meth:`SceneLabeller.label`.
    goal_xz : (x, z) world metres
    grid : GridSpec

    Returns
    -------
    dict
        ``occupancy``, ``semantic`` (R, C) uint8; ``goal_map`` (2, R, C) float32;
        ``label_ps``, ``label_rs``, ``label_re`` (R, C) float32 (0 off the masks);
        ``mask_ps`` (cells of labelled frontiers), ``mask_rs`` (of those with P_S = 1),
        ``mask_re`` (P_S = 0) (R, C) bool. Only reachable, labelled frontiers appear.
    """
    occupancy, semantic = np.asarray(occupancy), np.asarray(semantic)
    if occupancy.shape != grid.shape or semantic.shape != grid.shape:
        raise NavkitError(f"occupancy {occupancy.shape} and semantic {semantic.shape} must both have "
                          f"the grid's shape {grid.shape}")
    frontiers = list(frontier_set.frontiers)
    if len(labels) != len(frontiers):
        raise NavkitError(f"{len(labels)} labels for {len(frontiers)} frontiers; label this frontier set")
    shape = grid.shape
    label_ps, label_rs, label_re = (np.zeros(shape, np.float32) for _ in range(3))
    mask_ps, mask_rs, mask_re = (np.zeros(shape, bool) for _ in range(3))
    labelled = []
    for frontier, ps, rs, re in zip(frontiers, labels.ps, labels.rs, labels.re):
        if not frontier.reachable or np.isnan(ps):
            continue
        labelled.append(frontier)
        r, c = frontier_cells(frontier.cells, shape).T
        label_ps[r, c], mask_ps[r, c] = ps, True
        if ps == 1.0:
            label_rs[r, c], mask_rs[r, c] = rs, True
        else:
            label_re[r, c], mask_re[r, c] = re, True
    return {"occupancy": occupancy.astype(np.uint8), "semantic": semantic.astype(np.uint8),
            "goal_map": goal_offset_map(labelled, goal_xz, grid),
            "label_ps": label_ps, "label_rs": label_rs, "label_re": label_re,
            "mask_ps": mask_ps, "mask_rs": mask_rs, "mask_re": mask_re}
