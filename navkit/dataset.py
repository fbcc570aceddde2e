"""The dataset artifact (kind ``dataset``, docs/artifacts.md section 8): its arrays, listed once
here, a training sample's arrays (:func:`make_sample`), the writer the label stage grows it
with, and the reader the trainer indexes it with (:class:`FrontierDataset`).

One sample is a partial map, the goal channels and the frontier labels (P_S, R_S, R_E) on
frontier cells, with the masks that say where each label holds, and a few per-sample
scalars. On disk (schema 2) only the two maps are dense, one sample a chunk; the labels and
goal offsets are kept on the labelled frontier cells alone, in per-cell arrays that every
sample's cells follow one another in (``cell_count`` says how many are a sample's). Schema-1
datasets, with every label, mask and goal channel a dense map, are still read.

Writing: :func:`create_dataset` makes the artifact with no samples and every attribute set,
:func:`append_samples` grows it by packed samples (:func:`make_packed_sample`), the stage
commits by setting ``num_samples`` (and ``trials_done``), and a resumed run first cuts every
array back to ``num_samples`` (:func:`truncate_dataset`). Only the first ``num_samples``
samples of a dataset are valid.

Reading: :class:`DatasetReader` reads one open artifact of either schema sample by sample,
dense (:meth:`DatasetReader.sample`) or packed (:meth:`DatasetReader.packed`).
:class:`FrontierDataset` indexes several datasets at once (index -> (shard, sample)) and reads
one sample at a time, opening each artifact lazily in whichever process reads it (so it works
with DataLoader workers and never loads a whole set).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from navkit.artifacts import first_repeated, open_artifact, write_artifact
from navkit.errors import NavkitError
from navkit.frontiers import frontier_cells
from navkit.grid import GridSpec
from navkit.model_inputs import goal_offset_map

if TYPE_CHECKING:
    from navkit.labels import FrontierLabels

#: A training sample's arrays with one (row, col) map each, and their dtypes (every one of
#: them a dense array of a schema-1 dataset; schema 2 stores the first two dense).
MAP_ARRAYS = {"occupancy": np.uint8, "semantic": np.uint8, "label_ps": np.float32, "label_rs": np.float32,
              "label_re": np.float32, "mask_ps": bool, "mask_rs": bool, "mask_re": bool}
#: The goal channels: one (2, row, col) float32 map pair per sample.
GOAL_ARRAY = "goal_map"
#: Per-sample vectors: their shape (per sample) and dtype.
VECTOR_ARRAYS = {"robot": ((3,), np.float32), "goal": ((3,), np.float32), "episode": ((), np.int32),
                 "step": ((), np.int32), "frontier_count": ((), np.int32), "frontier_positive": ((), np.int32)}
#: The arrays of a training sample (:meth:`DatasetReader.sample`): the maps, goal channels,
#: labels and masks, each (R, C) or (2, R, C).
SAMPLE_ARRAYS = (*list(MAP_ARRAYS)[:2], GOAL_ARRAY, *list(MAP_ARRAYS)[2:])
#: The label arrays kept only on ``mask_ps`` cells by :func:`pack_sample`.
_SPARSE_ARRAYS = ("label_ps", "label_rs", "label_re", "mask_rs", "mask_re")
#: Schema 2's dense maps, one sample a chunk.
DENSE_ARRAYS = ("occupancy", "semantic")
#: Schema 2's per-cell arrays, one row per labelled frontier cell of every sample in turn:
#: per-cell shape and dtype. ``cells`` is (row, col); ``goal_offset`` the goal channels' (x, z).
CELL_ARRAYS = {"cells": ((2,), np.int32), **{name: ((), MAP_ARRAYS[name]) for name in _SPARSE_ARRAYS},
               "goal_offset": ((2,), np.float32)}
#: Schema 2's per-sample vectors: :data:`VECTOR_ARRAYS` and each sample's number of cells.
CELL_COUNT = "cell_count"
#: Every array of a dataset artifact the writer makes, in the order it creates them.
ARRAYS = (*DENSE_ARRAYS, *CELL_ARRAYS, *VECTOR_ARRAYS, CELL_COUNT)
#: Per-sample vectors are chunked by this many samples, per-cell arrays by this many cells.
VECTOR_CHUNK = 4096
CELL_CHUNK = 65536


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
    sample, which the dataset does not store."""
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
    """Keep label maps sparse (values on frontier cells only), as the dataset stores them and the
    label stage's workers send them; any per-sample vectors in ``sample`` pass through.
    :func:`unpack_sample` undoes it."""
    mask = sample["mask_ps"]
    packed = {"occupancy": sample["occupancy"], "semantic": sample["semantic"], "cells": np.argwhere(mask)}
    for name in _SPARSE_ARRAYS:
        packed[name] = sample[name][mask]
    packed[GOAL_ARRAY] = sample[GOAL_ARRAY][:, mask]
    packed.update({name: sample[name] for name in VECTOR_ARRAYS if name in sample})
    return packed


