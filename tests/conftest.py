"""Shared fixtures: a small hand-made scene built from boxes.

Layout seen from above (x to the right, z down the page; interiors, metres)::

    z = 0  +-----------+-+-----------+
           |  room A   | |  room B   |      A: x 0..3,     z 0..3
           |  [table]  door 1 m      |      B: x 3.1..6.1, z 0..3
    z = 3  +-----------+-+--+ door+--+      door A-B: wall x 3..3.1, opening z 1..2
                         |  room C |        C (dead end): x 3.6..5.6, z 3.1..4.6
    z = 4.6              +---------+        door B-C: wall z 3..3.1, opening x 4.1..5.1

Walls are 0.1 m thick boxes 2.5 m tall (mpcat40 1), floors are slabs with their top at
y = 0 (2), ceilings slabs at y = 2.5 (17), and a 0.5 x 0.5 x 0.8 m table (5) stands in A at
x 0.5..1.0, z 0.5..1.0. Every box's faces wind outwards, as the ground-truth ray casts expect.
"""

from __future__ import annotations

import numpy as np
import pytest

WALL, FLOOR, TABLE, CEILING = 1, 2, 5, 17
WALL_HEIGHT = 2.5

#: (x0, y0, z0, x1, y1, z1, category) of every box of the small scene.
SMALL_SCENE_BOXES = [
    # floors and ceilings: A+B slab and C slab
    (-0.1, -0.05, -0.1, 6.2, 0.0, 3.1, FLOOR),
    (3.5, -0.05, 3.1, 5.7, 0.0, 4.7, FLOOR),
    (-0.1, WALL_HEIGHT, -0.1, 6.2, WALL_HEIGHT + 0.05, 3.1, CEILING),
    (3.5, WALL_HEIGHT, 3.1, 5.7, WALL_HEIGHT + 0.05, 4.7, CEILING),
    # outer walls of A + B
    (-0.1, 0.0, -0.1, 6.2, WALL_HEIGHT, 0.0, WALL),  # north
    (-0.1, 0.0, 0.0, 0.0, WALL_HEIGHT, 3.1, WALL),  # west
    (6.1, 0.0, 0.0, 6.2, WALL_HEIGHT, 3.1, WALL),  # east
    (-0.1, 0.0, 3.0, 4.1, WALL_HEIGHT, 3.1, WALL),  # south, left of the door to C
    (5.1, 0.0, 3.0, 6.2, WALL_HEIGHT, 3.1, WALL),  # south, right of the door to C
    # wall between A and B with a 1 m door at z 1..2
    (3.0, 0.0, 0.0, 3.1, WALL_HEIGHT, 1.0, WALL),
    (3.0, 0.0, 2.0, 3.1, WALL_HEIGHT, 3.0, WALL),
    # room C
    (3.5, 0.0, 3.1, 3.6, WALL_HEIGHT, 4.7, WALL),
    (5.6, 0.0, 3.1, 5.7, WALL_HEIGHT, 4.7, WALL),
    (3.6, 0.0, 4.6, 5.6, WALL_HEIGHT, 4.7, WALL),
    # furniture
    (0.5, 0.0, 0.5, 1.0, 0.8, 1.0, TABLE),
]

#: Agent positions (on the floor) that stand well inside each room.
ROOM_CENTRES = {"A": (1.5, 0.0, 1.5), "B": (4.6, 0.0, 1.5), "C": (4.6, 0.0, 4.0)}

#: Four views all round: -z, -x (left), +z, +x (from the middle of A: through the door into B).
FOUR_YAWS = [0.0, np.pi / 2, np.pi, -np.pi / 2]

#: Habitat start rotations [x, y, z, w] written out by hand (not through yaw_to_quat).
FACING_MINUS_Z = [0.0, 0.0, 0.0, 1.0]  # yaw 0
FACING_MINUS_X = [0.0, 0.7071068, 0.0, 0.7071068]  # yaw +90 deg (turned left)
FACING_PLUS_X = [0.0, -0.7071068, 0.0, 0.7071068]  # yaw -90 deg
FACING_PLUS_Z = [0.0, 1.0, 0.0, 0.0]  # yaw 180 deg

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

# The 12 triangles of a unit box over corners 0..7 (bit 0 = x, bit 1 = y, bit 2 = z), each
# wound so that its normal points out of the box.
_BOX_FACES = np.array([
    [0, 4, 6], [0, 6, 2],  # -x
    [1, 3, 7], [1, 7, 5],  # +x
    [0, 1, 5], [0, 5, 4],  # -y
    [2, 6, 7], [2, 7, 3],  # +y
    [0, 2, 3], [0, 3, 1],  # -z
    [4, 5, 7], [4, 7, 6],  # +z
])


def box_mesh(boxes):
    """A SceneMesh of axis-aligned boxes ``(x0, y0, z0, x1, y1, z1, category)``, one object each."""
    from navkit.scene.mesh import SceneMesh
    from navkit.semantics import COLOURS

    vertices, faces, category, objects = [], [], [], []
    for index, (x0, y0, z0, x1, y1, z1, cat) in enumerate(boxes):
        corners = np.array([[(x0, x1)[i & 1], (y0, y1)[(i >> 1) & 1], (z0, z1)[(i >> 2) & 1]] for i in range(8)])
        faces.append(_BOX_FACES + 8 * index)
        vertices.append(corners)
        category += [cat] * 12
        objects += [index] * 12
    vertices = np.concatenate(vertices)
    faces = np.concatenate(faces)
    category = np.array(category)
    colors = np.asarray(COLOURS)[np.repeat(category[::12], 8)]
    return SceneMesh(vertices, colors, faces, category, np.array(objects))


