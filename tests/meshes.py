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
