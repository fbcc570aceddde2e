"""Build navkit scenes from 2D floor plans in the ROS ``map_server`` layout (the stages that
write them as scene directories and suites are :func:`navkit.stages.scene.import_floorplan` and
:func:`navkit.stages.scene.import_floorplan_suite`).

Input
-----
A plan is ``NAME.yaml`` with map_server's keys and meaning:

- ``image``: the plan image, relative to the YAML's folder (or absolute); 8-bit grey, or
  colour (averaged over its colour channels).
- ``resolution``: metres per cell (required).
- ``origin``: ``[x, y, yaw]`` of the lower-left corner of the image's lower-left cell in
  the map frame (required). A non-zero yaw is refused; ``[x, y]`` is read as yaw 0.
- ``negate`` (default 0), ``occupied_thresh`` (0.65), ``free_thresh`` (0.196), ``mode``
  (``trinary``): a pixel of value v (0..255) has occupancy probability
  ``p = (255 - v) / 255`` (``p = v / 255`` with ``negate: 1``); p > occupied_thresh is
  occupied, p < free_thresh is free, anything between is unknown. ``scale`` uses the same
  thresholds (its in-between probabilities become unknown, as navkit's worlds are solid or
  empty; a transparent pixel is unknown too). ``raw`` takes v (after ``negate``) as the
  occupancy value itself, 0..100, thresholded as v / 100; values above 100 are unknown.
- Numbers are read as map_server's yaml-cpp reads them: ``1e-1`` and a quoted ``"0.05"`` are
  numbers too.

Optional labels: ``NAME.labels.png`` (8-bit, the image's size, one label per cell) with
``labels.json`` (``{"0": "background", "1": "clutter", ...}``) naming each value. navkit
understands the names in :data:`ROLES`: background (outside the building and walls),
clutter (furniture and other obstacles), door, hallway, room, unknown. Without
``labels.json`` the values mean 0 background, 1 clutter, 2 door, 3 hallway, 4 room,
5 unknown. :func:`find_labels` looks for both beside the YAML.

Frame
-----
map_server's map frame has +x to the right of the image and +y up the image: image row 0
is the map's far (+y) edge. navkit's world (Habitat: +y up, forward -z) takes
``world x = map x`` and ``world z = -map y``, a rotation (not a mirror) of the plan seen
from above, so image row 0 lands at the smallest world z and the image, drawn as it is,
reads like a navkit top-down grid (row 0 at the top, forward up the page). Image cell
``(i, j)`` of an ``H``-row plan covers::

    x in origin_x + [j, j + 1] * resolution
    z in -(origin_y + H * resolution) + [i, i + 1] * resolution

What becomes what
-----------------
Every cell gets one *kind* (:func:`cell_kinds`): unknown cells, and cells labelled
unknown, are outside the building and get no geometry. The image decides what is solid:
an occupied cell is a wall (category wall) unless labelled clutter, which makes it part of
an object (category furniture, one object per 8-connected clutter component, 0.5 to 1.2 m
tall, the height drawn from the seed per component). A free cell is floor; labelled door,
it also gets a door frame: a lintel box (category door) from ``door_height`` to the wall
height over it, so the doorway stays passable. Hallway and room cells are both plain floor
(the map a robot builds has no region labels, so neither do the scene's semantics); the
regions go to the metadata (:func:`plan_regions`).

The mesh (:func:`floorplan_mesh`): walls, clutter and lintels are closed boxes over the
cells of each kind merged into few rectangles (:func:`merge_rectangles`), each box inset by
:data:`INSET` (1 mm) from its cells' edges, so a face never lies on a 5 cm ground-truth cell
boundary and the ray casts of :func:`navkit.scene.gtmaps.compute_gt_maps` put every face in
its own cell. Floor quads cover every known cell (under the walls too, so the mesh's bounds,
and with them the ground-truth grid, line up with the plan's cells); ceiling quads at the
wall height cover the free and clutter cells that hold no lintel (never a wall's inside).
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from navkit.errors import NavkitError
from navkit.grid import FREE, OCCUPIED, UNKNOWN
from navkit.scene.mesh import UNIT_CUBE_FACES, GroundTruthMaps, SceneMesh
from navkit.semantics import CEILING, COLOURS, DOOR, FLOOR, WALL, category_index

#: Label names navkit understands, in the order of the plans' usual values.
ROLES = ("background", "clutter", "door", "hallway", "room", "unknown")
#: The label table used when no labels.json is found: value -> name.
DEFAULT_LABEL_NAMES = {i: name for i, name in enumerate(ROLES)}
MODES = ("trinary", "scale", "raw")
#: map_server's usual thresholds, used where the YAML leaves them out.
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196

#: Cell kinds (:func:`cell_kinds`).
OUTSIDE, WALL_CELL, FLOOR_CELL, DOOR_CELL, CLUTTER_CELL = 0, 1, 2, 3, 4
KIND_NAMES = ("outside", "wall", "floor", "door", "clutter")

#: mpcat40 category of clutter objects: the plans say only "furniture and other obstacles".
CLUTTER_CATEGORY = category_index("furniture")
#: Range of clutter object heights (metres).
CLUTTER_HEIGHT = (0.5, 1.2)
#: Boxes stop this far (metres) inside their cells' edges; see the module notes.
INSET = 1e-3

_FOUR = ndimage.generate_binary_structure(2, 1)
_EIGHT = np.ones((3, 3), dtype=bool)

_BOX, _UP, _DOWN = (0, 1, 2, 3, 4, 5), (3,), (2,)


@dataclass(frozen=True)
class FloorPlan:
    """A plan read by :func:`read_floorplan`, in image order (row 0 = the map's far edge).

    Attributes
    ----------
    name : str
        The YAML's stem.
    occupancy : uint8 (H, W)
        0 unknown, 1 occupied, 2 free (navkit's values), from the image and the YAML.
    resolution : float
        Metres per cell.
    origin : (float, float)
        map_server's origin x, y: the map-frame corner of the image's lower-left cell.
    labels : uint8 (H, W) or None
        The label image's values.
    label_names : dict or None
        Label value -> one of :data:`ROLES`.
    params : dict
        The YAML's map_server parameters as read (with defaults filled in).
    inputs : dict
        Provenance: ``yaml``, ``image``, ``labels``, ``label_names`` as ``{"path", "sha256"}``
        (None where absent).
    """

    name: str
    occupancy: np.ndarray
    resolution: float
    origin: tuple
    labels: np.ndarray | None = None
    label_names: dict | None = None
    params: dict | None = None
    inputs: dict | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.occupancy.shape)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """World ``(min_x, min_z, max_x, max_z)`` of the whole image (metres)."""
        return plan_extent(self.shape, resolution=self.resolution, origin=self.origin)


# --------------------------------------------------------------------------- reading


def plan_extent(shape, *, resolution: float, origin) -> tuple[float, float, float, float]:
    """World ``(min_x, min_z, max_x, max_z)`` covered by a map_server image of ``shape``.

    World x = map x, world z = -map y; image row 0 is the map's far (+y) edge, so it lies
    at the smallest z.

    Examples
    --------
    A 3-row, 4-column plan at 0.5 m whose lower-left corner is at map (1, 2):

    >>> plan_extent((3, 4), resolution=0.5, origin=(1.0, 2.0))
    (1.0, -3.5, 3.0, -2.0)
    """
    rows, cols = int(shape[0]), int(shape[1])
    ox, oy = float(origin[0]), float(origin[1])
    return (ox, -(oy + rows * resolution) + 0.0, ox + cols * resolution, -oy + 0.0)


def occupancy_from_image(pixels, *, negate: bool = False, occupied_thresh: float = DEFAULT_OCCUPIED_THRESH,
                         free_thresh: float = DEFAULT_FREE_THRESH, mode: str = "trinary",
                         alpha=None) -> np.ndarray:
    """navkit occupancy (0 unknown, 1 occupied, 2 free) of map_server pixel values.

    Parameters
    ----------
    pixels : array of 0..255
        Grey values (colour images averaged over their colour channels beforehand).
    negate : bool, keyword-only
        map_server's ``negate``: white is occupied.
    occupied_thresh, free_thresh : float, keyword-only
        Probability thresholds: p > occupied_thresh is occupied, p < free_thresh free.
    mode : {"trinary", "scale", "raw"}, keyword-only
        ``trinary`` and ``scale``: p = (255 - v) / 255 (v / 255 negated), in-between unknown.
        ``raw``: v (255 - v negated) is the occupancy value 0..100, thresholded as v / 100;
        above 100 is unknown.
    alpha : array of 0..255, optional, keyword-only
        The image's alpha channel; in ``scale`` mode a pixel with alpha < 255 is unknown.

    Examples
    --------
    >>> occupancy_from_image([0, 100, 254, 255]).tolist()
    [1, 0, 2, 2]
    >>> occupancy_from_image([0, 100, 254, 255], negate=True).tolist()
    [2, 0, 1, 1]
    >>> occupancy_from_image([0, 10, 50, 100, 255], mode="raw").tolist()
    [2, 2, 0, 1, 0]
    """
    if mode not in MODES:
        raise NavkitError(f"unknown map_server mode {mode!r}; use one of {', '.join(MODES)}")
    value = np.asarray(pixels, dtype=np.float64)
    if negate:
        value = 255.0 - value
    if mode == "raw":
        p = np.where(value <= 100.0, value / 100.0, np.nan)
    else:
        p = (255.0 - value) / 255.0
    out = np.full(value.shape, UNKNOWN, dtype=np.uint8)
    with np.errstate(invalid="ignore"):
        out[p > occupied_thresh] = OCCUPIED
        out[p < free_thresh] = FREE
    if mode == "scale" and alpha is not None:
        out[np.asarray(alpha) < 255] = UNKNOWN
    return out


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _describe(path) -> dict | None:
    return None if path is None else {"path": str(path), "sha256": _sha256(Path(path))}


def _as_number(value):
    """A YAML scalar as map_server's yaml-cpp reads a number: a string that spells one (``1e-1``,
    which PyYAML leaves a string, or a quoted ``"0.05"``) is that number; anything else is kept."""
    if isinstance(value, str):
        try:
            return int(value.strip()) if value.strip().lstrip("+-").isdigit() else float(value.strip())
        except ValueError:
            return value
    return value


def _number(doc: dict, key: str, path: Path, default=None) -> float:
    value = _as_number(doc.get(key, default))
    if value is None:
        raise NavkitError(f"{path} has no '{key}'; a map_server YAML needs '{key}: <number>'")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise NavkitError(f"{path}: '{key}' must be a number, got {value!r}")
    return float(value)


def read_map_yaml(path) -> dict:
    """The map_server parameters of a plan's YAML, checked, with defaults filled in.

    Returns
    -------
    dict
        ``image`` (Path, resolved against the YAML's folder), ``resolution``, ``origin``
        [x, y, yaw], ``negate`` (bool), ``occupied_thresh``, ``free_thresh``, ``mode``.

    Raises
    ------
    NavkitError
        The file is missing or not YAML; ``image``, ``resolution`` or ``origin`` is missing
        or malformed; the thresholds or the mode are invalid; the yaw is not zero.
    """
    import yaml

    path = Path(path)
    if not path.is_file():
        raise NavkitError(f"plan {path} does not exist; pass the map_server YAML (NAME.yaml beside NAME.png)")
    try:
        doc = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise NavkitError(f"{path} is not readable YAML ({first}); a map_server YAML holds 'image: NAME.png', "
                          "'resolution:', 'origin: [x, y, yaw]'") from None
    if not isinstance(doc, dict):
        raise NavkitError(f"{path} is not a map_server YAML (expected keys image, resolution, origin, ...)")
    image = doc.get("image")
    if not isinstance(image, str) or not image.strip():
        raise NavkitError(f"{path} has no 'image'; add 'image: NAME.png' (relative to the YAML's folder)")
    resolution = _number(doc, "resolution", path)
    if resolution <= 0:
        raise NavkitError(f"{path}: 'resolution' must be positive (metres per cell), got {resolution:g}")
    origin = doc.get("origin")
    if isinstance(origin, (list, tuple)):
        origin = [_as_number(v) for v in origin]
    if (not isinstance(origin, (list, tuple)) or len(origin) not in (2, 3)
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in origin)):
        raise NavkitError(f"{path}: 'origin' must be [x, y, yaw] in metres and radians, got {origin!r}")
    origin = [float(v) for v in origin] + [0.0] * (3 - len(origin))
    if origin[2] != 0.0:
        raise NavkitError(f"{path}: origin yaw {origin[2]:g} rad is not supported; rotate the image so the "
                          "yaw is 0 and set 'origin: [x, y, 0]'")
    negate = _as_number(doc.get("negate", 0))
    if negate not in (0, 1) or (not isinstance(negate, (int, bool))):
        raise NavkitError(f"{path}: 'negate' must be 0 or 1, got {negate!r}")
    occupied = _number(doc, "occupied_thresh", path, DEFAULT_OCCUPIED_THRESH)
    free = _number(doc, "free_thresh", path, DEFAULT_FREE_THRESH)
    if not 0.0 <= free <= occupied <= 1.0:
        raise NavkitError(f"{path}: need 0 <= free_thresh <= occupied_thresh <= 1, got free_thresh {free:g} "
                          f"and occupied_thresh {occupied:g}")
    mode = doc.get("mode", "trinary")
    if mode not in MODES:
        raise NavkitError(f"{path}: 'mode' must be one of {', '.join(MODES)}, got {mode!r}")
    image_path = Path(image.strip())
    if not image_path.is_absolute():
        image_path = path.parent / image_path
    return {"image": image_path, "resolution": resolution, "origin": origin, "negate": bool(negate),
            "occupied_thresh": occupied, "free_thresh": free, "mode": mode}


def _read_image(path: Path, what: str, hint: str, options=()) -> np.ndarray:
    import cv2

    if not path.is_file():
        raise NavkitError(f"{what} {path} does not exist; {hint}", options=options)
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise NavkitError(f"{what} {path} is not a readable image; save it as an 8-bit PNG or PGM")
    if image.dtype != np.uint8:
        raise NavkitError(f"{what} {path} is {image.dtype}, not 8-bit; save it as an 8-bit image")
    return image


def read_label_names(path) -> dict:
    """Label value -> role (one of :data:`ROLES`) from a ``labels.json`` such as ``{"0": "background"}``."""
    import json

    path = Path(path)
    if not path.is_file():
        raise NavkitError(f"label names file {path} does not exist; pass {{label_names}} labels.json "
                          "({\"0\": \"background\", \"1\": \"clutter\", ...})", options=["label_names"])
    try:
        doc = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        raise NavkitError(f"{path} is not valid JSON ({exc}); it should map label values to names") from None
    if not isinstance(doc, dict) or not doc:
        raise NavkitError(f"{path} should map label values to names, like {{\"0\": \"background\", \"2\": \"door\"}}")
    names = {}
    for key, name in doc.items():
        try:
            value = int(key)
        except (TypeError, ValueError):
            raise NavkitError(f"{path}: key {key!r} is not a label value (0..255)") from None
        if not 0 <= value <= 255:
            raise NavkitError(f"{path}: label value {value} is outside 0..255")
        if name not in ROLES:
            raise NavkitError(f"{path}: label {value} is named {name!r}; navkit understands {', '.join(ROLES)}")
        names[value] = name
    return names


def find_labels(yaml_path, image_path=None) -> tuple[Path | None, Path | None]:
    """The label image and label names beside a plan's YAML, where they exist.

    ``NAME.labels.png`` beside ``NAME.yaml``, else, for a YAML named otherwise than its image
    (``IMAGE.png``), ``IMAGE.labels.png`` beside the image; ``labels.json`` beside the YAML.
    Either is None when absent.
    """
    yaml_path = Path(yaml_path)
    candidates = [yaml_path.with_name(f"{yaml_path.stem}.labels.png")]
    if image_path is not None:
        candidates.append(Path(image_path).with_name(f"{Path(image_path).stem}.labels.png"))
    labels = next((c for c in candidates if c.is_file()), None)
    names = yaml_path.with_name("labels.json")
    return labels, (names if names.is_file() else None)


def read_floorplan(yaml_path, *, labels=None, label_names=None, find: bool = True) -> FloorPlan:
    """Read a map_server plan and its optional labels (see the module notes).

    Parameters
    ----------
    yaml_path : str or Path
        ``NAME.yaml``.
    labels : str or Path, optional, keyword-only
        The label image; by default ``NAME.labels.png`` beside the YAML when it exists.
    label_names : str or Path, optional, keyword-only
        ``labels.json``; by default the one beside the label image, else the one beside the
        YAML, else :data:`DEFAULT_LABEL_NAMES`.
    find : bool, keyword-only
        Look for the label image and names beside the YAML when not given.

    Raises
    ------
    NavkitError
        A bad YAML (:func:`read_map_yaml`), a missing or unreadable image, a label image of
        another size or holding a value the names do not list.
    """
    yaml_path = Path(yaml_path)
    params = read_map_yaml(yaml_path)
    image_path = params["image"]
    image = _read_image(image_path, "plan image", f"the 'image' of {yaml_path} must name it, relative to the YAML")
    alpha = None
    if image.ndim == 3:  # grey + alpha, BGR or BGRA: average the colour channels
        channels = image.shape[2]
        if channels in (2, 4):
            alpha, image = image[..., -1], image[..., :-1]
        image = image.mean(axis=2)
    occupancy = occupancy_from_image(image, negate=params["negate"], occupied_thresh=params["occupied_thresh"],
                                     free_thresh=params["free_thresh"], mode=params["mode"], alpha=alpha)
    found_labels, found_names = find_labels(yaml_path, image_path) if find else (None, None)
    labels_path = Path(labels) if labels is not None else found_labels
    names_path = Path(label_names) if label_names is not None else None
    if names_path is None and labels_path is not None:
        beside = labels_path.with_name("labels.json")
        names_path = beside if beside.is_file() else found_names
    label_array, names = None, None
    if labels_path is not None:
        label_array = _read_image(labels_path, "label image", "pass {labels} NAME.labels.png or leave it out",
                                  options=["labels"])
        if label_array.ndim != 2:
            raise NavkitError(f"label image {labels_path} has {label_array.shape[2]} channels; it must be one "
                              "8-bit channel holding a label value per cell")
        if label_array.shape != occupancy.shape:
            raise NavkitError(f"label image {labels_path} is {label_array.shape[1]} x {label_array.shape[0]} pixels "
                              f"but the plan image {image_path} is {occupancy.shape[1]} x {occupancy.shape[0]}; "
                              "they must match cell for cell")
        names = read_label_names(names_path) if names_path is not None else dict(DEFAULT_LABEL_NAMES)
        present = np.unique(label_array)
        unknown = [int(v) for v in present if int(v) not in names]
        if unknown:
            table = names_path if names_path is not None else "the default table (0..5)"
            raise NavkitError(f"label image {labels_path} holds value(s) {', '.join(map(str, unknown[:8]))} that "
                              f"{table} does not name; add them to labels.json or fix the image")
    elif names_path is not None:
        raise NavkitError(f"{{label_names}} {names_path} was given but there is no label image; pass {{labels}} "
                          f"or put {yaml_path.stem}.labels.png beside {yaml_path.name}",
                          options=["label_names", "labels"])
    _check_plan_size(occupancy.shape, params["resolution"], yaml_path)
    inputs = {"yaml": _describe(yaml_path), "image": _describe(image_path), "labels": _describe(labels_path),
              "label_names": _describe(names_path) if label_array is not None else None}
    map_params = {k: v for k, v in params.items() if k != "image"}  # the image is under inputs
    return FloorPlan(name=yaml_path.stem, occupancy=occupancy, resolution=params["resolution"],
                     origin=(params["origin"][0], params["origin"][1]), labels=label_array, label_names=names,
                     params=map_params, inputs=inputs)


#: The longest side (metres) a plan may span: a floor of a building, not a town (a plan in
#: centimetres per pixel read as metres: minutes and gigabytes, or a MemoryError). The
#: largest real floor of the shipped set spans 111 m.
MAX_PLAN_SIDE_M = 1000.0


def _check_plan_size(shape, resolution: float, yaml_path) -> None:
    """Refuse a plan longer than :data:`MAX_PLAN_SIDE_M` (pixels times ``resolution``): its
    resolution is almost surely in other units.

    >>> _check_plan_size((61, 83), 0.05, "p.yaml")
    >>> _check_plan_size((61, 83), 100.0, "p.yaml")
    Traceback (most recent call last):
    ...
    navkit.errors.NavkitError: p.yaml: the plan is 83 x 61 pixels at 100 m a pixel, so 8300 x 6100 m, longer than a floor (at most 1000 m): check 'resolution' (metres per pixel)
    """
    rows, cols = int(shape[0]), int(shape[1])
    width, depth = cols * float(resolution), rows * float(resolution)
    if max(width, depth) > MAX_PLAN_SIDE_M:
        raise NavkitError(f"{yaml_path}: the plan is {cols} x {rows} pixels at {resolution:g} m a pixel, so "
                          f"{width:.4g} x {depth:.4g} m, longer than a floor (at most {MAX_PLAN_SIDE_M:g} m): check "
                          "'resolution' (metres per pixel)")


# --------------------------------------------------------------------------- cells and regions


def role_masks(plan: FloorPlan) -> dict:
    """Bool (H, W) mask per role of :data:`ROLES` (all False without labels)."""
    shape = plan.shape
    masks = {role: np.zeros(shape, dtype=bool) for role in ROLES}
    if plan.labels is not None:
        for value, role in plan.label_names.items():
            masks[role] |= plan.labels == value
    return masks


def cell_kinds(plan: FloorPlan) -> np.ndarray:
    """The kind of every plan cell: OUTSIDE 0, WALL_CELL 1, FLOOR_CELL 2, DOOR_CELL 3, CLUTTER_CELL 4.

    Unknown cells and cells labelled unknown are outside; an occupied cell is clutter where
    labelled clutter, else wall; a free cell is a door where labelled door, else floor.
    """
    roles = role_masks(plan)
    occupied, free = plan.occupancy == OCCUPIED, plan.occupancy == FREE
    kinds = np.full(plan.shape, OUTSIDE, dtype=np.uint8)
    kinds[occupied] = np.where(roles["clutter"][occupied], CLUTTER_CELL, WALL_CELL)
    kinds[free] = np.where(roles["door"][free], DOOR_CELL, FLOOR_CELL)
    kinds[roles["unknown"]] = OUTSIDE
    return kinds


def _metres(value) -> float:
    """A length for the metadata, rounded to a micrometre (cell arithmetic leaves 1e-15 noise)."""
    return round(float(value), 6) + 0.0


def _cell_rect(plan: FloorPlan, r0, c0, r1, c1) -> list:
    """World [min_x, min_z, max_x, max_z] of the image cells [r0, r1) x [c0, c1)."""
    min_x, min_z, _, _ = plan.extent
    res = plan.resolution
    return [_metres(min_x + c0 * res), _metres(min_z + r0 * res), _metres(min_x + c1 * res), _metres(min_z + r1 * res)]


def plan_regions(plan: FloorPlan) -> tuple[list, list]:
    """Rooms and doors of a labelled plan, in the generator's metadata keys.

    Rooms: 4-connected components of free room-labelled cells, then of free
    hallway-labelled cells, ``{"id", "type" ("room" or "hallway"), "bounds" [min_x, min_z,
    max_x, max_z], "area" (m^2)}``. Doors: 8-connected components of door cells,
    ``{"id", "centre" [x, z], "width", "axis", "rooms", "kind": "door"}``; ``width`` is the
    component's longer bounding-box side, ``axis`` the world axis it runs along, ``rooms``
    the ids of the regions with a cell 8-adjacent to the door's cells. Both lists are empty
    without labels.
    """
    if plan.labels is None:
        return [], []
    roles = role_masks(plan)
    kinds = cell_kinds(plan)
    free = (kinds == FLOOR_CELL) | (kinds == DOOR_CELL)
    res = plan.resolution
    min_x, min_z, _, _ = plan.extent
    region = np.zeros(plan.shape, dtype=np.int32)  # region id + 1, 0 = none
    rooms = []
    for kind in ("room", "hallway"):
        mask = roles[kind] & free & ~roles["door"]
        labels, count = ndimage.label(mask, structure=_FOUR)
        if not count:
            continue
        areas = np.bincount(labels.ravel(), minlength=count + 1)[1:] * res * res
        region[labels > 0] = labels[labels > 0] + len(rooms)
        for k, window in enumerate(ndimage.find_objects(labels)):
            ident = len(rooms)
            rooms.append({"id": ident, "type": kind,
                          "bounds": _cell_rect(plan, window[0].start, window[1].start, window[0].stop, window[1].stop),
                          "area": _metres(areas[k])})
    door_labels, n_doors = ndimage.label(kinds == DOOR_CELL, structure=_EIGHT)
    touching = [set() for _ in range(n_doors)]
    padded_region = np.pad(region, 1)
    rows, cols = np.nonzero(door_labels)
    door_of = door_labels[rows, cols] - 1
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            neighbour = padded_region[rows + 1 + dr, cols + 1 + dc]
            for d, r in set(zip(door_of[neighbour > 0].tolist(), (neighbour[neighbour > 0] - 1).tolist())):
                touching[d].add(r)
    doors = []
    if n_doors:
        centre_r = ndimage.mean(rows, door_of, np.arange(n_doors)) if len(rows) else []
        centre_c = ndimage.mean(cols, door_of, np.arange(n_doors)) if len(cols) else []
        for k, window in enumerate(ndimage.find_objects(door_labels)):
            extent_x = (window[1].stop - window[1].start) * res
            extent_z = (window[0].stop - window[0].start) * res
            doors.append({"id": k, "centre": [_metres(min_x + (centre_c[k] + 0.5) * res),
                                              _metres(min_z + (centre_r[k] + 0.5) * res)],
                          "width": _metres(max(extent_x, extent_z)), "axis": "x" if extent_x >= extent_z else "z",
                          "rooms": sorted(touching[k]), "kind": "door"})
    return rooms, doors


# --------------------------------------------------------------------------- rectangles


def _row_runs(values: np.ndarray):
    """Maximal runs of equal non-zero values along each row: (row, col0, col1, value), col1 exclusive."""
    rows_n, cols_n = values.shape
    padded = np.zeros((rows_n, cols_n + 2), dtype=values.dtype)
    padded[:, 1:-1] = values
    rows, cols = np.nonzero(padded[:, 1:] != padded[:, :-1])  # boundaries, row-major
    same = rows[:-1] == rows[1:]
    r, c0, c1 = rows[:-1][same], cols[:-1][same], cols[1:][same]
    v = values[r, c0]
    keep = v != 0
    return r[keep], c0[keep], c1[keep], v[keep]


def _merge_runs(values: np.ndarray) -> np.ndarray:
    r, c0, c1, v = _row_runs(values)
    if not len(r):
        return np.zeros((0, 5), dtype=np.int64)
    order = np.lexsort((r, v, c1, c0))
    r, c0, c1, v = r[order], c0[order], c1[order], v[order]
    starts = np.ones(len(r), dtype=bool)
    starts[1:] = (c0[1:] != c0[:-1]) | (c1[1:] != c1[:-1]) | (v[1:] != v[:-1]) | (r[1:] != r[:-1] + 1)
    first = np.flatnonzero(starts)
    last = np.r_[first[1:], len(r)] - 1
    return np.stack([r[first], c0[first], r[last] + 1, c1[first], v[first]], axis=1).astype(np.int64)


def merge_rectangles(values) -> np.ndarray:
    """Cover the non-zero cells of an integer grid with few axis-aligned rectangles.

    Greedy: maximal runs of one value along each row, stacked into one rectangle while the
    next row holds the same run; done along rows and along columns, the one with fewer
    rectangles is kept. The rectangles never overlap and cover exactly the non-zero cells,
    each a single value.

    Parameters
    ----------
    values : int (R, C)
        0 = empty; cells of different values never share a rectangle.

    Returns
    -------
    int64 (N, 5)
        ``[row0, col0, row1, col1, value]`` per rectangle, ends exclusive, sorted by
        (row0, col0).

    Examples
    --------
    An L of ones and a 2 x 2 block of twos:

    >>> grid = np.array([[1, 0, 2, 2],
    ...                  [1, 0, 2, 2],
    ...                  [1, 1, 1, 0]])
    >>> merge_rectangles(grid).tolist()
    [[0, 0, 2, 1, 1], [0, 2, 2, 4, 2], [2, 0, 3, 3, 1]]
    """
    values = np.asarray(values)
    if values.ndim != 2:
        raise NavkitError(f"merge_rectangles needs a 2-D grid, got shape {values.shape}")
    values = values.astype(np.int64)
    by_rows = _merge_runs(values)
    by_cols = _merge_runs(values.T)[:, [1, 0, 3, 2, 4]]
    best = by_rows if len(by_rows) <= len(by_cols) else by_cols
    return best[np.lexsort((best[:, 1], best[:, 0]))]


# --------------------------------------------------------------------------- mesh


def _faces_mesh(lo, hi, faces, category, obj, colour) -> SceneMesh:
    """One SceneMesh of axis-aligned items: item k spans [lo[k], hi[k]] and shows ``faces[k]``."""
    n_faces = np.array([len(f) for f in faces], dtype=np.int64)
    item = np.repeat(np.arange(len(faces)), n_faces)
    kind = np.concatenate([np.asarray(f, dtype=np.int64) for f in faces]) if len(faces) else np.zeros(0, np.int64)
    lo, hi = np.asarray(lo, np.float64)[item], np.asarray(hi, np.float64)[item]
    corners = lo[:, None, :] + UNIT_CUBE_FACES[kind] * (hi - lo)[:, None, :]
    quad = np.arange(len(kind))[:, None] * 4
    triangles = np.concatenate([quad + [0, 1, 2], quad + [0, 2, 3]], axis=1).reshape(-1, 3)
    return SceneMesh(vertices=corners.reshape(-1, 3),
                     colors=np.repeat(np.clip(np.asarray(colour, np.float64)[item], 0, 255).round(), 4, axis=0),
                     faces=triangles, face_category=np.repeat(np.asarray(category)[item], 2),
                     face_object=np.repeat(np.asarray(obj)[item], 2))


def floorplan_mesh(plan: FloorPlan, *, wall_height: float = 2.5, door_height: float = 2.0,
                   seed: int = 0) -> tuple[SceneMesh, dict]:
    """The scene mesh of a plan (see the module notes) and a summary of what it holds.

    Parameters
    ----------
    plan : FloorPlan
    wall_height : float, keyword-only
        Height of walls and ceiling (metres), above ``door_height``.
    door_height : float, keyword-only
        Underside of the door lintels (metres).
    seed : int, keyword-only
        Draws the clutter heights (one per 8-connected clutter component, uniform in
        :data:`CLUTTER_HEIGHT`) and the colour jitter.

    Returns
    -------
    mesh : SceneMesh
        Floor at y = 0. Object ids: clutter components 0..n-1, then door components; walls,
        floor and ceiling -1.
    summary : dict
        ``boxes`` {"wall", "clutter", "door"}, ``floor_quads``, ``ceiling_quads``,
        ``triangles``, ``clutter_heights`` [min, max] or null.
    """
    if not (math.isfinite(wall_height) and math.isfinite(door_height)) or not 0 < door_height < wall_height:
        raise NavkitError(f"need 0 < door height < wall height, got door height {door_height:g} m and wall height "
                          f"{wall_height:g} m; pass a {{wall_height}} above {door_height:g}", options=["wall_height"])
    kinds = cell_kinds(plan)
    if not ((kinds == FLOOR_CELL) | (kinds == DOOR_CELL)).any():
        raise NavkitError(f"plan {plan.name} has no free cells; check the image's values and the YAML's negate, "
                          "thresholds and mode")
    rng = np.random.default_rng(int(seed))
    res = plan.resolution
    min_x, min_z, _, _ = plan.extent
    clutter, n_clutter = ndimage.label(kinds == CLUTTER_CELL, structure=_EIGHT)
    heights = rng.uniform(*CLUTTER_HEIGHT, size=n_clutter)
    doors, n_doors = ndimage.label(kinds == DOOR_CELL, structure=_EIGHT)
    # One integer grid per kind of box: the rectangles never mix components.
    walls = merge_rectangles(kinds == WALL_CELL)
    objects = merge_rectangles(clutter)
    lintels = merge_rectangles(doors)
    floors = merge_rectangles(kinds != OUTSIDE)
    ceilings = merge_rectangles((kinds == FLOOR_CELL) | (kinds == CLUTTER_CELL))

    def xz(rects, inset):
        r0, c0, r1, c1 = (rects[:, k].astype(np.float64) for k in range(4))
        return (min_x + c0 * res + inset, min_z + r0 * res + inset, min_x + c1 * res - inset, min_z + r1 * res - inset)

    parts = []  # (lo, hi, faces, category, object, colour) arrays per group

    def add(rects, y0, y1, faces, category, obj, spread, inset):
        if not len(rects):
            return
        x0, z0, x1, z1 = xz(rects, inset)
        n = len(rects)
        lo = np.stack([x0, np.broadcast_to(y0, n), z0], axis=1)
        hi = np.stack([x1, np.broadcast_to(y1, n), z1], axis=1)
        base = COLOURS[np.asarray(category)].astype(np.float64).reshape(-1, 3)
        colour = base * rng.uniform(1 - spread, 1 + spread / 2, size=(n, 1))
        parts.append((lo, hi, [faces] * n, np.broadcast_to(category, n), np.broadcast_to(obj, n), colour))

    add(floors, 0.0, 0.0, _UP, FLOOR, -1, 0.03, 0.0)
    add(ceilings, wall_height, wall_height, _DOWN, CEILING, -1, 0.02, 0.0)
    add(walls, 0.0, wall_height, _BOX, WALL, -1, 0.05, INSET)
    if len(objects):
        component = objects[:, 4] - 1
        add(objects, 0.0, heights[component], _BOX, CLUTTER_CATEGORY, component, 0.15, INSET)
    if len(lintels):
        add(lintels, door_height, wall_height, _BOX, DOOR, n_clutter + lintels[:, 4] - 1, 0.05, INSET)
    lo = np.concatenate([p[0] for p in parts])
    hi = np.concatenate([p[1] for p in parts])
    faces = [f for p in parts for f in p[2]]
    mesh = _faces_mesh(lo, hi, faces, np.concatenate([p[3] for p in parts]), np.concatenate([p[4] for p in parts]),
                       np.concatenate([p[5] for p in parts]))
    summary = {"boxes": {"wall": int(len(walls)), "clutter": int(len(objects)), "door": int(len(lintels))},
               "floor_quads": int(len(floors)), "ceiling_quads": int(len(ceilings)),
               "triangles": int(len(mesh.faces)), "clutter_objects": int(n_clutter), "door_frames": int(n_doors),
               "clutter_heights": [float(heights.min()), float(heights.max())] if n_clutter else None}
    return mesh, summary


def expected_occupancy(plan: FloorPlan) -> np.ndarray:
    """The occupancy (0 unknown, 1 occupied, 2 free) the imported scene should show per plan cell."""
    kinds = cell_kinds(plan)
    out = np.full(plan.shape, UNKNOWN, dtype=np.uint8)
    out[(kinds == WALL_CELL) | (kinds == CLUTTER_CELL)] = OCCUPIED
    out[(kinds == FLOOR_CELL) | (kinds == DOOR_CELL)] = FREE
    return out


def plan_agreement(plan: FloorPlan, gt: GroundTruthMaps) -> float:
    """Share of ground-truth cells, over the plan's known cells, whose occupancy matches the plan.

    Each ground-truth cell is compared with the plan cell holding its centre (the plan
    resampled to the ground truth's grid); cells of the plan that are outside are skipped.
    """
    expected = expected_occupancy(plan)
    grid = gt.grid
    min_x, min_z, _, _ = plan.extent
    rows, cols = np.meshgrid(np.arange(grid.rows), np.arange(grid.cols), indexing="ij")
    x, z = grid.cell_centre(rows, cols)
    pr = np.floor((z - min_z) / plan.resolution).astype(np.int64)
    pc = np.floor((x - min_x) / plan.resolution).astype(np.int64)
    inside = (pr >= 0) & (pr < plan.shape[0]) & (pc >= 0) & (pc < plan.shape[1])
    want = np.zeros(grid.shape, dtype=np.uint8)
    want[inside] = expected[pr[inside], pc[inside]]
    known = want != UNKNOWN
    if not known.any():
        return 1.0
    return float((gt.occupancy[known] == want[known]).mean())


# --------------------------------------------------------------------------- import


def floorplan_scene(plan: FloorPlan, *, wall_height: float = 2.5, door_height: float = 2.0, seed: int = 0,
                    source_note: str | None = None):
    """Mesh, scene metadata and ground-truth maps of a plan, ready for :func:`navkit.scene.io.save_scene`.

    Returns
    -------
    mesh : SceneMesh
    meta : dict
        ``name``, ``source`` "floorplan", ``floor_y`` 0.0 and the ``import`` section
        (docs/artifacts.md section 2.1).
    gt : GroundTruthMaps
    """
    from navkit.scene.gtmaps import compute_gt_maps
    from navkit.scene.io import DEFAULT_AGENT

    start = time.perf_counter()
    mesh, summary = floorplan_mesh(plan, wall_height=wall_height, door_height=door_height, seed=seed)
    gt = compute_gt_maps(mesh, floor_y=0.0, agent_radius=DEFAULT_AGENT["radius"],
                         agent_height=DEFAULT_AGENT["height"], max_climb=DEFAULT_AGENT["max_climb"])
    kinds = cell_kinds(plan)
    if not gt.navigable.any():  # every stage after would fail on it, with less to go on
        free = float(((kinds == FLOOR_CELL) | (kinds == DOOR_CELL)).sum()) * plan.resolution ** 2
        raise NavkitError(f"plan {plan.name} has no place the agent (radius {DEFAULT_AGENT['radius']:g} m) fits: its "
                          f"free space is {free:.3g} m2 at {plan.resolution:g} m a pixel; check the YAML's "
                          "'resolution' (metres per pixel) and that the free cells are light (negate, thresholds)")
    rooms, doors = plan_regions(plan)
    inside = (kinds == FLOOR_CELL) | (kinds == DOOR_CELL) | (kinds == CLUTTER_CELL)
    rows, cols = np.flatnonzero(inside.any(axis=1)), np.flatnonzero(inside.any(axis=0))
    bounds = _cell_rect(plan, rows[0], cols[0], rows[-1] + 1, cols[-1] + 1)
    res2 = plan.resolution ** 2
    meta = {
        "name": plan.name,
        "source": "floorplan",
        "floor_y": 0.0,
        "import": {
            "plan": plan.name,
            "format": "ros map_server",
            "inputs": plan.inputs,
            "map_server": plan.params,
            "label_names": None if plan.label_names is None else {str(k): v for k, v in
                                                                   sorted(plan.label_names.items())},
            "source_note": source_note,
            "frame": "world x = map x, world z = -map y; image row 0 (the map's +y edge) at the smallest z",
            "shape": list(plan.shape),
            "resolution": plan.resolution,
            "extent": [_metres(v) for v in plan.extent],
            "bounds": bounds,
            "size": [_metres(bounds[2] - bounds[0]), _metres(bounds[3] - bounds[1])],
            "ceiling_height": float(wall_height),
            "door_height": float(door_height),
            "seed": int(seed),
            "cells": {name: int((kinds == k).sum()) for k, name in enumerate(KIND_NAMES)},
            "free_area": _metres(((kinds == FLOOR_CELL) | (kinds == DOOR_CELL)).sum() * res2),
            "mesh": summary,
            "rooms": rooms,
            "doors": doors,
            "gt_agreement": plan_agreement(plan, gt),
            "seconds": None,
        },
    }
    meta["import"]["seconds"] = round(time.perf_counter() - start, 3)
    return mesh, meta, gt


def building_of(name: str) -> str:
    """The building of a floor named ``<building>-<floor>``: the name before its last '-'.

    >>> building_of("W51-2"), building_of("a-b-3"), building_of("solo")
    ('W51', 'a-b', 'solo')
    """
    return name.rsplit("-", 1)[0] if "-" in name else name


def split_by_building(names, split=(61, 11, 18), *, seed: int = 0) -> dict:
    """Deal floors into train / val / test so that no building is in two splits.

    Target floor counts are ``split`` itself when it sums to the number of floors, else
    ``split`` scaled to it (:func:`navkit.scene.generate.split_sizes`). Whole buildings are
    assigned so that the summed absolute difference between the splits' floor counts and
    the targets is smallest (an exact search over the reachable (train, val) counts); among
    the best assignments one is picked by ``seed``.

    Returns
    -------
    dict
        ``{"train": [...], "val": [...], "test": [...]}``: floor names, sorted.

    Examples
    --------
    >>> split_by_building(["a-0", "a-1", "b-0", "c-0", "c-1", "c-2"], (3, 1, 2), seed=0)
    {'train': ['c-0', 'c-1', 'c-2'], 'val': ['b-0'], 'test': ['a-0', 'a-1']}
    """
    from navkit.scene.generate import split_sizes

    names = list(names)
    if len(set(names)) != len(names):
        raise NavkitError("two plans share a name; plans in one suite need distinct file names")
    split = tuple(int(v) for v in split)
    total = len(names)
    targets = split if sum(split) == total else split_sizes(total, split)
    buildings: dict[str, list] = {}
    for name in sorted(names):
        buildings.setdefault(building_of(name), []).append(name)
    rng = np.random.default_rng(int(seed))
    keys = [sorted(buildings)[i] for i in rng.permutation(len(buildings))]
    sizes = [len(buildings[k]) for k in keys]
    # reach[i, t, v]: the first i buildings can put t floors in train and v in val.
    reach = np.zeros((len(keys) + 1, total + 1, total + 1), dtype=bool)
    reach[0, 0, 0] = True
    for i, f in enumerate(sizes):
        reach[i + 1] |= reach[i]  # building i's f floors go to test,
        reach[i + 1, f:, :] |= reach[i, :-f, :]  # to train,
        reach[i + 1, :, f:] |= reach[i, :, :-f]  # or to val
    t, v = np.nonzero(reach[-1])
    cost = np.abs(t - targets[0]) + np.abs(v - targets[1]) + np.abs(total - t - v - targets[2])
    best = np.flatnonzero(cost == cost.min())
    pick = best[rng.integers(len(best))]
    t, v = int(t[pick]), int(v[pick])
    assigned = {"train": [], "val": [], "test": []}
    for i in range(len(keys) - 1, -1, -1):
        f = sizes[i]
        options = [("train", t - f, v), ("val", t, v - f), ("test", t, v)]
        for j in rng.permutation(3):
            split_name, pt, pv = options[j]
            if pt >= 0 and pv >= 0 and reach[i, pt, pv]:
                assigned[split_name] += buildings[keys[i]]
                t, v = pt, pv
                break
    empty = [name for name, target in zip(("train", "val", "test"), targets) if target and not assigned[name]]
    if empty:
        raise NavkitError(f"{total} floors of {len(keys)} building{'s' if len(keys) != 1 else ''} cannot be split "
                          f"{':'.join(str(n) for n in split)} with no building in two splits: {' and '.join(empty)} "
                          f"would be empty; ask for fewer splits (0 for one you do not need) or add plans of other "
                          "buildings")
    return {k: sorted(v) for k, v in assigned.items()}
