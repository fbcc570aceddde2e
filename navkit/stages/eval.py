"""The eval stage: run a planner on PointNav episodes and write per-episode results and a summary.

Output folder ``results/RUN``:

- ``run.json``: the configuration (planner, map, model and its hash, episodes file, limits);
- ``episodes.jsonl``: one JSON line per finished episode (appended as episodes finish, so a
  rerun resumes and skips them);
- ``summary.json``: Success / SPL / SoftSPL in percent with 95 % bootstrap intervals;
- ``episodes/<scene>__<id>.png``: the final map with the path, the subgoals chosen, start, end and goal;
- ``videos/<scene>__<id>.mp4`` (or ``.gif``) with ``--video``.

:func:`run_eval` takes a command's values (which planners take a model or true estimates, the
shipped model by default) and runs :func:`evaluate_planner` on the :class:`EvalConfig` they make.
"""

from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from navkit import __version__
from navkit.artifacts import (atomic_path, check_not_an_input, check_parent, describe_differences, describe_input,
                              make_folder, names_same_file, read_json, relative_record, remove_path, write_json)
from navkit.closedloop import MAX_STEPS, InvalidEpisode, LoopOptions, run_episode
from navkit.geometry import AGENT, AgentSpec
from navkit.errors import NavkitError, counted
from navkit.stages.report import BOUND_LABELS, robustness_suffix, tuned_settings
from navkit.workers import task_results


@dataclass(frozen=True)
class EvalConfig:
    planner: str
    scenes_dir: str
    episodes: str
    oracle_map: bool = False
    model: str | None = None
    max_steps: int = MAX_STEPS
    video: bool = False
    depth_noise: float = 0.0
    initial_scan: bool = True
    #: lsp-truth only: the estimates taken from the labeller (some of ps, rs, re), the rest from
    #: ``model``; None: all three.
    truth: tuple[str, ...] | None = None
    #: Degrees per TURN_LEFT / TURN_RIGHT (30: the paper's agent; habitat-lab's PointNav: 10).
    turn_angle: float = AGENT.turn_angle_deg
    #: lsp and lsp-truth only: P_S made wrong on purpose (:class:`navkit.planners.PSNoise` sigma).
    ps_noise: float = 0.0
    #: lsp and lsp-truth only: the detour bound of :class:`navkit.planners.LSPPlanner` (None: none).
    max_detour: float | None = None
    #: lsp and lsp-truth only: the travel budget of :class:`navkit.planners.LSPPlanner` (None: none).
    fallback_after: float | None = None
    #: lsp and lsp-truth only: the R_E cap of :class:`navkit.planners.LSPPlanner`, metres (None: none).
    max_re: float | None = None
    #: lsp and lsp-truth only: the logit shift of each P_S of :class:`navkit.planners.LSPPlanner` (None: none).
    ps_bias: float | None = None
    #: lsp and lsp-truth only: a new decision every that many steps (:class:`navkit.planners.LSPPlanner`'s
    #: ``replan_every``; None: every step).
    replan_every: float | None = None
    #: lsp only: estimate each frontier once, while its cells stay the same
    #: (:class:`navkit.planners.LSPPlanner`'s ``estimate_once``).
    estimate_once: bool = False
    #: lsp only: the bounds above that were not given and came from the model's planner settings
    #: (``navkit tune``); a label, like ``video``, not part of the run's identity.
    from_model: tuple[str, ...] = ()
    #: With ``from_model``: the map the model's settings were tuned with (``navkit tune``), when it says.
    tuned_map: str | None = None
    #: With ``from_model``: the turn angle the model's settings were tuned at, when not this run's.
    tuned_turn_angle: float | None = None

    #: The bounds above: recorded in run.json and the summary, and passed to the planner, only when set
    #: (given, or for lsp taken from the model by :func:`run_eval`; an EvalConfig takes them as they are
    #: and never reads the model's).
    BOUNDS = tuple(BOUND_LABELS)

    def map_kind(self) -> str:
        """The map the run plans on (:func:`run_map`)."""
        return run_map(self.planner, self.oracle_map)

    def bounds(self) -> dict:
        """The :attr:`BOUNDS` this run has set, by name."""
        return {key: getattr(self, key) for key in self.BOUNDS if getattr(self, key) is not None}

    def comparable(self) -> dict:
        """The fields a resumed run must share with the run it continues."""
        data = asdict(self)
        data.pop("video")
        data.pop("from_model")
        data.pop("tuned_map")
        data.pop("tuned_turn_angle")
        if self.truth is None:
            data.pop("truth")  # as runs recorded it before partial truth existed
        else:
            data["truth"] = list(self.truth)
        if not self.ps_noise:
            data.pop("ps_noise")  # as runs recorded it before the option existed
        if not self.estimate_once:
            data.pop("estimate_once")  # as runs recorded it before the option existed
        for key in self.BOUNDS:
            if getattr(self, key) is None:
                data.pop(key)  # as runs recorded it before the option existed
        return data


