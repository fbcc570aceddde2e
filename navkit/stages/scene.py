"""The scene stages: write scene directories and suites (generate, import MP3D or floor plans, add
mesh.glb) and measure them (``navkit scene generate|import-mp3d|import-floorplan|export-glb|stats``).

The algorithms stay in :mod:`navkit.scene`: building a scene (:mod:`navkit.scene.generate`,
:mod:`navkit.scene.floorplan`, :mod:`navkit.scene.mp3d`), writing a scene directory
(:mod:`navkit.scene.io`) and computing statistics (:mod:`navkit.scene.stats`). The functions
here read their inputs, check the outputs can be written, and write them.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from navkit.artifacts import check_not_an_input, check_output, make_folder, write_json
from navkit.errors import BadArgument, NavkitError
from navkit.scene.io import SCENE_JSON, SPLITS, list_scenes, load_scene, save_scene, scene_location
from navkit.scene.stats import DEFAULT_PAIRS, DEFAULT_STARTS, MIN_EUCLIDEAN, scene_stats, summarise

#: The train:val:test split of a suite unless one is given.
DEFAULT_SPLIT = (61, 11, 18)
#: A generated suite's settings (count, split, seed, style, generator options), in its folder:
#: a rerun resumes the suite only with the same ones.
SUITE_JSON = "suite.json"
SPLIT_LISTS = tuple(f"{split}.txt" for split in SPLITS)


def parse_split(value) -> tuple[int, int, int] | None:
    """Three scene counts from ``"TRAIN:VAL:TEST"`` text (or three counts); None stays None.

    >>> parse_split("61:11:18"), parse_split((1, 0, 1)), parse_split(None)
    ((61, 11, 18), (1, 0, 1), None)
    """
    if value is None:
        return None
    try:
        parts = tuple(int(v) for v in (value.split(":") if isinstance(value, str) else value))
    except (TypeError, ValueError):
        parts = ()
    if len(parts) != 3 or min(parts) < 0 or sum(parts) == 0:
        raise BadArgument(f"expected TRAIN:VAL:TEST counts such as 61:11:18, got {value!r}", "split")
    return parts


def scene_dirs(entries, split: str | None = None) -> list[Path]:
    """Scene directories from ``entries`` that are scene directories or suite folders (with
    ``split``, the scenes a suite folder's ``<split>.txt`` lists), in the order given, each once
    (a scene named twice, by itself and its suite or through a link above it, comes where it
    first does).

    Raises
    ------
    BadArgument
        ``split`` with a scene directory, or no scene at all.
    NavkitError
        An entry that is neither a scene nor a folder of scenes.
    """
    paths, seen = [], set()
    for entry in map(Path, entries):
        if (entry / SCENE_JSON).is_file():
            if split:
                raise BadArgument("{split} selects scenes of a suite folder, not of a scene directory", "split",
                                  options=["split"])
            found = [entry]
        elif entry.is_dir():
            found = list_scenes(entry, split)
            if not found and not split:
                raise NavkitError(f"{entry} is neither a scene nor a folder of scenes (no {SCENE_JSON} in it or in "
                                  "its subfolders); pass scene directories or suite folders")
            if not found:
                raise NavkitError(f"{entry / (split + '.txt')} lists no scenes: the suite's {split} split is empty; "
                                  "choose another {split}, or remake the suite with a split that fills it",
                                  options=["split"])
        else:
            load_scene(entry)  # raises the usual "does not exist" / "not a scene" error
            found = [entry]
        for path in found:
            location = scene_location(path)
            if location not in seen:
                seen.add(location)
                paths.append(path)
    if not paths:
        raise BadArgument("no scene directories found; pass scene directories or a suite folder", "scenes")
    return paths


# --------------------------------------------------------------------------- generate


def generate_scenes(out, *, style: str = "apartment", seed: int = 0, count: int | None = None, split=None,
                    overwrite: bool = False):
    """``navkit scene generate``: one scene directory at ``out``, or with ``count`` a suite there.

    ``split`` (``"TRAIN:VAL:TEST"`` or three counts, suites only; default 61:11:18, scaled)
    deals the suite's scenes. Returns the scene's path, or :func:`generate_suite`'s result.
    """
    from navkit.scene.generate import STYLES, SUITE_MIXES, generate_scene_with_maps

    split = parse_split(split)
    if count is None:
        if split is not None:
            raise BadArgument("{split} needs {count}", "split", options=["split", "count"])
        if style in SUITE_MIXES:
            raise BadArgument(f"'{style}' is for suites ({{count}}); pick one of {', '.join(STYLES)}", "style",
                              options=["count"])
        mesh, meta, gt = generate_scene_with_maps(style=style, seed=seed)
        return save_scene(out, mesh, meta, gt, overwrite=overwrite)
    if split is not None:
        from navkit.scene.generate import split_sizes

        sizes = split if sum(split) == count else split_sizes(count, split)
        refuse_empty_splits(split, sizes, f"{count} scene{'s' if count != 1 else ''}", "raise {count}")
    return generate_suite(out, count=count, split=split or DEFAULT_SPLIT, seed=seed, style=style, overwrite=overwrite)


def refuse_empty_splits(split, sizes, what: str, more: str) -> None:
    """Refuse a split asked for (``split``) that leaves a split it names empty (``sizes``):
    one building cannot fill 1:1:1, and an empty list would stop a workflow late, at its
    first stage that reads that split."""
    empty = [name for name, wanted, got in zip(("train", "val", "test"), split, sizes) if wanted > 0 and got == 0]
    if empty:
        text = ":".join(str(v) for v in split)
        raise BadArgument(f"the split {text} leaves {' and '.join(empty)} empty with {what}; {more}, or "
                          f"put 0 for {' and '.join(empty)} in {{split}}", "split", options=["split", "count"])


def generate_suite(out_dir, *, count: int, split=DEFAULT_SPLIT, seed: int = 0, style: str = "mixed",
                   overwrite: bool = False, options=None) -> dict:
    """Generate ``count`` scenes into ``out_dir`` with train.txt / val.txt / test.txt.

    Scene ``i`` is named ``gen-<style>-<i:04d>``; with ``style="mixed"`` even indices are
    apartments and odd ones offices, with ``"home-campus"`` homes and campus floors (the
    benchmark's mix). Its seed is drawn from ``SeedSequence([seed, i])``, so a
    scene does not depend on ``count``. Names are shuffled by ``seed`` and dealt into the
    splits with sizes :func:`navkit.scene.generate.split_sizes` (``split`` scaled to ``count``).
    ``options`` are the :class:`navkit.scene.generate.GeneratorOptions` of every scene.

    A scene directory already there from a run of the same suite (same style and seed) is
    kept, so a rerun of an interrupted suite resumes where it stopped; one holding another
    scene is refused unless ``overwrite``, which regenerates every scene and, once the new
    suite is written, removes the scenes of the old suite (those its lists or its suite.json
    name) that it does not hold (a smaller ``count``, another ``style``); other scenes in
    ``out_dir`` are left alone. A scene directory is refused as ``out_dir``.

    Returns
    -------
    dict
        ``{"train": [...], "val": [...], "test": [...], "seconds": [...], "kept": k}``: scene
        names per split, the generation time of each scene (seconds, without writing; 0 for
        the ``k`` scenes kept from an earlier run).
    """
    from navkit.scene.generate import SUITE_MIXES, SUITE_STYLES, generate_scene_with_maps, split_sizes

    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise NavkitError(f"count must be a positive integer, got {count!r}")
    if style not in SUITE_STYLES:
        raise NavkitError(f"unknown suite style {style!r}; choose one of {', '.join(SUITE_STYLES)}")
    sizes = split_sizes(int(count), split)
    out_dir = Path(out_dir)
    identity = json.loads(json.dumps({"count": int(count), "split": [int(n) for n in split], "seed": int(seed),
                                      "style": style,
                                      "options": None if options is None else dataclasses.asdict(options)}))
    if (out_dir / SCENE_JSON).is_file():
        raise NavkitError(f"{out_dir} is a scene ({SCENE_JSON} in it), not a folder of scenes; write the suite to "
                          "another folder")
    if not overwrite:
        _check_resumable_suite(out_dir, identity)
    old_scenes = _suite_scene_names(out_dir) if overwrite else set()  # before its lists are rewritten
    make_folder(out_dir)
    # Recorded before any scene, so that an interrupted run is resumed only by the same command.
    write_json(out_dir / SUITE_JSON, {"generator": "navkit scene generate", **identity}, overwrite=True)
    names, seconds = [], []
    for index in range(int(count)):
        scene_style = SUITE_MIXES[style][index % 2] if style in SUITE_MIXES else style
        scene_seed = int(np.random.SeedSequence([int(seed), index]).generate_state(1)[0])
        name = f"gen-{scene_style}-{index:04d}"
        names.append(name)
        if not overwrite and _kept_scene(out_dir / name, scene_style, scene_seed):
            seconds.append(0.0)  # written whole by an earlier, interrupted run: resume after it
            continue
        start = time.perf_counter()
        mesh, meta, gt = generate_scene_with_maps(style=scene_style, seed=scene_seed, options=options)
        seconds.append(time.perf_counter() - start)
        save_scene(out_dir / name, mesh, {**meta, "name": name}, gt, overwrite=overwrite)
    order = np.random.default_rng(int(seed)).permutation(len(names))
    result, start = {}, 0
    for split_name, size in zip(("train", "val", "test"), sizes):
        chosen = [names[i] for i in order[start : start + size]]
        start += size
        (out_dir / f"{split_name}.txt").write_text("".join(f"{n}\n" for n in chosen))
        result[split_name] = chosen
    if overwrite:
        _remove_stale_scenes(out_dir, old_scenes - set(names))
    result["seconds"] = seconds
    result["kept"] = sum(1 for t in seconds if t == 0.0)
    return result


def _suite_scene_names(out_dir: Path) -> set:
    """The scenes of the generated suite in ``out_dir``: those its train/val/test lists name
    and those its suite.json's count and style name (an interrupted run has written part of
    them); empty when it holds no suite."""
    from navkit.artifacts import read_json
    from navkit.scene.generate import SUITE_MIXES

    names = set()
    for split_list in SPLIT_LISTS:
        if (out_dir / split_list).is_file():
            names.update((out_dir / split_list).read_text().split())
    try:
        recorded = read_json(out_dir / SUITE_JSON) if (out_dir / SUITE_JSON).is_file() else {}
        count, style = int(recorded.get("count") or 0), str(recorded.get("style"))
    except (NavkitError, TypeError, ValueError):
        count, style = 0, ""
    for index in range(count):
        scene_style = SUITE_MIXES[style][index % 2] if style in SUITE_MIXES else style
        names.add(f"gen-{scene_style}-{index:04d}")
    return names


def _remove_stale_scenes(out_dir: Path, names: set) -> None:
    """Remove the scenes ``names`` of ``out_dir`` that are generated scenes (a ``generator``
    record in their scene.json): what ``--overwrite`` leaves of the suite it replaced."""
    import shutil

    from navkit.artifacts import read_json

    for name in sorted(names):
        entry = out_dir / name
        if "/" in name or entry.is_symlink() or not (entry / SCENE_JSON).is_file():
            continue
        try:
            generated = isinstance(read_json(entry / SCENE_JSON).get("generator"), dict)
        except NavkitError:
            generated = False
        if generated:
            shutil.rmtree(entry)


def _check_resumable_suite(out_dir: Path, identity: dict) -> None:
    """Refuse to write a generated suite into ``out_dir`` over one of other settings: its
    train/val/test lists would be dealt anew, moving scenes between splits (a test scene into
    training). The same command resumes; an empty or missing folder is new."""
    from navkit.artifacts import describe_differences, read_json

    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        raise NavkitError(f"{out_dir} is a file; write the suite to a folder")
    if (out_dir / SUITE_JSON).is_file():
        recorded = read_json(out_dir / SUITE_JSON)
        recorded = {key: recorded.get(key) for key in identity}
        if recorded != identity:
            raise NavkitError(f"{out_dir} holds a suite generated with other settings "
                              f"({describe_differences(recorded, identity)}); rerun with the same ones to resume it, "
                              "write to another folder, or pass {overwrite} to regenerate it",
                              flags=["overwrite"])
        return
    lists = [name for name in SPLIT_LISTS if (out_dir / name).exists()]
    if lists:
        raise NavkitError(f"{out_dir} already holds a suite ({', '.join(lists)}) that navkit scene generate did not "
                          "write there; write to another folder, or pass {overwrite} to regenerate its lists and "
                          "scenes", flags=["overwrite"])


def _kept_scene(path: Path, style: str, seed: int) -> bool:
    """Whether the suite scene at ``path`` was written by a run of the same suite (same style
    and seed; save_scene writes a directory whole or not at all), so a rerun keeps it. False
    when nothing is there; a directory holding another scene is refused."""
    if not path.exists():
        return False
    from navkit.artifacts import read_json

    try:
        generator = read_json(path / SCENE_JSON).get("generator") or {}
    except NavkitError:
        generator = {}
    if generator.get("style") != style or generator.get("seed") != seed or not (path / "gt_maps.zarr").exists():
        raise NavkitError(f"{path} holds a scene of another suite (other {{seed}} or {{style}}) or not a generated "
                          "scene; pass {overwrite} to replace the suite's scenes, or write the suite to another "
                          "folder", options=["seed", "style"], flags=["overwrite"])
    return True


# --------------------------------------------------------------------------- import


def import_mp3d(scan_dir, out, *, level: int | None = None, overwrite: bool = False) -> Path:
    """Convert a Habitat MP3D scan folder into a navkit scene directory at ``out``.

    Parameters
    ----------
    scan_dir : str or Path
        ``<scan>/`` holding ``<scan>_semantic.ply`` and ``<scan>.house``
        (:func:`navkit.scene.mp3d.mp3d_scene`).
    out : str or Path
        Scene directory to write (see :func:`navkit.scene.io.save_scene`).
    level : int, optional, keyword-only
        Keep only the faces of this .house level (its ``level_index``).
    overwrite : bool, keyword-only
        Replace ``out`` if it exists.

    Returns
    -------
    Path
        ``out``.
    """
    from navkit.scene.mp3d import mp3d_scene, scan_files

    scan_files(scan_dir)
    check_output(out, overwrite, inputs=(scan_dir,))  # fail before the (long) import rather than at the final rename
    mesh, meta, gt = mp3d_scene(scan_dir, level=level)
    return save_scene(out, mesh, meta, gt, overwrite=overwrite)


def _expand_plan_folders(plans) -> list[Path]:
    """The plans, a folder among them standing for the map_server YAMLs directly in it (sorted)."""
    expanded = []
    for plan in map(Path, plans):
        if plan.is_dir():
            found = sorted(p for p in plan.glob("*.yaml") if p.is_file()) + \
                sorted(p for p in plan.glob("*.yml") if p.is_file())
            if not found:
                raise NavkitError(f"{plan} holds no map_server YAML (NAME.yaml beside NAME.png); pass the plans' YAML "
                                  "files or the folder holding them")
            expanded += found
        else:
            expanded.append(plan)
    return expanded


def import_floorplans(plans, out, *, labels=None, label_names=None, wall_height: float = 2.5, split=None,
                      seed: int = 0, source_note: str | None = None, overwrite: bool = False, progress=None):
    """``navkit scene import-floorplan``: one plan into a scene directory at ``out``, or several
    plans (or one with ``split``) into a suite folder there.

    Returns the scene's path (:func:`import_floorplan`) or the suite's lists
    (:func:`import_floorplan_suite`, which calls ``progress`` with each scene's name).
    """
    plans = _expand_plan_folders(plans)
    split = parse_split(split)
    if len(plans) == 1 and split is None:
        return import_floorplan(plans[0], out, labels=labels, label_names=label_names, wall_height=wall_height,
                                seed=seed, source_note=source_note, overwrite=overwrite)
    if labels is not None:
        raise BadArgument("{labels} names the label image of one plan; with several plans, put "
                          "NAME.labels.png beside each NAME.yaml", "labels", options=["labels"])
    if split is not None:
        from navkit.scene.floorplan import building_of, split_by_building

        stems = [Path(p).stem for p in plans]
        if len(set(stems)) == len(stems):  # (the suite names the duplicate)
            lists = split_by_building(stems, split, seed=seed)
            buildings = len({building_of(s) for s in stems})
            refuse_empty_splits(split, [len(lists[k]) for k in SPLITS], f"{buildings} building"
                                f"{'s' if buildings != 1 else ''} (a building's floors stay in one split)",
                                "give plans of more buildings")
    return import_floorplan_suite(plans, out, split=split or DEFAULT_SPLIT, label_names=label_names,
                                  wall_height=wall_height, seed=seed, source_note=source_note, overwrite=overwrite,
                                  progress=progress)


def _plan_files(plans) -> list:
    """Every file the plans were read from (YAML, image, labels, label names)."""
    return [entry["path"] for plan in plans for entry in (plan.inputs or {}).values() if entry]


def import_floorplan(yaml_path, out, *, labels=None, label_names=None, wall_height: float = 2.5,
                     door_height: float = 2.0, seed: int = 0, source_note: str | None = None,
                     overwrite: bool = False) -> Path:
    """Convert one map_server plan into a scene directory at ``out`` (written atomically).

    Parameters
    ----------
    yaml_path : str or Path
        ``NAME.yaml``; ``NAME.labels.png`` and ``labels.json`` beside it are used when found.
    out : str or Path
        The scene directory.
    labels, label_names : str or Path, optional, keyword-only
        See :func:`navkit.scene.floorplan.read_floorplan`.
    wall_height, door_height, seed : keyword-only
        See :func:`navkit.scene.floorplan.floorplan_mesh`.
    source_note : str, optional, keyword-only
        Free text (a licence, a citation) kept in scene.json's import section.
    overwrite : bool, keyword-only
        Replace ``out`` if it exists.

    Returns
    -------
    Path
        ``out``.
    """
    from navkit.scene.floorplan import floorplan_scene, read_floorplan

    check_output(out, overwrite, inputs=(yaml_path, labels, label_names))
    plan = read_floorplan(yaml_path, labels=labels, label_names=label_names)
    check_not_an_input(out, _plan_files([plan]), overwrite=overwrite)  # the image the YAML names may lie elsewhere
    mesh, meta, gt = floorplan_scene(plan, wall_height=wall_height, door_height=door_height, seed=seed,
                                     source_note=source_note)
    return save_scene(out, mesh, meta, gt, overwrite=overwrite)


def import_floorplan_suite(yaml_paths, out_dir, *, split=DEFAULT_SPLIT, label_names=None, wall_height: float = 2.5,
                           door_height: float = 2.0, seed: int = 0, source_note: str | None = None,
                           overwrite: bool = False, progress=None) -> dict:
    """Import several plans into a suite folder: one scene per plan and train/val/test lists.

    Every plan is read and checked before anything is written, and the folder is built
    beside ``out_dir`` and renamed into place when complete, so a bad plan leaves nothing.
    Scene names are the YAMLs' stems; the lists (one name per line, as
    :func:`navkit.scene.io.list_scenes` reads them) come from
    :func:`navkit.scene.floorplan.split_by_building`.

    Parameters
    ----------
    yaml_paths : list of str or Path
    out_dir : str or Path
        The suite folder; it must not exist unless ``overwrite`` (then it is replaced whole).
    split : (int, int, int), keyword-only
        Requested floors per split (see :func:`navkit.scene.floorplan.split_by_building`).
    label_names, wall_height, door_height, seed, source_note : keyword-only
        As for :func:`import_floorplan`; each plan's labels are found beside its YAML.
    progress : callable, optional, keyword-only
        Called with each scene's name once it is built.

    Returns
    -------
    dict
        ``{"train": [...], "val": [...], "test": [...], "seconds": {name: s}}``.
    """
    from navkit.artifacts import atomic_path
    from navkit.scene.floorplan import floorplan_scene, read_floorplan, split_by_building

    paths = [Path(p) for p in yaml_paths]
    if not paths:
        raise NavkitError("no plans given; pass one or more map_server YAML files")
    stems = [p.stem for p in paths]
    duplicate = sorted({s for s in stems if stems.count(s) > 1})
    if duplicate:
        raise NavkitError(f"several plans are named {duplicate[0]!r}; scene names come from the YAML file names, "
                          "so rename one")
    out_dir = Path(out_dir)
    check_output(out_dir, overwrite, inputs=(*paths, label_names))
    plans = [read_floorplan(p, label_names=label_names) for p in paths]  # every check before any write
    check_not_an_input(out_dir, _plan_files(plans), overwrite=overwrite)  # the images the YAMLs name may lie elsewhere
    lists = split_by_building(stems, split, seed=seed)
    seconds = {}
    with atomic_path(out_dir, overwrite=overwrite) as tmp:
        tmp.mkdir()
        for plan in plans:
            start = time.perf_counter()
            mesh, meta, gt = floorplan_scene(plan, wall_height=wall_height, door_height=door_height, seed=seed,
                                             source_note=source_note)
            save_scene(tmp / plan.name, mesh, meta, gt)
            seconds[plan.name] = round(time.perf_counter() - start, 3)
            if progress is not None:
                progress(plan.name)
        for split_name in ("train", "val", "test"):
            (tmp / f"{split_name}.txt").write_text("".join(f"{n}\n" for n in lists[split_name]))
    return {**lists, "seconds": seconds}


# --------------------------------------------------------------------------- mesh.glb


def export_glb(scenes, *, overwrite: bool = False, progress=None) -> dict:
    """``navkit scene export-glb``: write ``mesh.glb`` and ``mesh.stage_config.json``
    (:func:`export_scene_glb`) into every scene of ``scenes`` (scene directories or suite
    folders) that has neither; one that has both is skipped, and with ``overwrite`` every scene
    gets both anew. ``progress`` is called with each glb's path.

    Returns
    -------
    dict
        ``written``: the glbs written, in order; ``skipped``: the scenes that had both files.

    Raises
    ------
    NavkitError
        Not a scene directory, or (without ``overwrite``, before anything is written) a scene
        with one of the two files: the stage config tells habitat-sim how to read the glb
        (y up, metres), so they are written together, and the one there may be another's.
    """
    from navkit.scene.io import MESH_GLB, STAGE_CONFIG

    todo, skipped = [], []
    for path in scene_dirs(scenes):
        present = [name for name in (MESH_GLB, STAGE_CONFIG) if (path / name).exists()]
        if overwrite or not present:
            todo.append(path)
        elif len(present) == 2:
            skipped.append(path)
        else:
            missing = STAGE_CONFIG if present == [MESH_GLB] else MESH_GLB
            raise NavkitError(f"{path} has {present[0]} but no {missing}, which navkit writes with it; move "
                              f"{present[0]} aside, or pass {{overwrite}} with only this scene to write both",
                              flags=["overwrite"])
    written = []
    for path in todo:
        written.append(export_scene_glb(path, overwrite=overwrite))
        if progress is not None:
            progress(written[-1])
    return {"written": written, "skipped": skipped}


def export_scene_glb(scene_dir, *, overwrite: bool = False) -> Path:
    """Write ``mesh.glb`` and ``mesh.stage_config.json`` into an existing scene directory
    (one written before navkit wrote them, or to rewrite them); return the glb's path.

    Raises
    ------
    NavkitError
        Not a scene directory, or the files exist and ``overwrite`` is false.
    """
    from navkit.scene.io import write_habitat_stage

    scene = load_scene(scene_dir)
    return write_habitat_stage(scene.path, scene.mesh, scene.meta, overwrite=overwrite)


# --------------------------------------------------------------------------- stats


def collect_stats(paths, *, pairs: int = DEFAULT_PAIRS, seed: int = 0, starts: int = DEFAULT_STARTS,
                  min_euclidean: float = MIN_EUCLIDEAN, progress: bool = False) -> dict:
    """Statistics of every scene under ``paths`` and of the set (what ``navkit scene stats`` prints).

    Parameters
    ----------
    paths : iterable of str or Path
        Scene directories and suite folders (:func:`scene_dirs`).
    pairs, seed, starts, min_euclidean
        Pair sampling per scene (:func:`navkit.scene.stats.sample_pairs`); every scene uses
        the same seed.
    progress : bool, keyword-only
        Show a tqdm bar over the scenes (when there are several).

    Returns
    -------
    dict
        ``params`` (the sampling options), ``scenes`` (a :func:`navkit.scene.stats.scene_stats`
        dict per scene) and ``summary`` (:func:`navkit.scene.stats.summarise`).
    """
    from tqdm import tqdm

    scenes = scene_dirs(paths)
    rows = [scene_stats(path, pairs=pairs, seed=seed, starts=starts, min_euclidean=min_euclidean)
            for path in tqdm(scenes, desc="scene stats", unit="scene", disable=not progress or len(scenes) < 2)]
    return {"params": {"pairs": int(pairs), "seed": int(seed), "starts": int(starts),
                       "min_euclidean_m": float(min_euclidean)},
            "scenes": rows, "summary": summarise(rows)}
