"""PointNav episodes in Habitat's PointNav-v1 dataset format: making, checking, reading, writing.

File format (``.json.gz``, as habitat-lab reads it)::

    {"episodes": [
        {"episode_id": "0",                       # str, unique within the file
         "scene_id": "apartment_0007",            # str, see resolve_scene
         "start_position": [x, y, z],             # metres, Habitat world frame
         "start_rotation": [0, sin(t/2), 0, cos(t/2)],   # [x, y, z, w], yaw t
         "info": {"geodesic_distance": 7.31,      # metres, exact shortest path start to goal
                  "difficulty": "medium"},        # easy | medium | hard
         "goals": [{"position": [x, y, z], "radius": 0.2}],
         "shortest_paths": null,
         "start_room": null}
    ]}

The sampling (habitat-lab's generator) is :mod:`navkit.episode_sampling`; the stage writing an
episodes file is :mod:`navkit.stages.episodes`.

Difficulty by geodesic distance, with the thresholds of the generator that made Habitat's
PointNav-v1 Gibson / MP3D sets (habitat-lab's current generator writes no difficulty):
easy below 6 m, medium from 6 m to below 8 m, hard from 8 m.
"""

from __future__ import annotations

import math
from pathlib import Path, PurePosixPath

import numpy as np

from navkit.artifacts import read_json, write_json
from navkit.errors import NavkitError
from navkit.geometry import quat_to_yaw, yaw_to_quat

#: Keys of every episode, as habitat-lab's PointNav-v1 files hold them.
EPISODE_KEYS = ("episode_id", "scene_id", "start_position", "start_rotation", "info", "goals",
                "shortest_paths", "start_room")
#: Keys an episode must have to be read; the others are optional (habitat-lab defaults them).
REQUIRED_KEYS = ("episode_id", "scene_id", "start_position", "start_rotation", "goals")
DIFFICULTIES = ("easy", "medium", "hard")
#: Upper geodesic bounds (metres, exclusive) of "easy" and "medium".
EASY_BELOW = 6.0
MEDIUM_BELOW = 8.0
GOAL_RADIUS = 0.2


def difficulty(geodesic: float) -> str:
    """Habitat PointNav-v1 difficulty of an episode of this geodesic length (metres).

    >>> difficulty(5.99), difficulty(6.0), difficulty(8.0)
    ('easy', 'medium', 'hard')
    """
    if geodesic < EASY_BELOW:
        return "easy"
    if geodesic < MEDIUM_BELOW:
        return "medium"
    return "hard"


def make_episode(*, episode_id, scene_id: str, start_position, start_yaw: float, goal_position,
                 geodesic: float, goal_radius: float | None = GOAL_RADIUS) -> dict:
    """One episode dict with exactly Habitat's PointNav-v1 keys."""
    return {
        "episode_id": str(episode_id),
        "scene_id": str(scene_id),
        "start_position": [float(v) for v in start_position],
        "start_rotation": [float(v) for v in yaw_to_quat(start_yaw)],
        "info": {"geodesic_distance": float(geodesic), "difficulty": difficulty(geodesic)},
        "goals": [{"position": [float(v) for v in goal_position],
                   "radius": None if goal_radius is None else float(goal_radius)}],
        "shortest_paths": None,
        "start_room": None,
    }


# --------------------------------------------------------------------------- validation and I/O


