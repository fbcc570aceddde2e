"""The calibrate stage: refit a model checkpoint's P_S calibration on dataset artifacts and write
the checkpoint, everything else unchanged but the planner settings tuned for the old P_S, which
are dropped (``navkit calibrate``; docs/design.md section 4).
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from navkit.artifacts import atomic_path, check_output, check_parent, json_safe
from navkit.calibration import calibrate
from navkit.dataset import validation_dataset
from navkit.model import check_symmetries, require_checkpoint
from navkit.stages.validate import trained_on
from navkit.training import data_loader


def calibrate_checkpoint(model, val, *, out=None, batch_size: int = 8, overwrite: bool = False,
                         device=None, skip_no_success: bool = False, symmetries: int | None = None,
                         progress: bool = True) -> dict:
    """Fit the P_S calibration of the checkpoint at ``model`` on the dataset artifacts ``val``
    (with ``skip_no_success``, only on their samples in which a frontier leads to the goal, see
    :class:`~navkit.dataset.FrontierDataset`) and write the checkpoint (everything else
    unchanged but planner settings, which are dropped and listed in the report's
    ``dropped_planner_settings``) to ``out`` (default: in place; an ``out`` that exists needs ``overwrite``).
    ``symmetries`` (1, 4 or 8; default: the checkpoint's) sets how many grid symmetries the
    model averages its predictions over, and the calibration is fitted on those averaged
    predictions. Returns :func:`~navkit.calibration.calibration_report`, with ``val``,
    ``skip_no_success``, ``symmetries`` and ``trained_on`` (the datasets of ``val`` the model
    was trained on, :func:`navkit.stages.validate.trained_on`). A degenerate fit (the report's
    ``at_bound``, ``separated`` or ``constant``, :func:`~navkit.calibration.degenerate_fit_warning`) is
    written all the same: it is the best fit on ``val`` within the fit's bounds, and the report
    says what it is. ``progress`` draws a tqdm bar over the validation batches on stderr."""
    path = Path(model)
    network, info = require_checkpoint(path, "model", device=device)
    if out is not None:
        check_output(out, overwrite, suffixes=(".pt",), what="a model checkpoint",
                     inputs=(path, *([val] if isinstance(val, (str, Path)) else val)))
    else:
        check_parent(path)  # in place: before the calibration, not at its write
    out = Path(out) if out is not None else path
    val_set = validation_dataset(val, resolution=network.config.resolution, skip_no_success=skip_no_success,
                                 stage="calibrate")
    if symmetries is not None:
        network.symmetries = check_symmetries(symmetries)
    report = calibrate(network, data_loader(val_set, batch_size=batch_size, workers=0, config=network.config,
                                            shuffle=False), device=device, progress=progress,
                       desc=f"calibrate {path.name}")
    report["val"] = [os.path.abspath(p) for p in val_set.paths]
    report["trained_on"] = trained_on(info, val_set.paths, base=Path(path).parent)
    report["skip_no_success"] = bool(skip_no_success)
    report["symmetries"] = int(network.symmetries)
    payload = torch.load(path, map_location="cpu", weights_only=True)
    payload["calibration"] = network.calibration.to_dict()
    payload["symmetries"] = int(network.symmetries)
    payload.setdefault("metrics", {})["calibration"] = json_safe(report)
    # Planner settings (navkit tune) were chosen for the old calibration's P_S; they do not carry over.
    report["dropped_planner_settings"] = dict(payload.pop("planner", None) or {})
    payload.pop("planner_tuning", None)
    with atomic_path(out, overwrite=True) as tmp:
        torch.save(payload, tmp)
    return json_safe(report)
