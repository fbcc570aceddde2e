"""The scene directory: ``scene.json`` + ``mesh.ply`` + ``gt_maps.zarr`` (docs/artifacts.md).

::

    scenes/<name>/
        scene.json      name, source, units, up_axis, floor_y, bounds, categories, agent, and
                        the generator's ("generator") or an importer's ("import", for
                        sources "mp3d" and "floorplan") metadata
        mesh.ply        binary little-endian triangle mesh, one mpcat40 category per face
        gt_maps.zarr    artifact kind "scene_maps": occupancy, semantic, navigable (rows, cols)
        mesh.glb        the same mesh as glTF 2.0 binary, for Habitat (navkit.scene.gltf), and
        mesh.stage_config.json   habitat-sim's stage config for it (y up); optional on reading

A scene directory is written whole and atomically (built beside its target, then renamed), so
a directory holding ``scene.json`` is always complete. :func:`load_scene` checks the three
parts exist but reads the mesh and the maps only when first asked for.
"""

from __future__ import annotations

import json
import math
import os
from functools import cached_property
from pathlib import Path

import numpy as np

from navkit.artifacts import atomic_path, json_default, open_artifact, read_json, write_artifact, write_json
from navkit.errors import ArtifactError, NavkitError
from navkit.geometry import AGENT, AgentSpec
from navkit.grid import GridSpec
from navkit.scene.mesh import GroundTruthMaps, SceneMesh
from navkit.scene.ply import _check_mesh, read_mesh_ply, write_mesh_ply
from navkit.semantics import MPCAT40

SCENE_JSON = "scene.json"
MESH_PLY = "mesh.ply"
MESH_GLB = "mesh.glb"
STAGE_CONFIG = "mesh.stage_config.json"
#: Where habitat-sim is told to find the navmesh it computes (docs/habitat.md).
NAVMESH = "mesh.navmesh"
GT_MAPS = "gt_maps.zarr"
#: Version of the scene.json layout (bumped when a field changes meaning).
SCENE_FORMAT_VERSION = 1
SOURCES = ("generated", "mp3d", "floorplan")
SPLITS = ("train", "val", "test")
#: Where a scene's source-specific metadata lives in scene.json.
METADATA_SECTION = {"generated": "generator", "mp3d": "import", "floorplan": "import"}
#: scene.json fields navkit computes itself; a meta dict's keys of these names go to the section.
_COMPUTED = ("format_version", "units", "up_axis", "bounds", "categories")

#: scene.json's ``agent`` as navkit writes it (the body and the camera; a scene may add
#: ``forward_step`` and ``turn_angle_deg``): Habitat's, from :data:`navkit.geometry.AGENT`.
DEFAULT_AGENT = {"radius": AGENT.radius, "height": AGENT.height, "max_climb": AGENT.max_climb,
                 "camera_height": AGENT.camera_height}