def episode_key(episode) -> str:
    return f"{episode.get('scene_id')}::{episode.get('episode_id')}"


def run_map(planner, oracle_map) -> str:
    """The map an eval run of ``planner`` plans on: ``known``, ``oracle`` or ``built`` (its
    summary's ``map``)."""
    return "known" if planner == "known" else "oracle" if oracle_map else "built"


def _safe(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in str(text))


def _output_name(row) -> str:
    """The stem of an episode's picture (``episodes/``) and video (``videos/``) in a run folder."""
    return f"{_safe(row['scene_id'])}__{_safe(row['episode_id'])}"


def _drop_outputs(out_dir: Path, rows) -> None:
    """Remove the pictures and videos of ``rows``' episodes from a run folder (their rows are gone)."""
    for row in rows:
        name = _output_name(row)
        for path in [out_dir / "episodes" / f"{name}.png"] + [out_dir / "videos" / f"{name}{ext}"
                                                             for ext in (".mp4", ".gif")]:
            path.unlink(missing_ok=True)


# Worker state: one scene (and its renderer) cached per process, one planner per process.
_WORKER: dict = {}


def _init_worker(config: EvalConfig):
    _WORKER.clear()
    _WORKER["config"] = config
    _WORKER["scenes"] = {}
    model = None
    if config.model is not None:
        from navkit.model import load_checkpoint

        model, _ = load_checkpoint(config.model)
    from navkit.planners import make_planner

    options = {"truth": config.truth} if config.truth is not None else {}
    if config.ps_noise:
        options["ps_noise"] = config.ps_noise
    options.update(config.bounds())
    if config.estimate_once:
        options["estimate_once"] = True
    _WORKER["planner"] = make_planner(config.planner, model=model, **options)


def _scene(scene_id):
    from navkit.pointnav import resolve_scene
    from navkit.raycast import Renderer
    from navkit.scene.io import load_scene

    cache = _WORKER["scenes"]
    if scene_id not in cache:
        cache.clear()  # one scene at a time keeps memory flat
        path = resolve_scene(scene_id, _WORKER["config"].scenes_dir)
        scene = load_scene(path)
        cache[scene_id] = (scene, Renderer(scene.mesh, camera_height=AgentSpec.from_scene(scene).camera_height))
    return cache[scene_id]


def _run_one(task):
    index, episode, out_dir = task
    config: EvalConfig = _WORKER["config"]
    from navkit.pointnav import validate_episode

    base = {"episode_id": str(episode.get("episode_id")) if isinstance(episode, dict) else str(index),
            "scene_id": str(episode.get("scene_id")) if isinstance(episode, dict) else None, "index": index}
    problem = validate_episode(episode)
    if problem is not None:
        return {**base, "valid": False, "invalid_reason": f"malformed episode: {problem}"}
    try:
        scene, renderer = _scene(episode["scene_id"])
        options = LoopOptions(max_steps=config.max_steps, oracle_map=config.oracle_map, record_video=config.video,
                              depth_noise=config.depth_noise, seed=index,
                              initial_scan=config.initial_scan, turn_angle_deg=config.turn_angle)
        row, record = run_episode(scene, renderer, episode, _WORKER["planner"], options)
    except InvalidEpisode as exc:
        return {**base, "valid": False, "invalid_reason": str(exc)}
    except NavkitError as exc:  # e.g. the scene directory is missing or damaged
        return {**base, "valid": False, "invalid_reason": str(exc)}
    row["index"] = index
    row["subgoals"] = record.subgoals
    if config.planner in ("lsp", "lsp-truth"):
        row["planning_ms"] = record.planning_ms
    name = _output_name(episode)
    draw_episode(scene, episode, record, Path(out_dir) / "episodes" / f"{name}.png", row,
                 run=f"{config.planner}, {config.map_kind()} map")
    if config.video:
        write_video(record, Path(out_dir) / "videos" / name, scene)
    return row


