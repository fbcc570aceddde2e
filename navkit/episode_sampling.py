"""Sampling PointNav episodes on a scene's navigable grid (the episodes' format, and their
difficulty, is :mod:`navkit.pointnav`).

Sampling follows habitat-lab's ``pointnav_generator`` (read to learn, not copied):

- start and goal lie on the same floor (one ``floor_y`` per scene, so always true here) and
  the same navigable island, at cell centres of the navigable grid;
- the geodesic distance lies in ``[min_geodesic, max_geodesic]`` (Habitat: 1 and 30 m);
- near-straight episodes, geodesic / Euclidean ratio below ``ratio_threshold`` (1.1), are
  kept only with probability ``20 * (ratio - 0.98) ** 2`` (0.008 at ratio 1, 0.288 at 1.1),
  Habitat's ``_ratio_sample_rate``;
- starts lie on the largest island of the navigable grid (4-connected, as
  :mod:`navkit.geodesic` passes the front); Habitat instead drops points whose island radius
  is under 1.5 m, and navkit's scene maps already hold only their largest island;
- the start yaw is uniform in [0, 2 pi), written as ``[0, sin(t/2), 0, cos(t/2)]``;
- the goal radius is 0.2 m (Habitat writes its success distance there).

The geodesic distance is the exact shortest path through the navigable cells
(:mod:`navkit.shortest_path`), as Habitat's is on its navmesh. Habitat samples the goal first
and tries up to 10 starts; geodesic distance is symmetric, so here one fast-marching distance
field is computed per start, and up to ``goals_per_start`` goals are drawn from the cells
whose field value may pass the bounds (the field runs a few per cent long), each kept only
when its exact distance does. For a given start, drawing uniformly among those cells and
rejecting the ones out of bounds is the same as Habitat's uniform draw over navigable points
followed by rejection, and far cheaper. Over the episodes as a whole the first points are
weighted slightly differently: Habitat gives up a first point after 10 draws that miss the
bounds, while here a start with few cells in bounds still gets its goals (on a generated
apartment the two schemes' median geodesic read 9.50 and 9.56 m; docs/habitat.md).
"""

from __future__ import annotations

import math
import zlib

import numpy as np

from navkit.errors import NavkitError
from navkit.geodesic import distance_field
from navkit.grid import GridSpec, largest_component
from navkit.pointnav import GOAL_RADIUS, make_episode
from navkit.shortest_path import shortest_paths


def ratio_keep_probability(ratio: float, ratio_threshold: float = 1.1) -> float:
    """Probability Habitat keeps an episode of geodesic / Euclidean ``ratio`` (1 above the threshold)."""
    if ratio >= ratio_threshold:
        return 1.0
    return min(1.0, 20.0 * (ratio - 0.98) ** 2)


def _scene_rng(seed: int, scene_id: str) -> np.random.Generator:
    # One stream per (seed, scene name): a scene's episodes do not change when other scenes
    # are added to or removed from the list.
    return np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(scene_id.encode())]))


