"""The inspect stage (``navkit inspect``): describe any navkit artifact as plain data, and as text or JSON."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navkit.artifacts import is_hdf5, open_artifact, read_json, strict_json
from navkit.errors import ArtifactError, NavkitError


def _array_entry(array) -> dict:
    chunks = getattr(array, "chunks", None)
    return {"shape": list(array.shape), "dtype": str(array.dtype), "chunks": list(chunks) if chunks else None}


def describe_artifact(path) -> dict:
    with open_artifact(path) as artifact:
        out = {"path": str(path), "format": "hdf5" if artifact.hdf5 else "zarr", "kind": artifact.kind,
               "attrs": artifact.attrs,
               "arrays": {name: _array_entry(artifact[name]) for name in artifact.array_names()}}
        if artifact.kind == "dataset":
            out["summary"] = summarize_dataset(artifact)
        return out


def summarize_dataset(artifact) -> dict:
    """Counts and value ranges of a label dataset, read a block of frontier cells at a time."""
    from navkit.dataset import DatasetReader

    reader = DatasetReader(artifact)
    n = len(reader)
    frontier_pixels = positive_pixels = 0
    rs_range = [np.inf, -np.inf]
    re_range = [np.inf, -np.inf]
    frontiers = positives = 0
    for block in reader.label_blocks():
        frontier_pixels += int(block["label_ps"].size)
        positive_pixels += int((block["label_ps"] > 0.5).sum())
        for name, bounds in (("rs", rs_range), ("re", re_range)):
            values = block[f"label_{name}"][block[f"mask_{name}"]]
            if values.size:
                bounds[0] = min(bounds[0], float(values.min()))
                bounds[1] = max(bounds[1], float(values.max()))
    if "frontier_count" in artifact:
        counts = np.asarray(artifact["frontier_count"][:n])
        frontiers = int(counts.sum())
        positives = int(np.asarray(artifact["frontier_positive"][:n]).sum())

    def finite(bounds):
        return {"min": bounds[0], "max": bounds[1]} if np.isfinite(bounds[0]) else None

    return {"samples": n, "frontiers": frontiers, "share_ps_1_frontiers": positives / frontiers if frontiers else None,
            "frontier_pixels": frontier_pixels,
            "share_ps_1_pixels": positive_pixels / frontier_pixels if frontier_pixels else None,
            "rs_range_m": finite(rs_range), "re_range_m": finite(re_range)}


def describe(path) -> dict:
    path = Path(path)
    if path.is_dir() and (path / "scene.json").exists():
        meta = read_json(path / "scene.json")
        out = {"path": str(path), "kind": "scene", "scene": {k: v for k, v in meta.items() if k != "categories"}}
        if (path / "gt_maps.zarr").exists():
            out["gt_maps"] = describe_artifact(path / "gt_maps.zarr")
        if (path / "mesh.ply").exists():
            out["mesh_bytes"] = (path / "mesh.ply").stat().st_size
        missing = [name for name in ("mesh.ply", "gt_maps.zarr") if not (path / name).exists()]
        if missing:
            out["hint"] = (f"incomplete: no {' or '.join(missing)}, which rendering and the planners read; copy the "
                           "scene again, or regenerate it")
        return out
    from navkit.scene.io import SPLITS, is_scene_folder, list_scenes

    if is_scene_folder(path):
        splits = {split: len(list_scenes(path, split)) for split in SPLITS if (path / f"{split}.txt").is_file()}
        return {"path": str(path), "kind": "suite", "scenes": len(list_scenes(path)), "splits": splits,
                "hint": "navkit scene stats for its statistics; navkit inspect SCENE for one scene"}
    from navkit.stages.eval import read_rows, unfinished_run

    stopped = unfinished_run(path) if path.is_dir() else None
    if path.is_dir() and (path / "summary.json").exists() and stopped is None:
        out = {"path": str(path), "kind": "eval_results", "summary": read_json(path / "summary.json")}
        if (path / "run.json").is_file():  # what it was run with: planner, model, episodes, steps
            run = read_json(path / "run.json")
            out["config"], out["inputs"] = run.get("config"), run.get("inputs")
        return out
    if path.is_dir() and (path / "run.json").is_file():
        # Stopped before its last episode: any summary.json there is an earlier, shorter pass's.
        run = read_json(path / "run.json")
        # num_episodes is recorded since 2026-12-25; without it, no summary says unfinished
        finished, total = stopped or (len(read_rows(path / "episodes.jsonl")), None)
        return {"path": str(path), "kind": "eval_results", "finished_episodes": finished, "num_episodes": total,
                "summary": None, "config": run.get("config"),
                "hint": f"unfinished{'' if total is None else f' ({finished} of {total} episodes)'}: rerun the "
                        "navkit eval command that wrote it to resume it"}
    if path.is_dir() and (path / "table1.json").is_file():  # navkit report's folder: its table
        return {**describe(path / "table1.json"), "path": str(path)}
    runs = sorted(child for child in path.iterdir() if (child / "run.json").is_file()) if path.is_dir() else []
    if runs:  # a folder of eval runs (results/, a tune's work folder): one line a run
        return {"path": str(path), "kind": "eval_runs", "runs": {run.name: _run_line(run) for run in runs},
                "hint": f"navkit inspect {path}/RUN for one; navkit report {path}/*/summary.json -o DIR tabulates them"}
    if path.suffix == ".pt":
        from navkit.model import checkpoint_info, finish_training_hint, unfinished_training

        out = {"path": str(path), "kind": "model", **checkpoint_info(path)}
        stopped = unfinished_training(out)
        if stopped is not None:
            out["hint"] = (f"unfinished (epoch {stopped[0]} of {stopped[1]}, its P_S not calibrated): to finish it, "
                           f"{finish_training_hint(out)}")
        return out
    if path.name.endswith((".json", ".json.gz")):
        data = read_json(path)
        if isinstance(data, dict) and "episodes" in data:
            from navkit.pointnav import _episodes_list, validate_episode

            episodes = _episodes_list(data, path)  # refused, in one line, unless a list
            objects = [e for e in episodes if isinstance(e, dict)]
            info = [e.get("info") if isinstance(e.get("info"), dict) else {} for e in objects]
            geodesic = [i.get("geodesic_distance") for i in info]
            geodesic = [g for g in geodesic if isinstance(g, (int, float))]
            scenes = sorted({str(e["scene_id"]) for e in objects if "scene_id" in e})
            out = {"path": str(path), "kind": "episodes", "episodes": len(episodes), "scenes": scenes,
                   "geodesic_m": {"min": float(min(geodesic)), "mean": float(np.mean(geodesic)),
                                  "max": float(max(geodesic))} if geodesic else None}
            malformed = sum(validate_episode(e) is not None for e in episodes)
            if malformed:
                out["malformed"] = malformed
                out["hint"] = "eval records malformed episodes as invalid; regenerate the file with navkit episodes"
            return out
        if isinstance(data, list) and data and all(isinstance(r, dict) and {"name", "spl"} <= set(r) for r in data):
            # navkit report's table1.json: a row a line, as the table reads
            return {"path": str(path), "kind": "report_table", "rows": {
                str(r["name"]): ", ".join(f"{label} {_percent(r.get(key))}" for key, label in
                                          (("success", "success"), ("spl", "SPL"), ("softspl", "SoftSPL")))
                + f" (%) on {r.get('episodes', '?')} episodes" for r in data},
                "hint": f"{path.with_name('table1.md')} holds the table with its intervals and note"}
        return {"path": str(path), "kind": data.get("kind", "json") if isinstance(data, dict) else "json", "data": data}
    if path.is_dir() or is_hdf5(path):
        return describe_artifact(path)
    raise ArtifactError(f"{path} is not a navkit artifact (expected a Zarr/HDF5 artifact, a scene directory, "
                        "a .pt model, an episodes .json.gz or a results folder)")


def _run_line(run: Path) -> str:
    """One eval run in a line: its planner, map and SPL over its episodes, how far it got, or why
    it cannot be read (one damaged run does not hide the others)."""
    try:
        described = describe(run)
    except NavkitError as exc:
        return f"unreadable: {exc}"
    config, summary = described.get("config") or {}, described.get("summary")
    from navkit.stages.eval import run_map

    what = f"{config.get('planner', '?')}, {run_map(config.get('planner'), config.get('oracle_map'))} map"
    if not summary:
        return f"{what}: {described.get('hint', 'unfinished')}"
    spl = (summary.get("spl") or {}).get("mean")
    return f"{what}: SPL {_percent(spl)} on {summary.get('num_valid', '?')} valid episodes"


def _percent(value) -> str:
    return "-" if not isinstance(value, (int, float)) else f"{value:.1f}"


def _number(value) -> str:
    return f"{value:.2f}" if isinstance(value, float) else str(value)


def _dataset_paths(value) -> bool:
    """Whether ``value`` is a list of label-dataset paths (a model's ``datasets``, ``val``)."""
    return isinstance(value, list) and bool(value) and all(
        isinstance(v, str) and v.lower().endswith((".zarr", ".h5", ".hdf5")) for v in value)


def format_description(description: dict, indent: int = 0) -> str:
    """Render :func:`describe` output as an indented tree."""
    lines: list[str] = []
    pad = "  " * indent
    for key, value in description.items():
        if key == "arrays":
            lines.append(f"{pad}arrays:")
            for name, entry in value.items():
                chunks = "x".join(map(str, entry["chunks"])) if entry["chunks"] else "-"
                lines.append(f"{pad}  {name:<24} {str(tuple(entry['shape'])):<24} {entry['dtype']:<8} chunks {chunks}")
        elif key == "planner_tuning" and isinstance(value, dict) and isinstance(value.get("candidates"), list):
            # navkit tune's record: its fields, then the candidates as the table tune printed
            from navkit.stages.tune import format_tuning

            lines.append(f"{pad}{key}:")
            lines.append(format_description({k: v for k, v in value.items() if k != "candidates"}, indent + 1))
            lines.append(f"{pad}  candidates (* chosen):")
            lines.extend(f"{pad}    {line}" for line in format_tuning(value))
        elif isinstance(value, dict) and value and set(value) <= {"min", "mean", "max"}:
            # a range of values on one line, each named: "geodesic_m: min 6.45, mean 14.37, max 27.24"
            lines.append(f"{pad}{key}: " + ", ".join(f"{name} {_number(value[name])}" for name in
                                                     ("min", "mean", "max") if name in value))
        elif isinstance(value, dict) and value:
            lines.append(f"{pad}{key}:")
            lines.append(format_description(value, indent + 1))
        elif value is None or value == {} or value == []:
            lines.append(f"{pad}{key}: none")
        elif _dataset_paths(value) and len(repr(value)) > 160:
            # A model's datasets: every one named (by its file's stem, the scene it was labelled
            # on), wrapped, rather than the list cut off; the paths are in the JSON.
            import textwrap

            lines.append(f"{pad}{key}: {len(value)} datasets (their paths: navkit inspect --json)")
            lines.extend(textwrap.wrap(", ".join(Path(v).stem for v in value), width=100, break_on_hyphens=False,
                                       initial_indent=pad + "  ", subsequent_indent=pad + "  "))
        else:
            text = repr(value) if not isinstance(value, str) else value
            if len(text) > 160:
                text = text[:157] + "..."
            lines.append(f"{pad}{key}: {text}")
    return "\n".join(line for line in lines if line)


def inspect(path, *, as_json: bool = False) -> str:
    """What ``navkit inspect`` prints of the artifact at ``path``: :func:`describe`'s tree as
    indented text (:func:`format_description`), or as JSON with ``as_json``."""
    description = describe(path)
    return strict_json(description, indent=2) if as_json else format_description(description)
