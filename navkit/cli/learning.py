"""Commands over learning: label, train, validate, calibrate and tune, one stage call each."""

import click

from navkit.cli.options import (FiniteFloat, SettingList, check_model, output_opt, overwrite_opt, run_stage, seed_opt,
                                workers_opt)
from navkit.geometry import AGENT
from navkit.metrics import MAX_STEPS


@click.command("label")
@click.argument("scene_dir", type=click.Path(exists=True, file_okay=False))
@click.option("--trials", type=click.IntRange(min=1), default=10, show_default=True,
              help="Trials (random start/goal pairs); raise it to extend a dataset.")
@click.option("--save-prob", type=FiniteFloat(0.0, 1.0, min_open=True), default=0.2, show_default=True,
              help="Probability that a step becomes a training sample.")
@click.option("--map", "map_kind", type=click.Choice(["built", "oracle"]), default="built", show_default=True,
              help="Map the trials with the built or the oracle mapper.")
@click.option("--max-steps", type=click.IntRange(min=1), default=MAX_STEPS, show_default=True, help="Steps per trial.")
@click.option("--planner", type=click.Choice(["optimistic", "lsp"]), default="optimistic", show_default=True,
              help="Planner that drives the trials; lsp (with --model, default the shipped model) labels the "
                   "states LSP itself reaches.")
@click.option("--model", type=click.Path(exists=True, dir_okay=False), default=None, callback=check_model,
              help="Checkpoint of the lsp planner that drives the trials (with its tuned settings, as eval runs it). "
                   "[default: the model shipped with navkit]")
@seed_opt
@workers_opt
@output_opt("Dataset (.zarr, or .h5 for HDF5); resumed or extended when it exists.")
@overwrite_opt
def label_command(scene_dir, trials, save_prob, map_kind, max_steps, planner, model, seed, workers, output, overwrite):
    """Generate training data: frontier labels P_S, R_S, R_E along optimistic (or LSP) trials.

    \b
    Example:
      navkit label scenes/gen-apartment-0000 --trials 50 -o data/apt0.zarr --workers 2
      navkit label scenes/gen-apartment-0000 --trials 10 --planner lsp --model model.pt --seed 1 -o data/apt0-lsp.zarr
    """
    from navkit.stages.label import LabelOptions, label_scene

    options = LabelOptions(trials=trials, save_prob=save_prob, seed=seed, map=map_kind, max_steps=max_steps,
                           planner=planner, model=model)
    result = run_stage(label_scene, scene_dir, output, options, workers=workers, overwrite=overwrite)
    from navkit.errors import counted

    click.echo(f"{output}: {counted(result['samples'], 'sample')} after {counted(result['trials_done'], 'trial')} "
               f"({result['new_samples']} new)")
    if result["trials_done"] > trials:
        click.echo(f"navkit: warning: {output} already held {counted(result['trials_done'], 'trial')}, more than the "
                   f"{trials} asked for; they are all kept (label into another output, or pass --overwrite, for "
                   "fewer)", err=True)


