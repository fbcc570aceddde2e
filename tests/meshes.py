"""Meshes built by hand for the tests (imported by test modules; pytest puts tests/ on sys.path)."""

import numpy as np

from navkit.scene.mesh import SceneMesh

GREY = 200


def quads_mesh(quads, *, grey=GREY):
    """SceneMesh of (corners (4, 3), category) quads, two triangles each, all one grey."""
    vertices, faces, category = [], [], []
    for corners, cat in quads:
        i = len(vertices)
        vertices.extend(corners)
        faces.extend([[i, i + 1, i + 2], [i, i + 2, i + 3]])
        category.extend([cat, cat])
    n = len(vertices)
    return SceneMesh(np.array(vertices), np.full((n, 3), grey), np.array(faces), np.array(category),
                     np.zeros(len(faces)))


def box_room_quads(half_x=2.0, half_z=3.0, ceiling=2.5):
    """Floor, ceiling and four walls of a (2 half_x) x (2 half_z) room centred on the origin."""
    from navkit.semantics import CEILING, FLOOR, WALL

    x, z, c = half_x, half_z, ceiling
    return [
        ([[-x, 0, -z], [x, 0, -z], [x, 0, z], [-x, 0, z]], FLOOR),
        ([[-x, c, -z], [x, c, -z], [x, c, z], [-x, c, z]], CEILING),
        ([[-x, 0, -z], [x, 0, -z], [x, c, -z], [-x, c, -z]], WALL),
        ([[-x, 0, z], [x, 0, z], [x, c, z], [-x, c, z]], WALL),
        ([[-x, 0, -z], [-x, 0, z], [-x, c, z], [-x, c, -z]], WALL),
        ([[x, 0, -z], [x, 0, z], [x, c, z], [x, c, -z]], WALL),
    ]
