"""A small glTF 2.0 binary (``.glb``) writer and reader for the scene mesh, so Habitat can load it.

No dependency beyond numpy: a ``.glb`` is a 12-byte header, a JSON chunk and a binary chunk
(the glTF 2.0 specification, section "Binary glTF Layout"). What navkit writes
(docs/artifacts.md, "mesh.glb"):

- one buffer: vertex positions (``float32`` VEC3, Habitat's frame, which is glTF's own: metres,
  +y up; so no node transform), vertex colours (``COLOR_0``, ``float32`` VEC3, linear, i.e.
  the PLY's sRGB bytes decoded), then ``uint32`` triangle indices;
- one mesh whose primitives (mode 4, triangles) each hold the faces of one mpcat40 category,
  in mesh order within it, all sharing the two vertex accessors. glTF has no per-face
  attribute, so the category is the primitive's: its ``extras`` hold
  ``{"mpcat40": index, "name": name}``, and its material is named after the category (white
  base colour, so the vertex colours show; the category colour in the material's ``extras``);
- ``asset.extras.navkit`` says so, with the frame, for a reader that did not read this.

:func:`read_glb` parses such a file (and plain glTF 2.0 binaries of indexed or non-indexed
triangles) back into arrays.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navkit.artifacts import atomic_path
from navkit.errors import NavkitError
from navkit.scene.mesh import SceneMesh
from navkit.semantics import MPCAT40

GLB_MAGIC = 0x46546C67  # "glTF"
CHUNK_JSON = 0x4E4F534A  # "JSON"
CHUNK_BIN = 0x004E4942  # "BIN\0"
FLOAT, UNSIGNED_INT = 5126, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
TRIANGLES = 4
#: numpy dtype and component count of the glTF accessor types navkit reads.
_COMPONENTS = {5120: "i1", 5121: "u1", 5122: "i2", 5123: "u2", 5125: "u4", 5126: "f4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def srgb_to_linear(values) -> np.ndarray:
    """sRGB-encoded colours (0..255) to linear floats in [0, 1] (glTF's vertex colours)."""
    c = np.asarray(values, dtype=np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(values) -> np.ndarray:
    """Linear floats in [0, 1] to sRGB-encoded uint8 (inverse of :func:`srgb_to_linear`)."""
    c = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0)
    encoded = np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)
    return np.rint(encoded * 255.0).astype(np.uint8)


def _pad(data: bytes, fill: bytes) -> bytes:
    return data + fill * (-len(data) % 4)