def _is_vector(value, size: int) -> bool:
    return (isinstance(value, (list, tuple)) and len(value) == size
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value))


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def validate_episode(episode) -> str | None:
    """The first problem with one episode dict, or ``None`` when it is a valid PointNav-v1 episode.

    Required: ``episode_id`` (str), ``scene_id`` (str), ``start_position`` (3 numbers),
    ``start_rotation`` (unit quaternion, 4 numbers), ``goals`` (non-empty list of
    ``{"position": 3 numbers, "radius": number or null}``). Optional: ``info`` (a dict;
    ``geodesic_distance`` a non-negative number, ``difficulty`` easy / medium / hard when
    present), ``shortest_paths``, ``start_room``.

    >>> validate_episode({"episode_id": "0"})
    "missing key 'scene_id'"
    """
    if not isinstance(episode, dict):
        return f"is a {type(episode).__name__}, not an object"
    for key in REQUIRED_KEYS:
        if key not in episode:
            return f"missing key {key!r}"
    if not isinstance(episode["episode_id"], str):
        return f"'episode_id' must be a string, got {episode['episode_id']!r}"
    if not isinstance(episode["scene_id"], str) or not episode["scene_id"]:
        return f"'scene_id' must be a non-empty string, got {episode['scene_id']!r}"
    if not _is_vector(episode["start_position"], 3):
        return f"'start_position' must be 3 finite numbers [x, y, z], got {episode['start_position']!r}"
    rotation = episode["start_rotation"]
    if not _is_vector(rotation, 4):
        return f"'start_rotation' must be 4 finite numbers [x, y, z, w], got {rotation!r}"
    if abs(math.sqrt(sum(v * v for v in rotation)) - 1.0) > 1e-3:
        return f"'start_rotation' {rotation!r} is not a unit quaternion"
    goals = episode["goals"]
    if not isinstance(goals, list) or not goals:
        return f"'goals' must be a non-empty list, got {goals!r}"
    for index, goal in enumerate(goals):
        if not isinstance(goal, dict) or "position" not in goal:
            return f"goals[{index}] must be an object with a 'position'"
        if not _is_vector(goal["position"], 3):
            return f"goals[{index}].position must be 3 finite numbers [x, y, z], got {goal['position']!r}"
        radius = goal.get("radius")
        if radius is not None and not (_is_number(radius) and radius >= 0):
            return f"goals[{index}].radius must be null or a non-negative number, got {radius!r}"
    info = episode.get("info")
    if info is not None:
        if not isinstance(info, dict):
            return f"'info' must be an object or null, got {info!r}"
        if "geodesic_distance" in info and not (_is_number(info["geodesic_distance"])
                                                and info["geodesic_distance"] >= 0):
            return f"info.geodesic_distance must be a non-negative number, got {info['geodesic_distance']!r}"
        if "difficulty" in info and info["difficulty"] not in DIFFICULTIES:
            return f"info.difficulty must be one of {', '.join(DIFFICULTIES)}, got {info['difficulty']!r}"
    return None


def _episodes_list(data, path) -> list:
    if not isinstance(data, dict) or not isinstance(data.get("episodes"), list):
        raise NavkitError(f"{path} is not a PointNav-v1 dataset: expected an object with an 'episodes' list; "
                          "regenerate it with `navkit episodes`")
    return data["episodes"]


def read_episodes(path, *, validate: bool = True) -> list[dict]:
    """Read a PointNav-v1 ``.json.gz`` (or ``.json``) file's episodes.

    Parameters
    ----------
    validate : bool
        Check every episode with :func:`validate_episode` and raise on the first bad one,
        then that no two share a scene and an id (:func:`check_unique_ids`). Pass ``False``
        to get them all and record bad ones individually (the evaluator, which checks ids).

    Raises
    ------
    NavkitError
        Unreadable file, no ``episodes`` list, or (when validating) a bad episode, naming it.
    """
    episodes = _episodes_list(read_json(path), path)
    if validate:
        for index, episode in enumerate(episodes):
            problem = validate_episode(episode)
            if problem is not None:
                name = episode.get("episode_id", "?") if isinstance(episode, dict) else "?"
                raise NavkitError(f"{path}: episode {index} (id {name!r}): {problem}; fix or regenerate the file")
        check_unique_ids(episodes, path)
    return episodes


def check_unique_ids(episodes, path) -> None:
    """Refuse episodes of which two share a scene and an ``episode_id``: runs, resumes and
    paired comparisons know an episode by the two (Habitat's files repeat ids across scenes,
    never within one).

    >>> check_unique_ids([{"scene_id": "a", "episode_id": "0"}, {"scene_id": "b", "episode_id": "0"}], "e.json")
    >>> check_unique_ids([{"scene_id": "a", "episode_id": "0"}, {"scene_id": "a", "episode_id": 0}], "e.json")
    Traceback (most recent call last):
    ...
    navkit.errors.NavkitError: e.json: episodes 0 and 1 of scene 'a' share the id '0'; give each episode of a scene its own id (navkit episodes numbers them)
    """
    seen = {}
    for index, episode in enumerate(episodes):
        if not isinstance(episode, dict) or "episode_id" not in episode:
            continue  # (malformed: validate_episode says so)
        key = (str(episode.get("scene_id")), str(episode["episode_id"]))
        if key in seen:
            raise NavkitError(f"{path}: episodes {seen[key]} and {index} of scene {key[0]!r} share the id {key[1]!r}; "
                              "give each episode of a scene its own id (navkit episodes numbers them)")
        seen[key] = index


