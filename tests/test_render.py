"""Renderer against analytic geometry: a 4 x 6 m box room, floor y = 0, ceiling y = 2.5."""

import numpy as np
import pytest

from navkit.errors import NavkitError
from navkit.geometry import CameraIntrinsics, yaw_to_quat
from navkit.raycast import AMBIENT, LIGHT_DIRECTION, Renderer
from navkit.semantics import CEILING, FLOOR, VOID, WALL
from meshes import box_room_quads, quads_mesh

HALF_X, HALF_Z, CEIL = 2.0, 3.0, 2.5
GREY = 200




def box_room():
    return quads_mesh(box_room_quads(HALF_X, HALF_Z, CEIL))


@pytest.fixture(scope="module")
def room():
    return Renderer(box_room())


def render_one(renderer, position, yaw):
    out = renderer.render(np.array([position], float), yaw_to_quat(yaw)[None])
    return {k: v[0] for k, v in out.items()}


def pixel_offsets(k=CameraIntrinsics()):
    """Normalised image coordinates of pixel centres: x to the right, y downward."""
    return (np.arange(k.width) + 0.5 - k.cx) / k.fx, (np.arange(k.height) + 0.5 - k.cy) / k.fy


def test_output_shapes_and_dtypes(room):
    out = room.render(np.zeros((2, 3)), np.stack([yaw_to_quat(0.0)] * 2))
    assert out["rgb"].shape == (2, 256, 256, 3) and out["rgb"].dtype == np.uint8
    assert out["depth"].shape == (2, 256, 256) and out["depth"].dtype == np.float32
    assert out["semantic"].shape == (2, 256, 256) and out["semantic"].dtype == np.uint8


def test_fronto_parallel_wall_has_constant_planar_depth(room):
    frame = render_one(room, [0.0, 0.0, 0.0], 0.0)
    x, y = pixel_offsets()
    # Pixels whose ray meets the far wall z = -3 inside it: |x| * 3 < 2, |1.25 - 3 y| within walls.
    cols = np.flatnonzero(np.abs(x) * HALF_Z < HALF_X - 0.05)
    rows = np.flatnonzero((1.25 - y * HALF_Z > 0.05) & (1.25 - y * HALF_Z < CEIL - 0.05))
    block = np.ix_(rows, cols)
    assert len(rows) > 80 and len(cols) > 150
    np.testing.assert_allclose(frame["depth"][block], HALF_Z, atol=1e-4)
    assert (frame["semantic"][block] == WALL).all()
    assert frame["depth"][128, 128] == pytest.approx(3.0, abs=1e-4)


def test_side_wall_depth_is_planar_not_range(room):
    frame = render_one(room, [0.0, 0.0, 0.0], 0.0)
    x, _ = pixel_offsets()
    u = 10  # far left: ray meets the wall x = -2 at planar depth 2 / |x|, before z = -3
    expected = HALF_X / abs(x[u])
    assert expected < HALF_Z
    assert frame["depth"][128, u] == pytest.approx(expected, abs=1e-4)
    assert frame["semantic"][128, u] == WALL


def test_centre_column_floor_wall_ceiling_rows(room):
    frame = render_one(room, [0.0, 0.0, 0.0], 0.0)
    _, y = pixel_offsets()
    column = 128
    for v, yv in enumerate(y):
        # The ray falls yv per metre of depth from 1.25 m: floor at 1.25 / yv, unless the wall
        # at depth 3 comes first; likewise the ceiling 1.25 m above for upward rays.
        if yv > 0 and 1.25 / yv < HALF_Z:
            want_sem, want_depth = FLOOR, 1.25 / yv
        elif yv < 0 and (CEIL - 1.25) / -yv < HALF_Z:
            want_sem, want_depth = CEILING, (CEIL - 1.25) / -yv
        else:
            want_sem, want_depth = WALL, HALF_Z
        assert frame["semantic"][v, column] == want_sem, v
        assert frame["depth"][v, column] == pytest.approx(want_depth, rel=1e-4), v
    # The bottom rows see floor, the middle row wall (the analytic row split is at 181.3).
    assert (frame["semantic"][182:, 128] == FLOOR).all() and frame["semantic"][180, 128] == WALL