def _jsonable(value):
    """Plain JSON values from numpy scalars/arrays and paths inside metadata."""
    try:
        return json.loads(json.dumps(value, default=json_default, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise NavkitError(f"scene metadata cannot be written as JSON ({exc}); keep it to numbers, strings, "
                          "lists and dicts") from None


def scene_document(mesh: SceneMesh, meta: dict, *, name: str) -> dict:
    """The scene.json content for ``mesh`` and a generator's or importer's ``meta`` dict.

    ``meta`` must hold ``floor_y``; it may hold ``name``, ``source`` ("generated", the default,
    "mp3d" or "floorplan"), ``agent`` (overrides of the Habitat defaults) and a ``generator`` / ``import``
    dict. Every other key goes into that section, so nothing the generator reports is lost.
    """
    if not isinstance(meta, dict):
        raise NavkitError(f"scene metadata must be a dict, got {type(meta).__name__}")
    floor_y = meta.get("floor_y")
    if not isinstance(floor_y, (int, float, np.number)) or not math.isfinite(float(floor_y)):
        raise NavkitError(f"scene metadata needs a finite 'floor_y' (metres), got {floor_y!r}")
    source = meta.get("source", "generated")
    if source not in SOURCES:
        raise NavkitError(f"scene source must be one of {', '.join(SOURCES)}, got {source!r}")
    section_name = METADATA_SECTION[source]
    section = dict(meta.get(section_name) or {})
    for key, value in meta.items():
        if key not in ("name", "source", "floor_y", "agent", *METADATA_SECTION.values()):
            section[key] = value  # e.g. the generator's rooms, doors, style and seed
    agent = dict(DEFAULT_AGENT)
    agent.update(meta.get("agent") or {})
    lo, hi = mesh.bounds if len(mesh.vertices) else (np.zeros(3), np.zeros(3))
    document = {
        "format_version": SCENE_FORMAT_VERSION,
        "name": str(meta.get("name", name)),
        "source": source,
        "units": "m",
        "up_axis": "y",
        "floor_y": float(floor_y),
        "bounds": {"min": [float(v) for v in lo], "max": [float(v) for v in hi]},
        "categories": [{"index": i, "name": n, "color": c} for i, n, c in MPCAT40],
        "agent": agent,
        section_name: section,
    }
    return _jsonable(document)


def _check_gt(gt: GroundTruthMaps) -> None:
    shape = gt.grid.shape
    for name in ("occupancy", "semantic", "navigable"):
        array = np.asarray(getattr(gt, name))
        if array.shape != shape:
            raise NavkitError(f"ground-truth {name} has shape {array.shape} but its grid is {shape}; "
                              "compute the maps with navkit.scene.gtmaps.compute_gt_maps")


def write_gt_maps(path, gt: GroundTruthMaps, *, params: dict | None = None, inputs: list | None = None,
                  overwrite: bool = False) -> None:
    """Write ground-truth maps as a ``scene_maps`` artifact (atomic).

    Arrays ``occupancy`` uint8, ``semantic`` uint8, ``navigable`` bool, all (rows, cols);
    attribute ``grid`` = ``GridSpec.to_attrs()``.
    """
    _check_gt(gt)
    with write_artifact(path, "scene_maps", params=params, inputs=inputs, overwrite=overwrite) as artifact:
        artifact.create_array("occupancy", np.asarray(gt.occupancy, dtype=np.uint8))
        artifact.create_array("semantic", np.asarray(gt.semantic, dtype=np.uint8))
        artifact.create_array("navigable", np.asarray(gt.navigable, dtype=bool))
        artifact.set_attrs(grid=gt.grid.to_attrs())


def read_gt_maps(path) -> GroundTruthMaps:
    """Read a ``scene_maps`` artifact written by :func:`write_gt_maps`."""
    with open_artifact(path, "scene_maps") as artifact:
        try:
            grid = GridSpec.from_attrs(artifact.attrs["grid"])
        except (KeyError, TypeError, ValueError):
            raise ArtifactError(f"{path} has no valid 'grid' attribute; regenerate the scene") from None
        arrays = {name: artifact.read(name) for name in ("occupancy", "semantic", "navigable")}
    for name, array in arrays.items():
        if array.shape != grid.shape:
            raise ArtifactError(f"{path}: array {name!r} has shape {array.shape}, grid says {grid.shape}; "
                                "the maps are damaged, regenerate the scene")
    return GroundTruthMaps(grid=grid, occupancy=arrays["occupancy"].astype(np.uint8),
                           semantic=arrays["semantic"].astype(np.uint8), navigable=arrays["navigable"].astype(bool))


def save_scene(path, mesh: SceneMesh, meta: dict, gt: GroundTruthMaps, *, overwrite: bool = False) -> Path:
    """Write a scene directory (scene.json, mesh.ply, mesh.glb and its stage config,
    gt_maps.zarr) atomically; return its path.

    Parameters
    ----------
    path : str or Path
        The scene directory. Its name is the scene's name unless ``meta`` has ``name``.
    mesh : SceneMesh
        The mesh in Habitat's frame.
    meta : dict
        Generator or importer metadata; see :func:`scene_document`.
    gt : GroundTruthMaps
        Maps from :func:`navkit.scene.gtmaps.compute_gt_maps`.
    overwrite : bool, keyword-only
        Replace an existing directory (only once the new one is complete).

    Raises
    ------
    NavkitError
        Bad metadata, an inconsistent mesh or maps, or ``path`` exists without ``overwrite``.
    """
    path = Path(path)
    _check_mesh(mesh, "scene mesh")
    _check_gt(gt)
    document = scene_document(mesh, meta, name=path.name)
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.mkdir()
        write_json(tmp / SCENE_JSON, document)
        write_mesh_ply(tmp / MESH_PLY, mesh)
        write_habitat_stage(tmp, mesh, document)
        write_gt_maps(tmp / GT_MAPS, gt, params={"floor_y": document["floor_y"], "agent": document["agent"]},
                      inputs=[{"path": MESH_PLY}])
    return path


def write_habitat_stage(directory, mesh: SceneMesh, document: dict, *, overwrite: bool = False) -> Path:
    """Write ``mesh.glb`` and ``mesh.stage_config.json`` into a scene directory; return the glb's path.

    ``document`` is the scene.json content (its name and floor height go into the glb's
    ``asset.extras.navkit``).
    """
    from navkit.scene.gltf import stage_config, write_glb

    directory = Path(directory)
    glb = write_glb(directory / MESH_GLB, mesh, name=str(document.get("name", directory.name)),
                    extras={"scene": document.get("name"), "floor_y": document.get("floor_y"),
                            "source": document.get("source")}, overwrite=overwrite)
    write_json(directory / STAGE_CONFIG, stage_config(MESH_GLB, navmesh_name=NAVMESH), overwrite=overwrite)
    return glb


class Scene:
    """A scene directory opened by :func:`load_scene`.

    ``meta`` is the scene.json dict; ``mesh`` and ``gt`` are read on first access and cached.
    """

    def __init__(self, path, meta: dict):
        self.path = Path(path)
        self.meta = meta

    @property
    def name(self) -> str:
        return self.meta["name"]

    @property
    def floor_y(self) -> float:
        return float(self.meta["floor_y"])

    @property
    def source(self) -> str:
        return self.meta.get("source", "generated")

    @property
    def agent(self) -> dict:
        return {**DEFAULT_AGENT, **(self.meta.get("agent") or {})}

    @cached_property
    def agent_spec(self) -> AgentSpec:
        """The robot of this scene (scene.json's ``agent`` over Habitat's defaults)."""
        return AgentSpec.from_dict(self.agent)

    @property
    def mesh_path(self) -> Path:
        return self.path / MESH_PLY

    @property
    def glb_path(self) -> Path:
        """The Habitat mesh (``mesh.glb``); scenes written before navkit wrote it lack it
        (``navkit scene export-glb`` adds it)."""
        return self.path / MESH_GLB

    @property
    def gt_path(self) -> Path:
        return self.path / GT_MAPS

    @cached_property
    def mesh(self) -> SceneMesh:
        return read_mesh_ply(self.mesh_path)

    @cached_property
    def gt(self) -> GroundTruthMaps:
        return read_gt_maps(self.gt_path)

    def __repr__(self) -> str:
        return f"Scene({str(self.path)!r}, name={self.name!r}, source={self.source!r})"


def is_scene_folder(path) -> bool:
    """Whether ``path`` is a folder of scenes (a suite: split lists, or scene directories in
    it) rather than a scene or an artifact: what a stage given it by mistake names it."""
    path = Path(path)
    if not path.is_dir() or (path / SCENE_JSON).exists() or (path / "zarr.json").exists():
        return False
    return any((path / f"{split}.txt").is_file() for split in SPLITS) or \
        any((child / SCENE_JSON).is_file() for child in path.iterdir() if child.is_dir())


def load_scene(path) -> Scene:
    """Open a scene directory written by :func:`save_scene`.

    Raises
    ------
    ArtifactError
        The directory, or its scene.json, mesh.ply or gt_maps.zarr, is missing; scene.json is
        not valid JSON or lacks ``name`` / ``floor_y``.
    """
    path = Path(path)
    if not path.exists():
        raise ArtifactError(f"scene {path} does not exist; create it with 'navkit scene generate' or "
                            "'navkit scene import-mp3d'")
    if not path.is_dir():
        raise ArtifactError(f"{path} is not a scene directory (expected a folder holding {SCENE_JSON}, "
                            f"{MESH_PLY}, {GT_MAPS})")
    if is_scene_folder(path):
        example = next((child.name for child in sorted(path.iterdir()) if (child / SCENE_JSON).is_file()), "NAME")
        raise ArtifactError(f"{path} is a folder of scenes, not a scene; pass one of its scenes "
                            f"({path / example}), one at a time")
    for part in (SCENE_JSON, MESH_PLY, GT_MAPS):
        if not (path / part).exists():
            raise ArtifactError(f"scene {path} has no {part}; it is incomplete or not a scene, regenerate it")
    meta = read_json(path / SCENE_JSON)
    if not isinstance(meta, dict):
        raise ArtifactError(f"{path / SCENE_JSON} holds a {type(meta).__name__}, not an object; regenerate the scene")
    version = meta.get("format_version", 1)
    if not isinstance(version, int) or version > SCENE_FORMAT_VERSION:
        raise ArtifactError(f"{path / SCENE_JSON} has format_version {version!r}, newer than this navkit reads "
                            f"({SCENE_FORMAT_VERSION}); upgrade navkit")
    floor_y = meta.get("floor_y")
    if not isinstance(floor_y, (int, float)) or isinstance(floor_y, bool) or not math.isfinite(floor_y):
        raise ArtifactError(f"{path / SCENE_JSON} has no numeric 'floor_y'; regenerate the scene")
    if not isinstance(meta.get("name"), str):
        raise ArtifactError(f"{path / SCENE_JSON} has no 'name'; regenerate the scene")
    return Scene(path, meta)


def scene_location(path) -> str:
    """Where the scene directory ``path`` lies: its absolute path with the links above it
    resolved, but not a link that is the scene directory itself (a suite of links to other
    suites' scenes keeps its own entries). Two paths of one scene give the same string."""
    path = os.path.abspath(path)
    return os.path.join(os.path.realpath(os.path.dirname(path)), os.path.basename(path))


def list_scenes(scenes_dir, split: str | None = None) -> list[Path]:
    """Scene directories under ``scenes_dir``: all of them (sorted), or those a split lists.

    With ``split`` ("train", "val" or "test") the scenes are read, in order, from
    ``scenes_dir/<split>.txt``: one scene directory name per line; blank lines and lines
    starting with ``#`` are skipped.
    """
    scenes_dir = Path(scenes_dir)
    if not scenes_dir.is_dir():
        raise ArtifactError(f"scenes folder {scenes_dir} does not exist; create it with "
                            "'navkit scene generate --count N -o DIR'")
    if split is None:
        return sorted(p for p in scenes_dir.iterdir() if p.is_dir() and (p / SCENE_JSON).is_file())
    if split not in SPLITS:
        raise NavkitError(f"unknown split {split!r}; choose one of {', '.join(SPLITS)}")
    listing = scenes_dir / f"{split}.txt"
    if not listing.is_file():
        raise ArtifactError(f"{listing} does not exist; write it (one scene name per line) or pass no split")
    scenes = []
    for number, line in enumerate(listing.read_text().splitlines(), start=1):
        name = line.strip()
        if not name or name.startswith("#"):
            continue
        scene = scenes_dir / name
        if not (scene / SCENE_JSON).is_file():
            raise ArtifactError(f"{listing} line {number} names {name!r}, but {scene} is not a scene directory")
        scenes.append(scene)
    return scenes