def draw_episode(scene, episode, record, out, row, *, run=None):
    """Top-down PNG: the final map cropped to what was seen and travelled, the path, the subgoals
    chosen, start, end and goal, sized to that region (:func:`navkit.drawing.floor_figure`).
    ``run`` (e.g. "lsp, oracle map") goes into the title."""
    from matplotlib.lines import Line2D

    from navkit.drawing import (crop, floor_figure, grid_extent, legend_below, metric_axes, occupancy_handles,
                                occupancy_image, region_metres, save_png)

    grid = scene.gt.grid
    occupancy = record.final_occupancy if record.final_occupancy is not None else scene.gt.occupancy
    path = np.asarray(record.positions).reshape(-1, 2)
    start = episode["start_position"]
    goal = episode["goals"][0]["position"]
    points = [tuple(p) for p in path] + [(start[0], start[2]), (goal[0], goal[2])]
    fig, (ax,) = floor_figure(*region_metres(grid, occupancy != 0, points=points), panels=1, smallest=7.0)
    ax.imshow(occupancy_image(occupancy), extent=grid_extent(grid), interpolation="nearest")
    ax.plot(path[:, 0], path[:, 1], "-", color="tab:orange", lw=1.5, zorder=3)
    handles = occupancy_handles() + [Line2D([], [], color="tab:orange", lw=1.5, label="path")]
    subgoals = np.array([s for s in record.subgoals if s is not None]).reshape(-1, 2)
    if len(subgoals):
        ax.scatter(subgoals[:, 0], subgoals[:, 1], s=14, marker="x", c="black", linewidths=1.0, zorder=4)
        handles.append(Line2D([], [], marker="x", color="black", ls="", ms=5, label="subgoals chosen"))
    ax.plot(start[0], start[2], "o", color="tab:green", mec="black", ms=8, zorder=5)
    ax.plot(path[-1, 0], path[-1, 1], "s", color="tab:orange", mec="black", ms=7, zorder=5)
    ax.plot(goal[0], goal[2], "*", color="tab:red", mec="black", ms=13, zorder=5)
    handles += [Line2D([], [], marker="o", color="tab:green", mec="black", ls="", ms=7, label="start"),
                Line2D([], [], marker="s", color="tab:orange", mec="black", ls="", ms=6, label="end"),
                Line2D([], [], marker="*", color="tab:red", mec="black", ls="", ms=11, label="goal")]
    how = {"stopped": "stopped", "max_steps": "out of steps", "no_path": "no path"}.get(row["end_reason"],
                                                                                       row["end_reason"])
    ax.set_title(f"{episode['scene_id']} #{episode['episode_id']}{f' ({run})' if run else ''}: success "
                 f"{row['success']:.0f}, SPL {row['spl']:.2f}, {how}", fontsize=9)
    metric_axes(ax)
    crop(ax, grid, occupancy != 0, points=points)
    legend_below(ax, handles, ncol=4)  # off the map, which it hid a corner of
    out.parent.mkdir(parents=True, exist_ok=True)
    save_png(fig, out, True)


def write_video(record, stem: Path, scene):
    """Egocentric RGB beside the growing map, as MP4 (or GIF when no MP4 encoder is available)."""
    import cv2

    from navkit.drawing import occupancy_image

    if not record.frames:
        return None
    h = record.frames[0].shape[0]
    frames = []
    for rgb, occupancy in zip(record.frames, record.maps):
        image = occupancy_image(occupancy)
        scale = h / image.shape[0]
        image = cv2.resize(image, (max(1, int(image.shape[1] * scale)), h), interpolation=cv2.INTER_NEAREST)
        frames.append(np.concatenate([rgb, image], axis=1))
    stem.parent.mkdir(parents=True, exist_ok=True)
    width = frames[0].shape[1]
    # The suffix added, not swapped in: a name may hold dots (a Habitat scene id's "mesh.glb"),
    # which with_suffix would cut at, giving every episode of the scene one file.
    out = stem.parent / f"{stem.name}.mp4"
    with atomic_path(out, overwrite=True) as tmp:
        writer = cv2.VideoWriter(str(tmp) + ".mp4", cv2.VideoWriter_fourcc(*"mp4v"), 8, (width, h))
        ok = writer.isOpened()
        if ok:
            for frame in frames:
                writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
            writer.release()
            os.replace(str(tmp) + ".mp4", tmp)
    if ok:
        return out
    out.unlink(missing_ok=True)
    from PIL import Image

    gif = stem.parent / f"{stem.name}.gif"
    with atomic_path(gif, overwrite=True) as tmp:
        images = [Image.fromarray(f) for f in frames]
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=125, loop=0)
    return gif


def read_rows(path: Path) -> list[dict]:
    """Finished rows of an ``episodes.jsonl``; a torn last line (killed run) is dropped."""
    rows = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except ValueError:
                continue
    return rows


def unfinished_run(run_dir) -> tuple[int, int] | None:
    """``(finished, planned)`` episodes of the eval run folder ``run_dir`` when it stopped before
    its last episode (its summary.json missing, or left by an earlier, shorter pass); None when
    it is finished or its run.json does not say how many episodes it covers (older runs)."""
    run_dir = Path(run_dir)
    run = run_dir / "run.json"
    planned = read_json(run).get("num_episodes") if run.is_file() else None
    if planned is None:
        return None
    done = len(read_rows(run_dir / "episodes.jsonl"))
    return (done, int(planned)) if done < planned or not (run_dir / "summary.json").exists() else None


def _drop_torn_tail(path: Path) -> None:
    """Cut a partial last line (a run killed mid-write) so rows appended next start on a line of their own."""
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as handle:
            handle.truncate(data.rfind(b"\n") + 1)


#: The fields of an eval configuration that are paths: compared resolved, so that a rerun that
#: spells them otherwise (absolute, ``./``, through a link) resumes.
PATH_FIELDS = ("scenes_dir", "episodes", "model")