def unpack_sample(packed: dict, window: tuple[slice, slice] | None = None) -> dict:
    """The dense sample (every array of :data:`SAMPLE_ARRAYS`, and the vectors) of a
    :func:`pack_sample`; with ``window`` (a (rows, cols) pair of slices with explicit bounds),
    only that part of the map: the maps cut to it and the labels of the cells inside it, as
    ``unpack_sample(packed)`` cut to ``window`` would be, without the whole map's label arrays."""
    occupancy, semantic = packed["occupancy"], packed["semantic"]
    cells = np.asarray(packed["cells"]).reshape(-1, 2)
    inside = slice(None)
    if window is not None:
        window_rows, window_cols = window
        occupancy, semantic = occupancy[window_rows, window_cols], semantic[window_rows, window_cols]
        cells = cells - [window_rows.start, window_cols.start]
        inside = np.flatnonzero((cells >= 0).all(axis=1) & (cells < occupancy.shape).all(axis=1))
        cells = cells[inside]
    shape = occupancy.shape
    rows, cols = cells.T
    sample = {"occupancy": occupancy, "semantic": semantic}
    mask = np.zeros(shape, bool)
    mask[rows, cols] = True
    sample["mask_ps"] = mask
    for name in _SPARSE_ARRAYS:
        dense = np.zeros(shape, MAP_ARRAYS[name])
        dense[rows, cols] = np.asarray(packed[name])[inside]
        sample[name] = dense
    goal_map = np.zeros((2,) + shape, np.float32)
    goal_map[:, rows, cols] = np.asarray(packed[GOAL_ARRAY]).reshape(2, -1)[:, inside]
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
        for name in DENSE_ARRAYS:
            artifact.create_array(name, shape=(0, r, c), dtype=MAP_ARRAYS[name], chunks=(1, r, c))
        for name, (shape, dtype) in CELL_ARRAYS.items():
            artifact.create_array(name, shape=(0,) + shape, dtype=dtype, chunks=(CELL_CHUNK,) + shape)
        for name, (shape, dtype) in {**VECTOR_ARRAYS, CELL_COUNT: ((), np.int32)}.items():
            artifact.create_array(name, shape=(0,) + shape, dtype=dtype, chunks=(VECTOR_CHUNK,) + shape)
        artifact.set_attrs(grid=grid.to_attrs(), scene=scene, scene_path=scene_path, num_samples=0, trials_done=0)


#: Set, and flushed to the file, while the label stage writes to an HDF5 dataset (an append
#: or a cut); cleared, with the commit, when the write is done. Found set, the last run was
#: killed in the middle of a write, and the file cannot be trusted: HDF5 keeps no journal, and
#: a killed append can leave even the committed samples' chunks pointing at other data.
WRITING = "writing"


