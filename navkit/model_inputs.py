"""What the U-Net sees and what its output means per frontier: the input channels built from a
partial map, its frontiers and the goal, and the per-frontier P_S, R_S, R_E read off its output.

The labeller's training samples, the trainer and the planner's inference build their inputs
here, so they cannot drift apart (docs/design.md section 4).

Inputs, at the 5 cm map resolution: occupancy (0 unknown, 1 occupied, 2 free), semantic
(mpcat40 indices) and a 2-channel goal map (:func:`goal_offset_map`) holding, on each
frontier's cells, the goal's offset (metres, x then z) from that frontier's subgoal point, 0
elsewhere.

Working resolution. The network (:mod:`navkit.model`) works on cells ``downsample`` times
coarser (default 4: 20 cm cells). :func:`encode_inputs` makes, for each coarse cell,

- occupancy channels 0..2: the fraction of its fine cells that are unknown / occupied / free;
- semantic channels 3..43: the fraction of its fine cells of each mpcat40 class;
- goal channels 44..45: the mean goal offset over its fine *frontier* cells (0 where it has
  none), divided by ``goal_scale`` metres so the values are O(1).

Maps whose size is not a multiple of ``downsample`` are padded (bottom and right) with unknown,
void cells first, so every fine cell ``(r, c)`` lies in coarse cell ``(r // f, c // f)``.
Training labels are brought to the coarse cells the same way (:func:`downsample_labels`).

Outputs per coarse cell: a P_S logit, and R_S, R_E as distance / ``distance_scale``.
:func:`predict_frontiers` applies the sigmoid, clamps distances at 0, converts them to metres
and averages each frontier's per-cell predictions over its fine cells
(:func:`frontier_means`: each fine cell takes its coarse cell's prediction, so a frontier's
value is the mean weighted by how many of its cells fall in each coarse cell).

Importing this module does not import torch (the label stage's workers need only
:func:`goal_offset_map`); the functions that make or read tensors import it when called.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import numpy as np

from navkit.errors import NavkitError
from navkit.frontiers import frontier_cells
from navkit.grid import GridSpec, mask_window
from navkit.semantics import NUM_CLASSES

if TYPE_CHECKING:
    import torch

    from navkit.model import FrontierUNet, ModelConfig

OCCUPANCY_CLASSES = 3
GOAL_CHANNELS = 2
#: Input channels of the network: 3 occupancy + ``NUM_CLASSES`` semantic + 2 goal.
INPUT_CHANNELS = OCCUPANCY_CLASSES + NUM_CLASSES + GOAL_CHANNELS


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


# --------------------------------------------------------------------------- network input
#
# The encoders run in numpy (in the DataLoader's collate during training) and touch each fine cell
# once: class fractions by one bincount a map over (coarse cell, class) codes, the goal and
# label means by weighted bincounts over the sparse frontier cells only. A dense one-hot
# (B, 41, R, C) tensor would be ~40 times the work.


def coarse_shape(shape, downsample: int) -> tuple[int, int]:
    """Coarse grid shape covering a fine ``(R, C)`` grid: ``(ceil(R / f), ceil(C / f))``."""
    rows, cols = shape[-2:]
    return math.ceil(rows / downsample), math.ceil(cols / downsample)


@functools.lru_cache(maxsize=8)
def _coarse_index(rows: int, cols: int, factor: int) -> np.ndarray:
    """(R, C) int64: flat index of each fine cell's coarse cell in an (Rc, Cc) grid."""
    _, cc = coarse_shape((rows, cols), factor)
    index = (np.arange(rows) // factor)[:, None] * cc + (np.arange(cols) // factor)[None, :]
    index.setflags(write=False)
    return index


@functools.lru_cache(maxsize=8)
def _padding_cells(rows: int, cols: int, factor: int) -> np.ndarray:
    """(Rc, Cc) int64: fine cells of each coarse cell that lie beyond the map (padding)."""
    rc, cc = coarse_shape((rows, cols), factor)
    real = np.bincount(_coarse_index(rows, cols, factor).ravel(), minlength=rc * cc)
    padding = factor * factor - real.reshape(rc, cc)
    padding.setflags(write=False)
    return padding


def _class_fractions(values: np.ndarray, classes: int, factor: int, name: str) -> np.ndarray:
    """(B, R, C) class indices -> (B, Rc, Cc, classes) float32 share of each class per coarse
    cell, channels last (the layout the network runs in).

    Cells of the padding (beyond R, C) count as class 0 (unknown / void).
    """
    b, rows, cols = values.shape
    if values.size and (values.min() < 0 or values.max() >= classes):
        raise NavkitError(f"{name} values must lie in [0, {classes}), found {int(values.min())}..{int(values.max())}")
    rc, cc = coarse_shape((rows, cols), factor)
    index, padding = _coarse_index(rows, cols, factor), _padding_cells(rows, cols, factor)
    out = np.empty((b, rc, cc, classes), np.float32)
    # One map at a time: a batch's int64 codes and counts (about 70 MB for 8 maps of 500 x 600
    # cells) would be fresh pages on every call, which made this several times slower.
    for k in range(b):
        # Cell-major codes (coarse cell, class): the counts come out channels last directly.
        codes = index * classes + values[k]
        counts = np.bincount(codes.ravel(), minlength=rc * cc * classes).reshape(rc, cc, classes)
        counts[..., 0] += padding
        out[k] = counts
    out /= np.float32(factor * factor)
    return out


def _masked_means(values: np.ndarray, mask: np.ndarray, factor: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean of (B, V, R, C) ``values`` over each coarse cell's masked fine cells, and the count.

    Returns (B, V, Rc, Cc) float32 means (0 where no cell is masked) and (B, Rc, Cc) counts.
    """
    b, v, rows, cols = values.shape
    rc, cc = coarse_shape((rows, cols), factor)
    batch, r, c = np.nonzero(mask)
    cell = (batch * rc + r // factor) * cc + c // factor
    count = np.bincount(cell, minlength=b * rc * cc)
    means = np.zeros((b, v, rc * cc), np.float32)
    for k in range(v):
        total = np.bincount(cell, weights=values[batch, k, r, c], minlength=b * rc * cc)
        means[:, k] = (total / np.maximum(count, 1)).reshape(b, rc * cc)
    return means.reshape(b, v, rc, cc), count.reshape(b, rc, cc)


def encode_inputs(occupancy, semantic, goal_map, *, config: ModelConfig | None = None,
                  frontier_mask=None, device=None, encoder: "IncrementalEncoder | None" = None,
                  pad_multiple: int = 1) -> torch.Tensor:
    """Encode maps as the network's coarse input (see the module docstring).

    Parameters
    ----------
    occupancy, semantic : (B, R, C) or (R, C) uint8 array_like
    goal_map : (B, 2, R, C) or (2, R, C) float array_like, metres
    config : ModelConfig, optional
        Supplies ``downsample`` and ``goal_scale`` (defaults: ``ModelConfig()``).
    frontier_mask : (B, R, C) or (R, C) bool array_like, optional
        Frontier cells; the goal channels average over them. Default: cells where the goal map
        is non-zero.
    device : torch.device, optional
    encoder : IncrementalEncoder, optional
        Counts the class fractions of one map (B = 1) from the last map it saw, recounting
        only where this one differs (same result).
    pad_multiple : int
        Pad the coarse grid (bottom and right) to a multiple of this, as
        :meth:`FrontierUNet.forward` would (``2 ** depth`` saves it the copy).

    Returns
    -------
    (B, 46, ceil(R / f), ceil(C / f)) float32 tensor (rounded up to ``pad_multiple``), stored
    channels last (``torch.channels_last``; ``.contiguous()`` for the NCHW layout).
    """
    import torch

    from navkit.model import ModelConfig

    config = config or ModelConfig()
    occupancy, semantic = np.asarray(occupancy), np.asarray(semantic)
    goal_map = np.asarray(goal_map, dtype=np.float32)
    single = occupancy.ndim == 2
    if single:
        occupancy, semantic, goal_map = occupancy[None], semantic[None], goal_map[None]
    if occupancy.ndim != 3 or semantic.shape != occupancy.shape:
        raise NavkitError(f"occupancy and semantic must both be (B, R, C) or (R, C), got {occupancy.shape[int(single):]} "
                          f"and {semantic.shape[int(single):]}")
    b, rows, cols = occupancy.shape
    if goal_map.shape != (b, GOAL_CHANNELS, rows, cols):
        raise NavkitError(f"goal_map must have shape {(b, GOAL_CHANNELS, rows, cols)[int(single):]}, "
                          f"got {goal_map.shape[int(single):]}")
    if frontier_mask is None:
        frontier_mask = (goal_map != 0).any(axis=1)
    else:
        frontier_mask = np.asarray(frontier_mask, dtype=bool)
        if single:
            frontier_mask = frontier_mask[None]
        if frontier_mask.shape != occupancy.shape:
            raise NavkitError(f"frontier_mask must match occupancy's shape, got {frontier_mask.shape}")
    f = config.downsample
    fractions = _class_fractions if encoder is None else encoder.fractions
    occ = fractions(occupancy, OCCUPANCY_CLASSES, f, "occupancy")
    sem = fractions(semantic, NUM_CLASSES, f, "semantic")
    goal, _ = _masked_means(goal_map, frontier_mask, f)
    goal /= np.float32(config.goal_scale)
    rc, cc = occ.shape[1:3]
    # One channels-last buffer, already padded as FrontierUNet.forward pads (unknown = 1 in
    # channel 0, 0 elsewhere): the network then neither copies nor pads it again.
    x = np.zeros((b, rc + (-rc) % pad_multiple, cc + (-cc) % pad_multiple, INPUT_CHANNELS), np.float32)
    x[:, :rc, :cc, :OCCUPANCY_CLASSES] = occ
    x[:, :rc, :cc, OCCUPANCY_CLASSES:OCCUPANCY_CLASSES + NUM_CLASSES] = sem
    x[:, :rc, :cc, OCCUPANCY_CLASSES + NUM_CLASSES:] = goal.transpose(0, 2, 3, 1)
    x[:, rc:, :, 0] = 1.0
    x[:, :, cc:, 0] = 1.0
    return torch.from_numpy(x).permute(0, 3, 1, 2).to(device or "cpu")


class IncrementalEncoder:
    """Class fractions for :func:`encode_inputs` over a sequence of maps of one episode,
    recounted only where the map changed.

    A coarse cell's occupancy and class fractions depend only on its own fine cells, so after a
    step only the coarse cells over the bounding box of the changed fine cells are recounted
    (with the same arithmetic: the input is identical to a fresh :func:`encode_inputs`). One
    map (B = 1) at a time; a map of another shape or ``downsample`` starts afresh.
    """

    def __init__(self):
        self.clear()

    def clear(self) -> None:
        self._state: dict[str, tuple[np.ndarray, np.ndarray, int]] = {}  # name -> (last values, fractions, factor)

    def fractions(self, values: np.ndarray, classes: int, factor: int, name: str) -> np.ndarray:
        """:func:`_class_fractions` of (1, R, C) ``values``, from the last call with this ``name``."""
        if values.shape[0] != 1:
            raise NavkitError(f"an IncrementalEncoder encodes one map at a time, got a batch of {values.shape[0]}")
        values = values[0]
        last = self._state.get(name)
        if last is None or last[0].shape != values.shape or last[2] != factor:
            fractions = _class_fractions(values[None], classes, factor, name)[0]
            self._state[name] = (values.copy(), fractions, factor)
            return fractions[None]
        previous, fractions, _ = last
        window = mask_window(values != previous)
        if window is not None:
            # Whole coarse cells: from the coarse row/col of the first change to that of the last.
            r0, c0 = window[0].start // factor, window[1].start // factor
            r1, c1 = (window[0].stop - 1) // factor + 1, (window[1].stop - 1) // factor + 1
            block = values[r0 * factor:r1 * factor, c0 * factor:c1 * factor]
            fractions[r0:r1, c0:c1] = _class_fractions(block[None], classes, factor, name)[0]
            previous[r0 * factor:r1 * factor, c0 * factor:c1 * factor] = block
        return fractions[None]


def downsample_labels(label, mask, factor: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Labels at the coarse resolution: the mean label of a coarse cell's masked fine cells.

    ``label`` (float) and ``mask`` (bool) are (B, R, C) arrays or CPU tensors; the fine grid
    is taken as padded with unmasked cells to a multiple of ``factor``. The coarse mask is
    true where any fine cell is masked; the coarse label is 0 where it is not.
    """
    import torch

    label, mask = np.asarray(label, dtype=np.float32), np.asarray(mask, dtype=bool)
    means, count = _masked_means(label[:, None], mask, factor)
    return torch.from_numpy(means[:, 0]), torch.from_numpy(count > 0)


# --------------------------------------------------------------------------- network output per frontier


def frontier_means(per_cell: np.ndarray, frontier_id_map, frontier_ids, downsample: int) -> np.ndarray:
    """Mean of coarse per-cell values over each frontier's fine cells.

    Parameters
    ----------
    per_cell : (V, Rc, Cc) array
        Values on the coarse grid.
    frontier_id_map : (R, C) int array
        Frontier id of each fine cell (0 = none).
    frontier_ids : (K,) ints
        The frontiers wanted, in output order.

    Returns
    -------
    (V, K) float64 array.
    """
    id_map = np.asarray(frontier_id_map)
    ids = np.asarray(frontier_ids, dtype=np.int64).reshape(-1)
    rows, cols = np.nonzero(id_map > 0)
    cell_ids = id_map[rows, cols].astype(np.int64)
    lookup = np.full(max(int(cell_ids.max(initial=0)), int(ids.max(initial=0))) + 1, -1, dtype=np.int64)
    lookup[ids] = np.arange(len(ids))
    slot = lookup[cell_ids]
    keep = slot >= 0
    slot, rows, cols = slot[keep], rows[keep], cols[keep]
    counts = np.bincount(slot, minlength=len(ids))
    if np.any(counts == 0):
        missing = ids[counts == 0][:5].tolist()
        raise NavkitError(f"frontier ids {missing} have no cells in frontier_id_map; pass the id map and ids of "
                          "one FrontierSet")
    values = np.asarray(per_cell, dtype=np.float64)[:, rows // downsample, cols // downsample]
    sums = np.stack([np.bincount(slot, weights=v, minlength=len(ids)) for v in values])
    return sums / counts[None, :]


def predict_frontiers(model: FrontierUNet, occupancy, semantic, goal_map, frontier_id_map, frontier_ids,
                      *, resolution: float | None = None, encoder: IncrementalEncoder | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """P_S, R_S and R_E (metres) of every frontier in ``frontier_ids``, in that order.

    Parameters
    ----------
    model : FrontierUNet
    occupancy, semantic : (R, C) uint8
    goal_map : (2, R, C) float, metres
    frontier_id_map : (R, C) int
        Frontier id per cell (0 = none), e.g. ``FrontierSet.id_map``.
    frontier_ids : (K,) ints
    resolution : float, optional
        The map's resolution; checked against the one the model was trained for.
    encoder : IncrementalEncoder, optional
        Kept across the steps of one episode, it recounts the input only where the map
        changed (same input, less work).

    Returns
    -------
    ps, rs, re : (K,) float64 arrays; ps in [0, 1] (after the model's :class:`Calibration`), rs and re >= 0
        metres.
    """
    import torch

    from navkit.model import inference_model, symmetric_forward

    config = model.config
    if resolution is not None:
        check_resolution(model, resolution)
    id_map = np.asarray(frontier_id_map)
    if id_map.shape != np.shape(occupancy):
        raise NavkitError(f"frontier_id_map shape {id_map.shape} must match occupancy {np.shape(occupancy)}")
    ids = np.asarray(frontier_ids, dtype=np.int64).reshape(-1)
    if ids.size == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    device = next(model.parameters()).device
    x = encode_inputs(occupancy, semantic, goal_map, config=config, frontier_mask=id_map > 0, device=device,
                      encoder=encoder, pad_multiple=2 ** config.depth)
    network = inference_model(model)
    with torch.inference_mode():
        out = symmetric_forward(network, x.contiguous(memory_format=torch.channels_last),  # already so: no copy
                                model.symmetries)[0]
    return frontier_estimates(model, out, id_map, ids)


def frontier_estimates(model: FrontierUNet, out, frontier_id_map, frontier_ids) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """P_S (calibrated), R_S and R_E (metres) of frontiers ``frontier_ids`` from the network's
    output ``out`` (3, Rc, Cc) on the coarse cells of the map ``frontier_id_map`` covers (more
    rows or columns are ignored): :func:`predict_frontiers`'s reading of it."""
    ps, rs, re = frontier_means(output_values(model, out), frontier_id_map, frontier_ids, model.config.downsample)
    return model.calibration.apply(ps), rs, re


def output_values(model: FrontierUNet, out) -> np.ndarray:
    """The network's output channels ``out`` (3, ...) read as P_S (before calibration), R_S and
    R_E in metres (clamped at 0): a float32 numpy array of the same shape."""
    import torch

    scale = model.config.distance_scale
    with torch.inference_mode():
        return torch.stack([torch.sigmoid(out[0]), out[1].clamp(min=0) * scale, out[2].clamp(min=0) * scale]).cpu().numpy()


def check_resolution(model: FrontierUNet, resolution: float) -> None:
    """Refuse a map whose cells are not the ``resolution`` the model was trained for."""
    if not math.isclose(resolution, model.config.resolution, rel_tol=1e-6):
        raise NavkitError(f"the map has {resolution} m cells but the model was trained on {model.config.resolution} m "
                          "cells; build maps at the model's resolution")
