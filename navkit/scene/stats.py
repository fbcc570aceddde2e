"""How big, how branched and how winding scenes are (``navkit scene stats``; docs/scenes.md).

Per scene, from its ground-truth maps and its scene.json metadata:

- ``free_area_m2``: free cells (occupancy 2) times the cell area; ``navigable_area_m2`` the same
  for the navigable cells (free space eroded by the agent radius, main island only).
- ``width_m`` x ``depth_m``: the bounding box of the known cells (occupied or free) along x and z,
  that is the building's footprint on the grid.
- ``rooms``, ``hallways``, ``doors``, ``one_door_share``, ``hallway_share``, ``room_area_m2``:
  from the room and door lists of the generator's (``generator``) or the importer's
  (``import``) section; ``None`` (shown ``-``) for a scene without them, such as an MP3D
  import. See :func:`layout_stats` for what counts as a hallway and as a door.
- ``ratio_mean`` and ``navigation_complexity``: the mean and the largest geodesic/Euclidean
  distance ratio over start-goal pairs sampled on the navigable cells (:func:`sample_pairs`);
  ``geodesic_mean_m`` and ``euclidean_mean_m`` are the pairs' mean distances.

Navigation complexity is Gibson's (Xia et al. 2018) and HM3D's (Ramakrishnan et al. 2021)
scene measure: the largest geodesic/Euclidean ratio over sampled point pairs. As in Gibson,
pairs closer than a minimum Euclidean distance are left out (here :data:`MIN_EUCLIDEAN`, 1 m):
two points a wall's thickness apart would otherwise give an unbounded ratio that says
nothing about the building. Being a maximum over samples, it is a lower bound of the true
maximum and grows slowly with the number of pairs.

Geodesic distances come from the fast-marching fields of :mod:`navkit.geodesic` (one field
per start, read at many goals), whose error is at most 0.35 cells plus about 1 % of the path
around obstacles; ratios are therefore good to about 2 % at the 1 m minimum and better beyond.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
from scipy import ndimage

from navkit.errors import NavkitError
from navkit.geodesic import FieldMarcher
from navkit.grid import FREE, UNKNOWN, mask_window
from navkit.scene.gtmaps import largest_island
from navkit.scene.io import Scene, load_scene

#: Room types that count as hallway: the importer's "hallway", and the generator's corridors
#: and hubs (an office's lobby); the other names cover what generators and plans call them.
#: An apartment's living room is a room although the generator uses it as a hub: people go
#: there and furnish it, and it is no passage.
HALLWAY_TYPES = frozenset({"hallway", "corridor", "hall", "lobby", "hub", "foyer", "entrance", "entry",
                           "landing", "atrium", "passage"})
#: Regions that are not hallway but smaller than this (m²) are no rooms: slivers of a label
#: image (a few room cells cut off between a door and a wall) that no one could stand in.
MIN_ROOM_AREA = 1.0
#: Pairs closer than this (metres, Euclidean) are not sampled (Gibson's rule; see the module notes).
MIN_EUCLIDEAN = 1.0
#: Start-goal pairs sampled per scene, and the number of starts they share (one field each).
DEFAULT_PAIRS = 1000
DEFAULT_STARTS = 20
#: Sections of scene.json that may hold room and door lists, in the order they are looked for.
LAYOUT_SECTIONS = ("generator", "import")
#: Per-scene numbers that :func:`summarise` summarises, in table order.
STAT_KEYS = ("free_area_m2", "navigable_area_m2", "width_m", "depth_m", "rooms", "hallways", "doors",
             "one_door_share", "hallway_share", "room_area_m2", "geodesic_mean_m", "euclidean_mean_m",
             "ratio_mean", "navigation_complexity", "pairs")


# --------------------------------------------------------------------------- layout (metadata)


def is_hallway(region: dict) -> bool:
    """Whether a metadata region is hallway (its ``type`` is one of :data:`HALLWAY_TYPES`).

    >>> is_hallway({"type": "corridor"}), is_hallway({"type": "living_room"}), is_hallway({"type": "room"})
    (True, False, False)
    """
    return str(region.get("type", "")).lower() in HALLWAY_TYPES


def layout_section(meta: dict) -> tuple[str, dict] | tuple[None, None]:
    """The first section of a scene.json dict that holds a non-empty ``rooms`` list, with its name.

    An empty list is no layout: a floor plan imported without labels has free space but no
    regions, and counting it as 0 rooms and 0 doors would pull every summary down.

    >>> layout_section({"generator": {"rooms": [{"id": 0, "type": "room", "area": 9.0}]}})[0]
    'generator'
    >>> layout_section({"import": {"scan": "17DRP5sb8fy"}}), layout_section({"import": {"rooms": [], "doors": []}})
    ((None, None), (None, None))
    """
    for name in LAYOUT_SECTIONS:
        section = meta.get(name)
        if isinstance(section, dict) and isinstance(section.get("rooms"), list) and section["rooms"]:
            return name, section
    return None, None


def _check_bounds(bounds, what: str):
    try:
        x0, z0, x1, z1 = (float(v) for v in bounds)
    except (TypeError, ValueError):
        raise NavkitError(f"{what} has bounds {bounds!r}; expected [min_x, min_z, max_x, max_z] in metres, "
                          "or give it an 'area'") from None
    if not (x1 >= x0 and z1 >= z0):
        raise NavkitError(f"{what} has bounds {bounds!r} with max below min; regenerate the scene")
    return x0, z0, x1, z1


def region_areas(regions: list, *, gt=None) -> np.ndarray:
    """Floor area (m²) of each metadata region.

    A region's ``area`` when it has one (the floor-plan importer writes it); otherwise from its
    ``bounds`` [min_x, min_z, max_x, max_z]: with ground-truth maps ``gt``, the free cells whose
    centres lie inside the bounds times the cell area (the region's free floor, without its
    walls and furniture), else the rectangle's area.

    Examples
    --------
    >>> region_areas([{"area": 12.5}, {"bounds": [0, 0, 2, 3]}]).tolist()
    [12.5, 6.0]
    """
    areas = np.zeros(len(regions))
    if gt is not None:
        free = np.asarray(gt.occupancy) == FREE
        grid = gt.grid
        zs = grid.origin_z + (np.arange(grid.rows) + 0.5) * grid.resolution  # cell centres per row
        xs = grid.origin_x + (np.arange(grid.cols) + 0.5) * grid.resolution  # and per column
    for index, region in enumerate(regions):
        if not isinstance(region, dict):
            raise NavkitError(f"room {index} of the scene metadata is a {type(region).__name__}, not an object; "
                              "regenerate the scene")
        area = region.get("area")
        if isinstance(area, (int, float)) and not isinstance(area, bool):
            if not (math.isfinite(area) and area >= 0):
                raise NavkitError(f"room {region.get('id', index)} has area {area!r}; expected a non-negative number")
            areas[index] = float(area)
            continue
        x0, z0, x1, z1 = _check_bounds(region.get("bounds"), f"room {region.get('id', index)}")
        if gt is None:
            areas[index] = (x1 - x0) * (z1 - z0)
            continue
        rows = np.flatnonzero((zs >= z0) & (zs <= z1))
        cols = np.flatnonzero((xs >= x0) & (xs <= x1))
        if rows.size and cols.size:
            inside = free[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
            areas[index] = np.count_nonzero(inside) * grid.resolution ** 2
    return areas


def layout_stats(section: dict | None, *, gt=None, free_area: float | None = None,
                 min_room_area: float = MIN_ROOM_AREA) -> dict:
    """Rooms, hallways and doors of a scene's metadata section.

    Parameters
    ----------
    section : dict or None
        The ``generator`` or ``import`` section of scene.json (see :func:`layout_section`):
        ``rooms`` [{"id", "type", "bounds" and/or "area"}] and ``doors`` [{"rooms": [ids]}].
        A room without ``id`` has its index as id. ``None`` gives every value ``None``.
    gt : GroundTruthMaps, optional
        Used for the areas of regions given by bounds only (:func:`region_areas`).
    free_area : float, optional
        The scene's free area (m²), the denominator of ``hallway_share``; by default the sum of
        the regions' areas.
    min_room_area : float, keyword-only
        Regions that are not hallway and smaller than this (m²) are not counted as rooms
        (``small_regions`` counts them); their area stays in the denominator of the shares.

    Returns
    -------
    dict
        ``rooms`` (regions that are not hallway, :func:`is_hallway`, of at least
        ``min_room_area``), ``hallways``, ``small_regions``, ``doors``
        (entries of the section's ``doors`` list, of every ``kind``: the generator lists there
        each cut through a wall between two regions, a wide doorless "opening" between kitchen
        and living room included; its ``openings`` list, the open edges where a corridor runs
        into its hub with no wall at all, holds no doors), ``one_door_share`` (the share of
        rooms that exactly one door lists; hallways left out), ``hallway_area_m2``,
        ``hallway_share`` (hallway area over ``free_area``, at most 1) and ``room_area_m2``
        (mean area of a room).

    Examples
    --------
    >>> section = {"rooms": [{"id": 0, "type": "corridor", "area": 10.0},
    ...                      {"id": 1, "type": "bedroom", "area": 12.0},
    ...                      {"id": 2, "type": "bathroom", "area": 4.0}],
    ...            "doors": [{"rooms": [1, 0]}, {"rooms": [2, 0]}, {"rooms": [2, 1]}]}
    >>> s = layout_stats(section, free_area=40.0)
    >>> s["rooms"], s["hallways"], s["doors"], s["one_door_share"], s["hallway_share"], s["room_area_m2"]
    (2, 1, 3, 0.0, 0.25, 8.0)
    """
    keys = ("rooms", "hallways", "small_regions", "doors", "one_door_share", "hallway_area_m2", "hallway_share",
            "room_area_m2")
    if section is None:
        return dict.fromkeys(keys)
    regions = section.get("rooms")
    doors = section.get("doors") or []
    if not isinstance(regions, list) or not isinstance(doors, list):
        raise NavkitError("the scene metadata's 'rooms' and 'doors' must be lists; regenerate or re-import the scene")
    areas = region_areas(regions, gt=gt)
    hallway = np.array([is_hallway(region) for region in regions], dtype=bool)
    ids = [region.get("id", index) for index, region in enumerate(regions)]
    door_count = Counter()
    for number, door in enumerate(doors):
        touching = door.get("rooms") if isinstance(door, dict) else None
        if not isinstance(touching, list):
            raise NavkitError(f"door {number} of the scene metadata has no 'rooms' list of the region ids it joins; "
                              "regenerate or re-import the scene")
        for region_id in {json_key(v) for v in touching}:
            door_count[region_id] += 1
    room = ~hallway & (areas >= min_room_area)
    room_ids = [json_key(i) for i, r in zip(ids, room) if r]
    n_rooms = len(room_ids)
    hallway_area = float(areas[hallway].sum())
    total = float(areas.sum()) if free_area is None else float(free_area)
    return {
        "rooms": n_rooms,
        "hallways": int(hallway.sum()),
        "small_regions": int(np.count_nonzero(~hallway & ~room)),
        "doors": len(doors),
        "one_door_share": sum(door_count[i] == 1 for i in room_ids) / n_rooms if n_rooms else None,
        "hallway_area_m2": hallway_area,
        "hallway_share": min(1.0, hallway_area / total) if total > 0 else None,
        "room_area_m2": float(areas[room].mean()) if n_rooms else None,
    }


def json_key(value):
    """A region id as a hashable key that matches however JSON wrote it (2, 2.0 and "2" agree).

    >>> json_key(2) == json_key("2") == json_key(2.0), json_key("hall-1")
    (True, 'hall-1')
    """
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, (int, float)) and float(value).is_integer():
        return str(int(value))
    return str(value)


# --------------------------------------------------------------------------- geometry (maps)


def footprint_size(gt) -> tuple[float, float]:
    """Width (along x) and depth (along z), metres, of the bounding box of the known cells."""
    window = mask_window(np.asarray(gt.occupancy) != UNKNOWN)
    if window is None:
        return 0.0, 0.0
    rows, cols = window
    return (cols.stop - cols.start) * gt.grid.resolution, (rows.stop - rows.start) * gt.grid.resolution


def marching_island(traversable) -> np.ndarray:
    """The largest island of ``traversable`` cells joined through cell edges (4-connected): the
    connectivity the fast-marching front passes (:mod:`navkit.geodesic`), so every pair of
    its cells has a finite geodesic distance."""
    labels, count = ndimage.label(np.asarray(traversable, dtype=bool))
    return largest_island(labels, count)


def pair_distances(traversable, start_cell, goal_cells, *, resolution: float, marcher=None):
    """Geodesic and Euclidean distances (metres) from one cell to many, through traversable cells.

    Parameters
    ----------
    traversable : bool ndarray (R, C)
    start_cell : (row, col)
    goal_cells : int ndarray (n, 2)
    resolution : float
        Cell width in metres.
    marcher : FieldMarcher, optional
        A marcher already built on ``traversable`` (saves the set-up when called per start).

    Returns
    -------
    geodesic, euclidean : float ndarray (n,)
        Geodesic ``inf`` where a goal cannot be reached; Euclidean between cell centres.

    Examples
    --------
    >>> free = np.ones((5, 5), dtype=bool); free[:4, 2] = False
    >>> geo, euc = pair_distances(free, (0, 0), np.array([[0, 4]]), resolution=1.0)
    >>> float(euc[0]), bool(geo[0] > 6.5)
    (4.0, True)
    """
    marcher = marcher or FieldMarcher(traversable, resolution=resolution)
    start = np.asarray(start_cell, dtype=np.int64).reshape(1, 2)
    goals = np.asarray(goal_cells, dtype=np.int64).reshape(-1, 2)
    field = marcher.field(start)
    geodesic = field[goals[:, 0], goals[:, 1]]
    euclidean = np.hypot(*(goals - start).T) * resolution
    return geodesic, euclidean


def sample_pairs(traversable, *, resolution: float, pairs: int = DEFAULT_PAIRS, seed: int = 0,
                 starts: int = DEFAULT_STARTS, min_euclidean: float = MIN_EUCLIDEAN):
    """Geodesic and Euclidean distances of start-goal pairs sampled on the largest island.

    ``starts`` start cells are drawn uniformly without replacement from the island's cells
    (:func:`marching_island`); the ``pairs`` goals are shared out among them as evenly as
    possible, each drawn uniformly from the island's cells at least ``min_euclidean`` metres
    from its start. One fast-marching field per start gives all its goals' distances.
    Deterministic from ``seed``.

    Returns
    -------
    geodesic, euclidean : float ndarray (n,)
        Metres; n = ``pairs`` unless the island is too small to hold pairs that far apart
        (then fewer, possibly none).

    Examples
    --------
    In an open 3 x 4 m room every ratio is about 1:

    >>> geo, euc = sample_pairs(np.ones((60, 80), bool), resolution=0.05, pairs=40, starts=4)
    >>> len(geo), bool((geo / euc).max() < 1.02), bool((euc >= 1.0).all())
    (40, True, True)
    """
    if isinstance(pairs, bool) or not isinstance(pairs, (int, np.integer)) or pairs < 1:
        raise NavkitError(f"pairs must be a positive integer, got {pairs!r}")
    if isinstance(starts, bool) or not isinstance(starts, (int, np.integer)) or starts < 1:
        raise NavkitError(f"starts must be a positive integer, got {starts!r}")
    if not min_euclidean > 0:
        raise NavkitError(f"min_euclidean must be positive metres, got {min_euclidean!r}")
    island = marching_island(traversable)
    cells = np.argwhere(island)
    empty = np.zeros(0), np.zeros(0)
    if not len(cells):
        return empty
    rng = np.random.default_rng(seed)
    n_starts = min(int(starts), int(pairs), len(cells))
    per_start = np.full(n_starts, int(pairs) // n_starts)
    per_start[: int(pairs) % n_starts] += 1
    marcher = FieldMarcher(island, resolution=resolution)
    geodesic, euclidean = [], []
    for start_index, count in zip(rng.choice(len(cells), size=n_starts, replace=False), per_start):
        start = cells[start_index]
        distance = np.hypot(*(cells - start).T) * resolution
        candidates = np.flatnonzero(distance >= min_euclidean)
        if not candidates.size:
            continue
        chosen = rng.choice(candidates, size=int(count), replace=candidates.size < count)
        geo, euc = pair_distances(island, start, cells[chosen], resolution=resolution, marcher=marcher)
        geodesic.append(geo)
        euclidean.append(euc)
    if not geodesic:
        return empty
    return np.concatenate(geodesic), np.concatenate(euclidean)


# --------------------------------------------------------------------------- per scene and per set


def _rounded(value, digits: int = 4):
    return None if value is None else round(float(value), digits)


def scene_stats(scene, *, pairs: int = DEFAULT_PAIRS, seed: int = 0, starts: int = DEFAULT_STARTS,
                min_euclidean: float = MIN_EUCLIDEAN) -> dict:
    """The statistics of one scene (see the module notes for each key).

    Parameters
    ----------
    scene : Scene or path
        A scene opened by :func:`navkit.scene.io.load_scene`, or its directory.
    pairs, seed, starts, min_euclidean
        Pair sampling, as :func:`sample_pairs` takes them.

    Returns
    -------
    dict
        ``name``, ``path``, ``source``, ``metadata`` (the section rooms and doors came from, or
        None), the keys of :data:`STAT_KEYS` and ``hallway_area_m2``; floats rounded to 4
        decimals; ``None`` where a value does not exist (no room metadata, no pairs).
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    gt = scene.gt
    resolution = gt.grid.resolution
    cell_area = resolution ** 2
    free_area = np.count_nonzero(np.asarray(gt.occupancy) == FREE) * cell_area
    navigable_area = np.count_nonzero(gt.navigable) * cell_area
    width, depth = footprint_size(gt)
    section_name, section = layout_section(scene.meta)
    layout = layout_stats(section, gt=gt, free_area=free_area)
    geodesic, euclidean = sample_pairs(gt.navigable, resolution=resolution, pairs=pairs, seed=seed, starts=starts,
                                       min_euclidean=min_euclidean)
    finite = np.isfinite(geodesic)  # always, on one island; kept so a bug cannot turn into a NaN mean
    geodesic, euclidean = geodesic[finite], euclidean[finite]
    ratio = geodesic / euclidean if len(geodesic) else None
    stats = {
        "name": scene.name,
        "path": str(scene.path),
        "source": scene.source,
        "metadata": section_name,
        "free_area_m2": free_area,
        "navigable_area_m2": navigable_area,
        "width_m": width,
        "depth_m": depth,
        **layout,
        "geodesic_mean_m": float(geodesic.mean()) if ratio is not None else None,
        "euclidean_mean_m": float(euclidean.mean()) if ratio is not None else None,
        "ratio_mean": float(ratio.mean()) if ratio is not None else None,
        "navigation_complexity": float(ratio.max()) if ratio is not None else None,
        "pairs": int(len(geodesic)),
    }
    return {key: _rounded(value) if isinstance(value, float) else value for key, value in stats.items()}


