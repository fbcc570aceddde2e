"""Copy a trained model into the package (navkit/data/model.pt) with its provenance.

Usage:
  .venv/bin/python pipelines/ship_model.py out/local pipelines/config/local.yaml
      a pipeline's model (the tuned one when the configuration has a tune block)
  .venv/bin/python pipelines/ship_model.py --checkpoint MODEL.pt --recipe TEXT [--data-licence FILE]
      a model made by hand (e.g. examples/finetune_on_floorplans.sh): the recipe says how, and
      the licence of the data it was trained on, when that asks to be kept with what is
      derived from it, is kept with the model
  .venv/bin/python pipelines/ship_model.py --checkpoint MODEL.pt --recipe TEXT --base NOW.pt
      the same, when the model it was fine-tuned from has moved since (a shipped model
      replaced and kept under another name): NOW.pt is that file where it lies now, refused
      unless it is the same file (sha256)

The checkpoint stays plain data (it loads with torch.load(weights_only=True)); a
``provenance`` dict records how it was made, the commit and the data it was trained on, and
for a fine-tuned model the provenance of the model it started from.
"""

import argparse
import hashlib
import subprocess
from datetime import datetime, timezone
from pathlib import Path

import torch

from navkit.artifacts import atomic_path, open_artifact

TARGET = Path(__file__).resolve().parents[1] / "navkit" / "data" / "model.pt"


def training_data(payload: dict, fallback=()) -> dict:
    """Scenes, trials and samples of every dataset the checkpoint lists (a DAgger round adds
    LSP-trial datasets to the optimistic ones); ``fallback`` when it lists none."""
    samples = trials = 0
    scene_names, by_planner = set(), {}
    for dataset in payload.get("datasets") or fallback:
        with open_artifact(dataset, "dataset") as artifact:
            n = int(artifact.attrs["num_samples"])
            samples += n
            trials += int(artifact.attrs["trials_done"])
            scene_names.add(artifact.attrs["scene"])
            planner = artifact.attrs.get("params", {}).get("planner", "optimistic")
            by_planner[planner] = by_planner.get(planner, 0) + n
    return {"training_scenes": len(scene_names), "training_trials": trials, "training_samples": samples,
            "training_samples_by_planner": by_planner}


def ship(payload: dict, provenance: dict, target: Path = TARGET) -> None:
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    payload["provenance"] = {**provenance, "git_commit": commit,
                             "shipped_at": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    with atomic_path(target, overwrite=True) as tmp:
        torch.save(payload, tmp)
    data = payload["provenance"]
    print(f"shipped {target} ({data['training_samples']} samples from {data['training_trials']} trials on "
          f"{data['training_scenes']} scenes)")


def ship_pipeline(out_dir: str, config_path: str, target: Path = TARGET) -> None:
    out = Path(out_dir)
    # The model the evals used: tuned (navkit tune) when the configuration has a tune block.
    import yaml

    tuned = bool(yaml.safe_load(Path(config_path).read_text()).get("tune"))
    model = out / "tuned" / "model.pt" if tuned else out / "model.pt"
    payload = torch.load(model, map_location="cpu", weights_only=True)
    data = training_data(payload, sorted(str(p) for p in (out / "data" / "train").glob("*.zarr")))
    ship(payload, {"pipeline_config": Path(config_path).read_text(), **data}, target)


def lineage(payload: dict, base: str | Path | None = None) -> dict | None:
    """What the checkpoint was fine-tuned from (``training.init``), as that model was: its own
    provenance when it was shipped, else its training data and in turn what it came from.
    ``base``: where that model lies now, when it has moved. Refused when that file is gone or
    changed."""
    init = (payload.get("training") or {}).get("init")
    if not init:
        if base is not None:
            raise SystemExit("error: --base names the model it was fine-tuned from, but the checkpoint was not "
                             "fine-tuned (no training.init); leave --base out")
        return None
    path = Path(base if base is not None else init["path"])
    if not path.exists() or hashlib.sha256(path.read_bytes()).hexdigest() != init.get("sha256"):
        moved = "" if base is None else f" (--base {path} is not the file it was fine-tuned from, {init['path']})"
        raise SystemExit(f"error: the model it was fine-tuned from ({path}) is not there as it was{moved}; "
                         "ship from a checkout that holds it, or pass --base where it lies now")
    start = torch.load(path, map_location="cpu", weights_only=True)
    if start.get("provenance"):
        return {"sha256": init["sha256"], "provenance": start["provenance"]}
    return {"sha256": init["sha256"], "training": start.get("training"), **training_data(start),
            "fine_tuned_from": lineage(start)}


def ship_checkpoint(checkpoint: str, recipe: str, data_licence: str | None, target: Path = TARGET,
                    base: str | None = None) -> None:
    payload = torch.load(checkpoint, map_location="cpu", weights_only=True)
    provenance = {"recipe": recipe, **training_data(payload), "fine_tuned_from": lineage(payload, base)}
    if data_licence:
        provenance["data_licence"] = Path(data_licence).read_text()
    ship(payload, provenance, target)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out_dir", nargs="?")
    parser.add_argument("config", nargs="?")
    parser.add_argument("--checkpoint")
    parser.add_argument("--recipe")
    parser.add_argument("--data-licence")
    parser.add_argument("--base", help="where the model it was fine-tuned from lies now, when it has moved")
    parser.add_argument("--to", default=str(TARGET), help="where to ship it (default: the package's model)")
    args = parser.parse_args(argv)
    if args.checkpoint:
        if not args.recipe:
            parser.error("--checkpoint needs --recipe: how the model was made")
        ship_checkpoint(args.checkpoint, args.recipe, args.data_licence, Path(args.to), args.base)
    elif args.base:
        parser.error("--base goes with --checkpoint")
    elif args.out_dir and args.config:
        ship_pipeline(args.out_dir, args.config, Path(args.to))
    else:
        parser.error("give OUT_DIR CONFIG (a pipeline's model) or --checkpoint MODEL --recipe TEXT")


if __name__ == "__main__":
    main()
