"""Train the frontier-property U-Net on dataset artifacts (docs/design.md section 4).

Data. Each dataset artifact (kind ``dataset``, ``docs/artifacts.md``) holds one scene's
samples; :class:`FrontierDataset` indexes several at once (index -> (shard, sample)) and reads
one sample at a time, opening each artifact lazily in whichever process reads it (so it works
with DataLoader workers and never loads a whole set). Only the first ``num_samples`` samples
of a shard count (the attribute is committed after each sample is written). Samples from
different scenes differ in (R, C): :func:`collate_samples` pads a batch to its largest map,
with unknown / void cells, zero goal offsets and false masks.

Resolution. The network works on coarse cells (``ModelConfig.downsample``, see
``navkit.model``). Labels are brought there by :func:`navkit.model.downsample_labels`: a
coarse cell's label is the mean of the labels of its masked fine cells, its mask is true where
any fine cell is masked. Coarse P_S targets may thus be fractional where frontiers of both
outcomes share a 20 cm cell; binary cross-entropy accepts soft targets.

Loss. ``BCE(P_S) + 0.01 * (L1(R_S) + L1(R_E))``, each a mean over the coarse cells of its own
mask (P_S on every labelled frontier cell, R_S where P_S = 1, R_E where P_S = 0); the L1 terms
are in metres (the network's output times ``distance_scale``), which is the scale the 0.01
weight of the LSP paper assumes. Adam, learning rate x ``lr_gamma`` every ``lr_step`` epochs.

Validation, after every epoch, on the ``val`` datasets or, without them, on a held-out 10 %
of the training samples (drawn with ``seed``; at least one; when there is a single sample it
validates on that sample and says so in the metrics). Metrics are per frontier, the way the
planner uses the network: a frontier is an 8-connected component of ``mask_ps`` (frontiers are
8-connected groups of cells, docs/design.md section 4; two frontiers that touch count as one), its
prediction the mean of the per-cell predictions over its fine cells, its P_S label the
rounded mean of its cells' labels. Reported: P_S accuracy (threshold 0.5) and ROC AUC, mean
absolute error in metres of R_S (over frontiers with R_S labels) and R_E (with R_E labels),
and the validation loss.

Calibration. The last epoch's validation pass also calibrates the P_S of its frontiers by Platt
scaling (:func:`navkit.model.fit_calibration`); the two numbers go into the checkpoint, which
:func:`navkit.model.predict_frontiers` applies, and the metrics record the reliability table
before and after (:func:`calibration_report`). :func:`calibrate_checkpoint` does the same for
an existing checkpoint (``navkit calibrate``).

Outputs beside the checkpoint ``out``: ``<stem>.metrics.json`` (the per-epoch history) and
``<stem>.curves.png`` (loss, accuracy, AUC and MAE against epoch).
"""

from __future__ import annotations

import functools
import json
import math
import os
from pathlib import Path

import numpy as np
import torch
from scipy import ndimage, stats
from torch.nn import functional as F
from torch.utils.data import DataLoader, Dataset

from navkit.artifacts import atomic_path, describe_input, open_artifact, write_json
from navkit.errors import NavkitError
from navkit.model import (
    Calibration,
    FrontierUNet,
    ModelConfig,
    downsample_labels,
    encode_inputs,
    fit_calibration,
    frontier_means,
    load_checkpoint,
    check_symmetries,
    save_checkpoint,
    select_device,
    symmetric_forward,
)

#: Arrays every dataset artifact must hold (docs/artifacts.md, section 8).
SAMPLE_ARRAYS = ("occupancy", "semantic", "goal_map", "label_ps", "label_rs", "label_re",
                 "mask_ps", "mask_rs", "mask_re")
#: Weight of the L1 distance terms (metres) against the P_S cross-entropy.
DISTANCE_LOSS_WEIGHT = 0.01
#: Share of the training samples held out for validation when no ``val`` is given.
VAL_FRACTION = 0.1


# --------------------------------------------------------------------------- data


class FrontierDataset(Dataset):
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


def _with_success(artifact, count: int) -> np.ndarray:
    """(count,) bool: which samples of a dataset artifact have a frontier labelled P_S = 1."""
    if "frontier_positive" in artifact:
        return np.asarray(artifact["frontier_positive"][:count]) > 0
    label, mask = artifact["label_ps"], artifact["mask_ps"]
    return np.array([bool(np.any(np.asarray(mask[i]) & (np.asarray(label[i]) > 0.5))) for i in range(count)])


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


