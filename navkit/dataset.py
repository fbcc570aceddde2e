"""The dataset artifact (kind ``dataset``, docs/artifacts.md section 8): its arrays, listed once
here, a training sample's arrays (:func:`make_sample`), the writer the label stage grows it
with, and the reader the trainer indexes it with (:class:`FrontierDataset`).

One sample is a partial map, the goal channels and the frontier labels (P_S, R_S, R_E) on
frontier cells, with the masks that say where each label holds, and a few per-sample
scalars. Map arrays hold one sample per chunk; the per-sample vectors are chunked by 4096.

Writing: :func:`create_dataset` makes the artifact with no samples and every attribute set,
:func:`append_sample` grows it, the stage commits by setting ``num_samples`` (and
``trials_done``), and a resumed run first cuts every array back to ``num_samples``
(:func:`truncate_dataset`). Only the first ``num_samples`` samples of a dataset are valid.

Reading: :class:`FrontierDataset` indexes several datasets at once (index -> (shard, sample))
and reads one sample at a time, opening each artifact lazily in whichever process reads it (so
it works with DataLoader workers and never loads a whole set).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from navkit.artifacts import open_artifact, write_artifact
from navkit.errors import NavkitError
from navkit.frontiers import frontier_cells
from navkit.grid import GridSpec
from navkit.model_inputs import goal_offset_map

if TYPE_CHECKING:
    from navkit.labels import FrontierLabels

#: Dataset arrays with one (row, col) map per sample, and their dtypes.
MAP_ARRAYS = {"occupancy": np.uint8, "semantic": np.uint8, "label_ps": np.float32, "label_rs": np.float32,
              "label_re": np.float32, "mask_ps": bool, "mask_rs": bool, "mask_re": bool}
#: The goal channels: one (2, row, col) float32 map pair per sample.
GOAL_ARRAY = "goal_map"
#: Per-sample vectors: their shape (per sample) and dtype.
VECTOR_ARRAYS = {"robot": ((3,), np.float32), "goal": ((3,), np.float32), "episode": ((), np.int32),
                 "step": ((), np.int32), "frontier_count": ((), np.int32), "frontier_positive": ((), np.int32)}
#: Every array of a dataset artifact, in the order the writer creates them.
ARRAYS = (*MAP_ARRAYS, GOAL_ARRAY, *VECTOR_ARRAYS)
#: The arrays of a training sample, which every dataset artifact must hold: the maps, goal
#: channels, labels and masks.
SAMPLE_ARRAYS = (*list(MAP_ARRAYS)[:2], GOAL_ARRAY, *list(MAP_ARRAYS)[2:])
#: The label arrays kept only on ``mask_ps`` cells by :func:`pack_sample`.
_SPARSE_ARRAYS = ("label_ps", "label_rs", "label_re", "mask_rs", "mask_re")
#: Per-sample vectors are chunked by this many samples.
VECTOR_CHUNK = 4096


# --------------------------------------------------------------------------- samples


def _sample_inputs(occupancy, semantic, frontier_set, labels, grid):
    """The checked arguments of a sample: ``(occupancy, semantic, frontiers)``."""
    occupancy, semantic = np.asarray(occupancy), np.asarray(semantic)
    if occupancy.shape != grid.shape or semantic.shape != grid.shape:
        raise NavkitError(f"occupancy {occupancy.shape} and semantic {semantic.shape} must both have "
                          f"the grid's shape {grid.shape}")
    frontiers = list(frontier_set.frontiers)
    if len(labels) != len(frontiers):
        raise NavkitError(f"{len(labels)} labels for {len(frontiers)} frontiers; label this frontier set")
    return occupancy, semantic, frontiers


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
    occupancy, semantic, frontiers = _sample_inputs(occupancy, semantic, frontier_set, labels, grid)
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


def make_packed_sample(*, occupancy, semantic, frontier_set, labels: FrontierLabels, goal_xz,
                       grid: GridSpec) -> dict:
    """``pack_sample(make_sample(...))`` (the same arrays, to the bit), built from the frontiers'
    cells without the dense label and goal maps: on a large floor those are some 30 MB of zeros a
    sample, which the label stage only packed again for the trip to the writer."""
    occupancy, semantic, frontiers = _sample_inputs(occupancy, semantic, frontier_set, labels, grid)
    shape = grid.shape
    cells, values, offsets = [], [], []
    gx, gz = float(goal_xz[0]), float(goal_xz[1])
    for frontier, ps, rs, re in zip(frontiers, labels.ps, labels.rs, labels.re):
        if not frontier.reachable or np.isnan(ps):
            continue
        own = frontier_cells(frontier.cells, shape)
        sx, sz = grid.cell_centre(*frontier.subgoal_cell)
        success = ps == 1.0
        cells.append(own)
        values.append(np.repeat([[ps, rs if success else 0.0, 0.0 if success else re, success, not success]],
                                len(own), axis=0))
        offsets.append(np.repeat([[gx - float(sx), gz - float(sz)]], len(own), axis=0))
    cells = np.concatenate(cells) if cells else np.zeros((0, 2), np.int64)
    # Row-major order, as np.argwhere of the mask gives the cells (frontiers never share a cell).
    order = np.argsort(cells[:, 0] * shape[1] + cells[:, 1], kind="stable")
    values = np.concatenate(values)[order] if values else np.zeros((0, 5))
    packed = {"occupancy": occupancy.astype(np.uint8), "semantic": semantic.astype(np.uint8),
              "cells": cells[order]}
    for k, name in enumerate(_SPARSE_ARRAYS):
        packed[name] = values[:, k].astype(MAP_ARRAYS[name])
    packed[GOAL_ARRAY] = (np.concatenate(offsets)[order] if offsets else np.zeros((0, 2))).T.astype(np.float32)
    return packed


def pack_sample(sample: dict) -> dict:
    """Keep label maps sparse (values on frontier cells only) for the trip between processes;
    any per-sample vectors in ``sample`` pass through. :func:`unpack_sample` undoes it."""
    mask = sample["mask_ps"]
    packed = {"occupancy": sample["occupancy"], "semantic": sample["semantic"], "cells": np.argwhere(mask)}
    for name in _SPARSE_ARRAYS:
        packed[name] = sample[name][mask]
    packed[GOAL_ARRAY] = sample[GOAL_ARRAY][:, mask]
    packed.update({name: sample[name] for name in VECTOR_ARRAYS if name in sample})
    return packed


def unpack_sample(packed: dict) -> dict:
    """The dense sample (every array of :data:`SAMPLE_ARRAYS`, and the vectors) of a :func:`pack_sample`."""
    shape = packed["occupancy"].shape
    rows, cols = packed["cells"].T
    sample = {"occupancy": packed["occupancy"], "semantic": packed["semantic"]}
    mask = np.zeros(shape, bool)
    mask[rows, cols] = True
    sample["mask_ps"] = mask
    for name in _SPARSE_ARRAYS:
        dense = np.zeros(shape, MAP_ARRAYS[name])
        dense[rows, cols] = packed[name]
        sample[name] = dense
    goal_map = np.zeros((2,) + shape, np.float32)
    goal_map[:, rows, cols] = packed[GOAL_ARRAY]
    sample[GOAL_ARRAY] = goal_map
    sample.update({name: packed[name] for name in VECTOR_ARRAYS if name in packed})
    return sample


# --------------------------------------------------------------------------- writer


def create_dataset(out, grid: GridSpec, *, scene: str, scene_path: str, params: dict, inputs: list,
                   overwrite: bool = False) -> None:
    """Create the dataset artifact ``out`` on ``grid`` atomically, with no samples and every
    attribute set (``num_samples`` and ``trials_done`` 0)."""
    r, c = grid.shape
    with write_artifact(out, "dataset", params=params, inputs=inputs, overwrite=overwrite) as artifact:
        for name, dtype in MAP_ARRAYS.items():
            artifact.create_array(name, shape=(0, r, c), dtype=dtype, chunks=(1, r, c))
        artifact.create_array(GOAL_ARRAY, shape=(0, 2, r, c), dtype=np.float32, chunks=(1, 2, r, c))
        for name, (shape, dtype) in VECTOR_ARRAYS.items():
            artifact.create_array(name, shape=(0,) + shape, dtype=dtype, chunks=(VECTOR_CHUNK,) + shape)
        artifact.set_attrs(grid=grid.to_attrs(), scene=scene, scene_path=scene_path, num_samples=0, trials_done=0)


def append_sample(artifact, sample: dict) -> None:
    """Append one dense sample (every array of :data:`ARRAYS`) to a dataset opened with ``mode="a"``;
    it counts once the caller commits ``num_samples``."""
    for name in MAP_ARRAYS:
        artifact.append(name, sample[name][None])
    artifact.append(GOAL_ARRAY, sample[GOAL_ARRAY][None])
    for name, (shape, dtype) in VECTOR_ARRAYS.items():
        artifact.append(name, np.asarray(sample[name], dtype).reshape((1,) + shape))


def truncate_dataset(artifact, n: int) -> None:
    """Cut every array back to the first ``n`` (the committed ``num_samples``) samples."""
    for name in ARRAYS:
        array = artifact[name]
        if array.shape[0] != n:
            array.resize((n,) + tuple(array.shape[1:]))


# --------------------------------------------------------------------------- reader


class FrontierDataset:
    """Samples of one or more dataset artifacts, read lazily one sample at a time.

    Parameters
    ----------
    paths : list of paths
        Dataset artifacts (Zarr or HDF5).
    resolution : float, optional
        When given, every shard's grid must have this resolution.
    skip_no_success : bool
        Leave out the samples in which no frontier leads to the goal (every P_S label 0). In
        nearly all of them the goal is already in known space, where LSP heads straight for it
        and never asks the network, so they only teach it P_S = 0 next to a visible goal. Read
        from each shard's per-sample ``frontier_positive`` (from ``label_ps`` and ``mask_ps``
        where a shard lacks it). ``skipped`` counts them.

    A map-style dataset (``len`` and indexing) for ``torch.utils.data.DataLoader`` and
    ``Subset``; it is not a subclass of torch's ``Dataset`` so that this module does not import
    torch (the label stage writes datasets without it).
    """

    def __init__(self, paths, *, resolution: float | None = None, skip_no_success: bool = False):
        self.paths = [Path(p) for p in paths]
        counts, kept = [], []
        for path in self.paths:
            with open_artifact(path, "dataset") as artifact:
                missing = [name for name in SAMPLE_ARRAYS if name not in artifact]
                if missing:
                    raise NavkitError(f"{path} lacks dataset arrays {missing}; regenerate it with navkit label")
                attrs = artifact.attrs
                count = int(attrs.get("num_samples", artifact["occupancy"].shape[0]))
                count = min(count, artifact["occupancy"].shape[0])
                grid_resolution = (attrs.get("grid") or {}).get("resolution")
                if resolution is not None and grid_resolution is not None \
                        and not math.isclose(float(grid_resolution), resolution, rel_tol=1e-6):
                    raise NavkitError(f"{path} has {grid_resolution} m cells but the model works on {resolution} m "
                                      "cells; label the scenes at the model's resolution")
                keep = _with_success(artifact, count) if skip_no_success else np.ones(count, bool)
            counts.append(count)
            kept.append(np.flatnonzero(keep))
        self.counts = counts
        self.index = [(shard, int(i)) for shard, rows in enumerate(kept) for i in rows]
        self.skipped = sum(counts) - len(self.index)
        self._open: dict[int, object] = {}
        self._arrays: dict[int, dict] = {}
        self._pid = None

    def __len__(self) -> int:
        return len(self.index)

    def _artifact(self, shard: int):
        # Open handles are per process: a forked DataLoader worker must not reuse the parent's.
        if self._pid != os.getpid():
            self._open, self._arrays, self._pid = {}, {}, os.getpid()
        if shard not in self._open:
            self._open[shard] = open_artifact(self.paths[shard], "dataset")
        return self._open[shard]

    def _shard_arrays(self, shard: int) -> dict:
        # Looking an array up in its group reads its metadata again (about 1 ms in Zarr 3, as
        # long as reading the sample), so each shard's arrays are looked up once per process.
        artifact = self._artifact(shard)
        if shard not in self._arrays:
            self._arrays[shard] = {name: artifact[name] for name in SAMPLE_ARRAYS}
        return self._arrays[shard]

    def __getitem__(self, item: int) -> dict:
        shard, i = self.index[item]
        arrays = self._shard_arrays(shard)
        return {name: np.asarray(arrays[name][i]) for name in SAMPLE_ARRAYS}

    def mask_ps(self, item: int) -> np.ndarray:
        """Sample ``item``'s frontier mask alone (bool (R, C)), without reading its maps."""
        shard, i = self.index[item]
        return np.asarray(self._shard_arrays(shard)["mask_ps"][i])

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_open"], state["_arrays"], state["_pid"] = {}, {}, None
        return state

    def has_positive(self) -> bool:
        """Whether any sample has a frontier cell labelled P_S = 1 (stops at the first)."""
        for shard, i in self.index:
            arrays = self._shard_arrays(shard)
            if np.any(np.asarray(arrays["mask_ps"][i]) & (np.asarray(arrays["label_ps"][i]) > 0.5)):
                return True
        return False


