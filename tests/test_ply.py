"""PLY reading and the scene-mesh PLY writer, against files packed by hand with struct."""

import struct

import numpy as np
import pytest

from navkit.errors import ArtifactError, NavkitError
from navkit.scene.mesh import SceneMesh
from navkit.scene.ply import read_mesh_ply, read_ply, write_mesh_ply


def _header(fmt, elements):
    lines = ["ply", f"format {fmt} 1.0", "comment made by hand"]
    for name, count, props in elements:
        lines.append(f"element {name} {count}")
        lines.extend(f"property {p}" for p in props)
    lines.append("end_header")
    return ("\n".join(lines) + "\n").encode()


def _tetra_mesh():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.5]], dtype=np.float32)
    colors = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [10, 20, 30]], dtype=np.uint8)
    faces = np.array([[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]])
    return SceneMesh(vertices, colors, faces, face_category=[1, 2, 3, 40], face_object=[-1, 0, 7, 123456])


def test_write_mesh_ply_header_and_bytes_are_exactly_the_documented_layout(tmp_path):
    mesh = _tetra_mesh()
    path = tmp_path / "mesh.ply"
    write_mesh_ply(path, mesh)
    data = path.read_bytes()
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        "comment navkit scene mesh: Habitat frame, metres, +y up; face category = mpcat40 index\n"
        "element vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        "element face 4\nproperty list uchar int vertex_indices\nproperty uchar category\n"
        "property int object_id\nend_header\n"
    ).encode()
    assert data.startswith(header)
    body = data[len(header):]
    assert len(body) == 4 * 15 + 4 * 18  # 3 floats + 3 uchars; count + 3 ints + uchar + int
    # vertex 3 and face 3 decoded by struct, independently of numpy's dtypes
    assert struct.unpack_from("<3f3B", body, 3 * 15) == (0.0, 0.0, 1.5, 10, 20, 30)
    assert struct.unpack_from("<B3iBi", body, 4 * 15 + 3 * 18) == (3, 0, 2, 3, 40, 123456)


def test_mesh_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(0)
    mesh = SceneMesh(rng.normal(size=(50, 3)), rng.integers(0, 256, (50, 3)), rng.integers(0, 50, (80, 3)),
                     rng.integers(0, 41, 80), rng.integers(-1, 1000, 80))
    write_mesh_ply(tmp_path / "m.ply", mesh)
    back = read_mesh_ply(tmp_path / "m.ply")
    for name in ("vertices", "colors", "faces", "face_category", "face_object"):
        np.testing.assert_array_equal(getattr(back, name), getattr(mesh, name))
        assert getattr(back, name).dtype == getattr(mesh, name).dtype


def test_write_refuses_existing_file_unless_overwrite(tmp_path):
    path = tmp_path / "m.ply"
    write_mesh_ply(path, _tetra_mesh())
    with pytest.raises(ArtifactError, match="already exists"):
        write_mesh_ply(path, _tetra_mesh())
    write_mesh_ply(path, _tetra_mesh(), overwrite=True)
    assert len(read_mesh_ply(path).faces) == 4


def test_big_endian_with_quads_and_a_triangle_is_fan_triangulated(tmp_path):
    # a quad, a triangle, a pentagon, and a 2-vertex "face" with no area (dropped)
    header = _header("binary_big_endian", [
        ("vertex", 5, ["double x", "double y", "double z"]),
        ("face", 4, ["uchar flags", "list uchar uint vertex_index", "short label"]),
    ])
    body = b"".join(struct.pack(">3d", i, 2 * i, -i) for i in range(5))
    polys = [[0, 1, 2, 3], [4, 3, 2], [0, 1, 2, 3, 4], [1, 2]]
    for k, poly in enumerate(polys):
        body += struct.pack(f">BB{len(poly)}Ih", 9, len(poly), *poly, -k)
    (tmp_path / "be.ply").write_bytes(header + body)
    data = read_ply(tmp_path / "be.ply")
    np.testing.assert_array_equal(data["vertex"]["y"], [0, 2, 4, 6, 8])
    assert data["vertex"]["x"].dtype == np.float64
    expected = [[0, 1, 2], [0, 2, 3], [4, 3, 2], [0, 1, 2], [0, 2, 3], [0, 3, 4]]
    np.testing.assert_array_equal(data["face"]["vertex_index"], expected)
    np.testing.assert_array_equal(data["face"]["label"], [0, 0, -1, -2, -2, -2])
    np.testing.assert_array_equal(data["face"]["flags"], [9] * 6)