def require_growable(artifact) -> None:
    """Refuse, with what to do, to grow a schema-1 dataset (dense label maps): this navkit
    reads those but writes frontier cells only, and one artifact cannot hold both."""
    if CELL_COUNT not in artifact:
        raise NavkitError(f"{artifact.path} is a schema-1 dataset (dense label maps), which this navkit reads but "
                          "no longer grows; label into a new output or pass {overwrite}", flags=["overwrite"])


def append_samples(artifact, packed: list[dict]) -> None:
    """Append packed samples (:func:`make_packed_sample` or :func:`pack_sample`, with every
    per-sample vector of :data:`VECTOR_ARRAYS`) to a dataset opened with ``mode="a"``, one
    append an array for them all; they count once the caller commits ``num_samples``."""
    if not packed:
        return
    require_growable(artifact)
    for name in DENSE_ARRAYS:
        artifact.append(name, np.stack([p[name] for p in packed]))
    columns = {"cells": [p["cells"] for p in packed], "goal_offset": [np.asarray(p[GOAL_ARRAY]).T for p in packed],
               **{name: [p[name] for p in packed] for name in _SPARSE_ARRAYS}}
    for name, (shape, dtype) in CELL_ARRAYS.items():
        artifact.append(name, np.concatenate([np.asarray(v, dtype).reshape((-1,) + shape) for v in columns[name]]))
    for name, (shape, dtype) in VECTOR_ARRAYS.items():
        artifact.append(name, np.stack([np.asarray(p[name], dtype).reshape(shape) for p in packed]))
    artifact.append(CELL_COUNT, np.array([len(p["cells"]) for p in packed], np.int32))


def truncate_dataset(artifact, n: int) -> None:
    """Cut every array of a schema-2 dataset back to the first ``n`` (the committed
    ``num_samples``) samples: the per-sample arrays to ``n`` rows, the per-cell arrays to those
    samples' cells."""
    require_growable(artifact)
    cells = int(np.sum(artifact.read(CELL_COUNT, slice(0, n)), dtype=np.int64))
    for name in ARRAYS:
        array = artifact[name]
        rows = cells if name in CELL_ARRAYS else n
        if array.shape[0] != rows:
            array.resize((rows,) + tuple(array.shape[1:]))


# --------------------------------------------------------------------------- reader


def num_samples(artifact) -> int:
    """How many samples of a dataset artifact are valid: ``num_samples``, at most what its maps hold."""
    stored = artifact["occupancy"].shape[0]
    if CELL_COUNT in artifact:  # a killed append may have grown the maps further than the counts
        stored = min(stored, artifact[CELL_COUNT].shape[0])
    return min(int(artifact.attrs.get("num_samples", stored)), stored)


