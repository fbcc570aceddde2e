"""Copy a pipeline's trained model into the package (navkit/data/model.pt) with its provenance.

Usage: .venv/bin/python pipelines/ship_model.py out/local pipelines/config/local.yaml

The checkpoint stays plain data (it loads with torch.load(weights_only=True)); a
``provenance`` dict records the configuration, the commit and the data it was trained on.
"""

import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

import torch

from navkit.artifacts import atomic_path, open_artifact


def main(out_dir: str, config_path: str) -> None:
    out = Path(out_dir)
    # The model the evals used: tuned (navkit tune) when the configuration has a tune block.
    import yaml

    tuned = bool(yaml.safe_load(Path(config_path).read_text()).get("tune"))
    model = out / "tuned" / "model.pt" if tuned else out / "model.pt"
    payload = torch.load(model, map_location="cpu", weights_only=True)
    # Every dataset the model was trained on (a DAgger round adds LSP-trial datasets to the
    # optimistic ones), as the checkpoint lists them.
    samples = trials = 0
    scene_names, by_planner = set(), {}
    for dataset in payload.get("datasets") or sorted(str(p) for p in (out / "data" / "train").glob("*.zarr")):
        with open_artifact(dataset, "dataset") as artifact:
            n = int(artifact.attrs["num_samples"])
            samples += n
            trials += int(artifact.attrs["trials_done"])
            scene_names.add(artifact.attrs["scene"])
            planner = artifact.attrs.get("params", {}).get("planner", "optimistic")
            by_planner[planner] = by_planner.get(planner, 0) + n
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    payload["provenance"] = {
        "pipeline_config": Path(config_path).read_text(),
        "git_commit": commit,
        "training_scenes": len(scene_names),
        "training_trials": trials,
        "training_samples": samples,
        "training_samples_by_planner": by_planner,
        "shipped_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    target = Path(__file__).resolve().parents[1] / "navkit" / "data" / "model.pt"
    with atomic_path(target, overwrite=True) as tmp:
        torch.save(payload, tmp)
    print(f"shipped {target} ({samples} samples from {trials} trials on {len(scene_names)} scenes)")


if __name__ == "__main__":
    main(*sys.argv[1:3])