def _check_outward(mesh):
    # Guard the helper itself: every face normal points away from its box's centre.
    v = mesh.vertices.astype(float)[mesh.faces]
    normals = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    centres = mesh.vertices.astype(float).reshape(-1, 8, 3).mean(axis=1)[mesh.faces[:, 0] // 8]
    assert (np.einsum("ij,ij->i", normals, v.mean(axis=1) - centres) > 0).all()


def build_small_scene(path):
    """Build, map and save the small scene at ``path``; return ``path``."""
    from navkit.scene.gtmaps import compute_gt_maps
    from navkit.scene.io import save_scene

    mesh = box_mesh(SMALL_SCENE_BOXES)
    _check_outward(mesh)
    gt = compute_gt_maps(mesh, floor_y=0.0)
    meta = {
        "floor_y": 0.0,
        "name": "small",
        "rooms": [{"type": "living_room", "bounds": [0.0, 0.0, 3.0, 3.0]},
                  {"type": "kitchen", "bounds": [3.1, 0.0, 6.1, 3.0]},
                  {"type": "closet", "bounds": [3.6, 3.1, 5.6, 4.6]}],
        "doors": [{"between": ["living_room", "kitchen"], "bounds": [3.0, 1.0, 3.1, 2.0]},
                  {"between": ["kitchen", "closet"], "bounds": [4.1, 3.0, 5.1, 3.1]}],
    }
    save_scene(path, mesh, meta, gt)
    return path


@pytest.fixture(scope="session")
def small_scene(tmp_path_factory):
    """Path of a saved scene directory: rooms A and B joined by a 1 m door, dead-end room C."""
    return build_small_scene(tmp_path_factory.mktemp("scenes") / "small")


@pytest.fixture(scope="session")
def untrained_model_path(tmp_path_factory):
    """A checkpoint of an untrained U-Net of the default configuration (seeded weights)."""
    import torch

    from navkit.model import FrontierUNet, ModelConfig, save_checkpoint

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("model") / "model.pt"
    save_checkpoint(path, FrontierUNet(ModelConfig()).eval())
    return path


# --------------------------------------------------------------------------- episodes and poses


def pointnav_episode(episode_id, start, goal, rotation, scene_id="small"):
    """A raw PointNav episode dict (habitat-lab's fields) with one goal of radius 0.2 m."""
    return {"episode_id": episode_id, "scene_id": scene_id, "start_position": list(start),
            "start_rotation": list(rotation), "goals": [{"position": list(goal), "radius": 0.2}],
            "info": {}, "shortest_paths": None, "start_room": None}


def write_poses(path, poses):
    """Write ``poses`` (a list of ``{"position": [x, y, z], "yaw": radians}``) as JSON; return ``path``."""
    import json

    path.write_text(json.dumps(poses))
    return path


@pytest.fixture(scope="session")
def room_a_views(small_scene, tmp_path_factory):
    """A folder with frames.zarr (four 64 x 64 views from the middle of room A, FOUR_YAWS),
    maps.zarr (mapped from them) and frontiers.zarr (found on that map), built through ``main``."""
    from navkit.cli.main import main

    out = tmp_path_factory.mktemp("room_a_views")
    poses = write_poses(out / "poses.json", [{"position": ROOM_CENTRES["A"], "yaw": yaw} for yaw in FOUR_YAWS])
    assert main(["render", str(small_scene), "--poses", str(poses), "--width", "64", "--height", "64",
                 "-o", str(out / "frames.zarr")]) == 0
    assert main(["map", str(out / "frames.zarr"), "-o", str(out / "maps.zarr")]) == 0
    assert main(["frontiers", str(out / "maps.zarr"), "-o", str(out / "frontiers.zarr")]) == 0
    return out


# --------------------------------------------------------------------------- the command line


def run_cli(runner, *args):
    """``runner.invoke(cli, args)`` (args made strings); assert it exited 0; return the result."""
    from navkit.cli.main import cli

    result = runner.invoke(cli, [str(a) for a in args], catch_exceptions=True)
    assert result.exit_code == 0, (result.output, result.exception)
    return result


def run_main(capsys, *args):
    """``main(args)`` in-process (args made strings): (exit code, stdout, stderr)."""
    from navkit.cli.main import main

    capsys.readouterr()
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def cli_error(capsys, *args, code=1, prefix="navkit: error: "):
    """Run ``main(args)`` and assert it failed with exit ``code`` and no traceback.

    ``code=1`` (a NavkitError): stderr holds one non-blank line, starting with ``prefix`` unless
    that is None, and no traceback is on stdout or stderr; returns that line.
    ``code=2`` (a click usage error): stderr has no traceback and no ``navkit: error``; returns
    all of stderr.
    """
    got, out, err = run_main(capsys, *args)
    assert got == code, (out, err)
    if code == 2:
        assert "Traceback" not in err
        assert "navkit: error" not in err
        return err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    if prefix is not None:
        assert lines[0].startswith(prefix), err
    assert "Traceback" not in err + out
    return lines[0]


@pytest.fixture
def make_read_only():
    """``make_read_only(folder)``: make an existing folder one this process cannot write to
    (mode 0o555, or for root, whom modes do not stop, immutable with ``chattr +i``), undone
    after the test; the test is skipped where neither takes."""
    import os
    import subprocess

    made = []

    def make(folder):
        folder.chmod(0o555)
        made.append(folder)
        if os.access(folder, os.W_OK):
            if subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode != 0 \
                    or os.access(folder, os.W_OK):
                pytest.skip("cannot make a folder read-only here")
        return folder

    yield make
    for folder in made:
        subprocess.run(["chattr", "-i", str(folder)], capture_output=True)
        folder.chmod(0o755)