class DatasetReader:
    """The samples of one open dataset artifact, of either schema, read one at a time.

    Schema 2 (frontier cells; what the label stage writes) is told from schema 1 (every map
    dense) by its ``cell_count`` array. Each array is looked up once: in Zarr 3 a lookup reads
    the array's metadata again, about as long as reading a sample.
    """

    def __init__(self, artifact):
        self.artifact = artifact
        self.sparse = CELL_COUNT in artifact
        needed = (*DENSE_ARRAYS, *CELL_ARRAYS, CELL_COUNT) if self.sparse else SAMPLE_ARRAYS
        missing = [name for name in needed if name not in artifact]
        if missing:
            raise NavkitError(f"{artifact.path} lacks dataset arrays {missing}; regenerate it with navkit label")
        self.arrays = {name: artifact[name] for name in needed}
        self.count = num_samples(artifact)
        if self.sparse:
            counts = self._get(CELL_COUNT, slice(0, self.count)).astype(np.int64)
            self.starts = np.concatenate([[0], np.cumsum(counts)])

    def __len__(self) -> int:
        return self.count

    def _get(self, name, index) -> np.ndarray:
        """``arrays[name][index]`` as a numpy array; a chunk that no longer decompresses (a
        damaged store) raises the artifact's one-line error, not the codec's."""
        return self.artifact.read_array(self.arrays[name], name, index)

    def _check(self, i: int) -> int:
        """``i`` as a committed sample's index: a sample past ``num_samples`` (a killed run's
        leftovers) or a negative index is refused, not read."""
        if not 0 <= int(i) < self.count:
            raise IndexError(f"sample {i} of {self.artifact.path}, which holds {self.count} (0 to {self.count - 1})")
        return int(i)

    def _cells(self, i: int, names) -> dict:
        part = slice(int(self.starts[i]), int(self.starts[i + 1]))
        return {name: self._get(name, part) for name in names}

    def packed(self, i: int, *, maps: bool = True) -> dict:
        """Sample ``i`` as :func:`pack_sample` gives it (``cells``, the labels on them, the goal
        channels (2, k)), with its ``occupancy`` and ``semantic`` unless ``maps`` is False."""
        i = self._check(i)
        if not self.sparse:
            dense = {name: self._get(name, i) for name in SAMPLE_ARRAYS}
            packed = pack_sample(dense)
            return packed if maps else {k: v for k, v in packed.items() if k not in DENSE_ARRAYS}
        packed = self._cells(i, CELL_ARRAYS)
        packed["cells"] = packed["cells"].astype(np.int64)
        packed[GOAL_ARRAY] = packed.pop("goal_offset").T
        if maps:
            packed.update({name: self._get(name, i) for name in DENSE_ARRAYS})
        return packed

    def sample(self, i: int) -> dict:
        """Sample ``i``'s dense arrays (:data:`SAMPLE_ARRAYS`)."""
        i = self._check(i)
        if not self.sparse:
            return {name: self._get(name, i) for name in SAMPLE_ARRAYS}
        return unpack_sample(self.packed(i))

    def frontier_cells(self, i: int) -> np.ndarray:
        """(k, 2) int64: sample ``i``'s labelled frontier cells (row, col), without its maps."""
        i = self._check(i)
        if not self.sparse:
            return np.argwhere(self._get("mask_ps", i))
        return self._cells(i, ["cells"])["cells"].astype(np.int64)

    def label_blocks(self):
        """The labels of every valid sample's cells, in blocks (dicts of :data:`CELL_ARRAYS`'
        label and mask arrays) that follow one another: whole chunks of cells in schema 2,
        one sample at a time in schema 1. For statistics over cells, without a sample's maps."""
        names = list(_SPARSE_ARRAYS)
        if not self.sparse:
            for i in range(self.count):
                packed = self.packed(i, maps=False)
                yield {name: packed[name] for name in names}
            return
        end = int(self.starts[-1])
        for start in range(0, end, CELL_CHUNK):
            part = slice(start, min(start + CELL_CHUNK, end))
            yield {name: self._get(name, part) for name in names}

    def positive(self) -> np.ndarray:
        """(count,) bool: which samples have a frontier labelled P_S = 1."""
        if "frontier_positive" in self.artifact:
            return np.asarray(self.artifact["frontier_positive"][:self.count]) > 0
        return np.array([bool(np.any(self.packed(i, maps=False)["label_ps"] > 0.5)) for i in range(self.count)], bool)