def sample_scene_episodes(scene_id: str, navigable, grid: GridSpec, floor_y: float, *, n: int, seed: int,
                          min_geodesic: float = 1.0, max_geodesic: float = 30.0, ratio_threshold: float = 1.1,
                          goals_per_start: int = 10, max_starts: int | None = None,
                          goal_radius: float | None = GOAL_RADIUS, first_id: int = 0, on_episode=None) -> list[dict]:
    """``n`` episodes of one scene (see the module docstring); deterministic for ``seed``.
    ``on_episode``: called with no arguments after each episode is drawn (a progress bar's update).

    Raises
    ------
    NavkitError
        When fewer than ``n`` episodes pass after ``max_starts`` starts (default ``50 * n``):
        the navigable map is too small for the distance bounds.
    """
    navigable = np.asarray(navigable)
    if navigable.dtype != bool or navigable.shape != grid.shape:
        raise NavkitError(f"scene {scene_id!r}: navigable must be a bool array of the grid's shape {grid.shape}, "
                          f"got {navigable.dtype} {navigable.shape}")
    if not 0 <= min_geodesic < max_geodesic:
        raise NavkitError(f"need 0 <= min_geodesic < max_geodesic, got {min_geodesic} and {max_geodesic}")
    rng = _scene_rng(seed, scene_id)
    island = largest_component(navigable)
    start_cells = np.argwhere(island)
    if len(start_cells) == 0:
        raise NavkitError(f"scene {scene_id!r} has no navigable cell; check its gt_maps")
    max_starts = 50 * n if max_starts is None else max_starts
    paths = shortest_paths(island, grid)
    # Fast marching only proposes goals: its distances run a few per cent long (and at most
    # half a cell short), so every cell whose exact distance may lie in the bounds is a
    # candidate, and the exact distance of the one drawn decides.
    field_low = min_geodesic - 0.5 * grid.resolution
    field_high = max_geodesic * (1.0 + 2.0 * paths.FIELD_SLACK) + 2.0 * paths.FIELD_SLACK_CELLS * grid.resolution
    episodes: list[dict] = []
    for _ in range(max_starts):
        if len(episodes) >= n:
            break
        start = start_cells[rng.integers(len(start_cells))]
        field = distance_field(island, start[None, :], resolution=grid.resolution, max_distance=field_high)
        candidates = np.argwhere((field >= field_low) & (field <= field_high))
        if len(candidates) == 0:
            continue
        sx, sz = grid.cell_centre(start[0], start[1])
        for _ in range(goals_per_start):
            goal = candidates[rng.integers(len(candidates))]
            gx, gz = grid.cell_centre(goal[0], goal[1])
            # Searched from the goal towards the start, whose field guides the search.
            geodesic = paths.distance((gx, gz), (sx, sz), field=field)
            euclid = math.hypot(float(gx - sx), float(gz - sz))
            # Draw the keep test for every candidate, like Habitat, so the random stream
            # does not depend on which branch was taken.
            keep_draw = rng.random()
            if not min_geodesic <= geodesic <= max_geodesic:
                continue
            if euclid > 0 and keep_draw < ratio_keep_probability(geodesic / euclid, ratio_threshold):
                yaw = rng.uniform(0.0, 2.0 * np.pi)
                episodes.append(make_episode(
                    episode_id=first_id + len(episodes), scene_id=scene_id,
                    start_position=(sx, floor_y, sz), start_yaw=yaw, goal_position=(gx, floor_y, gz),
                    geodesic=geodesic, goal_radius=goal_radius))
                if on_episode is not None:
                    on_episode()
                break
    if len(episodes) < n:
        raise NavkitError(f"scene {scene_id!r}: only {len(episodes)} of {n} episodes with geodesic distance in "
                          f"[{min_geodesic}, {max_geodesic}] m after {max_starts} starts; lower min_geodesic "
                          "or check the scene's navigable map")
    return episodes


def sample_episodes(scenes, *, n_per_scene: int, seed: int, min_geodesic: float = 1.0, max_geodesic: float = 30.0,
                    ratio_threshold: float = 1.1, goals_per_start: int = 10, max_starts: int | None = None,
                    goal_radius: float | None = GOAL_RADIUS) -> list[dict]:
    """PointNav-v1 episodes for several scenes, ``n_per_scene`` each, ids "0", "1", ... in order.

    Parameters
    ----------
    scenes : list of (scene_id, navigable, grid, floor_y)
        ``scene_id`` is written as the episodes' ``scene_id`` (navkit: the scene directory's
        name); ``navigable`` a bool (R, C) grid on ``grid``; ``floor_y`` the floor height
        given to every position.
    n_per_scene, seed : int
        A scene's episodes depend only on ``seed`` and its ``scene_id``.
    min_geodesic, max_geodesic : float
        Bounds (metres) of the start-goal geodesic distance.
    ratio_threshold : float
        Episodes with geodesic / Euclidean below it are mostly rejected (Habitat's rule).

    Returns
    -------
    list of episode dicts (Habitat's keys, see :mod:`navkit.pointnav`).
    """
    if n_per_scene < 1:
        raise NavkitError(f"n_per_scene must be at least 1, got {n_per_scene}")
    episodes: list[dict] = []
    for scene_id, navigable, grid, floor_y in scenes:
        episodes += sample_scene_episodes(
            scene_id, navigable, grid, float(floor_y), n=n_per_scene, seed=seed, min_geodesic=min_geodesic,
            max_geodesic=max_geodesic, ratio_threshold=ratio_threshold, goals_per_start=goals_per_start,
            max_starts=max_starts, goal_radius=goal_radius, first_id=len(episodes))
    return episodes