def glb_bytes(mesh: SceneMesh, *, name: str = "scene", extras: dict | None = None) -> bytes:
    """The ``.glb`` file content of a scene mesh (see the module docstring).

    Parameters
    ----------
    mesh : SceneMesh
        In Habitat's frame (metres, +y up), one mpcat40 category per face.
    name : str, keyword-only
        Name of the glTF scene, node and mesh.
    extras : dict, keyword-only
        More JSON for ``asset.extras.navkit`` (e.g. the scene's name and floor height).
    """
    from navkit import __version__

    vertices = np.ascontiguousarray(mesh.vertices, dtype="<f4")
    colors = np.ascontiguousarray(srgb_to_linear(mesh.colors), dtype="<f4")
    faces = np.asarray(mesh.faces, dtype=np.int64)
    category = np.asarray(mesh.face_category)
    order = np.argsort(category, kind="stable")  # faces grouped by category, mesh order within
    indices = np.ascontiguousarray(faces[order], dtype="<u4")
    names = {index: (n, colour) for index, n, colour in MPCAT40}
    info = {"frame": "habitat: metres, +x right, +y up, forward -z (glTF's frame; no node transform)",
            "semantics": "mpcat40; each primitive holds the faces of one category (primitive extras)",
            "face_order": "grouped by category, mesh order within a category",
            **(extras or {})}
    document = {
        "asset": {"version": "2.0", "generator": f"navkit {__version__}", "extras": {"navkit": info}},
        "scene": 0,
        "scenes": [{"name": name, "nodes": []}],
        "nodes": [],
        "buffers": [],
        "bufferViews": [],
        "accessors": [],
        "materials": [],
        "meshes": [],
    }
    blob = b""
    if len(vertices) and len(faces):
        parts = [vertices.tobytes(), colors.tobytes(), indices.tobytes()]
        offsets = np.cumsum([0] + [len(p) for p in parts])  # each part's length is a multiple of 4
        blob = b"".join(parts)
        document["bufferViews"] = [
            {"buffer": 0, "byteOffset": int(offsets[0]), "byteLength": len(parts[0]), "target": ARRAY_BUFFER},
            {"buffer": 0, "byteOffset": int(offsets[1]), "byteLength": len(parts[1]), "target": ARRAY_BUFFER},
            {"buffer": 0, "byteOffset": int(offsets[2]), "byteLength": len(parts[2]), "target": ELEMENT_ARRAY_BUFFER},
        ]
        document["accessors"] = [
            {"bufferView": 0, "componentType": FLOAT, "count": len(vertices), "type": "VEC3",
             "min": vertices.min(axis=0).astype(float).tolist(), "max": vertices.max(axis=0).astype(float).tolist()},
            {"bufferView": 1, "componentType": FLOAT, "count": len(vertices), "type": "VEC3"},
        ]
        primitives = []
        present, first, counts = np.unique(category[order], return_index=True, return_counts=True)
        for index, start, count in zip(present.tolist(), first.tolist(), counts.tolist()):
            label, colour = names.get(index, (f"category_{index}", "#ffffff"))
            document["accessors"].append({"bufferView": 2, "byteOffset": 12 * start, "componentType": UNSIGNED_INT,
                                          "count": 3 * count, "type": "SCALAR"})
            document["materials"].append({
                "name": label, "doubleSided": True,
                "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0,
                                         "roughnessFactor": 1.0},
                "extras": {"mpcat40": index, "color": colour}})
            primitives.append({"attributes": {"POSITION": 0, "COLOR_0": 1},
                               "indices": len(document["accessors"]) - 1, "material": len(document["materials"]) - 1,
                               "mode": TRIANGLES, "extras": {"mpcat40": index, "name": label}})
        document["buffers"] = [{"byteLength": len(blob)}]
        document["meshes"] = [{"name": name, "primitives": primitives}]
        document["nodes"] = [{"name": name, "mesh": 0}]
        document["scenes"][0]["nodes"] = [0]
    for key in [k for k, v in document.items() if v == []]:
        del document[key]  # glTF forbids empty arrays
    text = _pad(json.dumps(document, separators=(",", ":")).encode("utf-8"), b" ")
    chunks = struct.pack("<II", len(text), CHUNK_JSON) + text
    if blob:
        blob = _pad(blob, b"\0")
        chunks += struct.pack("<II", len(blob), CHUNK_BIN) + blob
    return struct.pack("<III", GLB_MAGIC, 2, 12 + len(chunks)) + chunks


def write_glb(path, mesh: SceneMesh, *, name: str = "scene", extras: dict | None = None,
              overwrite: bool = False) -> Path:
    """Write :func:`glb_bytes` of ``mesh`` to ``path`` atomically; return the path."""
    path = Path(path)
    data = glb_bytes(mesh, name=name, extras=extras)
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_bytes(data)
    return path


@dataclass
class GlbMesh:
    """Triangles read from a ``.glb`` by :func:`read_glb`.

    vertices (N, 3) float32; colors (N, 3) uint8 sRGB (grey 128 where the file has none);
    faces (M, 3) int64 into ``vertices``, primitive after primitive; face_category (M,) int64,
    the primitive's ``extras.mpcat40`` (-1 where absent); document: the glTF JSON.
    """

    vertices: np.ndarray
    colors: np.ndarray
    faces: np.ndarray
    face_category: np.ndarray
    document: dict = field(repr=False, default_factory=dict)


def _accessor(document, blob, index) -> np.ndarray:
    accessor = document["accessors"][index]
    view = document["bufferViews"][accessor["bufferView"]]
    dtype = np.dtype("<" + _COMPONENTS[accessor["componentType"]])
    width = _WIDTH[accessor["type"]]
    count = accessor["count"]
    start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    stride = view.get("byteStride", dtype.itemsize * width)
    end = start + stride * (count - 1) + dtype.itemsize * width if count else start
    if end > view.get("byteOffset", 0) + view["byteLength"] or end > len(blob):
        raise NavkitError(f"glTF accessor {index} runs past its buffer; the file is damaged")
    rows = np.lib.stride_tricks.as_strided(np.frombuffer(blob, dtype=np.uint8, count=end - start, offset=start),
                                           shape=(count, dtype.itemsize * width), strides=(stride, 1))
    values = np.ascontiguousarray(rows).view(dtype).reshape(count, width)
    if accessor.get("normalized") and dtype.kind == "u":
        values = values / float(np.iinfo(dtype).max)
    return values