def collate_samples(samples: list[dict], *, config: ModelConfig) -> dict:
    """Pad a list of samples to the batch's largest map and encode them for the network.

    Returns a dict with ``inputs`` (B, 46, h, w), ``targets`` (B, 3, h, w) (P_S, R_S m, R_E m)
    and ``masks`` (B, 3, h, w) bool at the coarse resolution, plus the padded fine-resolution
    numpy label and mask arrays (``label_ps``, ..., ``mask_re``) for per-frontier metrics.
    """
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


# --------------------------------------------------------------------------- loss and metrics


def masked_loss(output: torch.Tensor, targets: torch.Tensor, masks: torch.Tensor, *, distance_scale: float,
                distance_weight: float = DISTANCE_LOSS_WEIGHT) -> tuple[torch.Tensor, dict]:
    """``BCE(P_S) + distance_weight * (L1(R_S) + L1(R_E))`` over each term's masked cells only.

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
    return loss, {"bce": float(bce.detach()), "l1_rs_m": float(l1_rs.detach()), "l1_re_m": float(l1_re.detach())}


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


def batch_frontier_predictions(output: torch.Tensor, batch: dict, config: ModelConfig) -> dict:
    """Per-frontier predictions and labels of a batch (frontiers = components of ``mask_ps``).

    Returns a dict of 1-D arrays: ``ps``, ``ps_label`` for every frontier; ``rs``,
    ``rs_label`` for frontiers with R_S labels; ``re``, ``re_label`` for those with R_E labels.
    """
    output = output.detach().float().cpu()
    per_cell = torch.stack([torch.sigmoid(output[:, 0]), output[:, 1].clamp(min=0) * config.distance_scale,
                            output[:, 2].clamp(min=0) * config.distance_scale], 1).numpy()
    result = {key: [] for key in ("ps", "ps_label", "rs", "rs_label", "re", "re_label")}
    eight = np.ones((3, 3), dtype=bool)
    for b in range(per_cell.shape[0]):
        components, count = ndimage.label(batch["mask_ps"][b], structure=eight)
        if count == 0:
            continue
        ids = np.arange(1, count + 1)
        predicted = frontier_means(per_cell[b], components, ids, config.downsample)
        result["ps"].append(predicted[0])
        result["ps_label"].append(np.round(ndimage.mean(batch["label_ps"][b], components, ids)))
        for channel, row in (("rs", 1), ("re", 2)):
            mask = batch[f"mask_{channel}"][b].astype(float)
            labelled = ndimage.sum(mask, components, ids)
            label_sum = ndimage.sum(batch[f"label_{channel}"][b] * mask, components, ids)
            has = labelled > 0
            result[channel].append(predicted[row][has])
            result[f"{channel}_label"].append(label_sum[has] / labelled[has])
    return {key: np.concatenate(values) if values else np.zeros(0) for key, values in result.items()}


def frontier_metrics(frontiers: dict) -> dict:
    """Accuracy, AUC and MAEs from :func:`batch_frontier_predictions` output (concatenated)."""
    return {
        "ps_accuracy": binary_accuracy(frontiers["ps"], frontiers["ps_label"]),
        "ps_auc": roc_auc(frontiers["ps"], frontiers["ps_label"]),
        "rs_mae_m": mean_absolute_error(frontiers["rs"], frontiers["rs_label"]),
        "re_mae_m": mean_absolute_error(frontiers["re"], frontiers["re_label"]),
        "frontiers": int(len(frontiers["ps"])),
    }


def evaluate(model: FrontierUNet, loader, *, device=None, frontiers: dict | None = None) -> dict:
    """Validation loss and per-frontier metrics of ``model`` over ``loader``'s batches.

    The metrics are of the raw network (no :class:`~navkit.model.Calibration`), averaged over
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
            weights.append(len(batch["inputs"]))
            parts.append(batch_frontier_predictions(output, batch, config))
    model.train(was_training)
    merged = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]} if parts else \
        {key: np.zeros(0) for key in ("ps", "ps_label", "rs", "rs_label", "re", "re_label")}
    if frontiers is not None:
        frontiers.update(merged)
    metrics = {"loss": float(np.average(losses, weights=weights)) if losses else math.nan}
    metrics.update(frontier_metrics(merged))
    return metrics