def _same_paths(recorded, current: dict, relative: dict, base):
    """``recorded`` (a run.json's config, or anything else as it is) with each of its
    :data:`PATH_FIELDS` that names the file ``current`` names (:func:`names_same_file`: from
    here, or through ``relative``, its path from the run folder ``base``) spelled as
    ``current`` spells it."""
    if not isinstance(recorded, dict):
        return recorded
    same = {key: current.get(key) for key in PATH_FIELDS
            if isinstance(recorded.get(key), str) and isinstance(current.get(key), str)
            and names_same_file(current[key], recorded[key], (relative or {}).get(key), base)}
    return {**recorded, **same}


def _stale_reason(previous: dict, config: EvalConfig, inputs: list[dict], out_dir=None) -> str | None:
    """Why the run recorded in ``previous`` (a run.json) cannot be resumed by ``config`` with
    ``inputs``: another configuration, or an input file (episodes, model) whose content changed
    at the same path since that run began. None when it can. Paths match from any working
    directory, and after the project was moved whole (through run.json's ``relative``, from
    ``out_dir``)."""
    recorded = previous.get("config")
    if isinstance(recorded, dict) and "turn_angle" not in recorded:
        recorded = {**recorded, "turn_angle": 30.0}  # a run from before the option turned 30 degrees
    recorded = _same_paths(recorded, config.comparable(), previous.get("relative"), out_dir)
    if recorded != config.comparable():
        return f"another configuration ({describe_differences(recorded or {}, config.comparable())})"
    before = {os.path.realpath(str(entry.get("path"))): entry.get("sha256") for entry in previous.get("inputs", [])}
    changed = [entry["path"] for entry in inputs
               if entry.get("sha256") and before.get(os.path.realpath(str(entry["path"]))) not in (None, entry["sha256"])]
    if changed:
        return f"inputs whose content has changed since it began ({', '.join(changed)})"
    return None


def check_scenes(episodes: list, scenes_dir) -> None:
    """Refuse episodes none of whose scenes resolve under ``scenes_dir`` (a wrong --scenes-dir),
    saying why and, when ``scenes_dir`` is itself a scene directory, which folder was meant.
    Episodes of some missing scenes are left to run and be recorded as invalid."""
    from navkit.pointnav import resolve_scene

    scene_ids = list(dict.fromkeys(str(e.get("scene_id")) for e in episodes
                                   if isinstance(e, dict) and e.get("scene_id") is not None))
    for scene_id in scene_ids:
        try:
            resolve_scene(scene_id, scenes_dir)
            return
        except NavkitError:
            continue
    if scene_ids:
        n = len(scene_ids)
        names = ", ".join(repr(name) for name in scene_ids[:3]) + (", ..." if n > 3 else "")
        raise NavkitError(f"none of the {n} scene{'s' if n != 1 else ''} the episodes name ({names}) is under "
                          f"{scenes_dir}; pass the folder holding the scene directories{scenes_dir_hint(scenes_dir)}",
                          options=["scenes_dir"])


def episode_scene_dirs(episodes: list, scenes_dir) -> list[Path]:
    """The scene directories the episodes' scenes resolve to under ``scenes_dir`` (those that
    resolve; each once), for the output checks."""
    from navkit.pointnav import resolve_scene

    found = []
    for scene_id in dict.fromkeys(str(e.get("scene_id")) for e in episodes if isinstance(e, dict)):
        try:
            found.append(resolve_scene(scene_id, scenes_dir))
        except NavkitError:
            continue
    return found


#: Scene sources whose names are those of real buildings (a floor plan's, a scan's): a model's
#: dataset of the same name was labelled on the same building. Generated scenes' names repeat
#: in every suite (gen-home-0000), whatever their seed, so they are not compared.
REAL_SOURCES = ("floorplan", "mp3d")


def seen_scenes(model, scene_ids, scenes_dir) -> list[str]:
    """The real buildings among the episodes' scenes whose name a training or validation
    dataset of ``model`` bears (its file's stem, as ``navkit label -o DATA/SCENE.zarr`` names
    it): scenes the model has probably seen, on which its scores do not measure transfer."""
    from navkit.model import load_checkpoint
    from navkit.pointnav import resolve_scene
    from navkit.scene.io import SCENE_JSON

    _, info = load_checkpoint(model, device="cpu")
    paths = [*(info.get("datasets") or []), *((info.get("training") or {}).get("val") or [])]
    stems = {Path(str(path)).stem for path in paths}
    seen = []
    for scene_id in dict.fromkeys(str(s) for s in scene_ids if s is not None):
        try:
            meta = read_json(resolve_scene(scene_id, scenes_dir) / SCENE_JSON)
        except NavkitError:
            continue
        if meta.get("source") in REAL_SOURCES and str(meta.get("name")) in stems:
            seen.append(str(meta["name"]))
    return sorted(seen)


