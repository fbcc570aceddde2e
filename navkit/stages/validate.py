"""The validate stage: the validation metrics of model checkpoints on dataset artifacts, side by
side (``navkit validate``), so that a new model can be judged against the shipped one on the
same samples before any closed-loop run (docs/artifacts.md, the metrics of a model).
"""

from __future__ import annotations

from pathlib import Path

from navkit.artifacts import json_safe, names_same_file, recorded_pairs
from navkit.dataset import validation_dataset
from navkit.model import require_checkpoint, shipped_model_path
from navkit.training import data_loader, validate

#: The metrics ``navkit validate`` prints, in order, with their labels.
PRINTED = (("ps_auc", "P_S AUC"), ("ps_top1", "P_S top-1 per decision"), ("ps_auc_within", "P_S AUC within a decision"),
           ("ps_accuracy", "P_S accuracy"), ("rs_mae_m", "R_S MAE (m)"), ("re_mae_m", "R_E MAE (m)"),
           ("loss", "loss"), ("decisions", "decisions"), ("frontiers", "frontiers"))


def trained_on(info: dict, paths, base=None) -> list[str]:
    """The datasets among ``paths`` that are training datasets of the checkpoint whose
    :func:`navkit.model.load_checkpoint` info is ``info`` (its ``datasets``, absolute since
    2026-12-25, and their paths relative to the checkpoint's folder ``base``, which hold after
    the project was moved): on those the model's metrics measure how well it fits, not how well
    it generalises. Its validation datasets are not among them."""
    pairs = recorded_pairs(info.get("datasets"), (info.get("training") or {}).get("datasets_relative"))
    return [str(p) for p in paths if any(names_same_file(p, r, rel, base) for r, rel in pairs)]


def training_data_warning(model, seen) -> str:
    """The warning line of ``navkit validate`` and ``calibrate`` for datasets ``seen`` that
    ``model`` was trained on (:func:`trained_on`)."""
    names = ", ".join(seen[:4]) + (", ..." if len(seen) > 4 else "")
    return (f"{model} was trained on {len(seen)} of these datasets ({names}): its figures there measure how well it "
            "fits its training data, not how well it generalises; use held-out datasets (navkit inspect MODEL "
            "--json lists its training datasets)")


def validate_checkpoints(val, *, models=(), batch_size: int = 8, device=None, skip_no_success: bool = False,
                         progress: bool = True) -> list[dict]:
    """:func:`navkit.training.validate` of each checkpoint in ``models`` (default: the shipped
    model) on the dataset artifacts ``val``, the metrics ``navkit train`` reports for its
    validation data (of the raw network, before calibration). With ``skip_no_success`` only
    the samples in which a frontier leads to the goal count. Returns one dict a model, with
    ``model`` (its path), ``samples``, the metrics (``*_by_band`` included) and
    ``trained_on``, the datasets of ``val`` the model was trained on (:func:`trained_on`).
    ``progress`` draws a tqdm bar over each model's validation batches on stderr, labelled with
    the model's number (``[1]``, ... as ``navkit validate`` prints them) and file name."""
    from tqdm import tqdm

    models = [Path(m) for m in models] or [shipped_model_path()]
    loaded = [require_checkpoint(path, "models", device=device) for path in models]
    datasets = {}  # by resolution: models of one resolution read one dataset
    rows = []
    for number, (path, (network, info)) in enumerate(zip(models, loaded), start=1):
        resolution = network.config.resolution
        if resolution not in datasets:
            datasets[resolution] = validation_dataset(val, resolution=resolution, skip_no_success=skip_no_success)
        val_set = datasets[resolution]
        loader = data_loader(val_set, batch_size=batch_size, workers=0, config=network.config, shuffle=False)
        batches = tqdm(loader, desc=f"validate [{number}] {path.name}", unit="batch", disable=not progress)
        metrics = validate(network, batches, device=device)
        rows.append(json_safe({"model": str(path), "samples": len(val_set), **metrics,
                               "trained_on": trained_on(info, val_set.paths, base=path.parent)}))
    return rows