class FrontierDataset:
    """Samples of one or more dataset artifacts, read lazily one sample at a time.

    Parameters
    ----------
    paths : list of paths
        Dataset artifacts (Zarr or HDF5), of either schema.
    resolution : float, optional
        When given, every shard's grid must have this resolution.
    skip_no_success : bool
        Leave out the samples in which no frontier leads to the goal (every P_S label 0). In
        nearly all of them the goal is already in known space, where LSP heads straight for it
        and never asks the network, so they only teach it P_S = 0 next to a visible goal. Read
        from each shard's per-sample ``frontier_positive`` (from the P_S labels where a shard
        lacks it). ``skipped`` counts them.

    A map-style dataset (``len`` and indexing) for ``torch.utils.data.DataLoader`` and
    ``Subset``; it is not a subclass of torch's ``Dataset`` so that this module does not import
    torch (the label stage writes datasets without it).
    """

    def __init__(self, paths, *, resolution: float | None = None, skip_no_success: bool = False):
        self.paths = [Path(p) for p in paths]
        counts, kept = [], []
        for path in self.paths:
            with open_artifact(path, "dataset") as artifact:
                if artifact.attrs.get(WRITING):  # the label stage refuses to resume it, for the same reason
                    raise NavkitError(f"{path} was being written when its label run was killed, and an HDF5 file "
                                      "cannot be trusted after that; relabel it with navkit label --overwrite")
                reader = DatasetReader(artifact)
                grid_resolution = (artifact.attrs.get("grid") or {}).get("resolution")
                if resolution is not None and grid_resolution is not None \
                        and not math.isclose(float(grid_resolution), resolution, rel_tol=1e-6):
                    raise NavkitError(f"{path} has {grid_resolution} m cells but the model works on {resolution} m "
                                      "cells; label the scenes at the model's resolution")
                keep = reader.positive() if skip_no_success else np.ones(len(reader), bool)
            counts.append(len(reader))
            kept.append(np.flatnonzero(keep))
        self.counts = counts
        self.index = [(shard, int(i)) for shard, rows in enumerate(kept) for i in rows]
        self.skipped = sum(counts) - len(self.index)
        self._open: dict[int, object] = {}
        self._readers: dict[int, DatasetReader] = {}
        self._pid = None

    def __len__(self) -> int:
        return len(self.index)

    def _reader(self, shard: int) -> DatasetReader:
        # Open handles are per process: a forked DataLoader worker must not reuse the parent's.
        if self._pid != os.getpid():
            self._open, self._readers, self._pid = {}, {}, os.getpid()
        if shard not in self._readers:
            self._open[shard] = open_artifact(self.paths[shard], "dataset")
            self._readers[shard] = DatasetReader(self._open[shard])
        return self._readers[shard]

    def __getitem__(self, item: int) -> dict:
        shard, i = self.index[item]
        return self._reader(shard).sample(i)

    def packed(self, item: int) -> dict:
        """Sample ``item`` packed (:meth:`DatasetReader.packed`): its maps and its frontier cells'
        labels, for a reader that wants part of the map only (:func:`unpack_sample`)."""
        shard, i = self.index[item]
        return self._reader(shard).packed(i)

    def frontier_cells(self, item: int) -> tuple[np.ndarray, tuple[int, int]]:
        """Sample ``item``'s labelled frontier cells ((k, 2) rows and columns) and its map's
        shape, without reading its maps."""
        shard, i = self.index[item]
        reader = self._reader(shard)
        return reader.frontier_cells(i), tuple(reader.arrays["occupancy"].shape[1:])

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_open"], state["_readers"], state["_pid"] = {}, {}, None
        return state

    def has_positive(self) -> bool:
        """Whether any sample has a frontier cell labelled P_S = 1 (stops at the first)."""
        for shard, i in self.index:
            if np.any(self._reader(shard).packed(i, maps=False)["label_ps"] > 0.5):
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
    twice = first_repeated(paths)
    if twice is not None:  # its samples would count twice in every figure
        raise NavkitError(f"{twice} is given twice; give each validation dataset once")
    data = FrontierDataset(paths, resolution=resolution, skip_no_success=skip_no_success)
    if len(data) == 0:
        if data.skipped:
            raise NavkitError(f"none of the {data.skipped} validation samples has a frontier that leads to the goal; "
                              f"{stage} on more samples or without skip_no_success")
        raise NavkitError(f"the validation datasets hold no samples ({', '.join(map(str, paths))})")
    return data