def scenes_dir_hint(scenes_dir) -> str:
    """`` (did you mean {scenes_dir} scenes/? ...)`` when ``scenes_dir`` is a scene directory (the
    ``{scenes_dir}`` field names the argument, as :class:`navkit.errors.NavkitError` shows it)."""
    scenes_dir = Path(scenes_dir)
    if (scenes_dir / "scene.json").exists():
        parent = scenes_dir.resolve().parent if str(scenes_dir.parent) in ("", ".") else scenes_dir.parent
        return f" (did you mean {{scenes_dir}} {parent}/? {scenes_dir} is a scene directory itself)"
    return ""


def run_eval(planner: str, *, scenes_dir, episodes, output, model=None, truth=(), oracle_map=False, limit=None,
             max_steps=MAX_STEPS, depth_noise=0.0, initial_scan=True, turn_angle=AGENT.turn_angle_deg, video=False,
             name=None, workers=1, overwrite=False, replace_stale=False, progress=True, ps_noise=0.0,
             max_detour=None, fallback_after=None, max_re=None, ps_bias=None, estimate_once=False,
             replan_every=None) -> dict:
    """Evaluate ``planner`` as ``navkit eval`` does; return the summary (:func:`evaluate_planner`).

    ``truth`` (some of :data:`navkit.planners.TRUTH_HEADS`) is for lsp-truth only: those estimates
    come from the labeller and the others from ``model``; all three is the plain lsp-truth run.
    ``model`` is for the lsp planner, and lsp-truth with some ``truth``; they default to the
    model shipped with navkit, and the other planners refuse one. ``ps_noise`` (lsp and
    lsp-truth only) makes their P_S wrong on purpose (:class:`navkit.planners.PSNoise`);
    ``max_detour`` (the same two) bounds how far from the optimistic route a decision may head
    (:class:`navkit.planners.LSPPlanner`), ``fallback_after`` makes them plan optimistically
    once the robot has travelled that many times the straight line to the goal, and ``max_re``
    caps each frontier's R_E at that many metres; ``ps_bias`` adds that much to each P_S's logit
    (a prior towards optimism where positive), and ``replan_every`` has them decide on one step in
    that many, keeping a frontier decision between. The lsp planner takes each of these five that is
    None from the model's planner settings (``navkit tune``), when it has them: the shipped
    model's too, when ``model`` is None; pass :data:`NO_SETTING` (``"none"``) to run without one
    all the same. lsp-truth takes none of them from the model (its estimates are not all the
    model's), and :func:`evaluate_planner` takes an :class:`EvalConfig`'s as they are. ``estimate_once`` (lsp only) has the network
    estimate each frontier once, while its cells stay the same, instead of every step."""
    from navkit.errors import BadArgument
    from navkit.planners import TRUTH_HEADS

    unknown = [head for head in truth if head not in TRUTH_HEADS]
    if unknown:
        raise BadArgument(f"{', '.join(unknown)} is not an estimate; name some of {', '.join(TRUTH_HEADS)}", "truth")
    truth = tuple(head for head in TRUTH_HEADS if head in truth) or None
    if truth is not None and planner != "lsp-truth":
        raise BadArgument("only the lsp-truth planner takes true estimates", "truth")
    if truth == TRUTH_HEADS:
        truth = None  # all three: the plain lsp-truth run
    partial = planner == "lsp-truth" and truth is not None
    if (planner == "lsp" or partial) and model is None:
        from navkit.model import shipped_model_path

        model = shipped_model_path()
    if not (planner == "lsp" or partial) and model is not None:
        raise BadArgument("only the lsp planner (and lsp-truth with {truth}) uses a model", "model",
                          options=["truth"])
    given = {"max_detour": max_detour, "fallback_after": fallback_after, "max_re": max_re, "ps_bias": ps_bias,
             "replan_every": replan_every}
    for key, value in given.items():
        if isinstance(value, str) and value != NO_SETTING:
            raise BadArgument(f"must be a number or {NO_SETTING!r}, got {value!r}", key)
    from_model, tuned_map, tuned_turn_angle = (), None, None
    if planner == "lsp":
        from navkit.model import require_checkpoint

        network = require_checkpoint(model, "model", device="cpu")[0]
        tuned = network.planner_settings
        from_model = tuple(key for key in EvalConfig.BOUNDS if given[key] is None and key in tuned)
        given.update({key: tuned[key] for key in from_model})
        if from_model:
            tuned_map = (network.planner_tuning or {}).get("map")
            if network.planner_tuning:  # (a record without the angle: tuned at 30 degrees)
                angle = float(network.planner_tuning.get("turn_angle", AGENT.turn_angle_deg))
                tuned_turn_angle = angle if angle != float(turn_angle) else None
    bounds = {key: None if value is None or value == NO_SETTING else float(value) for key, value in given.items()}
    # Absolute, so that a resume, `seen_scenes` and `navkit show` read the same files from any directory.
    config = EvalConfig(planner=planner, scenes_dir=os.path.abspath(scenes_dir), episodes=os.path.abspath(episodes),
                        oracle_map=oracle_map, model=os.path.abspath(model) if model else None, max_steps=max_steps,
                        video=video, depth_noise=depth_noise, initial_scan=initial_scan, truth=truth, turn_angle=turn_angle,
                        ps_noise=float(ps_noise), estimate_once=bool(estimate_once), from_model=from_model,
                        tuned_map=tuned_map, tuned_turn_angle=tuned_turn_angle, **bounds)
    return evaluate_planner(config, output, workers=workers, limit=limit, overwrite=overwrite,
                            replace_stale=replace_stale, progress=progress, name=name)


