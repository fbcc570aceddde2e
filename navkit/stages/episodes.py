"""The episodes stage: scene directories (or suite folders and a split) in, a PointNav-v1 episodes
file out (``navkit episodes``; the sampling is :mod:`navkit.episode_sampling`, the format
:mod:`navkit.pointnav`)."""

from __future__ import annotations

from navkit.errors import BadArgument

#: How the episodes' ``scene_id`` names a scene: its directory's name, or the path of its
#: mesh.glb under the scenes folder (what habitat-lab loads).
SCENE_ID_FORMS = ("name", "habitat")


def generate_episodes(scenes, out, *, num: int = 10, split: str | None = None, min_geodesic: float = 1.0,
                      max_geodesic: float = 30.0, scene_id_form: str = "name", seed: int = 0,
                      overwrite: bool = False) -> dict:
    """Sample ``num`` episodes per scene and write them to ``out`` (``.json.gz``).

    Parameters
    ----------
    scenes : list of str or Path
        Scene directories, or suite folders (with ``split``, the scenes of their
        ``<split>.txt``; :func:`navkit.stages.scene.scene_dirs`).
    num, seed, min_geodesic, max_geodesic
        As :func:`navkit.episode_sampling.sample_episodes` (``n_per_scene`` is ``num``).
    scene_id_form : "name" or "habitat"
        The episodes' ``scene_id``: the scene directory's name, or its mesh.glb's path relative
        to the folder holding the scene (:func:`navkit.pointnav.habitat_scene_id`). Either
        form samples the same episodes.

    Returns
    -------
    dict
        ``{"episodes": number written, "scenes": number of scenes}``.
    """
    from navkit.episode_sampling import sample_episodes
    from navkit.pointnav import habitat_scene_id, with_scene_ids, write_episodes
    from navkit.scene.io import load_scene
    from navkit.stages.scene import scene_dirs

    if min_geodesic >= max_geodesic:
        raise BadArgument("must be below {max_geodesic}", "min_geodesic", options=["max_geodesic"])
    if scene_id_form not in SCENE_ID_FORMS:
        raise BadArgument(f"must be one of {', '.join(SCENE_ID_FORMS)}, got {scene_id_form!r}", "scene_id_form")
    entries, habitat_ids = [], {}
    for path in scene_dirs(scenes, split):
        scene = load_scene(path)
        entries.append((scene.name, scene.gt.navigable, scene.gt.grid, scene.floor_y))
        if scene_id_form == "habitat":
            habitat_ids[scene.name] = habitat_scene_id(scene.path)
    episodes = sample_episodes(entries, n_per_scene=num, seed=seed, min_geodesic=min_geodesic,
                               max_geodesic=max_geodesic)
    if scene_id_form == "habitat":
        episodes = with_scene_ids(episodes, habitat_ids)
    write_episodes(out, episodes, overwrite=overwrite)
    return {"episodes": len(episodes), "scenes": len(entries)}