def test_uniform_quads_are_split_without_triangulate_flag(tmp_path):
    header = _header("binary_little_endian", [
        ("vertex", 4, ["float x", "float y", "float z"]),
        ("face", 2, ["list uchar int vertex_indices"]),
    ])
    body = np.arange(12, dtype="<f4").tobytes() + struct.pack("<B4iB4i", 4, 0, 1, 2, 3, 4, 3, 2, 1, 0)
    (tmp_path / "q.ply").write_bytes(header + body)
    np.testing.assert_array_equal(read_ply(tmp_path / "q.ply", triangulate=False)["face"]["vertex_indices"],
                                  [[0, 1, 2, 3], [3, 2, 1, 0]])
    np.testing.assert_array_equal(read_ply(tmp_path / "q.ply")["face"]["vertex_indices"],
                                  [[0, 1, 2], [0, 2, 3], [3, 2, 1], [3, 1, 0]])


def test_ascii_mesh_with_category_and_object_reads_as_scene_mesh(tmp_path):
    header = _header("ascii", [
        ("vertex", 3, ["float x", "float y", "float z", "uchar red", "uchar green", "uchar blue"]),
        ("face", 1, ["list uchar int vertex_indices", "uchar category", "int object_id"]),
    ])
    body = b"0 0 0 1 2 3\n1.5 0 0 4 5 6\n0 0 -2.25 7 8 9\n3 0 2 1 5 -1\n"
    (tmp_path / "a.ply").write_bytes(header + body)
    mesh = read_mesh_ply(tmp_path / "a.ply")
    np.testing.assert_array_equal(mesh.vertices, [[0, 0, 0], [1.5, 0, 0], [0, 0, -2.25]])
    np.testing.assert_array_equal(mesh.colors[2], [7, 8, 9])
    np.testing.assert_array_equal(mesh.faces, [[0, 2, 1]])
    assert mesh.face_category.tolist() == [5] and mesh.face_object.tolist() == [-1]


def _plain_triangle_ply(tmp_path, face_props=("list uchar int vertex_indices",), face_values=""):
    header = _header("ascii", [("vertex", 3, ["float x", "float y", "float z"]), ("face", 1, list(face_props))])
    path = tmp_path / "t.ply"
    path.write_bytes(header + b"0 0 0\n1 0 0\n0 0 1\n3 0 1 2" + face_values.encode() + b"\n")
    return path


def test_mesh_without_category_or_object_id_names_the_missing_property(tmp_path):
    path = _plain_triangle_ply(tmp_path)
    assert read_ply(path)["face"]["vertex_indices"].shape == (1, 3)
    with pytest.raises(NavkitError, match="no face property 'category'"):
        read_mesh_ply(path)
    path = _plain_triangle_ply(tmp_path, ("list uchar int vertex_indices", "uchar category"), " 2")
    with pytest.raises(NavkitError, match="no face property 'object_id'"):
        read_mesh_ply(path)


def test_unknown_category_and_bad_vertex_index_are_rejected(tmp_path):
    props = ("list uchar int vertex_indices", "uchar category", "int object_id")
    with pytest.raises(NavkitError, match=r"categories \[41\]"):
        read_mesh_ply(_plain_triangle_ply(tmp_path, props, " 41 0"))
    header = _header("ascii", [("vertex", 3, ["float x", "float y", "float z"]), ("face", 1, list(props))])
    (tmp_path / "v.ply").write_bytes(header + b"0 0 0\n1 0 0\n0 0 1\n3 0 1 3 1 0\n")
    with pytest.raises(NavkitError, match="3 vertices"):
        read_mesh_ply(tmp_path / "v.ply")


def test_truncated_and_garbage_files_raise_navkit_error_naming_the_file(tmp_path):
    write_mesh_ply(tmp_path / "m.ply", _tetra_mesh())
    data = (tmp_path / "m.ply").read_bytes()
    cases = {
        "short.ply": data[:-5],          # inside the last face
        "nobody.ply": data[: data.index(b"end_header") + 11 + 20],  # inside the vertices
        "noheader.ply": data[:40],       # header never ends
        "junk.ply": b"\x00\x01garbage" * 10,
        "badtype.ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float128 x\nend_header\n",
        "badfmt.ply": b"ply\nformat binary_middle_endian 1.0\nend_header\n",
        "asciijunk.ply": b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\nabc\n",
        "asciishort.ply": b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1 2\n",
    }
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(NavkitError, match=name.replace(".", r"\.")):
            read_mesh_ply(tmp_path / name)
    with pytest.raises(NavkitError, match="does not exist"):
        read_ply(tmp_path / "missing.ply")


def test_large_mesh_reads_vectorised(tmp_path):
    # 200k faces through the structured-dtype path: exact (speed is measured in bench/)
    rng = np.random.default_rng(1)
    mesh = SceneMesh(rng.random((100_000, 3)), rng.integers(0, 256, (100_000, 3)),
                     rng.integers(0, 100_000, (200_000, 3)), rng.integers(0, 41, 200_000), rng.integers(0, 9, 200_000))
    write_mesh_ply(tmp_path / "big.ply", mesh)
    back = read_mesh_ply(tmp_path / "big.ply")
    np.testing.assert_array_equal(back.faces, mesh.faces)
