"""The U-Net's encoder kept over a map and its decoder evaluated at chosen cells
(navkit.prediction_cache.IncrementalUNet): outputs checked against a whole-map forward pass of
the same network."""

import numpy as np
import pytest
import torch

from navkit.model import FrontierUNet, ModelConfig, inference_model
from navkit.prediction_cache import IncrementalUNet, _merge_boxes


@pytest.fixture(scope="module")
def network():
    """A small untrained U-Net (depth 3) whose BatchNorms are not the identity, so folding them
    into the convolutions (inference_model) matters."""
    torch.manual_seed(0)
    model = FrontierUNet(ModelConfig(base_channels=4)).eval()
    for module in model.modules():
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
    return model


def channels_last(x):
    return x.contiguous(memory_format=torch.channels_last)


def every_cell(rows, cols):
    return np.stack(np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij"), axis=-1).reshape(-1, 2)


def whole(network, x, cells):
    return network(x)[0][:, cells[:, 0], cells[:, 1]].T


def test_updated_encoder_equals_a_whole_pass(network):
    """Small changes anywhere (the grid's edges too), one after another: the decoded output at
    every cell equals a whole-map pass over the changed input."""
    rng = np.random.default_rng(0)
    rows, cols = 80, 104  # multiples of 2 ** depth = 8
    x = torch.rand(1, 46, rows, cols)
    cells = every_cell(rows, cols)
    with torch.inference_mode():
        unet = IncrementalUNet(inference_model(network))
        unet.start(channels_last(x))
        np.testing.assert_allclose(unet.decode_cells(cells), whole(network, x, cells), atol=1e-5)
        for trial in range(6):
            r0, c0 = (0, int(rng.integers(0, cols - 6))) if trial == 0 else \
                (int(rng.integers(0, rows - 6)), int(rng.integers(0, cols - 6)))
            r1, c1 = r0 + int(rng.integers(1, 7)), c0 + int(rng.integers(1, 7))
            values = torch.rand(1, 46, r1 - r0, c1 - c0)
            x[..., r0:r1, c0:c1] = values
            unet.update((r0, r1, c0, c1), channels_last(values))
            # Every level near the change only: under half a whole pass (4 times the grid's area)
            # on this small grid, where a change of a few cells reaches much of the deepest level.
            assert unet.cells < 2 * rows * cols
            np.testing.assert_allclose(unet.decode_cells(cells), whole(network, x, cells), atol=1e-5)


def test_update_changes_only_what_depends_on_the_change(network):
    """An update far from some cells leaves their output exactly as it was: each level is
    recomputed only within reach of the change."""
    x = torch.rand(1, 46, 64, 128)
    left = every_cell(64, 40)
    with torch.inference_mode():
        unet = IncrementalUNet(inference_model(network))
        unet.start(channels_last(x))
        before = unet.decode_cells(left).clone()
        values = torch.rand(1, 46, 4, 4)
        unet.update((30, 34, 120, 124), channels_last(values))
        np.testing.assert_array_equal(unet.decode_cells(left), before)
        x[..., 30:34, 120:124] = values
        right = every_cell(64, 128)
        np.testing.assert_allclose(unet.decode_cells(right), whole(network, x, right), atol=1e-5)


def test_incremental_unet_refuses_a_grid_off_the_stride(network):
    with pytest.raises(ValueError, match="multiple of 8"):
        IncrementalUNet(inference_model(network)).start(torch.zeros(1, 46, 60, 64))


def test_decoding_only_the_wanted_cells_equals_a_whole_pass(network):
    """decode_cells evaluates the decoder only where the wanted outputs need it (a thin line
    of frontier cells, cells at the grid's edges and corners, scattered ones): the whole pass's
    values there, in the order asked."""
    rng = np.random.default_rng(2)
    rows, cols = 72, 96
    x = torch.rand(1, 46, rows, cols)
    line = np.stack([np.full(20, 30), np.arange(40, 60)], axis=1)
    edges = np.array([[0, 0], [0, cols - 1], [rows - 1, 0], [rows - 1, cols - 1], [0, 50], [35, cols - 1]])
    scattered = np.stack([rng.integers(0, rows, 25), rng.integers(0, cols, 25)], axis=1)
    cells = np.concatenate([scattered, line, edges, line[:3]])  # repeats are fine
    with torch.inference_mode():
        unet = IncrementalUNet(inference_model(network))
        unet.start(channels_last(x))
        np.testing.assert_allclose(unet.decode_cells(cells), whole(network, x, cells), atol=1e-5)
        # And after an update of the encoder.
        values = torch.rand(1, 46, 5, 7)
        x[..., 28:33, 45:52] = values
        unet.update((28, 33, 45, 52), channels_last(values))
        np.testing.assert_allclose(unet.decode_cells(cells), whole(network, x, cells), atol=1e-5)


def area(box):
    return (box[1] - box[0]) * (box[3] - box[2])


def test_merge_boxes_joins_boxes_only_where_one_box_is_no_more_work():
    boxes = [[0, 10, 0, 10], [2, 12, 2, 12],      # overlapping: 144 cells for 200
             [0, 10, 40, 50],                      # far away: a box round both is 500 for 200
             [100, 108, 100, 108]]
    groups = _merge_boxes(boxes)
    assert sorted(sorted(m) for _, m in groups) == [[0, 1], [2], [3]]
    assert next(box for box, m in groups if sorted(m) == [0, 1]) == [0, 12, 0, 12]
    # Every box lies inside its group's box, and no two groups would be cheaper as one.
    rng = np.random.default_rng(1)
    for _ in range(20):
        boxes = []
        for _ in range(8):
            r, c = rng.integers(0, 60, size=2)
            h, w = rng.integers(4, 20, size=2)
            boxes.append([int(r), int(r + h), int(c), int(c + w)])
        groups = _merge_boxes(boxes)
        assert sorted(i for _, m in groups for i in m) == list(range(8))
        for box, members in groups:
            for i in members:
                b = boxes[i]
                assert box[0] <= b[0] and b[1] <= box[1] and box[2] <= b[2] and b[3] <= box[3]
        for a in range(len(groups)):
            for b in range(a + 1, len(groups)):
                p, q = groups[a][0], groups[b][0]
                union = [min(p[0], q[0]), max(p[1], q[1]), min(p[2], q[2]), max(p[3], q[3])]
                assert area(union) > area(p) + area(q)


def test_decoding_near_the_grid_edges_equals_a_whole_pass(network):
    """Boxes of wanted cells at every distance from the grid's edges up to a few cells on each
    level (where one convolution's input meets the edge and the next one's does not), and in
    the interior: the whole pass's values."""
    rows, cols = 64, 72
    x = torch.rand(1, 46, rows, cols)
    with torch.inference_mode():
        unet = IncrementalUNet(inference_model(network))
        unet.start(channels_last(x))
        full = network(x)[0]
        for r0 in list(range(0, 20)) + [40, rows - 4]:
            for c0 in list(range(0, 20, 3)) + [cols - 6]:
                cells = np.array([[r0, c0], [min(r0 + 3, rows - 1), min(c0 + 5, cols - 1)]])
                want = full[:, cells[:, 0], cells[:, 1]].T
                np.testing.assert_allclose(unet.decode_cells(cells), want, atol=1e-5, err_msg=f"{r0} {c0}")