@click.command("train")
@click.argument("datasets", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("--val", "val", multiple=True, type=click.Path(exists=True),
              help="Validation dataset; repeat it for each (after `--val val/*.zarr` the shell's second and "
                   "later matches become training datasets).")
@click.option("--epochs", type=click.IntRange(min=1), default=6, show_default=True,
              help="Passes over the training samples (the learning rate drops x0.1 every 2).")
@click.option("--batch-size", type=click.IntRange(min=1), default=8, show_default=True,
              help="Samples per optimizer step.")
@click.option("--lr", type=FiniteFloat(min=0.0, min_open=True), default=1e-3, show_default=True,
              help="Adam's initial learning rate.")
@click.option("--resume", is_flag=True, help="Continue the run saved in the output checkpoint.")
@click.option("--init", "init", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Start from this checkpoint's weights (fine-tune) with a fresh optimizer and schedule.")
@click.option("--threads", type=click.IntRange(min=1), default=None,
              help="Torch CPU threads (default: torch's choice; 1 when the cores are shared).")
@seed_opt
@click.option("--workers", type=click.IntRange(min=0), default=0, show_default=True,
              help="DataLoader worker processes (0: samples are read in this process).")
@click.option("--augment/--no-augment", default=True, show_default=True,
              help="Show each training sample under a random rotation / reflection of the grid.")
@click.option("--skip-no-success", is_flag=True,
              help="Leave out samples in which no frontier leads to the goal (it is already in known space, "
                   "where LSP never asks the network).")
@click.option("--symmetries", type=click.Choice(["1", "4", "8"]), default="1", show_default=True,
              help="Grid symmetries (rotations / reflections) the model averages each prediction over, "
                   "saved with it (8: 8 forward passes a step); the calibration is fitted on the averaged predictions.")
@click.option("--device", default="auto", show_default=True, metavar="DEVICE",
              help="Torch device to train on: auto (a CUDA GPU when torch sees one, else the CPU), cpu, cuda or cuda:N.")
@click.option("--depth", type=click.IntRange(min=0), default=None,
              help="U-Net levels of a new model [default: 3]; each one more doubles the view "
                   "(about 10 m at 3, 21 m at 4) for about 40 % more time.")
@click.option("--width", type=click.IntRange(min=1), default=None,
              help="Channels of a new model's first level, doubled at each level below [default: 16].")
@click.option("--rank-weight", type=FiniteFloat(min=0.0), default=0.0, show_default=True,
              help="Weight of a ranking term of P_S: per sample, -log of the softmax mass on the frontier "
                   "cells that lead to the goal, so that they rank above the others of the same map "
                   "(0: the paper's loss).")
@output_opt("Model checkpoint (.pt).")
@overwrite_opt
def train_command(datasets, val, epochs, batch_size, lr, resume, init, threads, seed, workers, augment,
                  skip_no_success, symmetries, device, depth, width, rank_weight, output, overwrite):
    """Train the frontier-property U-Net on label datasets.

    Loss BCE(P_S) + 0.01 L1(R_S, R_E) on labelled frontier cells; Adam, lr x0.1 every 2 epochs.

    \b
    Example:
      navkit train data/*.zarr --val data/val.zarr -o model.pt
      navkit train data/*.zarr data-lsp/*.zarr --val data/val.zarr --init model.pt --epochs 1 --lr 1e-4 -o model-r1.pt
    """
    from navkit.model import ModelConfig
    from navkit.stages.train import train

    config = None
    if depth is not None or width is not None:
        if init or resume:
            raise click.UsageError("--depth and --width shape a new model; a fine-tuned (--init) or resumed "
                                   "(--resume) one keeps its checkpoint's architecture, so leave them out")
        defaults = ModelConfig()
        config = ModelConfig(depth=defaults.depth if depth is None else depth,
                             base_channels=defaults.base_channels if width is None else width)
    metrics = run_stage(train, list(datasets), out=output, val=list(val) or None, epochs=epochs,
                        batch_size=batch_size, lr=lr, workers=workers, resume=resume, seed=seed, overwrite=overwrite,
                        augment=augment, init=init, skip_no_success=skip_no_success, symmetries=int(symmetries),
                        threads=threads, device=device, config=config, rank_weight=rank_weight)
    click.echo(f"wrote {output}")
    if (metrics or {}).get("skipped_no_success") is not None:
        click.echo(f"left out {metrics['skipped_no_success']} samples in which no frontier leads to the goal")
    final = (metrics or {}).get("final") or {}
    shown = {k: v for k, v in final.items() if isinstance(v, float)}
    if shown:
        # Three significant digits: a learning rate of 3e-4 is not "0.000".
        click.echo(", ".join(f"{k} {v:.3g}" for k, v in shown.items()))
    from navkit.calibration import degenerate_fit_warning

    # The calibration fitted after the last epoch (with --val), flagged as navkit calibrate flags it.
    degenerate = degenerate_fit_warning((metrics or {}).get("calibration") or {})
    if degenerate:
        click.echo(f"navkit: warning: {degenerate}", err=True)
    shared = (metrics or {}).get("val_trained_on") or []
    if shared:
        from navkit.errors import counted

        click.echo(f"navkit: warning: {counted(len(shared), 'validation dataset')} ({', '.join(shared[:3])}"
                   f"{', ...' if len(shared) > 3 else ''}) also in training: the validation figures and the P_S "
                   "calibration are measured on samples the model trained on; validate on other datasets", err=True)


#: Below this many validation frontiers, calibrate warns that the fit is uncertain: the
#: reliability table it prints has 10 bins, so fewer leave about 10 frontiers a bin.
FEW_CALIBRATION_FRONTIERS = 100


@click.command("validate")
@click.argument("val", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("--model", "models", multiple=True, type=click.Path(exists=True, dir_okay=False),
              callback=check_model,
              help="Checkpoint to validate; repeat it to compare models (default: the shipped model).")
@click.option("--skip-no-success", is_flag=True,
              help="Leave out samples in which no frontier leads to the goal (as train and calibrate do with it).")
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as JSON (with the per-band errors).")
def validate_command(val, models, skip_no_success, as_json):
    """Validation metrics of models on datasets VAL, side by side.

    The metrics navkit train reports for its validation data, of the raw network: P_S AUC
    over all frontiers, and within each decision (top-1: whether the frontier of highest P_S
    leads to the goal), R_S and R_E errors. Compare a new model with the shipped one on the same
    samples before running episodes.

    \b
    Example:
      navkit validate data/val/*.zarr                                  # the shipped model
      navkit validate data/val/*.zarr --model model.pt --model old.pt  # two models side by side
    """
    from navkit.artifacts import strict_json
    from navkit.stages.validate import PRINTED, training_data_warning, validate_checkpoints

    rows = run_stage(validate_checkpoints, list(val), models=list(models), skip_no_success=skip_no_success)
    for row in rows:
        if row["trained_on"]:
            click.echo(f"navkit: warning: {training_data_warning(row['model'], row['trained_on'])}", err=True)
    if as_json:
        click.echo(strict_json(rows, indent=2))
        return
    click.echo(f"validation on {len(val)} dataset(s), {rows[0]['samples']} samples")
    width = max(len(label) for _, label in PRINTED)
    names = [f"[{i + 1}]" for i in range(len(rows))]
    for name, row in zip(names, rows):
        click.echo(f"  {name} {row['model']}")
    click.echo(f"  {'':{width}s}" + "".join(f"{name:>10s}" for name in names))
    for key, label in PRINTED:
        values = [row.get(key) for row in rows]
        cells = "".join(f"{'-':>10s}" if v is None else (f"{v:>10d}" if isinstance(v, int) else f"{v:>10.3f}")
                        for v in values)
        click.echo(f"  {label:{width}s}{cells}")


@click.command("calibrate")
@click.argument("model", type=click.Path(exists=True, dir_okay=False), callback=check_model)
@click.argument("val", nargs=-1, required=True, type=click.Path(exists=True))
@output_opt("Calibrated checkpoint to write; without it, --overwrite rewrites MODEL in place.", required=False)
@click.option("--skip-no-success", is_flag=True,
              help="Leave out samples in which no frontier leads to the goal (it is already in known space, "
                   "where LSP never asks the network).")
@click.option("--symmetries", type=click.Choice(["1", "4", "8"]), default=None,
              help="Grid symmetries (rotations / reflections) the model averages each prediction over, "
                   "saved with it (default: the model's own setting); the calibration is fitted on the averaged predictions.")
@overwrite_opt
def calibrate_command(model, val, output, skip_no_success, symmetries, overwrite):
    """Fit a model's P_S calibration (Platt scaling) on validation datasets VAL.

    Fit on held-out data, not the training data. navkit train does this after its last epoch; use this for a checkpoint trained without it
    or to refit on other data. The reliability table before and after is printed.

    MODEL is left as it is unless --overwrite (without -o) asks to rewrite it in place.

    \b
    Example:
      navkit calibrate model.pt data/val/*.zarr -o model-cal.pt
      navkit calibrate model.pt data/val/*.zarr --overwrite
    """
    from navkit.stages.calibrate import calibrate_checkpoint

    # The command's own rule, not the library's: in Python ``out=None`` means in place, but
    # MODEL, an input, is rewritten only when --overwrite asks for it.
    if output is None and not overwrite:
        raise click.BadParameter(f"give the calibrated checkpoint to write (-o calibrated.pt), or pass --overwrite "
                                 f"to rewrite {model} in place", param_hint="'-o'")
    report = run_stage(calibrate_checkpoint, model, list(val), out=output, overwrite=overwrite,
                       skip_no_success=skip_no_success, symmetries=None if symmetries is None else int(symmetries))
    if report["trained_on"]:
        from navkit.stages.validate import training_data_warning

        click.echo(f"navkit: warning: {training_data_warning(model, report['trained_on'])}", err=True)
    if report["frontiers"] < FEW_CALIBRATION_FRONTIERS:
        click.echo(f"navkit: warning: the calibration was fitted on {report['frontiers']} frontiers, fewer than "
                   f"{FEW_CALIBRATION_FRONTIERS}; its two parameters are uncertain, calibrate on more validation "
                   "data (navkit label more trials)", err=True)
    from navkit.calibration import degenerate_fit_warning

    # Written all the same (the best fit within the bounds); MODEL is kept as it was unless rewritten in place.
    degenerate = degenerate_fit_warning(report, keep=model if output is not None else None)
    if degenerate:
        click.echo(f"navkit: warning: {degenerate}", err=True)
    if report.get("nll_before") is None:
        # fit_calibration needs two positive and two negative frontiers; with fewer it keeps the identity.
        click.echo(f"wrote {output or model}: {report['frontiers']} frontiers hold too few successes or failures "
                   "to fit; P_S is left uncalibrated")
    else:
        click.echo(f"wrote {output or model}: P_S' = sigmoid({report['scale']:.3f} logit(P_S) + {report['bias']:.3f}) "
                   f"fitted on {report['frontiers']} frontiers; NLL {report['nll_before']:.4f} -> "
                   f"{report['nll_after']:.4f}")
    if report.get("dropped_planner_settings"):
        dropped = ", ".join(f"{key} {value:g}" for key, value in report["dropped_planner_settings"].items())
        click.echo(f"navkit: warning: dropped the planner settings tuned for the old P_S ({dropped}); "
                   "retune them with navkit tune", err=True)
    for name in ("raw", "calibrated"):
        click.echo(f"  {name}: P_S bin, frontiers, mean P_S, observed success rate")
        for row in report[f"reliability_{name}"]:
            click.echo(f"    {row['bin'][0]:.1f}-{row['bin'][1]:.1f} {row['frontiers']:7d}  {row['mean_ps']:.3f}  "
                       f"{row['success_rate']:.3f}")


@click.command("tune")
@click.argument("model", type=click.Path(exists=True, dir_okay=False), callback=check_model)
@click.option("--scenes-dir", type=click.Path(exists=True, file_okay=False), required=True,
              help="Folder holding the scene directories the episodes name.")
@click.option("--episodes", "episodes_path", type=click.Path(exists=True, dir_okay=False), required=True,
              help="Validation episodes (Habitat PointNav-v1), not the test split the model is reported on.")
@click.option("--ps-bias", type=SettingList(), default="0,1,2,3,4", show_default=True, metavar="LIST",
              help="P_S logit shifts to try (eval --ps-bias), comma-separated; 'none' for none.")
@click.option("--max-re", type=SettingList(0.0), default="none", show_default=True, metavar="LIST",
              help="R_E caps in metres to try (eval --max-re).")
@click.option("--max-detour", type=SettingList(0.0), default="none", show_default=True, metavar="LIST",
              help="Detour bounds to try (eval --max-detour).")
@click.option("--fallback-after", type=SettingList(1.0), default="none", show_default=True, metavar="LIST",
              help="Travel budgets to try (eval --fallback-after).")
@click.option("--replan-every", type=SettingList(1.0, whole=True), default="none", show_default=True, metavar="LIST",
              help="Steps per decision to try (eval --replan-every).")
@click.option("--oracle-map", is_flag=True, help="Tune with the oracle map (the paper's *) instead of the built one.")
@click.option("--limit", type=click.IntRange(min=1), default=None, help="Use only the first K episodes.")
@click.option("--max-steps", type=click.IntRange(min=1), default=MAX_STEPS, show_default=True, help="Step limit.")
@click.option("--turn-angle", type=FiniteFloat(min=0.0, max=180.0, min_open=True), default=AGENT.turn_angle_deg,
              show_default=True, metavar="DEG",
              help="Degrees per turn in the candidates' runs (eval --turn-angle): tune at the angle you will evaluate at.")
@click.option("--work", type=click.Path(file_okay=False), default=None,
              help="Folder for the candidates' eval runs (reruns resume them). [default: OUTPUT with suffix .tune]")
@workers_opt
@output_opt("Tuned checkpoint to write (MODEL itself only with --overwrite).")
@overwrite_opt
def tune_command(model, scenes_dir, episodes_path, ps_bias, max_re, max_detour, fallback_after, replan_every,
                 oracle_map, limit,
                 max_steps, turn_angle, work, workers, output, overwrite):
    """Choose MODEL's LSP planner settings by SPL on validation episodes, and write them into it.

    Every combination of the listed values is one navkit eval --planner lsp run; the one with the
    highest mean SPL is stored in the checkpoint, which eval --planner lsp and plan then use
    unless told otherwise (eval --ps-bias none and the like). The table of candidates is printed
    and kept in the checkpoint (navkit inspect OUTPUT). Training or recalibrating the model drops
    the settings.

    \b
    Example:
      navkit tune model.pt --scenes-dir scenes --episodes val.json.gz --oracle-map \\
          --ps-bias 0,2,3,4 --max-re none,20 -o model-tuned.pt --workers 2
    """
    from navkit.stages.tune import candidates, describe, format_tuning, tune_checkpoint

    grid = {"ps_bias": ps_bias, "max_re": max_re, "max_detour": max_detour, "fallback_after": fallback_after,
            "replan_every": replan_every}
    from navkit.errors import counted

    run_stage(candidates, grid)  # a bad value is refused before any run
    record = run_stage(tune_checkpoint, model, scenes_dir=scenes_dir, episodes=episodes_path, output=output, grid=grid,
                       work=work, oracle_map=oracle_map, limit=limit, max_steps=max_steps, turn_angle=turn_angle,
                       workers=workers, overwrite=overwrite)
    for line in format_tuning(record):
        click.echo(line)
    for line in record.get("invalid") or []:
        click.echo(f"navkit: warning: {line}", err=True)
    if record.get("warning"):
        click.echo(f"navkit: warning: {record['warning']}", err=True)
    chosen = describe(record["chosen"]) if record["chosen"] else "its defaults (none of the settings tried)"
    click.echo(f"wrote {output}: lsp plans with {chosen} (mean SPL {record['chosen_spl']:.1f} on "
               f"{counted(record['candidates'][0]['episodes'], 'episode')}, {record['map']} map)")