def calibration_report(frontiers: dict, calibration: Calibration) -> dict:
    """The fitted calibration with the validation reliability before and after it: per P_S
    bin (0-0.1, ..., 0.9-1), the frontiers, mean predicted P_S and observed success rate."""
    raw = np.asarray(frontiers["ps"], dtype=float)
    labels = np.asarray(frontiers["ps_label"], dtype=float) > 0.5
    report = calibration.to_dict()
    for name, scores in (("raw", raw), ("calibrated", calibration.apply(raw))):
        bins = np.minimum((scores * 10).astype(int), 9)
        report[f"reliability_{name}"] = [
            {"bin": [b / 10, (b + 1) / 10], "frontiers": int((bins == b).sum()),
             "mean_ps": float(scores[bins == b].mean()), "success_rate": float(labels[bins == b].mean())}
            for b in range(10) if (bins == b).any()]
    return report


def calibrate(model: FrontierUNet, loader, *, device=None) -> dict:
    """Fit ``model.calibration`` on ``loader``'s frontiers (Platt scaling, see
    :func:`navkit.model.fit_calibration`) and return :func:`calibration_report`."""
    frontiers: dict = {}
    evaluate(model, loader, device=device, frontiers=frontiers)  # raw P_S: evaluate ignores the calibration
    model.calibration = fit_calibration(frontiers["ps"], frontiers["ps_label"])
    return calibration_report(frontiers, model.calibration)


def calibrate_checkpoint(path, val, *, out=None, batch_size: int = 8, overwrite: bool = False,
                         device=None, skip_no_success: bool = False, symmetries: int | None = None) -> dict:
    """Fit the P_S calibration of the checkpoint at ``path`` on the dataset artifacts ``val``
    (with ``skip_no_success``, only on their samples in which a frontier leads to the goal, see
    :class:`FrontierDataset`) and write the checkpoint (everything else unchanged) to ``out``
    (default: in place). ``symmetries`` (1, 4 or 8; default: the checkpoint's) sets how many grid
    symmetries the model averages its predictions over, and the calibration is fitted on those
    averaged predictions. Returns :func:`calibration_report`."""
    path = Path(path)
    out = Path(out) if out is not None else path
    if out != path and out.exists() and not overwrite:
        raise NavkitError(f"{out} already exists; pass overwrite to replace it")
    val_paths = [Path(p) for p in ([val] if isinstance(val, (str, Path)) else val)]
    if not val_paths:
        raise NavkitError("no validation datasets given; pass the dataset artifacts to calibrate on")
    if symmetries is not None:
        symmetries = check_symmetries(symmetries)
    model, _ = load_checkpoint(path, device=device)
    if symmetries is not None:
        model.symmetries = symmetries
    val_set = FrontierDataset(val_paths, resolution=model.config.resolution, skip_no_success=skip_no_success)
    if len(val_set) == 0:
        if val_set.skipped:
            raise NavkitError(f"none of the {val_set.skipped} validation samples has a frontier that leads to the goal; "
                              "calibrate on more samples or without skip_no_success")
        raise NavkitError(f"the validation datasets hold no samples ({', '.join(map(str, val_paths))})")
    report = calibrate(model, _loader(val_set, batch_size=batch_size, workers=0, config=model.config,
                                      shuffle=False), device=device)
    report["val"] = [str(p) for p in val_paths]
    report["skip_no_success"] = bool(skip_no_success)
    report["symmetries"] = int(model.symmetries)
    payload = torch.load(path, map_location="cpu", weights_only=True)
    payload["calibration"] = model.calibration.to_dict()
    payload["symmetries"] = int(model.symmetries)
    payload.setdefault("metrics", {})["calibration"] = _json_safe(report)
    with atomic_path(out, overwrite=True) as tmp:
        torch.save(payload, tmp)
    return _json_safe(report)


# --------------------------------------------------------------------------- outputs