#: The value of a bound (``max_detour``, ``fallback_after``, ``max_re``, ``ps_bias``, ``replan_every``) that runs the lsp
#: planner without it even where the model carries a tuned one (``navkit eval --max-re none``).
NO_SETTING = "none"


#: Why a planner other than lsp and lsp-truth refuses each of :attr:`EvalConfig.BOUNDS`.
_BOUND_REFUSALS = {
    "max_detour": "only the lsp and lsp-truth planners weigh frontiers, so only they take a detour bound",
    "fallback_after": "only the lsp and lsp-truth planners can fall back on optimism, so only they take a "
                      "travel budget",
    "max_re": "only the lsp and lsp-truth planners estimate R_E, so only they take an R_E cap",
    "ps_bias": "only the lsp and lsp-truth planners estimate P_S, so only they take a P_S bias",
    "replan_every": "only the lsp and lsp-truth planners make decisions they can keep, so only they take a "
                    "decision interval",
}


def evaluate_planner(config: EvalConfig, out_dir, *, workers=1, limit=None, overwrite=False, replace_stale=False,
                     progress=True, name: str | None = None) -> dict:
    """Run (or resume) an evaluation; return the summary.

    ``name``, when given, is the row's name in :mod:`navkit.stages.report`'s table (a label, not part
    of the run's identity: a run resumes whatever it is called).

    A folder holding a run of the same configuration and the same input contents resumes it.
    One holding any other run is refused, or replaced when ``replace_stale`` (what a workflow
    manager wants: resume a killed job, start over when the model or episodes changed);
    ``overwrite`` always starts over."""
    from tqdm import tqdm

    from navkit.errors import BadArgument
    from navkit.metrics import summarize
    from navkit.pointnav import check_unique_ids, read_episodes

    out_dir = Path(out_dir)
    if config.planner not in ("lsp", "lsp-truth"):
        # Checked here, for the CLI and for an EvalConfig alike: the other planners would
        # ignore these options and the run would still record them.
        if config.ps_noise:
            raise BadArgument("only the lsp and lsp-truth planners estimate P_S, so only they take P_S noise",
                              "ps_noise")
        for key in config.bounds():  # the first one given is refused
            raise BadArgument(_BOUND_REFUSALS[key], key)
    for key, value in config.bounds().items():  # (only lsp and lsp-truth have bounds: they load torch anyway)
        from navkit.model import WHOLE_SETTINGS

        if not math.isfinite(value):
            what = "logit shift" if key == "ps_bias" else "number"
            raise BadArgument(f"must be a finite {what}, got {value}; pass a number, or none for none", key)
        if key in WHOLE_SETTINGS and not (value >= 1 and float(value).is_integer()):
            raise BadArgument(f"must be a whole number of steps, at least 1, got {value:g}", key)
    if config.estimate_once and config.planner != "lsp":
        raise BadArgument("only the lsp planner estimates frontiers with its network, so only it can keep an "
                          "estimate per frontier", "estimate_once")
    if config.truth is not None:
        # Checked here, not first in the workers that build the planner.
        from navkit.planners import check_truth

        if config.planner != "lsp-truth":
            raise NavkitError(f"only the lsp-truth planner takes true estimates, not {config.planner}")
        check_truth(tuple(config.truth), has_model=config.model is not None)
    episodes = read_episodes(config.episodes, validate=False)
    if not episodes:  # before any output exists
        raise NavkitError(f"{config.episodes} holds no episodes; write some with navkit episodes")
    check_unique_ids(episodes, config.episodes)  # rows, resumes and pictures know an episode by scene and id
    if limit is not None:
        episodes = episodes[:limit]
    from navkit.pointnav import validate_episode

    problems = [validate_episode(e) for e in episodes]
    if problems and all(problems):  # before any output exists; some malformed ones are recorded as invalid
        raise NavkitError(f"none of the {len(episodes)} episodes of {config.episodes} is well formed (the first: "
                          f"{problems[0]}); fix the file, or write one with navkit episodes")
    check_scenes(episodes, config.scenes_dir)  # before any output exists
    # The scenes themselves too: one reached through a link in --scenes-dir lies elsewhere.
    check_not_an_input(out_dir, (config.scenes_dir, config.episodes, config.model,
                                 *episode_scene_dirs(episodes, config.scenes_dir)), overwrite=overwrite)
    run_path = out_dir / "run.json"
    rows_path = out_dir / "episodes.jsonl"
    if not overwrite and (out_dir.is_file() or (out_dir.is_dir() and not run_path.exists() and any(out_dir.iterdir()))):
        if (out_dir / "scene.json").is_file():  # --overwrite would delete it: not offered
            raise NavkitError(f"{out_dir} is a scene directory; write the eval run to another folder")
        what = "a file" if out_dir.is_file() else "a folder that holds no eval run"
        raise NavkitError(f"{out_dir} exists and is {what}; use another output folder, or pass {{overwrite}} "
                          "to replace it", flags=["overwrite"])
    inputs = [describe_input(config.episodes)] + ([describe_input(config.model)] if config.model else [])
    previous = read_json(run_path) if run_path.exists() and not overwrite else None
    stale = _stale_reason(previous, config, inputs, out_dir) if previous is not None else None
    if stale is not None and not replace_stale:
        raise NavkitError(f"{out_dir} holds a run with {stale}; use another output folder, "
                          "or pass {overwrite} (or {replace_stale}) to start over", flags=["overwrite", "replace_stale"])
    beyond = []
    if limit is not None and stale is None and not overwrite:
        # The summary covers the first `limit` episodes, while compare pairs every finished
        # one: a smaller limit than the folder's would leave the two disagreeing.
        _drop_torn_tail(rows_path)
        rows = read_rows(rows_path)
        beyond = [r for r in rows if int(r.get("index", 0)) >= limit]
        if beyond and not replace_stale:
            raise BadArgument(f"{out_dir} holds {len(rows)} finished episodes, reaching past the first {limit}; "
                              f"pass a limit of at least {max(int(r.get('index', 0)) for r in rows) + 1} (or none) "
                              "to resume it, {replace_stale} to keep only the first ones, or {overwrite} to start "
                              "over", "limit", flags=["overwrite", "replace_stale"])
        if beyond:  # a workflow's lowered limit: the rows of the first `limit` episodes stay
            with atomic_path(rows_path, overwrite=True) as tmp:
                tmp.write_text("".join(json.dumps(r) + "\n" for r in rows if int(r.get("index", 0)) < limit))
            _drop_outputs(out_dir, beyond)  # no picture or video of an episode the run no longer holds
    if not name and previous is not None and stale is None:
        name = previous.get("name")  # a resume without --name keeps the row name it began with
    if overwrite or stale is not None:
        check_parent(out_dir)  # before the removal, which an unwritable parent would stop half-way
        remove_path(out_dir)
    make_folder(out_dir)
    write_json(run_path, {"kind": "eval_run", "navkit_version": __version__, "config": config.comparable(),
                          "video": config.video, "inputs": inputs, "num_episodes": len(episodes),
                          "relative": {key: relative_record(getattr(config, key), out_dir) for key in PATH_FIELDS
                                       if getattr(config, key)},
                          **({"name": str(name)} if name else {})}, overwrite=True)
    _drop_torn_tail(rows_path)
    done = {episode_key(r) for r in read_rows(rows_path)}
    tasks = [(i, e, str(out_dir)) for i, e in enumerate(episodes)
             if not (isinstance(e, dict) and episode_key(e) in done)]
    tasks.sort(key=lambda t: (str(t[1].get("scene_id")) if isinstance(t[1], dict) else "", t[0]))
    if progress and beyond:
        print(f"eval: dropped the rows of {counted(len(beyond), 'episode')} beyond the first {limit} from {out_dir}",
              file=sys.stderr, flush=True)
    if progress and stale is not None:
        print(f"eval: starting over in {out_dir}: it held a run with {stale}", file=sys.stderr, flush=True)
    elif progress and len(tasks) < len(episodes):
        print(f"eval: resuming {out_dir}: {len(episodes) - len(tasks)} of {len(episodes)} episodes already done",
              file=sys.stderr, flush=True)
    if tasks:  # a summary.json is of a finished run: an earlier pass's must not outlive a killed resume
        (out_dir / "summary.json").unlink(missing_ok=True)
    bar = tqdm(total=len(episodes), initial=len(episodes) - len(tasks), desc=f"eval {config.planner}",
               unit="episode", disable=not progress)
    # The bar shows the running means over the valid episodes so far (resumed ones included).
    running = [[r["success"], r["spl"]] for r in read_rows(rows_path) if r.get("valid")]
    with open(rows_path, "a") as handle:
        def record(row):
            handle.write(json.dumps(row) + "\n")
            handle.flush()
            if row.get("valid"):
                running.append([row["success"], row["spl"]])
                success, spl = 100 * np.mean(running, axis=0)
                bar.set_postfix_str(f"success {success:.0f}%, mean SPL {spl:.1f}", refresh=False)
            bar.update(1)

        with task_results(_run_one, tasks, workers=workers, initializer=_init_worker, initargs=(config,),
                          ordered=False) as rows:
            for row in rows:
                record(row)
    bar.close()
    keys = {episode_key(e) for e in episodes if isinstance(e, dict)}
    rows = sorted((r for r in read_rows(rows_path) if f"{r.get('scene_id')}::{r.get('episode_id')}" in keys),
                  key=lambda r: r.get("index", 0))
    summary = summarize(rows)
    if config.truth is not None:
        summary["truth"] = list(config.truth)
    if config.ps_noise:
        summary["ps_noise"] = config.ps_noise
    summary.update(config.bounds())
    if config.from_model:
        summary["from_model"] = list(config.from_model)
        if config.tuned_map:
            summary["tuned_map"] = config.tuned_map
        if config.tuned_turn_angle is not None:
            summary["tuned_turn_angle"] = config.tuned_turn_angle
    if config.estimate_once:
        summary["estimate_once"] = True
    if config.model:
        summary["seen_scenes"] = seen_scenes(config.model, [r.get("scene_id") for r in rows], config.scenes_dir)
    if name:
        summary["name"] = str(name)
    summary.update({"planner": config.planner, "turn_angle": config.turn_angle,
                    "map": config.map_kind(),
                    "invalid": [{"episode_id": r["episode_id"], "scene_id": r["scene_id"],
                                 "reason": r.get("invalid_reason")} for r in rows if not r.get("valid")],
                    "mean_steps": float(np.mean([r["steps"] for r in rows if r.get("valid")] or [0])),
                    "mean_wall_time_s": float(np.mean([r["wall_time_s"] for r in rows if r.get("valid")] or [0]))})
    write_json(out_dir / "summary.json", summary, overwrite=True)
    return summary