@pytest.mark.parametrize(
    "yaw_deg, expected",
    [(90.0, 2.5), (-90.0, 1.5), (180.0, 3.0 - 1.0), (0.0, 3.0 + 1.0)],
)
def test_yaw_convention(room, yaw_deg, expected):
    # Camera at x = 0.5, z = 1: +90 deg faces -x (wall 2.5 away), -90 faces +x (1.5), 180 faces +z.
    frame = render_one(room, [0.5, 0.0, 1.0], np.deg2rad(yaw_deg))
    assert frame["depth"][128, 128] == pytest.approx(expected, abs=1e-4)
    assert frame["semantic"][128, 128] == WALL


def test_depth_beyond_max_depth_is_zero_and_misses_are_void():
    far_wall = quads_mesh([([[-1, 0, -12], [1, 0, -12], [1, 2.5, -12], [-1, 2.5, -12]], WALL)])
    frame = render_one(Renderer(far_wall), [0.0, 0.0, 0.0], 0.0)
    assert frame["depth"][128, 128] == 0.0  # hit at 12 m > 10 m: no valid return
    assert frame["semantic"][128, 128] == WALL  # only depth is clipped
    assert frame["depth"][0, 0] == 0.0 and frame["semantic"][0, 0] == VOID
    assert (frame["rgb"][0, 0] == 0).all()  # no hit is black
    wide = render_one(Renderer(far_wall, max_depth=20.0), [0.0, 0.0, 0.0], 0.0)
    assert wide["depth"][128, 128] == pytest.approx(12.0, abs=1e-3)


def test_rgb_is_lambertian_shading_of_vertex_colour(room):
    frame = render_one(room, [0.0, 0.0, 0.0], 0.0)
    light = np.array(LIGHT_DIRECTION) / np.linalg.norm(LIGHT_DIRECTION)

    def shade(normal):
        return round(GREY * (AMBIENT + (1 - AMBIENT) * abs(np.dot(normal, light))))

    floor_rgb, wall_rgb = frame["rgb"][250, 128], frame["rgb"][128, 128]
    assert (floor_rgb == shade([0, 1, 0])).all()
    assert (wall_rgb == shade([0, 0, 1])).all()
    assert floor_rgb[0] != wall_rgb[0]
    side = render_one(room, [0.0, 0.0, 0.0], np.deg2rad(90.0))
    assert (side["rgb"][128, 128] == shade([1, 0, 0])).all()


def test_batch_equals_single_frames(room):
    positions = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 1.0], [-1.0, 0.0, -2.0]])
    yaws = np.deg2rad([0.0, 75.0, -140.0])
    batch = room.render(positions, np.stack([yaw_to_quat(t) for t in yaws]))
    for i in range(3):
        single = render_one(room, positions[i], yaws[i])
        for key in ("rgb", "depth", "semantic"):
            np.testing.assert_array_equal(batch[key][i], single[key])


def test_non_unit_quaternion_is_normalised(room):
    a = room.render(np.zeros((1, 3)), yaw_to_quat(0.3)[None])
    b = room.render(np.zeros((1, 3)), 3.0 * yaw_to_quat(0.3)[None])
    np.testing.assert_allclose(a["depth"], b["depth"], atol=1e-5)


@pytest.mark.parametrize(
    "positions, rotations, match",
    [
        ([[np.nan, 0, 0]], [[0, 0, 0, 1]], "position 0 is not finite"),
        ([[0, 0, 0]], [[0, np.inf, 0, 1]], "rotation 0 is not finite"),
        ([[0, 0, 0]], [[0, 0, 0, 0]], "zero quaternion"),
        ([[0, 0]], [[0, 0, 0, 1]], r"shape \(N, 3\)"),
        ([[0, 0, 0]], [[0, 0, 1]], r"shape \(N, 4\)"),
        ([[0, 0, 0], [0, 0, 0]], [[0, 0, 0, 1]], "2 positions but 1 rotations"),
    ],
)
def test_bad_poses_raise(room, positions, rotations, match):
    with pytest.raises(NavkitError, match=match):
        room.render(np.array(positions, float), np.array(rotations, float))
