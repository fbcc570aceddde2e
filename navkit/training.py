"""Training algorithms of the frontier-property U-Net (docs/design.md section 4): batches, grid
augmentation, the loss, the validation pass and its per-frontier metrics, and the curves.

The train stage (:mod:`navkit.stages.train`) runs the epochs with these; the calibrate stage
validates with them.

Batches. Samples (:class:`navkit.dataset.FrontierDataset`) from different scenes differ in
(R, C): each is cut to the window around its labelled frontiers that the network's output
there depends on (:func:`crop_to_frontiers`; :func:`data_loader` reads them through
:class:`FrontierWindows`, which builds only the window and turns it under the sample's
symmetry, the same arrays as turning the whole map and cutting it), and
:func:`collate_samples` pads the batch to its largest window, with unknown / void cells,
zero goal offsets and false masks, and encodes it (:func:`navkit.model_inputs.encode_inputs`).

Resolution. The network works on coarse cells (``ModelConfig.downsample``). Labels are
brought there by :func:`navkit.model_inputs.downsample_labels`: a coarse cell's label is the
mean of the labels of its masked fine cells, its mask is true where any fine cell is masked.
Coarse P_S targets may thus be fractional where frontiers of both outcomes share a 20 cm
cell; binary cross-entropy accepts soft targets.

Loss. ``BCE(P_S) + 0.01 * (L1(R_S) + L1(R_E))``, each a mean over the coarse cells of its own
mask (P_S on every labelled frontier cell, R_S where P_S = 1, R_E where P_S = 0); the L1 terms
are in metres (the network's output times ``distance_scale``), which is the scale the 0.01
weight of the LSP paper assumes.
``train --rank-weight`` adds a listwise ranking term of P_S (:func:`rank_loss`).

Validation (:func:`validate`). Metrics are per frontier, the way the planner uses the network:
a frontier is an 8-connected component of ``mask_ps`` (frontiers are 8-connected groups of
cells, docs/design.md section 4; two frontiers that touch count as one), its prediction the
mean of the per-cell predictions over its fine cells, its P_S label the rounded mean of its
cells' labels. Reported: P_S accuracy (threshold 0.5) and ROC AUC, mean absolute error in
metres of R_S (over frontiers with R_S labels) and R_E (with R_E labels), and the loss.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import torch
from scipy import ndimage, stats
from torch.nn import functional as F
from torch.utils.data import DataLoader, Dataset

from navkit.artifacts import atomic_path
from navkit.dataset import SAMPLE_ARRAYS, unpack_sample
from navkit.errors import NavkitError
from navkit.model import FrontierUNet, ModelConfig, symmetric_forward
from navkit.model_inputs import downsample_labels, encode_inputs, frontier_means
from navkit.prediction_cache import receptive_crop

#: Weight of the L1 distance terms (metres) against the P_S cross-entropy.
DISTANCE_LOSS_WEIGHT = 0.01
#: Share of the training samples held out for validation when no ``val`` is given.
VAL_FRACTION = 0.1


# --------------------------------------------------------------------------- batches


def dihedral(sample: dict, k: int) -> dict:
    """``sample`` under symmetry ``k`` (0..7) of the square grid, applied in this order: bit 4
    transposes (swaps x and z), bit 2 flips the rows (z -> -z), bit 1 flips the columns
    (x -> -x); 0 is the identity. Maps, labels and masks move with their cells; the goal
    channels hold a world offset (x, z) and are swapped and negated to match. Distances (R_S,
    R_E) are unchanged, since every symmetry is an isometry of the grid.
    """
    if not 0 <= int(k) < 8:
        raise NavkitError(f"dihedral symmetry index must lie in 0..7, got {k}")
    out = {}
    for name, array in sample.items():
        array = np.asarray(array)
        if k & 4:
            array = np.swapaxes(array, -1, -2)
        if k & 2:
            array = array[..., ::-1, :]
        if k & 1:
            array = array[..., :, ::-1]
        out[name] = np.ascontiguousarray(array)
    if "goal_map" in out:
        goal = out["goal_map"].copy()
        if k & 4:
            goal = goal[::-1].copy()  # (dx, dz) -> (dz, dx)
        if k & 2:
            goal[1] = -goal[1]
        if k & 1:
            goal[0] = -goal[0]
        out["goal_map"] = goal + np.float32(0.0)  # no negative zeros off the frontiers
    return out


class AugmentedDataset(Dataset):
    """A training set seen under a random grid symmetry (:func:`dihedral`) per sample and epoch.

    The symmetry of sample ``i`` in epoch ``e`` is drawn from ``(seed, e, i)``, so a resumed run
    sees what an uninterrupted one would; set :attr:`epoch` before each epoch.
    """

    def __init__(self, base, *, seed: int = 0):
        self.base = base
        self.seed = int(seed)
        self.epoch = 0

    def __len__(self) -> int:
        return len(self.base)

    def symmetry(self, item: int) -> int:
        # Seed words must be non-negative: a negative seed maps to its 64-bit two's complement.
        return int(np.random.default_rng([self.seed % (1 << 64), self.epoch, int(item)]).integers(8))

    def __getitem__(self, item: int) -> dict:
        return dihedral(self.base[item], self.symmetry(item))


def _stack_padded(arrays: list, rows: int, cols: int) -> np.ndarray:
    """Stack arrays of shape (..., r, c) into (B, ..., rows, cols), padded with zeros (unknown
    occupancy, void, no goal offset, false masks) at the bottom and right, in one copy."""
    out = np.zeros((len(arrays),) + arrays[0].shape[:-2] + (rows, cols), np.result_type(*arrays))
    for slot, array in zip(out, arrays):
        slot[..., :array.shape[-2], :array.shape[-1]] = array
    return out


def crop_to_frontiers(sample: dict, config: ModelConfig) -> dict:
    """``sample`` cut to the window around its labelled frontier cells on which the network
    gives what it gives on the whole map (:func:`navkit.prediction_cache.receptive_crop`): in
    evaluation mode its outputs there, so its validation loss and frontier metrics, are the
    whole map's, and a pass costs the window's area, not the map's (the frontiers of a 30 m
    episode on a 58 x 58 m floor need about 30 % of it). In training mode the batch-norm
    statistics come from the windows: cells near frontiers rather than the far unknown. A
    sample without frontier cells, which adds nothing to the loss, keeps one stride block.
    Cutting a sample twice gives the first cut (its corners stay on the stride's multiples)."""
    rows, cols = _window(np.argwhere(sample["mask_ps"]), sample["mask_ps"].shape, config)
    return {name: value[..., rows, cols] if name in SAMPLE_ARRAYS else value for name, value in sample.items()}


def _window(cells, shape, config: ModelConfig) -> tuple[slice, slice]:
    """:func:`crop_to_frontiers`'s window of a map of ``shape`` whose frontier cells are ``cells``."""
    if len(cells):
        return receptive_crop(cells, shape, config)
    stride = int(config.downsample) * 2 ** int(config.depth)
    return slice(0, min(stride, shape[0])), slice(0, min(stride, shape[1]))


def symmetric_window(cells, shape, k: int, config: ModelConfig) -> tuple[slice, slice]:
    """The window, in a sample's own frame (a map of ``shape`` with frontier cells ``cells``),
    whose image under symmetry ``k`` (:func:`dihedral`) is the window :func:`crop_to_frontiers`
    cuts from the sample under ``k``: so cutting it and then applying ``k`` gives what applying
    ``k`` and then cutting gives, at the window's cost."""
    cells = np.asarray(cells, np.int64).reshape(-1, 2)
    rows, cols = int(shape[0]), int(shape[1])
    if k & 4:
        cells, rows, cols = cells[:, ::-1], cols, rows
    if k & 2:
        cells = np.column_stack([rows - 1 - cells[:, 0], cells[:, 1]])
    if k & 1:
        cells = np.column_stack([cells[:, 0], cols - 1 - cells[:, 1]])
    window_rows, window_cols = _window(cells, (rows, cols), config)
    (r0, r1), (c0, c1) = (window_rows.start, window_rows.stop), (window_cols.start, window_cols.stop)
    # Back to the sample's frame, the steps undone in reverse order.
    if k & 1:
        c0, c1 = cols - c1, cols - c0
    if k & 2:
        r0, r1 = rows - r1, rows - r0
    if k & 4:
        (r0, r1), (c0, c1) = (c0, c1), (r0, r1)
    return slice(r0, r1), slice(c0, c1)


def frontier_sample(dataset, item: int, config: ModelConfig, k: int = 0) -> dict:
    """``crop_to_frontiers(dihedral(dataset[item], k), config)``. Where ``dataset`` reads
    packed samples (a :class:`navkit.dataset.FrontierDataset`, or ``Subset`` views of one), only
    the window is built and turned: on a campus floor a third of the map, without the whole
    map's label arrays (the same arrays, to the bit)."""
    base, index = _source(dataset, item)
    if not hasattr(base, "packed"):
        return crop_to_frontiers(dihedral(dataset[item], k), config)
    packed = base.packed(index)
    window = symmetric_window(packed["cells"], packed["occupancy"].shape, k, config)
    return dihedral(unpack_sample(packed, window), k)


def _source(dataset, item: int, *, through=()) -> tuple:
    """The dataset under ``dataset``'s ``Subset`` views (and under wrappers of the types
    ``through``, by their ``base``), and the index ``item`` has there."""
    while True:
        if isinstance(dataset, torch.utils.data.Subset):
            dataset, item = dataset.dataset, dataset.indices[item]
        elif through and isinstance(dataset, through):
            dataset = dataset.base
        else:
            return dataset, item


class FrontierWindows(Dataset):
    """``base``'s samples as :func:`frontier_sample` gives them: cut to their frontier window,
    each under the symmetry ``symmetry(item)`` (none by default; an :class:`AugmentedDataset`'s
    draw for augmented training). :func:`data_loader` reads every dataset through one."""

    def __init__(self, base, config: ModelConfig, symmetry=None):
        self.base, self.config, self.symmetry = base, config, symmetry

    def __len__(self) -> int:
        return len(self.base)

    def __getitem__(self, item: int) -> dict:
        return frontier_sample(self.base, item, self.config, self.symmetry(item) if self.symmetry else 0)


def collate_samples(samples: list[dict], *, config: ModelConfig, crop: bool = True) -> dict:
    """Pad a list of samples to the batch's largest map and encode them for the network.
    ``crop``: first cut each to its frontiers' window (:func:`crop_to_frontiers`).

    Returns a dict with ``inputs`` (B, 46, h, w), ``targets`` (B, 3, h, w) (P_S, R_S m, R_E m)
    and ``masks`` (B, 3, h, w) bool at the coarse resolution, plus the padded fine-resolution
    numpy label and mask arrays (``label_ps``, ..., ``mask_re``) for per-frontier metrics.
    """
    if crop:
        samples = [crop_to_frontiers(sample, config) for sample in samples]
    rows = max(s["occupancy"].shape[0] for s in samples)
    cols = max(s["occupancy"].shape[1] for s in samples)
    batch = {name: _stack_padded([s[name] for s in samples], rows, cols) for name in SAMPLE_ARRAYS}
    # Stored channels last, as the encoder writes it and the trainer's model runs.
    inputs = encode_inputs(batch["occupancy"], batch["semantic"], batch["goal_map"], config=config,
                           frontier_mask=batch["mask_ps"])
    targets, masks = [], []
    for channel in ("ps", "rs", "re"):
        label, mask = downsample_labels(batch[f"label_{channel}"], batch[f"mask_{channel}"], config.downsample)
        targets.append(label)
        masks.append(mask)
    out = {name: batch[name] for name in SAMPLE_ARRAYS if name.startswith(("label_", "mask_"))}
    out.update(inputs=inputs, targets=torch.stack(targets, 1), masks=torch.stack(masks, 1))
    return out


def holdout_split(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, str]:
    """Training and validation indices when no validation set is given: a held-out
    :data:`VAL_FRACTION` of ``n`` samples drawn with ``seed`` (at least one; a single sample is
    both), and where the validation samples came from, in words."""
    if n < 2:
        return np.arange(n), np.arange(n), "training samples (too few to hold any out)"
    order = np.random.default_rng(seed).permutation(n)
    n_val = max(1, int(round(VAL_FRACTION * n)))
    return np.sort(order[n_val:]), np.sort(order[:n_val]), f"held-out {n_val} of {n} training samples (seed {seed})"


def window_areas(dataset, config: ModelConfig) -> np.ndarray:
    """Map cells of each sample's frontier window (:func:`crop_to_frontiers`; 0 without a
    frontier cell), read from its frontier cells alone; ``dataset`` a
    :class:`navkit.dataset.FrontierDataset`, or ``Subset`` or :class:`AugmentedDataset` views
    of one. The area is the unturned sample's: under a symmetry the window's corners snap to
    the network's stride in the turned frame, so near a map edge its area may differ a little.
    Only the batch sampler's grouping of similar sizes reads it."""
    areas = []
    for item in range(len(dataset)):
        base, index = _source(dataset, item, through=AugmentedDataset)
        cells, shape = base.frontier_cells(index)
        if len(cells):
            rows, cols = receptive_crop(cells, shape, config)
            areas.append((rows.stop - rows.start) * (cols.stop - cols.start))
        else:
            areas.append(0)
    return np.asarray(areas, dtype=np.int64)


class SizeGroupedBatches:
    """Shuffled batches of samples of similar window size, so a batch is not padded to a far
    larger map than most of its samples (a home's window beside a campus floor's).

    Each pass draws a random order of the samples (from ``generator``), sorts each run of
    ``group * batch_size`` of them by ``areas``, cuts the runs into batches and shuffles the
    batches. Every sample comes once a pass; the last batch of a run may be short.
    """

    def __init__(self, areas, batch_size: int, *, generator=None, group: int = 32):
        self.areas = np.asarray(areas)
        self.batch_size = int(batch_size)
        self.generator = generator
        self.group = int(group)

    def __len__(self) -> int:
        run = self.group * self.batch_size
        full, rest = divmod(len(self.areas), run)
        return full * self.group + -(-rest // self.batch_size)

    def __iter__(self):
        order = torch.randperm(len(self.areas), generator=self.generator).numpy()
        run = self.group * self.batch_size
        batches = []
        for start in range(0, len(order), run):
            chunk = order[start:start + run]
            chunk = chunk[np.argsort(self.areas[chunk], kind="stable")]
            batches += [chunk[i:i + self.batch_size].tolist() for i in range(0, len(chunk), self.batch_size)]
        for b in torch.randperm(len(batches), generator=self.generator).tolist():
            yield batches[b]


def data_loader(dataset, *, batch_size, workers, config, shuffle, generator=None, areas=None):
    """A DataLoader of ``dataset``'s samples in batches made by :func:`collate_samples` for
    ``config``; shuffled with ``areas`` (:func:`window_areas`), in :class:`SizeGroupedBatches`."""
    # Each sample is cut to its window as it is read, so collate need not cut it again.
    collate = functools.partial(collate_samples, config=config, crop=False)
    if isinstance(dataset, AugmentedDataset):
        dataset = FrontierWindows(dataset.base, config, symmetry=dataset.symmetry)
    elif not isinstance(dataset, FrontierWindows):
        dataset = FrontierWindows(dataset, config)
    if shuffle and areas is not None:
        return DataLoader(dataset, batch_sampler=SizeGroupedBatches(areas, batch_size, generator=generator),
                          num_workers=workers, collate_fn=collate)
    return DataLoader(dataset, batch_size=batch_size, shuffle=shuffle, num_workers=workers,
                      collate_fn=collate, generator=generator, drop_last=False)


# --------------------------------------------------------------------------- loss and validation


def masked_loss(output: torch.Tensor, targets: torch.Tensor, masks: torch.Tensor, *, distance_scale: float,
                distance_weight: float = DISTANCE_LOSS_WEIGHT, rank_weight: float = 0.0) -> tuple[torch.Tensor, dict]:
    """``BCE(P_S) + distance_weight * (L1(R_S) + L1(R_E)) + rank_weight * rank`` over each
    term's masked cells only (:func:`rank_loss`; the part is reported as ``rank``, 0 when the
    weight is).

    ``output`` is the network's (B, 3, h, w) (logit, R_S / scale, R_E / scale); ``targets``
    (B, 3, h, w) holds P_S in [0, 1] and distances in metres; ``masks`` (B, 3, h, w) bool.
    A term whose mask is empty contributes 0. Returns the loss and its parts as floats.
    """
    def masked_mean(values, mask):
        mask = mask.to(values.dtype)
        return (values * mask).sum() / mask.sum().clamp(min=1.0)

    bce = masked_mean(F.binary_cross_entropy_with_logits(output[:, 0], targets[:, 0], reduction="none"), masks[:, 0])
    l1_rs = masked_mean((output[:, 1] * distance_scale - targets[:, 1]).abs(), masks[:, 1])
    l1_re = masked_mean((output[:, 2] * distance_scale - targets[:, 2]).abs(), masks[:, 2])
    loss = bce + distance_weight * (l1_rs + l1_re)
    rank = rank_loss(output[:, 0], targets[:, 0], masks[:, 0]) if rank_weight else torch.zeros(())
    if rank_weight:
        loss = loss + rank_weight * rank
    return loss, {"bce": float(bce.detach()), "l1_rs_m": float(l1_rs.detach()), "l1_re_m": float(l1_re.detach()),
                  "rank": float(rank.detach())}


def rank_loss(logits: torch.Tensor, ps: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Listwise ranking term of the P_S logits: per sample, ``-log`` of the softmax mass (over its
    labelled frontier cells) on the cells that lead to the goal (``ps >= 0.5``), averaged over the
    samples with cells of both outcomes (0 when none has).

    Cross-entropy on each cell alone learns each frontier's odds; a decision needs the frontier
    that leads to the goal ranked above the others of the same map, which this asks for directly
    (the softmax compares the cells of one map only).
    """
    flat_logits, flat_mask = logits.flatten(1), mask.flatten(1)
    positive = flat_mask & (ps.flatten(1) >= 0.5)
    both = positive.any(1) & (flat_mask & ~positive).any(1)
    if not both.any():
        return logits.sum() * 0.0
    flat_logits, flat_mask, positive = flat_logits[both], flat_mask[both], positive[both]
    low = torch.finfo(flat_logits.dtype).min
    everything = torch.logsumexp(flat_logits.masked_fill(~flat_mask, low), dim=1)
    success = torch.logsumexp(flat_logits.masked_fill(~positive, low), dim=1)
    return (everything - success).mean()


def binary_accuracy(scores, labels, *, threshold: float = 0.5) -> float:
    """Share of ``scores >= threshold`` that agree with the 0/1 ``labels`` (NaN when empty)."""
    scores, labels = np.asarray(scores, dtype=float), np.asarray(labels) > 0.5
    return float(np.mean((scores >= threshold) == labels)) if scores.size else math.nan


def roc_auc(scores, labels) -> float:
    """ROC AUC by the Mann-Whitney statistic with tied scores counting half (NaN if one class)."""
    scores, labels = np.asarray(scores, dtype=float), np.asarray(labels) > 0.5
    positives, negatives = int(labels.sum()), int((~labels).sum())
    if positives == 0 or negatives == 0:
        return math.nan
    ranks = stats.rankdata(scores)  # average ranks for ties
    return float((ranks[labels].sum() - positives * (positives + 1) / 2) / (positives * negatives))


def mean_absolute_error(predicted, target) -> float:
    predicted, target = np.asarray(predicted, dtype=float), np.asarray(target, dtype=float)
    return float(np.mean(np.abs(predicted - target))) if predicted.size else math.nan


#: The per-frontier arrays of :func:`batch_frontier_predictions`.
FRONTIER_KEYS = ("ps", "ps_label", "sample", "rs", "rs_label", "re", "re_label")


def batch_frontier_predictions(output: torch.Tensor, batch: dict, config: ModelConfig) -> dict:
    """Per-frontier predictions and labels of a batch (frontiers = components of ``mask_ps``).

    Returns a dict of 1-D arrays: ``ps``, ``ps_label`` and ``sample`` (the index of its sample
    in the batch) for every frontier; ``rs``, ``rs_label`` for frontiers with R_S labels;
    ``re``, ``re_label`` for those with R_E labels.
    """
    output = output.detach().float().cpu()
    per_cell = torch.stack([torch.sigmoid(output[:, 0]), output[:, 1].clamp(min=0) * config.distance_scale,
                            output[:, 2].clamp(min=0) * config.distance_scale], 1).numpy()
    result = {key: [] for key in FRONTIER_KEYS}
    eight = np.ones((3, 3), dtype=bool)
    for b in range(per_cell.shape[0]):
        components, count = ndimage.label(batch["mask_ps"][b], structure=eight)
        if count == 0:
            continue
        ids = np.arange(1, count + 1)
        predicted = frontier_means(per_cell[b], components, ids, config.downsample)
        result["ps"].append(predicted[0])
        result["ps_label"].append(np.round(ndimage.mean(batch["label_ps"][b], components, ids)))
        result["sample"].append(np.full(count, b, dtype=np.int64))
        for channel, row in (("rs", 1), ("re", 2)):
            mask = batch[f"mask_{channel}"][b].astype(float)
            labelled = ndimage.sum(mask, components, ids)
            label_sum = ndimage.sum(batch[f"label_{channel}"][b] * mask, components, ids)
            has = labelled > 0
            result[channel].append(predicted[row][has])
            result[f"{channel}_label"].append(label_sum[has] / labelled[has])
    return {key: np.concatenate(values) if values else np.zeros(0) for key, values in result.items()}


#: Upper edges (metres) of the label bands :func:`band_errors` splits the R_S / R_E error into.
DISTANCE_BANDS_M = (5.0, 10.0, 20.0, 40.0)


def band_errors(predicted, target, edges=DISTANCE_BANDS_M) -> dict:
    """Mean absolute error and frontier count per band of the *label* (``"0-5"``, ``"5-10"``,
    ..., ``"40+"`` for the default edges, a band holding ``edges[i-1] <= label < edges[i]``):
    whether a model's distances are wrong near or far. A band without frontiers has MAE nan."""
    predicted, target = np.asarray(predicted, float), np.asarray(target, float)
    bounds = [0.0, *map(float, edges), math.inf]
    out = {}
    for low, high in zip(bounds[:-1], bounds[1:]):
        name = f"{low:g}-{high:g}" if math.isfinite(high) else f"{low:g}+"
        inside = (target >= low) & (target < high)
        out[name] = {"frontiers": int(inside.sum()), "mae_m": mean_absolute_error(predicted[inside], target[inside])}
    return out


def decision_metrics(scores, labels, samples) -> dict:
    """How well P_S ranks the frontiers of one map against each other, as a planner compares
    them: over the samples with frontiers of both outcomes (``decisions``), the share whose
    highest-scored frontier leads to the goal (``ps_top1``; a tie for the highest counts as the
    share of tied frontiers that do) and the mean within-sample ROC AUC (``ps_auc_within``).

    The pooled AUC also ranks frontiers of different maps against each other, where the many
    rooms off a campus corridor are easy negatives; these two ask what a decision asks.
    """
    scores, labels = np.asarray(scores, float), np.asarray(labels) > 0.5
    samples = np.asarray(samples)
    top1, aucs = [], []
    for sample in np.unique(samples):
        mine = samples == sample
        s, y = scores[mine], labels[mine]
        if y.all() or not y.any():
            continue
        best = s == s.max()
        top1.append(float(y[best].mean()))
        aucs.append(roc_auc(s, y))
    return {"ps_top1": float(np.mean(top1)) if top1 else math.nan,
            "ps_auc_within": float(np.mean(aucs)) if aucs else math.nan, "decisions": len(top1)}


def frontier_metrics(frontiers: dict) -> dict:
    """Accuracy, AUC, the per-decision ranking (:func:`decision_metrics`, when the arrays carry
    ``sample``) and MAEs (overall and per label band, :func:`band_errors`) from
    :func:`batch_frontier_predictions` output (concatenated, sample indices made unique)."""
    ranking = (decision_metrics(frontiers["ps"], frontiers["ps_label"], frontiers["sample"])
               if "sample" in frontiers else {})
    return {
        "ps_accuracy": binary_accuracy(frontiers["ps"], frontiers["ps_label"]),
        "ps_auc": roc_auc(frontiers["ps"], frontiers["ps_label"]),
        **ranking,
        "rs_mae_m": mean_absolute_error(frontiers["rs"], frontiers["rs_label"]),
        "re_mae_m": mean_absolute_error(frontiers["re"], frontiers["re_label"]),
        "rs_mae_by_band": band_errors(frontiers["rs"], frontiers["rs_label"]),
        "re_mae_by_band": band_errors(frontiers["re"], frontiers["re_label"]),
        "frontiers": int(len(frontiers["ps"])),
    }


def validate(model: FrontierUNet, loader, *, device=None, frontiers: dict | None = None) -> dict:
    """Validation loss and per-frontier metrics of ``model`` over ``loader``'s batches.

    The metrics are of the raw network (no :class:`~navkit.calibration.Calibration`), averaged over
    ``model.symmetries`` grid symmetries (:func:`~navkit.model.symmetric_forward`). When
    ``frontiers`` is a dict it receives the per-frontier arrays of
    :func:`batch_frontier_predictions`, concatenated.
    """
    device = device or next(model.parameters()).device
    config = model.config
    was_training = model.training
    model.eval()
    losses, weights, parts = [], [], []
    with torch.no_grad():
        for batch in loader:
            output = symmetric_forward(model, batch["inputs"].to(device), model.symmetries)
            loss, _ = masked_loss(output, batch["targets"].to(device), batch["masks"].to(device),
                                  distance_scale=config.distance_scale)
            losses.append(float(loss))
            part = batch_frontier_predictions(output, batch, config)
            part["sample"] = part["sample"] + sum(weights)  # unique over the whole pass
            weights.append(len(batch["inputs"]))
            parts.append(part)
    model.train(was_training)
    merged = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]} if parts else \
        {key: np.zeros(0) for key in FRONTIER_KEYS}
    if frontiers is not None:
        frontiers.update(merged)
    metrics = {"loss": float(np.average(losses, weights=weights)) if losses else math.nan}
    metrics.update(frontier_metrics(merged))
    return metrics


# --------------------------------------------------------------------------- outputs


#: The least range the accuracy and AUC panels of :func:`plot_curves` show: autoscaled to a
#: change of 0.004, a steady AUC looked like a collapse.
FRACTION_SPAN = 0.05


def _span_at_least(axis, values, span: float) -> None:
    """Widen ``axis``'s y range about its values' middle to at least ``span``, within [0, 1]."""
    finite = np.asarray([v for v in values if np.isfinite(v)], float)
    if not finite.size or np.ptp(finite) >= span:
        return
    middle = float(np.clip((finite.min() + finite.max()) / 2, span / 2, 1 - span / 2))
    axis.set_ylim(middle - span / 2 - 0.005, middle + span / 2 + 0.005)


def plot_curves(history: list[dict], path) -> None:
    """Loss, P_S accuracy and AUC, and R MAE against epoch, in one PNG (written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt
    from matplotlib.ticker import MaxNLocator

    def series(key):
        return [np.nan if h.get(key) is None else h[key] for h in history]

    epochs = [h["epoch"] for h in history]
    figure, axes = plt.subplots(1, 4, figsize=(16, 3.5))
    axes[0].plot(epochs, series("train_loss"), "o-", label="train")
    axes[0].plot(epochs, series("val_loss"), "o-", label="validation")
    axes[0].set_title("loss")
    axes[1].plot(epochs, series("val_ps_accuracy"), "o-")
    axes[1].set_title("P_S accuracy (validation)")
    axes[2].plot(epochs, series("val_ps_auc"), "o-")
    axes[2].set_title("P_S AUC (validation)")
    axes[3].plot(epochs, series("val_rs_mae_m"), "o-", label="R_S")
    axes[3].plot(epochs, series("val_re_mae_m"), "o-", label="R_E")
    axes[3].set_title("MAE (m, validation)")
    for axis, key in ((axes[1], "val_ps_accuracy"), (axes[2], "val_ps_auc")):
        _span_at_least(axis, series(key), FRACTION_SPAN)
    for axis in axes:
        axis.set_xlabel("epoch")
        axis.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))  # no epoch 0.5, even for one
        axis.grid(alpha=0.3)
    axes[0].legend()
    axes[3].legend()
    figure.tight_layout()
    with atomic_path(path, overwrite=True) as tmp:
        figure.savefig(tmp, format="png", dpi=80)
    plt.close(figure)