def check_episodes_output(path, overwrite: bool = False, inputs=()) -> None:
    """Refuse ``path`` as an episodes file to write (:func:`navkit.artifacts.check_output`):
    one that exists without ``overwrite``, a name not ending in .json.gz or .json, or (with
    ``inputs``, the scenes sampled) one that is, or with ``overwrite`` lies inside, an input."""
    from navkit.artifacts import check_output

    check_output(path, overwrite, suffixes=(".json.gz", ".json"), what="an episodes file", inputs=inputs)


def write_episodes(path, episodes, *, overwrite: bool = False) -> None:
    """Write episodes atomically as a PointNav-v1 file (gzip when ``path`` ends in ``.gz``)."""
    check_episodes_output(path, overwrite)
    episodes = list(episodes)
    for index, episode in enumerate(episodes):
        problem = validate_episode(episode)
        if problem is not None:
            raise NavkitError(f"episode {index} cannot be written: {problem}")
    write_json(path, {"episodes": episodes}, overwrite=overwrite)


def start_yaw(episode: dict) -> float:
    """Heading (radians, 0 faces -z, positive to the left) of an episode's start rotation."""
    return quat_to_yaw(episode["start_rotation"])


def goal_position(episode: dict) -> np.ndarray:
    """``[x, y, z]`` of the episode's first goal (PointNav has one)."""
    return np.asarray(episode["goals"][0]["position"], dtype=float)


def habitat_scene_id(scene_dir, relative: str | None = None) -> str:
    """The ``scene_id`` Habitat loads for a navkit scene: its ``mesh.glb``, as a path relative
    to the folder holding the scene directory (``"apt0/mesh.glb"``), or with ``relative`` (the
    scene directory's path under the dataset's scenes folder) relative to that
    (``"real/apt0/mesh.glb"``).

    Raises
    ------
    NavkitError
        When the scene has no ``mesh.glb`` (written before navkit wrote one).
    """
    from navkit.scene.io import MESH_GLB

    scene_dir = Path(scene_dir)
    if not (scene_dir / MESH_GLB).is_file():
        raise NavkitError(f"scene {scene_dir} has no {MESH_GLB}; write it with `navkit scene export-glb {scene_dir}`")
    return f"{relative or scene_dir.name}/{MESH_GLB}"


def resolve_scene(scene_id: str, scenes_dir) -> Path:
    """The scene directory an episode's ``scene_id`` names.

    Tried in order, under ``scenes_dir``:

    1. ``scene_id`` itself, as navkit writes it (the scene directory's name, or a relative path);
    2. a file of that path (``"apt0/mesh.glb"``, as ``navkit episodes --scene-id-form habitat``
       writes): the directory holding it;
    3. for a Habitat-style file id such as ``"mp3d/17DRP5sb8fy/17DRP5sb8fy.glb"`` or
       ``"data/scene_datasets/gibson/Adrian.glb"``: the directory named by the file's stem
       (``17DRP5sb8fy``, ``Adrian``), then by its parent directory's name.

    Raises
    ------
    NavkitError
        When no candidate is a directory, listing what was tried.
    """
    scenes_dir = Path(scenes_dir)
    text = str(scene_id).replace("\\", "/").strip()
    pure = PurePosixPath(text)
    if not text or pure.is_absolute() or ".." in pure.parts:
        raise NavkitError(f"scene_id {scene_id!r} must be a scene name or a relative path without '..'")
    if (scenes_dir / text).is_dir():
        return scenes_dir / text
    if (scenes_dir / text).is_file() and pure.parent.name:
        return scenes_dir / pure.parent
    candidates = [text]
    if pure.suffix:
        candidates.append(pure.stem)
        if pure.parent.name:
            candidates.append(pure.parent.name)
    for candidate in candidates[1:]:
        path = scenes_dir / candidate
        if path.is_dir():
            return path
    raise NavkitError(f"scene {scene_id!r} not found under {scenes_dir} (tried {', '.join(dict.fromkeys(candidates))}); "
                      "pass the folder holding the scene directories")
