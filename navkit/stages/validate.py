"""The validate stage: the validation metrics of model checkpoints on dataset artifacts, side by
side (``navkit validate``), so that a new model can be judged against the shipped one on the
same samples before any closed-loop run (docs/artifacts.md, the metrics of a model).
"""

from __future__ import annotations

from pathlib import Path

from navkit.dataset import validation_dataset
from navkit.model import require_checkpoint, shipped_model_path
from navkit.training import data_loader, json_safe, validate

#: The metrics ``navkit validate`` prints, in order, with their labels.
PRINTED = (("ps_auc", "P_S AUC"), ("ps_top1", "P_S top-1 per decision"), ("ps_auc_within", "P_S AUC within a decision"),
           ("ps_accuracy", "P_S accuracy"), ("rs_mae_m", "R_S MAE (m)"), ("re_mae_m", "R_E MAE (m)"),
           ("loss", "loss"), ("decisions", "decisions"), ("frontiers", "frontiers"))


def validate_checkpoints(val, *, models=(), batch_size: int = 8, device=None, skip_no_success: bool = False) -> list[dict]:
    """:func:`navkit.training.validate` of each checkpoint in ``models`` (default: the shipped
    model) on the dataset artifacts ``val``, the metrics ``navkit train`` reports for its
    validation data (of the raw network, before calibration). With ``skip_no_success`` only
    the samples in which a frontier leads to the goal count. Returns one dict a model, with
    ``model`` (its path), ``samples`` and the metrics (``*_by_band`` included)."""
    models = [Path(m) for m in models] or [shipped_model_path()]
    networks = [require_checkpoint(path, "models", device=device)[0] for path in models]
    datasets = {}  # by resolution: models of one resolution read one dataset
    rows = []
    for path, network in zip(models, networks):
        resolution = network.config.resolution
        if resolution not in datasets:
            datasets[resolution] = validation_dataset(val, resolution=resolution, skip_no_success=skip_no_success)
        val_set = datasets[resolution]
        metrics = validate(network, data_loader(val_set, batch_size=batch_size, workers=0, config=network.config,
                                                shuffle=False), device=device)
        rows.append(json_safe({"model": str(path), "samples": len(val_set), **metrics}))
    return rows