def summarise(rows: list[dict]) -> dict:
    """Median, min, max and mean of each :data:`STAT_KEYS` value over scenes that have it.

    Returns
    -------
    dict
        ``scenes`` (how many rows), and per key ``{"count", "median", "min", "max", "mean"}``
        (all but ``count`` None when no scene has the value).

    Examples
    --------
    >>> s = summarise([{"rooms": 3, "doors": 4}, {"rooms": 5, "doors": None}, {"rooms": 10}])
    >>> s["scenes"], s["rooms"]["median"], s["rooms"]["max"], s["doors"]["count"], s["doors"]["mean"]
    (3, 5.0, 10.0, 1, 4.0)
    """
    summary = {"scenes": len(rows)}
    for key in STAT_KEYS:
        values = np.array([row[key] for row in rows if row.get(key) is not None], dtype=float)
        if values.size:
            summary[key] = {"count": int(values.size), "median": _rounded(np.median(values)),
                            "min": _rounded(values.min()), "max": _rounded(values.max()),
                            "mean": _rounded(values.mean())}
        else:
            summary[key] = {"count": 0, "median": None, "min": None, "max": None, "mean": None}
    return summary


# --------------------------------------------------------------------------- text table


def _number(value, spec: str) -> str:
    if value is None:
        return "-"
    if spec == "int":  # counts: whole in a scene's row, a median may be a half
        return f"{value:.0f}" if float(value).is_integer() else f"{value:.1f}"
    return format(value, spec)


