"""Read a Matterport3D scan in Habitat's layout as a navkit scene: mesh, metadata, ground truth
(the stage that writes it as a scene directory is :func:`navkit.stages.scene.import_mp3d`).

Habitat's MP3D download holds, per scan ``<scan>/``:

- ``<scan>_semantic.ply``: binary PLY, vertex ``x, y, z`` (float) and ``red, green, blue``
  (uchar); face ``vertex_indices`` (list uchar int) and ``object_id`` (int), the index of the
  face's object in the .house file.
- ``<scan>.house``: ASCII, first line ``ASCII 1.1``, then one record per line (Matterport3D's
  ``data_organization.md``; fields are space separated, ``#`` stands for a space in names)::

      L level_index #regions label  px py pz  xlo ylo zlo xhi yhi zhi  0 0 0 0 0
      C category_index category_mapping_index category_mapping_name mpcat40_index mpcat40_name 0 0 0 0 0
      O object_index region_index category_index  px py pz  a0x a0y a0z  a1x a1y a1z  r0 r1 r2  0 ...

  (H, R, P, S, V, I and E records are skipped.)

Semantics: face ``object_id`` -> its O record's ``category_index`` -> that C record's
``mpcat40_index``. Faces whose object is not in the .house file, objects with category -1,
and mpcat40 indices outside 0..40 (mpcat40.tsv's 41 "unlabeled") all become 0 (void): they
are unlabelled geometry, not a known "misc" object.

Frames: MP3D is z-up; Habitat ``(x, y, z)`` = MP3D ``(x, z, -y)``, so heights are MP3D z.

Levels: with ``level=K`` only faces whose centroid height lies in level K's
``[zlo, zhi]`` (its L record) are kept, and unused vertices are dropped. ``floor_y`` is the
5th percentile of the centroid heights of the kept floor faces (mpcat40 2): the level's box
comes from its regions' boxes, which are drawn by hand and sit a few centimetres off the
floor, while the floor faces are the floor. Without floor faces, ``floor_y`` falls back to
the level's ``zlo`` (or, with no level given, the lowest vertex).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from navkit.errors import NavkitError
from navkit.scene.mesh import SceneMesh
from navkit.scene.ply import read_ply
from navkit.semantics import FLOOR, NUM_CLASSES, VOID

#: Percentile of floor-face heights taken as the floor (robust to a few sunken faces).
FLOOR_PERCENTILE = 5.0


def mp3d_to_habitat(points) -> np.ndarray:
    """Convert (N, 3) MP3D z-up points to Habitat's y-up frame: (x, y, z) -> (x, z, -y).

    >>> mp3d_to_habitat([[1.0, 2.0, 3.0]]).tolist()
    [[1.0, 3.0, -2.0]]
    """
    points = np.asarray(points)
    return np.stack([points[:, 0], points[:, 2], -points[:, 1]], axis=1)


def parse_house(path) -> dict:
    """Read the L, C and O records of a Matterport3D ``.house`` file.

    Returns
    -------
    dict
        ``levels``: {level_index: {"label", "position" (3,), "bounds_min" (3,), "bounds_max" (3,)}}
        in MP3D coordinates; ``categories``: {category_index: {"mapping_index", "mapping_name",
        "mpcat40_index", "mpcat40_name"}}; ``objects``: {object_index: {"region_index",
        "category_index", "center" (3,)}}; ``name``: the H record's house name (or None).
    """
    path = Path(path)
    try:
        lines = path.read_text(errors="replace").splitlines()
    except FileNotFoundError:
        raise NavkitError(f"{path} does not exist; a Habitat MP3D scan folder holds <scan>.house") from None
    if not lines or not lines[0].strip().startswith("ASCII"):
        raise NavkitError(f"{path} is not a Matterport3D .house file (its first line should be 'ASCII 1.1')")
    house = {"name": None, "levels": {}, "categories": {}, "objects": {}}
    # minimum token counts of the records we read (tokens[0] is the record letter)
    needed = {"L": 13, "C": 6, "O": 16, "H": 2}
    for number, line in enumerate(lines[1:], start=2):
        tokens = line.split()
        if not tokens or tokens[0] not in needed:
            continue
        kind = tokens[0]
        if len(tokens) < needed[kind]:
            raise NavkitError(f"{path} line {number}: {kind} record has {len(tokens) - 1} fields, expected at least "
                              f"{needed[kind] - 1}; the file is truncated or damaged")
        try:
            if kind == "H":
                house["name"] = tokens[1]
            elif kind == "L":
                values = [float(v) for v in tokens[4:13]]
                house["levels"][int(tokens[1])] = {
                    "label": tokens[3], "position": values[0:3], "bounds_min": values[3:6], "bounds_max": values[6:9]}
            elif kind == "C":
                house["categories"][int(tokens[1])] = {
                    "mapping_index": int(tokens[2]), "mapping_name": tokens[3].replace("#", " "),
                    "mpcat40_index": int(tokens[4]), "mpcat40_name": tokens[5]}
            elif kind == "O":
                house["objects"][int(tokens[1])] = {
                    "region_index": int(tokens[2]), "category_index": int(tokens[3]),
                    "center": [float(v) for v in tokens[4:7]]}
        except ValueError:
            raise NavkitError(f"{path} line {number}: {kind} record holds a non-number where a number belongs "
                              f"({line.strip()[:60]!r}); the file is damaged") from None
    return house


def object_mpcat40(house: dict) -> np.ndarray:
    """Lookup table: mpcat40 index of every object index 0..max (0 = void where unknown)."""
    objects = house["objects"]
    table = np.full(max(objects, default=-1) + 1, VOID, dtype=np.uint8)
    for index, obj in objects.items():
        if index < 0:
            continue
        category = house["categories"].get(obj["category_index"])
        if category is not None and 0 <= category["mpcat40_index"] < NUM_CLASSES:
            table[index] = category["mpcat40_index"]
    return table


def face_categories(face_object: np.ndarray, house: dict) -> np.ndarray:
    """mpcat40 index of each face from its object id (0 = void for unknown objects)."""
    table = object_mpcat40(house)
    face_object = np.asarray(face_object, dtype=np.int64)
    known = (face_object >= 0) & (face_object < len(table))
    out = np.full(face_object.shape, VOID, dtype=np.uint8)
    out[known] = table[face_object[known]]
    return out


def read_mp3d_mesh(ply_path, house: dict) -> SceneMesh:
    """The semantic PLY as a SceneMesh in Habitat's frame with mpcat40 face categories."""
    ply_path = Path(ply_path)
    data = read_ply(ply_path)
    vertex, face = data.get("vertex"), data.get("face")
    if vertex is None or face is None:
        raise NavkitError(f"{ply_path} has no vertex or face element; it is not an MP3D semantic mesh")
    for name in ("x", "y", "z"):
        if name not in vertex:
            raise NavkitError(f"{ply_path} has no vertex property {name!r}; it is not an MP3D semantic mesh")
    key = "vertex_indices" if "vertex_indices" in face else "vertex_index"
    for name in (key, "object_id"):
        if name not in face:
            raise NavkitError(f"{ply_path} has no face property {name!r}; use the <scan>_semantic.ply of "
                              "Habitat's MP3D download")
    n = len(vertex["x"])
    faces = face[key]
    if faces.size and (faces.min() < 0 or faces.max() >= n):
        raise NavkitError(f"{ply_path}: faces name vertices up to {faces.max()} but there are {n}; the file is damaged")
    points = mp3d_to_habitat(np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1))
    if all(c in vertex for c in ("red", "green", "blue")):
        colors = np.stack([vertex["red"], vertex["green"], vertex["blue"]], axis=1)
    else:
        colors = np.full((n, 3), 128, dtype=np.uint8)
    return SceneMesh(vertices=points, colors=colors, faces=faces,
                     face_category=face_categories(face["object_id"], house), face_object=face["object_id"])