def format_summary(summary: dict) -> str:
    """The printed table: Success, SPL, SoftSPL in percent with 95 % intervals."""
    truth = f" with true {', '.join(summary['truth'])}" if summary.get("truth") else ""
    if summary.get("turn_angle", 30.0) != AGENT.turn_angle_deg:
        truth += f", {summary['turn_angle']:g} degree turns"
    truth += robustness_suffix(summary)
    lines = [f"{summary['planner']}{truth} ({summary['map']} map): {counted(summary['num_valid'], 'valid episode')}, "
             f"{summary['num_invalid']} invalid",
             f"{'metric':<10}{'mean %':>9}{'95% CI':>18}"]
    if summary.get("from_model"):
        tuned = tuned_settings(summary)
        where = f", {summary['tuned_map']} map" if summary.get("tuned_map") else ""
        lines.insert(1, f"the model's tuned settings (navkit tune{where}): {tuned}")
    for name in ("success", "spl", "softspl"):
        entry = summary.get(name)
        if entry and entry.get("mean") is not None:
            interval = "[{:.1f}, {:.1f}]".format(entry["ci_low"], entry["ci_high"])
            lines.append(f"{name:<10}{entry['mean']:>9.1f}{interval:>18}")
        else:
            lines.append(f"{name:<10}{'-':>9}")
    return "\n".join(lines)