def _json_safe(value):
    """NaN / inf -> None so the metrics file is strict JSON."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def metrics_path(out) -> Path:
    out = Path(out)
    return out.with_name(out.stem + ".metrics.json")


def curves_path(out) -> Path:
    out = Path(out)
    return out.with_name(out.stem + ".curves.png")


def plot_curves(history: list[dict], path) -> None:
    """Loss, P_S accuracy and AUC, and R MAE against epoch, in one PNG (written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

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
    for axis in axes:
        axis.set_xlabel("epoch")
        axis.grid(alpha=0.3)
    axes[0].legend()
    axes[3].legend()
    figure.tight_layout()
    with atomic_path(path, overwrite=True) as tmp:
        figure.savefig(tmp, format="png", dpi=80)
    plt.close(figure)


# --------------------------------------------------------------------------- training


def _split(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, str]:
    """Training and validation indices when no validation set is given."""
    if n < 2:
        return np.arange(n), np.arange(n), "training samples (too few to hold any out)"
    order = np.random.default_rng(seed).permutation(n)
    n_val = max(1, int(round(VAL_FRACTION * n)))
    return np.sort(order[n_val:]), np.sort(order[:n_val]), f"held-out {n_val} of {n} training samples (seed {seed})"


def _loader(dataset, *, batch_size, workers, config, shuffle, generator=None):
    return DataLoader(dataset, batch_size=batch_size, shuffle=shuffle, num_workers=workers,
                      collate_fn=functools.partial(collate_samples, config=config), generator=generator,
                      drop_last=False)


def train(datasets, *, out, val=None, epochs: int = 6, batch_size: int = 8, lr: float = 1e-3, lr_step: int = 2,
          lr_gamma: float = 0.1, workers: int = 0, resume: bool = False, seed: int = 0,
          config: ModelConfig | None = None, progress: bool = True, overwrite: bool = False,
          device=None, augment: bool = True, init=None, skip_no_success: bool = False,
          symmetries: int = 1) -> dict:
    """Train a :class:`FrontierUNet` and write its checkpoint to ``out``.

    Parameters
    ----------
    datasets : list of paths
        Training dataset artifacts.
    out : path
        The checkpoint (``.pt``); metrics and curves are written beside it.
    val : list of paths, optional
        Validation dataset artifacts; default: a held-out 10 % of the training samples.
    epochs, batch_size, lr, lr_step, lr_gamma :
        Adam with the learning rate multiplied by ``lr_gamma`` every ``lr_step`` epochs.
    workers : int
        DataLoader worker processes (0: read in this process).
    resume : bool
        Continue the run saved at ``out`` (its model config, weights, optimizer, scheduler and
        history) up to ``epochs``; a missing ``out`` starts afresh.
    seed : int
        Seeds the initial weights, the validation split and each epoch's shuffle (seeded by
        (seed, epoch), so a resumed run sees the same order as an uninterrupted one).
    config : ModelConfig, optional
        Architecture for a new run (default ``ModelConfig()``); ignored when resuming.
    progress : bool
        Show a tqdm bar with the running loss.
    overwrite : bool
        Replace an existing ``out`` when not resuming.
    device : str or torch.device, optional
        Default: :func:`navkit.model.select_device`.
    augment : bool
        Show each training sample under a random symmetry of the grid (:class:`AugmentedDataset`:
        the 8 rotations and reflections, drawn per sample and epoch); validation never is.
        Ignored when resuming: the run continues with the setting it started with.
    init : path, optional
        Start from this checkpoint's architecture and weights (fine-tuning, say on data
        gathered along the model's own trajectories) with a fresh optimizer, schedule and
        history; ``config`` is then ignored. The checkpoint records it in ``training.init``.
    skip_no_success : bool
        Train, validate and calibrate only on samples in which some frontier leads to the goal
        (:class:`FrontierDataset`); the states where LSP asks the network. Recorded in
        ``training.skip_no_success``; a resumed run keeps the setting it started with.
    symmetries : int
        The grid symmetries (1, 4 or 8) the finished model averages its predictions over
        (:func:`navkit.model.symmetric_forward`), saved with it. The per-epoch validation is of
        the plain network; the P_S calibration after the last epoch is fitted on the averaged
        predictions, in one more validation pass when ``symmetries`` > 1. Recorded in
        ``training.symmetries``; a resumed run keeps the setting it started with.

    Returns
    -------
    dict
        ``history`` (one dict per epoch: ``epoch``, ``lr``, ``train_loss``, ``train_bce``,
        ``train_l1_rs_m``, ``train_l1_re_m``, ``val_loss``, ``val_ps_accuracy``, ``val_ps_auc``,
        ``val_rs_mae_m``, ``val_re_mae_m``, ``val_frontiers``), ``final`` (the last of them),
        ``validation`` (where validation samples came from), ``train_samples``,
        ``val_samples``, ``checkpoint``, and with ``skip_no_success`` the samples left out
        (``skipped_no_success``).
    """
    from tqdm import tqdm

    datasets = [Path(p) for p in ([datasets] if isinstance(datasets, (str, Path)) else datasets)]
    if not datasets:
        raise NavkitError("no training datasets given; pass at least one dataset artifact")
    for name, value in (("epochs", epochs), ("batch_size", batch_size), ("lr_step", lr_step)):
        if int(value) < 1:
            raise NavkitError(f"{name} must be >= 1, got {value}")
    if not lr > 0:
        raise NavkitError(f"lr must be > 0, got {lr}")
    symmetries = check_symmetries(symmetries)
    out = Path(out)
    device = select_device(device)

    previous = None
    if init is not None:
        init = Path(init)
        if resume:
            raise NavkitError("pass either --init (start a new run from a checkpoint) or --resume, not both")
        if not init.is_file():
            raise NavkitError(f"init checkpoint {init} does not exist; pass a model written by navkit train")
        if init.resolve() == out.resolve():
            raise NavkitError(f"--init {init} is also the output; write the fine-tuned model elsewhere")
    if resume and out.exists():
        model, previous = load_checkpoint(out, device=device)
        config = previous["config"]
        # Continue as the run began (checkpoints from before augmentation trained without it).
        began = previous.get("training") or {}
        augment = bool(began.get("augment", False))
        skip_no_success = bool(began.get("skip_no_success", False))
        symmetries = int(began.get("symmetries", 1))
    else:
        if out.exists() and not overwrite:
            raise NavkitError(f"{out} already exists; pass resume to continue it or overwrite to replace it")
        if init is not None:
            model, started_from = load_checkpoint(init, device=device)
            config = started_from["config"]
        else:
            config = config or ModelConfig()
            torch.manual_seed(seed)
            model = FrontierUNet(config).to(device)

    full = FrontierDataset(datasets, resolution=config.resolution, skip_no_success=skip_no_success)
    if len(full) == 0:
        if full.skipped:
            raise NavkitError(f"none of the {full.skipped} training samples has a frontier that leads to the goal; "
                              "label more trials or train without skip_no_success")
        raise NavkitError(f"the training datasets hold no samples ({', '.join(map(str, datasets))}); "
                          "label some episodes first")
    if not full.has_positive():
        raise NavkitError("no training sample has a frontier with P_S = 1, so the network cannot learn success; "
                          "label more episodes or scenes")
    if val:
        val_paths = [Path(p) for p in ([val] if isinstance(val, (str, Path)) else val)]
        train_set = full
        val_set = FrontierDataset(val_paths, resolution=config.resolution, skip_no_success=skip_no_success)
        if len(val_set) == 0:
            raise NavkitError(f"the validation datasets hold no samples ({', '.join(map(str, val_paths))})")
        validation = "validation datasets"
    else:
        val_paths = []
        train_index, val_index, validation = _split(len(full), seed)
        train_set = torch.utils.data.Subset(full, train_index.tolist())
        val_set = torch.utils.data.Subset(full, val_index.tolist())

    # Channels-last (NHWC) weights run this U-Net's CPU training step faster than NCHW (343
    # against 420 ms for a batch of 8 paper maps on 2 cores); the same arithmetic up to rounding.
    model = model.to(memory_format=torch.channels_last)
    model.symmetries = 1  # validate the plain network each epoch; the setting is applied at the end
    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    scheduler = torch.optim.lr_scheduler.StepLR(optimizer, step_size=lr_step, gamma=lr_gamma)
    history: list[dict] = []
    start_epoch = 0
    seen = [str(p) for p in datasets]
    if previous is not None:
        if previous.get("optimizer_state"):
            optimizer.load_state_dict(previous["optimizer_state"])
        if previous.get("scheduler_state"):
            scheduler.load_state_dict(previous["scheduler_state"])
        history = list((previous.get("metrics") or {}).get("history", []))
        start_epoch = int(previous.get("epoch") or 0)
        seen = list(dict.fromkeys([*(previous.get("datasets") or []), *seen]))
    training = {"epochs": int(epochs), "batch_size": int(batch_size), "lr": float(lr), "lr_step": int(lr_step),
                "lr_gamma": float(lr_gamma), "seed": int(seed), "workers": int(workers),
                "distance_loss_weight": DISTANCE_LOSS_WEIGHT, "val": [str(p) for p in val_paths],
                "validation": validation, "val_fraction": VAL_FRACTION, "augment": bool(augment),
                "skip_no_success": bool(skip_no_success), "symmetries": int(symmetries)}
    if init is not None:
        training["init"] = describe_input(init)
    elif previous is not None and (previous.get("training") or {}).get("init"):
        training["init"] = previous["training"]["init"]
    fit_set = AugmentedDataset(train_set, seed=seed) if augment else train_set
    val_loader = _loader(val_set, batch_size=batch_size, workers=workers, config=config, shuffle=False)

    calibration = None  # the P_S calibration report, once the last epoch has fitted it

    def summary():
        result = {"history": history, "final": history[-1] if history else {}, "validation": validation,
                  "train_samples": len(train_set), "val_samples": len(val_set), "checkpoint": str(out)}
        if skip_no_success:
            # Samples left out of the training and validation datasets together.
            result["skipped_no_success"] = full.skipped + (val_set.skipped if val_paths else 0)
        if calibration is not None:
            result["calibration"] = calibration
        return result

    for epoch in range(start_epoch, epochs):
        generator = torch.Generator().manual_seed(seed * 1_000_003 + epoch)
        if augment:
            fit_set.epoch = epoch
        loader = _loader(fit_set, batch_size=batch_size, workers=workers, config=config, shuffle=True,
                         generator=generator)
        model.train()
        total, count = 0.0, 0
        part_sums = {"bce": 0.0, "l1_rs_m": 0.0, "l1_re_m": 0.0}
        current_lr = optimizer.param_groups[0]["lr"]
        bar = tqdm(loader, desc=f"epoch {epoch + 1}/{epochs}", unit="batch", disable=not progress, leave=False)
        for batch in bar:
            output = model(batch["inputs"].to(device))
            loss, parts = masked_loss(output, batch["targets"].to(device), batch["masks"].to(device),
                                      distance_scale=config.distance_scale)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            n = len(batch["inputs"])
            total += float(loss.detach()) * n
            count += n
            for key in part_sums:
                part_sums[key] += parts[key] * n
            bar.set_postfix(loss=f"{total / count:.4f}")
        bar.close()
        scheduler.step()
        record = {"epoch": epoch + 1, "lr": current_lr, "train_loss": total / max(count, 1)}
        record.update({f"train_{key}": value / max(count, 1) for key, value in part_sums.items()})
        frontiers: dict = {}
        record.update({f"val_{key}": value
                       for key, value in evaluate(model, val_loader, device=device, frontiers=frontiers).items()})
        history.append(record)
        if epoch + 1 == epochs:
            # Post-hoc P_S calibration, fitted on this last validation pass's frontiers (or on
            # one more pass averaged over the symmetries the model will predict with).
            if symmetries > 1:
                model.symmetries = symmetries
                calibration = _json_safe(calibrate(model, val_loader, device=device))
            else:
                model.calibration = fit_calibration(frontiers["ps"], frontiers["ps_label"])
                calibration = _json_safe(calibration_report(frontiers, model.calibration))
        save_checkpoint(out, model, config=config, training=training, datasets=seen, metrics=summary(),
                        optimizer_state=optimizer.state_dict(), scheduler_state=scheduler.state_dict(),
                        epoch=epoch + 1, overwrite=True)
        write_json(metrics_path(out), _json_safe(summary()), overwrite=True)
        if progress:
            tqdm.write(json.dumps(_json_safe({k: round(v, 4) if isinstance(v, float) else v for k, v in record.items()})))
    if history:
        plot_curves(history, curves_path(out))
        if calibration is None:
            # A resumed run with no epoch left to train: calibrate on one validation pass.
            model.symmetries = symmetries
            calibration = _json_safe(calibrate(model, val_loader, device=device))
            save_checkpoint(out, model, config=config, training=training, datasets=seen, metrics=summary(),
                            optimizer_state=optimizer.state_dict(), scheduler_state=scheduler.state_dict(),
                            epoch=len(history), overwrite=True)
            write_json(metrics_path(out), _json_safe(summary()), overwrite=True)
    return _json_safe(summary())
