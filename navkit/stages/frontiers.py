"""The frontiers stage: one step of a ``maps`` artifact in, a ``frontiers`` artifact out (the
extraction is :mod:`navkit.frontiers`)."""

from __future__ import annotations

import numpy as np

from navkit.artifacts import check_output, describe_input, write_artifact
from navkit.errors import NavkitError
from navkit.grid import GridSpec
from navkit.stages.map import load_map, robot_cell_on_map


def write_frontiers(out, frontier_set, grid: GridSpec, *, robot_xz, params=None, inputs=None, overwrite=False):
    """Write a ``frontiers`` artifact of ``frontier_set`` (:func:`navkit.frontiers.extract_frontiers`) on ``grid``."""
    frontiers = frontier_set.frontiers
    k = len(frontiers)
    with write_artifact(out, "frontiers", params=params, inputs=inputs, overwrite=overwrite) as artifact:
        artifact.create_array("id_map", frontier_set.id_map.astype(np.int32))
        artifact.create_array("frontier_id", np.array([f.id for f in frontiers], np.int32))
        artifact.create_array("size", np.array([f.size for f in frontiers], np.int32))
        cells = np.array([f.subgoal_cell for f in frontiers], np.int32).reshape(k, 2)
        artifact.create_array("subgoal_cell", cells)
        x, z = grid.cell_centre(cells[:, 0], cells[:, 1])
        artifact.create_array("subgoal_xz", np.stack([x, z], axis=1).astype(np.float32).reshape(k, 2))
        artifact.create_array("reachable", np.array([f.reachable for f in frontiers], bool))
        artifact.set_attrs(grid=grid.to_attrs(), robot_xz=list(robot_xz), num_frontiers=k,
                           num_reachable=int(sum(f.reachable for f in frontiers)))


def compute_frontiers(maps_path, out, *, robot=None, min_size=1, inflation_cells=None, step=-1, overwrite=False):
    """Extract the frontiers of one step of a maps artifact and write a frontiers artifact.

    ``robot`` is the robot's position x, z (default: the last pose in the maps);
    ``inflation_cells`` None: the map's robot's radius in cells of its grid (2 on 5 cm cells).
    Returns the :class:`~navkit.frontiers.FrontierSet`; where the inflation left no cell of the
    robot's free space clear of obstacles (its ``cramped``, also ``params.cramped``), every
    cell of that free space counted as reachable."""
    from navkit.frontiers import extract_frontiers

    check_output(out, overwrite, inputs=(maps_path,))
    state, attrs = load_map(maps_path, step=step)
    robot_xz = robot
    if robot_xz is None:
        if attrs.get("last_pose") is None:
            raise NavkitError(f"{maps_path} has no robot pose; pass {{robot}} x,z", options=["robot"])
        robot_xz = (attrs["last_pose"][0], attrs["last_pose"][2])
    cell = robot_cell_on_map(state, robot_xz, argument="robot")
    if inflation_cells is None:
        inflation_cells = state.agent.inflation_cells(state.grid.resolution)
    frontier_set = extract_frontiers(state.occupancy, robot_cell=cell, inflation_cells=inflation_cells,
                                     min_size=min_size)
    write_frontiers(out, frontier_set, state.grid, robot_xz=robot_xz,
                    params={"min_size": min_size, "inflation_cells": inflation_cells, "step": step,
                            "cramped": frontier_set.cramped},
                    inputs=[describe_input(maps_path)], overwrite=overwrite)
    return frontier_set