def validation_dataset(val, *, resolution: float, skip_no_success: bool = False,
                       stage: str = "validate") -> FrontierDataset:
    """The :class:`FrontierDataset` of the validation artifacts ``val`` (a path or a list of
    them) for the stage ``stage`` (``calibrate``, ``validate``: the verb its messages name),
    refused with a :class:`NavkitError` saying what to do when it holds no sample to use."""
    paths = [Path(p) for p in ([val] if isinstance(val, (str, Path)) else val)]
    if not paths:
        raise NavkitError(f"no validation datasets given; pass the dataset artifacts to {stage} on")
    data = FrontierDataset(paths, resolution=resolution, skip_no_success=skip_no_success)
    if len(data) == 0:
        if data.skipped:
            raise NavkitError(f"none of the {data.skipped} validation samples has a frontier that leads to the goal; "
                              f"{stage} on more samples or without skip_no_success")
        raise NavkitError(f"the validation datasets hold no samples ({', '.join(map(str, paths))})")
    return data


def _with_success(artifact, count: int) -> np.ndarray:
    """(count,) bool: which samples of a dataset artifact have a frontier labelled P_S = 1."""
    if "frontier_positive" in artifact:
        return np.asarray(artifact["frontier_positive"][:count]) > 0
    label, mask = artifact["label_ps"], artifact["mask_ps"]
    return np.array([bool(np.any(np.asarray(mask[i]) & (np.asarray(label[i]) > 0.5))) for i in range(count)])
