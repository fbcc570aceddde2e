"""The train stage: train the frontier-property U-Net on dataset artifacts and write its
checkpoint, metrics and curves (docs/design.md section 4).

The pieces it runs (batches, augmentation, loss, validation metrics, curves) are in
:mod:`navkit.training`; the datasets are read by :class:`navkit.dataset.FrontierDataset`. Only
the first ``num_samples`` samples of a dataset count (the attribute is committed after each
sample is written).

Optimiser: Adam, learning rate x ``lr_gamma`` every ``lr_step`` epochs, on the loss of
:func:`navkit.training.masked_loss`.

Validation, after every epoch (:func:`navkit.training.validate`), on the ``val`` datasets or,
without them, on a held-out 10 % of the training samples (drawn with ``seed``; at least one;
when there is a single sample it validates on that sample and says so in the metrics).

Calibration. The last epoch's validation pass also calibrates the P_S of its frontiers by Platt
scaling (:func:`navkit.calibration.fit_calibration`); the two numbers go into the checkpoint,
which :func:`navkit.model_inputs.predict_frontiers` applies, and the metrics record the
reliability table before and after (:func:`navkit.calibration.calibration_report`). The
calibrate stage (:mod:`navkit.stages.calibrate`) does the same for an existing checkpoint.

Outputs beside the checkpoint ``out``: ``<stem>.metrics.json`` (the per-epoch history,
:func:`metrics_path`) and ``<stem>.curves.png`` (loss, accuracy, AUC and MAE against epoch,
:func:`curves_path`).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import torch

from navkit.artifacts import (check_parent, check_suffix, describe_input, first_repeated, json_safe, names_same_file,
                              recorded_pairs, relative_record, write_json)
from navkit.calibration import calibrate, calibration_report, fit_calibration
from navkit.dataset import FrontierDataset, validation_dataset
from navkit.errors import NavkitError
from navkit.model import (
    FrontierUNet,
    ModelConfig,
    check_symmetries,
    load_checkpoint,
    non_finite_tensors,
    require_checkpoint,
    save_checkpoint,
    select_device,
)
from navkit.training import (
    DISTANCE_LOSS_WEIGHT,
    VAL_FRACTION,
    AugmentedDataset,
    data_loader,
    holdout_split,
    masked_loss,
    plot_curves,
    validate,
    window_areas,
)


def changed_on_resume(previous: dict, *, datasets, val, base=None, **settings) -> list[str]:
    """What a resumed run would change of the run saved in ``previous`` (a checkpoint's info):
    its training or validation datasets, or a setting that shapes its batches or steps (a
    changed learning rate would be recorded while the saved optimizer kept the old one).
    Datasets match from any working directory, and, through the paths the checkpoint records
    relative to its folder ``base``, after the project was moved whole."""
    began = previous.get("training") or {}
    changed = [f"{name} {began[name]} (now {value})" for name, value in settings.items()
               if name in began and float(began[name]) != float(value)]

    def same(now, recorded, relative):
        now = [now] if isinstance(now, (str, Path)) else list(now)
        pairs = recorded_pairs(recorded, relative)
        return len(now) == len(pairs) and all(names_same_file(n, r, rel, base) for n, (r, rel) in zip(now, pairs))

    if previous.get("datasets") and not same(datasets, previous["datasets"], began.get("datasets_relative")):
        changed.append(f"the training datasets {', '.join(map(str, previous['datasets']))} (now other ones)")
    if "val" in began and not same(val, began["val"], began.get("val_relative")):
        changed.append(f"the validation datasets {', '.join(map(str, began['val'])) or '(none: a held-out part)'} "
                       "(now other ones)")
    return changed


def train(datasets, *, out, val=None, epochs: int = 6, batch_size: int = 8, lr: float = 1e-3, lr_step: int = 2,
          lr_gamma: float = 0.1, workers: int = 0, resume: bool = False, seed: int = 0,
          config: ModelConfig | None = None, progress: bool = True, overwrite: bool = False,
          device=None, augment: bool = True, init=None, skip_no_success: bool = False,
          symmetries: int = 1, threads: int | None = None, rank_weight: float = 0.0) -> dict:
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
        (seed, epoch), so a resumed run sees the same order as an uninterrupted one) into
        batches of similar frontier-window size (:class:`~navkit.training.SizeGroupedBatches`).
    config : ModelConfig, optional
        Architecture for a new run (default ``ModelConfig()``); ignored when resuming.
    progress : bool
        Show a tqdm bar with the running loss.
    overwrite : bool
        Replace an existing ``out`` when not resuming.
    device : str or torch.device, optional
        Default: :func:`navkit.model.select_device`.
    augment : bool
        Show each training sample under a random symmetry of the grid (:class:`~navkit.training.AugmentedDataset`:
        the 8 rotations and reflections, drawn per sample and epoch); validation never is.
        Ignored when resuming: the run continues with the setting it started with.
    init : path, optional
        Start from this checkpoint's architecture and weights (fine-tuning, say on data
        gathered along the model's own trajectories) with a fresh optimizer, schedule and
        history; ``config`` is then ignored. The checkpoint records it in ``training.init``.
    skip_no_success : bool
        Train, validate and calibrate only on samples in which some frontier leads to the goal
        (:class:`~navkit.dataset.FrontierDataset`); the states where LSP asks the network. Recorded in
        ``training.skip_no_success``; a resumed run keeps the setting it started with.
    rank_weight : float
        Weight of the listwise ranking term of P_S (:func:`~navkit.training.rank_loss`: the
        frontier that leads to the goal above the others of its map); 0, the paper's loss, leaves
        it out. Recorded in ``training.rank_weight``; a resumed run keeps the weight it began with.
    symmetries : int
        The grid symmetries (1, 4 or 8) the finished model averages its predictions over
        (:func:`navkit.model.symmetric_forward`), saved with it. The per-epoch validation is of
        the plain network; the P_S calibration after the last epoch is fitted on the averaged
        predictions, in one more validation pass when ``symmetries`` > 1. Recorded in
        ``training.symmetries``; a resumed run keeps the setting it started with.
    threads : int, optional
        Torch CPU threads (``torch.set_num_threads``; default: torch's choice).

    Raises
    ------
    NavkitError
        ``out`` exists and neither ``resume`` nor ``overwrite`` is set; ``init`` is not a
        checkpoint, is ``out`` itself, or comes with ``resume``; the datasets hold no usable samples.

    Returns
    -------
    dict
        ``history`` (one dict per epoch: ``epoch``, ``lr``, ``train_loss``, ``train_bce``,
        ``train_l1_rs_m``, ``train_l1_re_m``, ``val_loss``, ``val_ps_accuracy``, ``val_ps_auc``, ``val_ps_top1``,
        ``val_ps_auc_within``, ``val_decisions``,
        ``val_rs_mae_m``, ``val_re_mae_m``, ``val_rs_mae_by_band``, ``val_re_mae_by_band``
        (:func:`~navkit.training.band_errors`), ``val_frontiers``), ``final`` (the last of them),
        ``validation`` (where validation samples came from), ``train_samples``,
        ``val_samples``, ``checkpoint``, with ``skip_no_success`` the samples left out
        (``skipped_no_success``), and the ``val`` datasets that are also training ones, when
        some are (``val_trained_on``). A training dataset given twice is refused.
    """
    from tqdm import tqdm

    datasets = [Path(p) for p in ([datasets] if isinstance(datasets, (str, Path)) else datasets)]
    if not datasets:
        raise NavkitError("no training datasets given; pass at least one dataset artifact")
    twice = first_repeated(datasets)
    if twice is not None:  # its samples would count twice, and a holdout could hold copies of training ones
        raise NavkitError(f"{twice} is given twice; give each training dataset once")
    val_given = [val] if isinstance(val, (str, Path)) else list(val or [])
    trained = {p.resolve() for p in datasets}
    # Validation and calibration measured on training samples: said (``val_trained_on``), not
    # refused, as validate and calibrate say it (a test of overfitting does it on purpose).
    val_trained_on = [str(p) for p in val_given if Path(p).resolve() in trained]
    for name, value in (("epochs", epochs), ("batch_size", batch_size), ("lr_step", lr_step)):
        if int(value) < 1:
            raise NavkitError(f"{name} must be >= 1, got {value}")
    if not lr > 0:
        raise NavkitError(f"lr must be > 0, got {lr}")
    symmetries = check_symmetries(symmetries)
    given, out = out, Path(out)
    check_suffix(out, (".pt",), "a model checkpoint")  # (an existing one may be resumed: no check_output)
    check_parent(out)  # before the first epoch, not at its checkpoint
    device = select_device(device)

    previous = started = None
    if init is not None:
        init = Path(init)
        if not init.is_file():
            raise NavkitError(f"init checkpoint {init} does not exist; pass a model written by navkit train")
        started = require_checkpoint(init, "init", device=device)
    if out.exists() and not (overwrite or resume):
        raise NavkitError(f"{given} already exists; pass {{resume}} to continue it or {{overwrite}} to replace it",
                          flags=["resume", "overwrite"])
    if init is not None:
        if resume:
            raise NavkitError("pass either {init} (start a new run from a checkpoint) or {resume}, not both",
                              options=["init"], flags=["resume"])
        if init.resolve() == out.resolve():
            raise NavkitError(f"{{init}} {init} is also the output; write the fine-tuned model elsewhere",
                              options=["init"])
    if threads is not None:
        torch.set_num_threads(threads)
    if resume and out.exists():
        model, previous = load_checkpoint(out, device=device)
        # More epochs change the estimates that settings tuned on the checkpoint (navkit tune) were chosen for.
        model.planner_settings, model.planner_tuning = {}, None
        config = previous["config"]
        # Continue as the run began (checkpoints from before augmentation trained without it).
        began = previous.get("training") or {}
        augment = bool(began.get("augment", False))
        skip_no_success = bool(began.get("skip_no_success", False))
        symmetries = int(began.get("symmetries", 1))
        rank_weight = float(began.get("rank_weight", 0.0))
    else:
        if init is not None:
            model, started_from = started
            config = started_from["config"]
            # Settings tuned for the old weights' estimates (navkit tune) do not carry over.
            model.planner_settings, model.planner_tuning = {}, None
        else:
            config = config or ModelConfig()
            torch.manual_seed(seed)
            model = FrontierUNet(config).to(device)

    if previous is not None:
        changed = changed_on_resume(previous, datasets=datasets, val=val or [], base=Path(out).parent,
                                    batch_size=batch_size, lr=lr, lr_step=lr_step, lr_gamma=lr_gamma, seed=seed)
        if changed:
            raise NavkitError(f"{given} began with {'; '.join(changed)}; a resumed run keeps what it began with: "
                              "pass the same, or {overwrite} to start over (or {init} it with another output to "
                              "fine-tune it)", options=["init"], flags=["overwrite"])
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
        train_set = full
        val_set = validation_dataset(val, resolution=config.resolution, skip_no_success=skip_no_success,
                                     stage="train")
        val_paths = val_set.paths
        validation = "validation datasets"
    else:
        val_paths = []
        train_index, val_index, validation = holdout_split(len(full), seed)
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
    seen = [os.path.abspath(p) for p in datasets]  # absolute: resumes and leak warnings hold from any directory
    if previous is not None:
        if previous.get("optimizer_state"):
            optimizer.load_state_dict(previous["optimizer_state"])
        if previous.get("scheduler_state"):
            scheduler.load_state_dict(previous["scheduler_state"])
        history = list((previous.get("metrics") or {}).get("history", []))
        start_epoch = int(previous.get("epoch") or 0)
        # The resume was refused unless these are the run's datasets, however spelled: each
        # once, as this run names them (from here, after a move of the project too).
    training = {"epochs": int(epochs), "batch_size": int(batch_size), "lr": float(lr), "lr_step": int(lr_step),
                "lr_gamma": float(lr_gamma), "seed": int(seed), "workers": int(workers),
                "distance_loss_weight": DISTANCE_LOSS_WEIGHT, "val": [os.path.abspath(p) for p in val_paths],
                "validation": validation, "val_fraction": VAL_FRACTION, "augment": bool(augment),
                "skip_no_success": bool(skip_no_success), "symmetries": int(symmetries), "device": str(device),
                "rank_weight": float(rank_weight),
                # Beside the absolute paths, relative to the checkpoint's folder: a project moved
                # whole (or mounted elsewhere) still resumes.
                "datasets_relative": [relative_record(p, Path(out).parent) for p in seen],
                "val_relative": [relative_record(p, Path(out).parent) for p in val_paths]}
    if init is not None:
        training["init"] = describe_input(init)
    elif previous is not None and (previous.get("training") or {}).get("init"):
        training["init"] = previous["training"]["init"]
    fit_set = AugmentedDataset(train_set, seed=seed) if augment else train_set
    areas = window_areas(train_set, config)
    val_loader = data_loader(val_set, batch_size=batch_size, workers=workers, config=config, shuffle=False)

    calibration = None  # the P_S calibration report, once the last epoch has fitted it

    def summary():
        result = {"history": history, "final": history[-1] if history else {}, "validation": validation,
                  "train_samples": len(train_set), "val_samples": len(val_set), "checkpoint": str(out)}
        if skip_no_success:
            # Samples left out of the training and validation datasets together.
            result["skipped_no_success"] = full.skipped + (val_set.skipped if val_paths else 0)
        if calibration is not None:
            result["calibration"] = calibration
        if val_trained_on:
            result["val_trained_on"] = val_trained_on
        return result

    def diverged(what: str, epoch: int, lr_now: float) -> NavkitError:
        """The error that stops a diverging run before it saves epoch ``epoch + 1``."""
        kept = f"{out} keeps epoch {epoch}" if epoch else "nothing was saved"
        return NavkitError(f"{what} (learning rate {lr_now:g}): the network diverged ({kept}); train again into a "
                           "new output with a lower --lr")

    for epoch in range(start_epoch, epochs):
        generator = torch.Generator().manual_seed(seed * 1_000_003 + epoch)
        if augment:
            fit_set.epoch = epoch
        loader = data_loader(fit_set, batch_size=batch_size, workers=workers, config=config, shuffle=True,
                             generator=generator, areas=areas)
        model.train()
        total, count = 0.0, 0
        part_sums = {"bce": 0.0, "l1_rs_m": 0.0, "l1_re_m": 0.0, **({"rank": 0.0} if rank_weight else {})}
        current_lr = optimizer.param_groups[0]["lr"]
        bar = tqdm(loader, desc=f"epoch {epoch + 1}/{epochs}", unit="batch", disable=not progress, leave=False)
        for batch in bar:
            output = model(batch["inputs"].to(device))
            loss, parts = masked_loss(output, batch["targets"].to(device), batch["masks"].to(device),
                                      distance_scale=config.distance_scale, rank_weight=rank_weight)
            if not torch.isfinite(loss):  # one NaN step turns every weight NaN; stop before it is saved
                raise diverged(f"the training loss became {float(loss.detach())} in epoch {epoch + 1}", epoch,
                               current_lr)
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
                       for key, value in validate(model, val_loader, device=device, frontiers=frontiers).items()})
        if non_finite_tensors(model) or (len(val_set) and not math.isfinite(record.get("val_loss", 0.0))):
            # The last step of the epoch diverged, or its weights overflow the network: not saved.
            raise diverged(f"the validation loss after epoch {epoch + 1} is {record.get('val_loss')}", epoch,
                           current_lr)
        history.append(record)
        if epoch + 1 == epochs:
            # Post-hoc P_S calibration, fitted on this last validation pass's frontiers (or on
            # one more pass averaged over the symmetries the model will predict with).
            if symmetries > 1:
                model.symmetries = symmetries
                calibration = json_safe(calibrate(model, val_loader, device=device))
            else:
                model.calibration = fit_calibration(frontiers["ps"], frontiers["ps_label"])
                calibration = json_safe(calibration_report(frontiers, model.calibration))
        save_checkpoint(out, model, config=config, training=training, datasets=seen, metrics=summary(),
                        optimizer_state=optimizer.state_dict(), scheduler_state=scheduler.state_dict(),
                        epoch=epoch + 1, overwrite=True)
        write_json(metrics_path(out), json_safe(summary()), overwrite=True)
        if progress:
            tqdm.write(json.dumps(json_safe({k: round(v, 4) if isinstance(v, float) else v for k, v in record.items()})))
    if history:
        plot_curves(history, curves_path(out))
        if calibration is None:
            # A resumed run with no epoch left to train: calibrate on one validation pass.
            model.symmetries = symmetries
            calibration = json_safe(calibrate(model, val_loader, device=device))
            save_checkpoint(out, model, config=config, training=training, datasets=seen, metrics=summary(),
                            optimizer_state=optimizer.state_dict(), scheduler_state=scheduler.state_dict(),
                            epoch=len(history), overwrite=True)
            write_json(metrics_path(out), json_safe(summary()), overwrite=True)
    return json_safe(summary())


def metrics_path(out) -> Path:
    out = Path(out)
    return out.with_name(out.stem + ".metrics.json")


def curves_path(out) -> Path:
    out = Path(out)
    return out.with_name(out.stem + ".curves.png")