def read_glb(path) -> GlbMesh:
    """Read the triangles of a glTF 2.0 binary file.

    Every primitive of every mesh the default scene's nodes reference directly is read (node
    transforms are not applied: navkit writes none). Vertices of primitives that share their
    accessors are shared.

    Raises
    ------
    NavkitError
        Not a glTF 2.0 binary, damaged, or holding primitives other than triangles.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise NavkitError(f"{path} cannot be read ({exc.strerror}); check the path") from None
    if len(data) < 20:
        raise NavkitError(f"{path} is not a glTF binary (too short)")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC or version != 2:
        raise NavkitError(f"{path} is not a glTF 2.0 binary (magic {magic:#x}, version {version})")
    if length > len(data):
        raise NavkitError(f"{path} is truncated: the header says {length} bytes, the file has {len(data)}")
    offset, document, blob = 12, None, b""
    while offset + 8 <= length:
        size, kind = struct.unpack_from("<II", data, offset)
        chunk = data[offset + 8: offset + 8 + size]
        if kind == CHUNK_JSON:
            document = json.loads(chunk.decode("utf-8"))
        elif kind == CHUNK_BIN:
            blob = chunk
        offset += 8 + size
    if document is None:
        raise NavkitError(f"{path} has no JSON chunk; it is not a glTF binary")
    scene = document.get("scenes", [{}])[document.get("scene", 0)]
    meshes = [document["nodes"][n]["mesh"] for n in scene.get("nodes", []) if "mesh" in document["nodes"][n]]
    vertex_blocks, colour_blocks, face_blocks, category_blocks = [], [], [], []
    base, seen = 0, {}
    for mesh_index in meshes:
        for primitive in document["meshes"][mesh_index]["primitives"]:
            if primitive.get("mode", TRIANGLES) != TRIANGLES:
                raise NavkitError(f"{path}: a primitive of mode {primitive['mode']} is not triangles; "
                                  "navkit reads triangle meshes only")
            attributes = primitive["attributes"]
            key = (attributes["POSITION"], attributes.get("COLOR_0"))
            if key not in seen:  # primitives sharing accessors share their vertices
                positions = _accessor(document, blob, attributes["POSITION"]).astype(np.float32)
                if attributes.get("COLOR_0") is not None:
                    colours = linear_to_srgb(_accessor(document, blob, attributes["COLOR_0"])[:, :3])
                else:
                    colours = np.full((len(positions), 3), 128, np.uint8)
                seen[key] = base
                vertex_blocks.append(positions)
                colour_blocks.append(colours)
                base += len(positions)
            first = seen[key]
            count = document["accessors"][attributes["POSITION"]]["count"]
            if "indices" in primitive:
                triangles = _accessor(document, blob, primitive["indices"]).reshape(-1, 3).astype(np.int64)
            else:
                triangles = np.arange(count, dtype=np.int64).reshape(-1, 3)
            face_blocks.append(triangles + first)
            category = primitive.get("extras", {}).get("mpcat40", -1)
            category_blocks.append(np.full(len(triangles), category, np.int64))
    if not face_blocks:
        return GlbMesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint8), np.zeros((0, 3), np.int64),
                       np.zeros(0, np.int64), document)
    return GlbMesh(np.concatenate(vertex_blocks), np.concatenate(colour_blocks), np.concatenate(face_blocks),
                   np.concatenate(category_blocks), document)


def stage_config(glb_name: str, *, navmesh_name: str | None = None) -> dict:
    """A habitat-sim stage config (``<stem>.stage_config.json``) for a navkit ``.glb``.

    habitat-sim takes a ``.glb`` stage without a config for an MP3D mesh whose up axis is +z
    and turns it upright; navkit's ``.glb`` is already y-up, so the config says so (``up``
    +y, ``front`` -z), and renders the vertex colours unlit (``shader_type`` flat, as navkit's
    renderer and habitat-sim's MP3D meshes do). habitat-sim reads the file of that name
    beside the ``.glb`` when an episode's ``scene_id`` names the ``.glb`` (docs/habitat.md).
    """
    config = {"render_asset": glb_name, "collision_asset": glb_name, "up": [0.0, 1.0, 0.0],
              "front": [0.0, 0.0, -1.0], "origin": [0.0, 0.0, 0.0], "units_to_meters": 1.0,
              "shader_type": "flat"}
    if navmesh_name is not None:
        config["nav_asset"] = navmesh_name
    return config