#: (header, key or (key, key) for W x D, format) of the table's columns after the name.
_COLUMNS = (
    ("free m2", "free_area_m2", ".0f"),
    ("W x D m", ("width_m", "depth_m"), ".1f"),
    ("rooms", "rooms", "int"),
    ("m2/room", "room_area_m2", ".1f"),
    ("doors", "doors", "int"),
    ("1-door", "one_door_share", ".0%"),
    ("hall", "hallway_share", ".0%"),
    ("geo m", "geodesic_mean_m", ".1f"),
    ("geo/euc", "ratio_mean", ".3f"),
    ("NC", "navigation_complexity", ".2f"),
)


def _cells(get) -> list[str]:
    cells = []
    for _, key, spec in _COLUMNS:
        if isinstance(key, tuple):
            width, depth = get(key[0]), get(key[1])
            cells.append("-" if width is None or depth is None else f"{width:{spec}} x {depth:{spec}}")
        else:
            cells.append(_number(get(key), spec))
    return cells


def format_table(report: dict) -> str:
    """An aligned text table of :func:`navkit.stages.scene.collect_stats`'s report: a row per scene, then the set's
    median, min, max and mean; ``-`` where a value does not exist."""
    rows = [[row["name"], *_cells(row.get)] for row in report["scenes"]]
    summary = report["summary"]
    statistics = ("median", "min", "max", "mean") if len(rows) > 1 else ()
    summary_rows = [[name, *_cells(lambda key, name=name: summary[key][name])] for name in statistics]
    header = ["scene", *(column[0] for column in _COLUMNS)]
    table = [header, *rows, *summary_rows]
    widths = [max(len(line[i]) for line in table) for i in range(len(header))]

    def line(cells):
        return "  ".join([cells[0].ljust(widths[0]), *(c.rjust(w) for c, w in zip(cells[1:], widths[1:]))]).rstrip()

    out = [line(header), *map(line, rows)]
    if summary_rows:
        out.append("  ".join("-" * w for w in widths))
        out += [line(cells) for cells in summary_rows]
    params = report["params"]
    out.append(f"{summary['scenes']} scene(s); {params['pairs']} start-goal pairs each (seed {params['seed']}, "
               f"Euclidean >= {params['min_euclidean_m']:g} m); NC = largest geodesic/Euclidean ratio; "
               "'-' = no room metadata")
    return "\n".join(out)
