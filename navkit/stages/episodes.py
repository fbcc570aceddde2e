"""The episodes stage: scene directories (or suite folders and a split) in, a PointNav-v1 episodes
file out (``navkit episodes``; the sampling is :mod:`navkit.episode_sampling`, the format
:mod:`navkit.pointnav`)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from navkit.errors import BadArgument

#: How the episodes' ``scene_id`` names a scene: its directory's name, or the path of its
#: mesh.glb under the scenes folder (what habitat-lab loads).
SCENE_ID_FORMS = ("name", "habitat")


def generate_episodes(scenes, out, *, num: int = 10, split: str | None = None, min_geodesic: float = 1.0,
                      max_geodesic: float = 30.0, scene_id_form: str = "name", scenes_dir=None, seed: int = 0,
                      overwrite: bool = False, progress: bool = True) -> dict:
    """Sample ``num`` episodes per scene and write them to ``out`` (``.json.gz``).

    Parameters
    ----------
    scenes : list of str or Path
        Scene directories, or suite folders (with ``split``, the scenes of their
        ``<split>.txt``; :func:`navkit.stages.scene.scene_dirs`).
    num, seed, min_geodesic, max_geodesic
        As :func:`navkit.episode_sampling.sample_scene_episodes` (``n`` is ``num``, at least
        1); a scene's episodes depend on the seed and the scene's name only.
    scene_id_form : "name" or "habitat"
        The episodes' ``scene_id``: the scene directory's name, or its mesh.glb's path relative
        to the folder holding the scene (:func:`navkit.pointnav.habitat_scene_id`). Either
        form samples the same episodes.
    scenes_dir : str or Path, optional
        The folder the episodes will be resolved under (``navkit eval --scenes-dir``): each
        ``scene_id`` is then the scene directory's path relative to it (``"real/10-0"``, or
        ``"real/10-0/mesh.glb"`` in the habitat form), so that one file can hold the scenes of
        several suites. Without it the scenes must lie in one folder and have distinct names.
    progress : bool
        Show a tqdm bar over the episodes drawn.

    Returns
    -------
    dict
        ``{"episodes": number written, "scenes": number of scenes}``.
    """
    from tqdm import tqdm

    from navkit.episode_sampling import sample_scene_episodes
    from navkit.pointnav import check_episodes_output, habitat_scene_id, write_episodes
    from navkit.scene.io import load_scene
    from navkit.stages.scene import scene_dirs

    if num < 1:
        raise BadArgument(f"must be at least 1, got {num}", "num")
    for name, value in (("min_geodesic", min_geodesic), ("max_geodesic", max_geodesic)):
        if not (np.isfinite(value) and value >= 0):  # NaN and inf too
            raise BadArgument(f"must be a finite distance of at least 0 m, got {value}", name)
    if min_geodesic >= max_geodesic:
        raise BadArgument("must be below {max_geodesic}", "min_geodesic", options=["max_geodesic"])
    if scene_id_form not in SCENE_ID_FORMS:
        raise BadArgument(f"must be one of {', '.join(SCENE_ID_FORMS)}, got {scene_id_form!r}", "scene_id_form")
    paths = scene_dirs(scenes, split)  # a scene named twice (itself and in its suite) is sampled once
    check_episodes_output(out, overwrite, inputs=(*scenes, scenes_dir, *paths))  # before the sampling, not after
    ids = scene_ids(paths, scenes_dir)
    episodes = []
    with tqdm(total=num * len(paths), desc="episodes", unit="episode", disable=not progress) as bar:
        for path, scene_id in zip(paths, ids):
            scene = load_scene(path)
            # Sampled under the scene's name, so a scene's episodes are the same in a file of its own
            # suite and in one that mixes suites (only the id written differs).
            drawn = sample_scene_episodes(scene.name, scene.gt.navigable, scene.gt.grid, scene.floor_y, n=num,
                                          seed=seed, min_geodesic=min_geodesic, max_geodesic=max_geodesic,
                                          first_id=len(episodes), on_episode=bar.update)
            written_id = habitat_scene_id(scene.path, scene_id) if scene_id_form == "habitat" else scene_id
            episodes += [{**episode, "scene_id": written_id} for episode in drawn]
    write_episodes(out, episodes, overwrite=overwrite)
    return {"episodes": len(episodes), "scenes": len(paths)}


def scene_ids(paths, scenes_dir=None) -> list[str]:
    """The ``scene_id`` an episodes file gives each scene directory of ``paths``: its path
    relative to ``scenes_dir`` (POSIX; as given, or where only that holds it, with the links
    above the scene directory resolved in both) or, without one, its directory's name.

    Raises
    ------
    BadArgument
        A scene not under ``scenes_dir``; or, without it, scenes in more than one folder (no
        single ``--scenes-dir`` would resolve them all by name).
    """
    from navkit.scene.io import scene_location

    def under(path, root):
        relative = os.path.relpath(path, root)
        return None if relative == "." or relative.split(os.sep)[0] == ".." else relative

    if scenes_dir is not None:
        ids = []
        for path in paths:
            path = os.path.abspath(path)
            relative = (under(path, os.path.abspath(scenes_dir))
                        or under(scene_location(path), os.path.realpath(scenes_dir)))
            if relative is None:
                raise BadArgument(f"must hold every scene, and {path} is not under it; pass the folder that "
                                  "holds all the scene directories (or suites) given", "scenes_dir")
            ids.append(Path(relative).as_posix())
        return ids
    ids = [Path(path).name for path in paths]
    folders = list(dict.fromkeys(Path(os.path.abspath(path)).parent for path in paths))
    if len(folders) > 1:
        raise BadArgument(f"the scenes lie in {len(folders)} folders ({', '.join(map(str, folders[:3]))}"
                          f"{', ...' if len(folders) > 3 else ''}), which no single eval --scenes-dir resolves by "
                          "name; pass {scenes_dir}, a folder holding them all (scene ids are then paths under it)",
                          "scenes", options=["scenes_dir"])
    return ids