def select_faces(mesh: SceneMesh, keep: np.ndarray) -> SceneMesh:
    """The sub-mesh of the faces where ``keep`` is True, without unused vertices."""
    faces = mesh.faces[keep]
    used, inverse = np.unique(faces, return_inverse=True)
    return SceneMesh(vertices=mesh.vertices[used], colors=mesh.colors[used], faces=inverse.reshape(faces.shape),
                     face_category=mesh.face_category[keep], face_object=mesh.face_object[keep])


def face_heights(mesh: SceneMesh) -> np.ndarray:
    """Habitat y (height) of every face centroid."""
    return mesh.vertices[mesh.faces, 1].mean(axis=1)


def estimate_floor_y(mesh: SceneMesh, *, fallback: float) -> tuple[float, str]:
    """Floor height: the 5th percentile of floor-face centroid heights, else ``fallback``."""
    floor = mesh.face_category == FLOOR
    if floor.any():
        return float(np.percentile(face_heights(mesh)[floor], FLOOR_PERCENTILE)), \
            f"p{FLOOR_PERCENTILE:g} of floor-face heights"
    return float(fallback), "fallback (no floor faces)"


def scan_files(scan_dir) -> tuple[str, Path, Path]:
    """The scan's name and its ``<scan>_semantic.ply`` and ``<scan>.house``, refusing a folder
    without them."""
    scan_dir = Path(scan_dir)
    if not scan_dir.is_dir():
        raise NavkitError(f"MP3D scan folder {scan_dir} does not exist; pass the folder holding "
                          "<scan>_semantic.ply and <scan>.house")
    scan = Path(os.path.abspath(scan_dir)).name  # `.` or `..` spelled out; a link keeps its own name
    ply_path, house_path = scan_dir / f"{scan}_semantic.ply", scan_dir / f"{scan}.house"
    for required in (ply_path, house_path):
        if not required.is_file():
            raise NavkitError(f"{scan_dir} has no {required.name}; Habitat's MP3D layout is "
                              f"<scan>/<scan>_semantic.ply and <scan>/<scan>.house")
    return scan, ply_path, house_path