def format_invalid(summary: dict, scenes_dir=None, *, cli: bool = False) -> list[str]:
    """One line per kind of reason the summary's invalid episodes were left out, most common
    first: ``"3 episodes invalid: scene 'x' not found under ..."``. Reasons that differ only in
    coordinates (``start [1.0, 0.0, 2.0] is not navigable ...``) are one kind, shown by its
    first reason and the number of episodes. A missing scene adds the hint of :func:`scenes_dir_hint`,
    naming the argument for the CLI when ``cli``."""
    import re

    kinds: dict[str, list[str]] = {}
    scenes: dict[str, set] = {}
    for entry in summary.get("invalid", []):
        reason = str(entry.get("reason") or "no reason recorded")
        kind = re.sub(r"\[[^\]]*\]", "[...]", reason)
        if "made on another scene" in kind:  # one kind over every scene and distance
            kind = re.sub(r"\d+(\.\d+)? m\b", "N m", re.sub(r" in scene .*?: the episode", ": the episode", kind))
        kinds.setdefault(kind, []).append(reason)
        scenes.setdefault(kind, set()).add(str(entry.get("scene_id")))
    lines = []
    for kind, reasons in sorted(kinds.items(), key=lambda item: -len(item[1])):
        n = len(reasons)
        hint = scenes_dir_hint(scenes_dir) if scenes_dir is not None and "not found under" in kind else ""
        if "made on another scene" in kind:  # the same scene's episodes that still agreed ran there too
            named = sorted(scenes[kind])
            hint = (f"; the other episodes of {', '.join(named[:3])}{', ...' if len(named) > 3 else ''} were run "
                    "there too, and their figures are suspect")
        hint = NavkitError(hint, options=["scenes_dir"]).render(cli=cli)
        lines.append(f"{n} episode{'s' if n != 1 else ''} invalid: {reasons[0]}"
                     f"{' (and alike)' if len(set(reasons)) > 1 else ''}{hint}")
    return lines