def mp3d_scene(scan_dir, *, level: int | None = None):
    """Mesh, scene metadata and ground-truth maps of a Habitat MP3D scan folder, ready for
    :func:`navkit.scene.io.save_scene` (the stage is :func:`navkit.stages.scene.import_mp3d`).

    Parameters
    ----------
    scan_dir : str or Path
        ``<scan>/`` holding ``<scan>_semantic.ply`` and ``<scan>.house``.
    level : int, optional, keyword-only
        Keep only the faces of this .house level (its ``level_index``).

    Returns
    -------
    mesh : SceneMesh
    meta : dict
        ``name`` (``<scan>`` or ``<scan>_level<K>``), ``source`` "mp3d", ``floor_y`` and the
        ``import`` section.
    gt : GroundTruthMaps
    """
    from navkit.scene.gtmaps import compute_gt_maps
    from navkit.scene.io import DEFAULT_AGENT

    scan, ply_path, house_path = scan_files(scan_dir)
    house = parse_house(house_path)
    mesh = read_mp3d_mesh(ply_path, house)
    total_faces = len(mesh.faces)
    level_record = None
    if level is not None:
        if level not in house["levels"]:
            found = ", ".join(str(k) for k in sorted(house["levels"])) or "none"
            raise NavkitError(f"{house_path} has no level {level}; its levels are: {found}")
        level_record = house["levels"][level]
        zlo, zhi = level_record["bounds_min"][2], level_record["bounds_max"][2]
        heights = face_heights(mesh)
        mesh = select_faces(mesh, (heights >= zlo) & (heights <= zhi))
        if not len(mesh.faces):
            raise NavkitError(f"level {level} of {house_path} (z {zlo:g}..{zhi:g} m) holds no faces of {ply_path.name}")
        fallback = zlo
    else:
        fallback = float(mesh.vertices[:, 1].min()) if len(mesh.vertices) else 0.0
    if not len(mesh.faces):
        raise NavkitError(f"{ply_path} holds no faces")
    floor_y, floor_source = estimate_floor_y(mesh, fallback=fallback)

    gt = compute_gt_maps(mesh, floor_y=floor_y, agent_radius=DEFAULT_AGENT["radius"],
                         agent_height=DEFAULT_AGENT["height"], max_climb=DEFAULT_AGENT["max_climb"])
    counts = np.bincount(mesh.face_category, minlength=NUM_CLASSES)
    meta = {
        "name": scan if level is None else f"{scan}_level{level}",
        "source": "mp3d",
        "floor_y": floor_y,
        "import": {
            "scan": scan,
            "scan_dir": str(Path(scan_dir)),
            "semantic_ply": ply_path.name,
            "house": house_path.name,
            "house_name": house["name"],
            "frame": "habitat (x, y, z) = mp3d (x, z, -y)",
            "level": level,
            "level_bounds_mp3d": None if level_record is None else
            {"min": level_record["bounds_min"], "max": level_record["bounds_max"]},
            "floor_y_source": floor_source,
            "faces_total": total_faces,
            "faces_kept": len(mesh.faces),
            "unknown_category": "void (0)",
            "face_category_counts": {str(i): int(c) for i, c in enumerate(counts) if c},
        },
    }
    return mesh, meta, gt
