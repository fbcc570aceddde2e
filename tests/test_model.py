import numpy as np
import pytest
import torch

from navkit.errors import NavkitError
from navkit.calibration import Calibration, fit_calibration
from navkit.model import FrontierUNet, ModelConfig, load_checkpoint, save_checkpoint
from navkit.model_inputs import (
    INPUT_CHANNELS,
    downsample_labels,
    encode_inputs,
    frontier_means,
    predict_frontiers,
)
from navkit.semantics import NUM_CLASSES

TINY = ModelConfig(base_channels=4, depth=2, downsample=2)


def tiny_model(seed=0, config=TINY):
    torch.manual_seed(seed)
    model = FrontierUNet(config)
    # Non-trivial BatchNorm statistics, so a checkpoint that lost them would predict differently.
    for module in model.modules():
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.2, 0.2)
            module.running_var.uniform_(0.5, 1.5)
    return model.eval()


def random_map(rng, rows, cols):
    occupancy = rng.integers(0, 3, size=(rows, cols), dtype=np.uint8)
    semantic = rng.integers(0, NUM_CLASSES, size=(rows, cols), dtype=np.uint8)
    return occupancy, semantic


def test_encode_inputs_fractions_and_goal_means():
    occupancy = np.array([[0, 1, 2, 2],
                          [2, 2, 2, 2],
                          [1, 1, 0, 0],
                          [1, 2, 0, 0]], dtype=np.uint8)
    semantic = np.zeros((4, 4), dtype=np.uint8)
    semantic[0, 0] = 5
    goal = np.zeros((2, 4, 4), dtype=np.float32)
    frontier = np.zeros((4, 4), dtype=bool)
    frontier[0, 0], frontier[1, 1] = True, True
    goal[:, 0, 0] = [2.0, -4.0]
    goal[:, 1, 1] = [4.0, 0.0]
    x = encode_inputs(occupancy, semantic, goal, config=ModelConfig(downsample=2, goal_scale=2.0),
                      frontier_mask=frontier)
    assert x.shape == (1, INPUT_CHANNELS, 2, 2)
    # Top-left coarse cell holds {0, 1, 2, 2}: unknown 1/4, occupied 1/4, free 2/4.
    np.testing.assert_allclose(x[0, :3, 0, 0], [0.25, 0.25, 0.5])
    np.testing.assert_allclose(x[0, :3, 1, 1], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(x[0, :3, 1, 0], [0.0, 0.75, 0.25])
    assert x[0, 3 + 5, 0, 0] == pytest.approx(0.25)
    assert x[0, 3 + 0, 0, 0] == pytest.approx(0.75)
    # Goal channels: mean over the two frontier cells, / goal_scale 2.
    np.testing.assert_allclose(x[0, -2:, 0, 0], [1.5, -1.0])
    np.testing.assert_allclose(x[0, -2:, 0, 1], [0.0, 0.0])
    # Per coarse cell the one-hot fractions sum to 1.
    np.testing.assert_allclose(x[0, :3].sum(0), 1.0)
    np.testing.assert_allclose(x[0, 3:3 + NUM_CLASSES].sum(0), 1.0)


def test_class_fractions_of_a_batch_match_a_dense_one_hot():
    from navkit.model_inputs import _class_fractions

    rng = np.random.default_rng(0)
    for b, rows, cols, factor, classes in [(3, 7, 11, 3, 41), (2, 8, 8, 4, 3), (1, 5, 2, 2, 5), (4, 1, 9, 5, 7)]:
        values = rng.integers(0, classes, (b, rows, cols)).astype(np.uint8)
        rc, cc = -(-rows // factor), -(-cols // factor)
        padded = np.zeros((b, rc * factor, cc * factor), np.int64)  # the padding counts as class 0
        padded[:, :rows, :cols] = values
        dense = np.eye(classes)[padded].reshape(b, rc, factor, cc, factor, classes).mean(axis=(2, 4))
        got = _class_fractions(values, classes, factor, "semantic")
        assert got.shape == (b, rc, cc, classes) and got.dtype == np.float32
        np.testing.assert_allclose(got, dense, rtol=0, atol=1e-7)


def test_encode_inputs_pads_odd_maps_as_unknown():
    occupancy = np.full((3, 5), 2, dtype=np.uint8)
    x = encode_inputs(occupancy, np.zeros((3, 5), np.uint8), np.zeros((2, 3, 5)), config=ModelConfig(downsample=2))
    assert x.shape[-2:] == (2, 3)
    # The last coarse row has 2 real cells of 4 in its first columns, the corner 1 of 4.
    np.testing.assert_allclose(x[0, 2].numpy(), [[1, 1, 0.5], [0.5, 0.5, 0.25]])
    np.testing.assert_allclose(x[0, 0].numpy(), 1 - x[0, 2].numpy())


def test_encode_inputs_pads_as_the_network_would():
    """Padded in the encoder (channels last, as predict_frontiers feeds the network) or inside
    forward: the same input cells and bit-identical outputs on the real cells."""
    model = tiny_model(seed=2).eval()
    rng = np.random.default_rng(5)
    occupancy = rng.integers(0, 3, (37, 29)).astype(np.uint8)
    semantic = rng.integers(0, NUM_CLASSES, (37, 29)).astype(np.uint8)
    mask = rng.random((37, 29)) < 0.05
    goal = np.zeros((2, 37, 29), np.float32)
    goal[:, mask] = rng.normal(size=(2, mask.sum()))
    multiple = 2 ** TINY.depth
    plain = encode_inputs(occupancy, semantic, goal, config=TINY, frontier_mask=mask)
    padded = encode_inputs(occupancy, semantic, goal, config=TINY, frontier_mask=mask, pad_multiple=multiple)
    h, w = plain.shape[-2:]
    assert padded.shape[-2] % multiple == 0 and padded.shape[-1] % multiple == 0 and padded.shape[-2] > h
    assert padded.is_contiguous(memory_format=torch.channels_last)
    assert torch.equal(padded[..., :h, :w], plain)
    beyond = torch.ones(padded.shape[-2:], dtype=bool)
    beyond[:h, :w] = False
    assert (padded[0, 0][beyond] == 1).all() and (padded[0, 1:][:, beyond] == 0).all()
    with torch.inference_mode():
        np.testing.assert_array_equal(model(padded)[..., :h, :w].numpy(), model(plain).numpy())

def test_encode_inputs_validates():
    with pytest.raises(NavkitError, match="goal_map"):
        encode_inputs(np.zeros((4, 4), np.uint8), np.zeros((4, 4), np.uint8), np.zeros((4, 4)))
    with pytest.raises(NavkitError, match="semantic"):
        encode_inputs(np.zeros((4, 4), np.uint8), np.full((4, 4), 99, np.uint8), np.zeros((2, 4, 4)))


def test_downsample_labels_mean_of_masked_cells():
    label = torch.tensor([[[1.0, 0.0, 7.0], [3.0, 9.0, 0.0]]])
    mask = torch.tensor([[[True, False, True], [True, False, False]]])
    coarse, coarse_mask = downsample_labels(label, mask, 2)
    assert coarse.shape == (1, 1, 2)
    np.testing.assert_allclose(coarse[0, 0].numpy(), [2.0, 7.0])
    assert coarse_mask[0, 0].tolist() == [True, True]
    coarse, coarse_mask = downsample_labels(label, torch.zeros_like(mask), 2)
    assert not coarse_mask.any() and float(coarse.abs().sum()) == 0


def test_network_runs_on_any_map_size():
    model = tiny_model()
    for shape in [(5, 7), (8, 8), (13, 1)]:
        out = model(torch.rand(2, INPUT_CHANNELS, *shape))
        assert out.shape == (2, 3, *shape)


def test_every_frontier_gets_a_prediction_including_corners_and_odd_sizes():
    rng = np.random.default_rng(0)
    rows, cols = 37, 53  # neither a multiple of downsample (2) nor of 2**depth
    occupancy, semantic = random_map(rng, rows, cols)
    id_map = np.zeros((rows, cols), dtype=np.int32)
    id_map[0, 0] = 1  # corner, one cell
    id_map[rows - 1, cols - 1] = 2  # opposite corner, in a padded coarse cell
    id_map[10:13, 20] = 3
    id_map[rows - 1, 0:4] = 7  # ids need not be contiguous
    goal = np.zeros((2, rows, cols), dtype=np.float32)
    goal[:, id_map > 0] = rng.normal(size=(2, int((id_map > 0).sum())))
    model = tiny_model()
    with torch.no_grad():  # distances mostly above the clamp at 0, and R_E unlike R_S
        model.head.bias.copy_(torch.tensor([0.0, 0.3, 0.9]))
    ids = np.array([7, 1, 3, 2])
    ps, rs, re = predict_frontiers(model, occupancy, semantic, goal, id_map, ids)
    assert ps.shape == rs.shape == re.shape == (4,)
    assert np.all((ps > 0) & (ps < 1))
    assert np.all(rs >= 0) and np.all(re >= 0)
    # Independently: nearest-upsample the coarse prediction to fine cells and average.
    with torch.no_grad():
        out = model(encode_inputs(occupancy, semantic, goal, config=TINY, frontier_mask=id_map > 0))[0]
    fine = out.numpy().repeat(2, axis=1).repeat(2, axis=2)[:, :rows, :cols]
    for k, frontier in enumerate(ids):
        cells = id_map == frontier
        assert ps[k] == pytest.approx(float(np.mean(1 / (1 + np.exp(-fine[0][cells])))), rel=1e-5)
        assert rs[k] == pytest.approx(float(np.mean(np.maximum(fine[1][cells], 0))) * TINY.distance_scale,
                                      rel=1e-5, abs=1e-6)
        assert re[k] == pytest.approx(float(np.mean(np.maximum(fine[2][cells], 0))) * TINY.distance_scale,
                                      rel=1e-5, abs=1e-6)
    # The check above can tell the channels apart: neither distance is all zero, nor the other's.
    assert re.max() > 0 and rs.max() > 0 and not np.allclose(re, rs)


def test_frontier_means_weighted_by_fine_cells_and_missing_ids():
    per_cell = np.array([[[1.0, 2.0], [3.0, 4.0]]])  # coarse 2 x 2 of a 4 x 4 fine grid
    id_map = np.zeros((4, 4), dtype=int)
    id_map[0, 0:3] = 5  # two cells in coarse (0, 0), one in (0, 1)
    id_map[3, 3] = 6
    means = frontier_means(per_cell, id_map, [6, 5], 2)
    np.testing.assert_allclose(means, [[4.0, (1 + 1 + 2) / 3]])
    with pytest.raises(NavkitError, match="no cells"):
        frontier_means(per_cell, id_map, [5, 9], 2)


def test_predict_frontiers_checks_resolution():
    model = tiny_model()
    with pytest.raises(NavkitError, match="resolution|cells"):
        predict_frontiers(model, np.zeros((4, 4), np.uint8), np.zeros((4, 4), np.uint8), np.zeros((2, 4, 4)),
                          np.ones((4, 4), int), [1], resolution=0.1)


def test_checkpoint_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    occupancy, semantic = random_map(rng, 20, 18)
    id_map = np.zeros((20, 18), dtype=np.int32)
    id_map[3, 3:7] = 1
    id_map[19, 17] = 2
    goal = np.zeros((2, 20, 18), dtype=np.float32)
    goal[:, id_map > 0] = 3.0
    model = tiny_model(seed=3)
    before = predict_frontiers(model, occupancy, semantic, goal, id_map, [1, 2])
    path = tmp_path / "model.pt"
    save_checkpoint(path, model, training={"lr": 1e-3}, datasets=["a.zarr"], metrics={"history": [{"x": 1.0}]},
                    epoch=4)
    raw = torch.load(path, weights_only=True)  # plain data only
    assert raw["config"] == TINY.to_dict() and raw["epoch"] == 4
    loaded, info = load_checkpoint(path, device="cpu")
    assert info["config"] == TINY and info["epoch"] == 4 and info["datasets"] == ["a.zarr"]
    assert info["training"] == {"lr": 1e-3} and info["metrics"]["history"] == [{"x": 1.0}]
    after = predict_frontiers(loaded, occupancy, semantic, goal, id_map, [1, 2])
    for a, b in zip(before, after):
        np.testing.assert_allclose(a, b, rtol=1e-6)
    # A different seed predicts differently, so the comparison above can fail.
    other = predict_frontiers(tiny_model(seed=4), occupancy, semantic, goal, id_map, [1, 2])
    assert not np.allclose(other[0], before[0])


def test_damaged_or_foreign_checkpoints_are_user_errors(tmp_path):
    path = tmp_path / "model.pt"
    save_checkpoint(path, tiny_model())
    data = path.read_bytes()
    damaged = tmp_path / "damaged.pt"
    damaged.write_bytes(data[: len(data) // 2])
    with pytest.raises(NavkitError, match="damaged"):
        load_checkpoint(damaged)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(2)}, foreign)
    with pytest.raises(NavkitError, match="not a navkit"):
        load_checkpoint(foreign)
    with pytest.raises(NavkitError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.pt")
    with pytest.raises(NavkitError, match="is a folder, not a model checkpoint"):
        load_checkpoint(tmp_path)


def test_config_validation():
    with pytest.raises(NavkitError, match="in_channels"):
        ModelConfig(in_channels=10)
    with pytest.raises(NavkitError, match="unknown fields"):
        ModelConfig.from_dict({**TINY.to_dict(), "bogus": 1})
    assert ModelConfig.from_dict(TINY.to_dict()) == TINY


@pytest.mark.parametrize("depth,width", [(0, 1), (1, 3), (3, 16), (4, 8), (2, 5)])
def test_parameter_count_is_the_networks_without_building_it(depth, width):
    config = ModelConfig(depth=depth, base_channels=width)
    assert config.parameter_count == sum(p.numel() for p in FrontierUNet(config).parameters())


def test_a_network_too_large_to_build_is_refused_before_it_is_built():
    """Depth 12 at width 16 would be about 127 billion parameters: refused by its count (the
    limit is 50 M), not by the kernel's out-of-memory killer."""
    from navkit.model import MAX_PARAMETERS

    with pytest.raises(NavkitError, match=r"depth 12 and width 16 has 127,418 M parameters, over navkit's limit of 50 M"):
        ModelConfig(depth=12)
    largest = ModelConfig(depth=6, base_channels=16)  # a view of about 86 m: 31 M parameters
    assert ModelConfig().parameter_count * 50 < largest.parameter_count < MAX_PARAMETERS


# --------------------------------------------------------------------------- calibration


def test_fit_calibration_recovers_a_known_platt_model():
    rng = np.random.default_rng(0)
    raw = rng.beta(0.4, 4.0, size=40000)  # mostly small scores, like frontier P_S
    logit = np.log(raw) - np.log1p(-raw)
    true_p = 1 / (1 + np.exp(-(0.8 * logit + 1.2)))
    labels = rng.random(raw.size) < true_p
    fitted = fit_calibration(raw, labels)
    assert fitted.scale == pytest.approx(0.8, abs=0.05)
    assert fitted.bias == pytest.approx(1.2, abs=0.1)
    assert fitted.frontiers == raw.size
    assert fitted.nll_after < fitted.nll_before
    # The fitted map reproduces the generating probabilities.
    np.testing.assert_allclose(fitted.apply(raw), true_p, atol=0.03)


def test_already_calibrated_scores_fit_near_identity_and_degenerate_labels_give_identity():
    rng = np.random.default_rng(1)
    raw = rng.uniform(0.01, 0.99, size=20000)
    labels = rng.random(raw.size) < raw
    fitted = fit_calibration(raw, labels)
    assert fitted.scale == pytest.approx(1.0, abs=0.08) and fitted.bias == pytest.approx(0.0, abs=0.08)
    assert fit_calibration(raw[:10], np.zeros(10)) == Calibration(frontiers=10)
    assert fit_calibration([0.2, 0.3, 0.4], [1, 0, 0]).scale == 1.0  # a single positive: nothing to fit
    np.testing.assert_array_equal(Calibration().apply(raw), raw)
    with pytest.raises(NavkitError, match="same length"):
        fit_calibration([0.1, 0.2], [1])


def test_predict_frontiers_applies_the_checkpointed_calibration(tmp_path):
    rng = np.random.default_rng(2)
    occupancy, semantic = random_map(rng, 20, 18)
    id_map = np.zeros((20, 18), dtype=np.int32)
    id_map[3, 3:7] = 1
    id_map[15, 10:12] = 2
    goal = np.zeros((2, 20, 18), dtype=np.float32)
    goal[:, id_map > 0] = 2.0
    model = tiny_model(seed=5)
    raw_ps, raw_rs, raw_re = predict_frontiers(model, occupancy, semantic, goal, id_map, [1, 2])
    model.calibration = Calibration(scale=0.5, bias=1.5)
    path = save_checkpoint(tmp_path / "m.pt", model)
    loaded, info = load_checkpoint(path, device="cpu")
    assert loaded.calibration == Calibration(scale=0.5, bias=1.5)
    ps, rs, re = predict_frontiers(loaded, occupancy, semantic, goal, id_map, [1, 2])
    logit = np.log(raw_ps / (1 - raw_ps))
    np.testing.assert_allclose(ps, 1 / (1 + np.exp(-(0.5 * logit + 1.5))), rtol=1e-6)
    np.testing.assert_allclose(rs, raw_rs, rtol=1e-6)  # distances are untouched
    np.testing.assert_allclose(re, raw_re, rtol=1e-6)
    # A checkpoint written before calibration existed loads as the identity.
    raw = torch.load(path, weights_only=True)
    del raw["calibration"]
    torch.save(raw, tmp_path / "old.pt")
    assert load_checkpoint(tmp_path / "old.pt", device="cpu")[0].calibration == Calibration()


def test_inference_model_folds_batchnorm_and_follows_weight_changes():
    from navkit.model import inference_model

    model = tiny_model(seed=3)
    x = torch.rand(1, INPUT_CHANNELS, 19, 23)
    fused = inference_model(model)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fused.modules())
    with torch.no_grad():
        torch.testing.assert_close(fused(x), model(x), rtol=1e-4, atol=1e-5)
    assert inference_model(model) is fused  # cached while the weights stay put
    # A training step changes the weights (and the BN statistics): the copy must follow.
    model.train()
    optimiser = torch.optim.SGD(model.parameters(), lr=0.1)
    model(x).sum().backward()
    optimiser.step()
    refreshed = inference_model(model)
    assert refreshed is not fused
    assert model.training  # building the copy leaves the model's own mode alone
    model.eval()
    with torch.no_grad():
        torch.testing.assert_close(refreshed(x), model(x), rtol=1e-4, atol=1e-5)
        assert not torch.allclose(fused(x), model(x), atol=1e-3)
    assert "_inference" not in dict(model.named_modules()) and all("_inference" not in k for k in model.state_dict())


def test_predict_frontiers_leaves_a_training_model_in_training_mode():
    rng = np.random.default_rng(1)
    occupancy, semantic = random_map(rng, 12, 12)
    id_map = np.zeros((12, 12), dtype=np.int32)
    id_map[3, 3:6] = 1
    goal = np.zeros((2, 12, 12), dtype=np.float32)
    model = tiny_model().train()
    predict_frontiers(model, occupancy, semantic, goal, id_map, [1])
    assert model.training


def test_inference_model_draws_no_random_numbers():
    from navkit.model import inference_model

    model = tiny_model(seed=1)
    torch.manual_seed(7)
    inference_model(model)
    after = torch.rand(3)
    torch.manual_seed(7)
    torch.testing.assert_close(after, torch.rand(3))


def test_incremental_encoder_matches_a_fresh_encoding_step_after_step():
    from navkit.model_inputs import IncrementalEncoder

    rng = np.random.default_rng(3)
    config = ModelConfig(downsample=4)
    encoder = IncrementalEncoder()

    def check(occupancy, semantic, goal_map, mask):
        fresh = encode_inputs(occupancy, semantic, goal_map, config=config, frontier_mask=mask)
        incremental = encode_inputs(occupancy, semantic, goal_map, config=config, frontier_mask=mask, encoder=encoder)
        assert torch.equal(incremental, fresh)

    # 37 x 29 is not a multiple of 4: changes on the last, partly padded coarse row / column too.
    occupancy = np.zeros((37, 29), np.uint8)
    semantic = np.zeros((37, 29), np.uint8)
    for step in range(40):
        r, c = rng.integers(0, 37), rng.integers(0, 29)
        h, w = rng.integers(1, 9, size=2)
        occupancy[r:r + h, c:c + w] = rng.integers(0, 3, size=occupancy[r:r + h, c:c + w].shape)
        semantic[r:r + h, c:c + w] = rng.integers(0, NUM_CLASSES, size=semantic[r:r + h, c:c + w].shape)
        if step % 7 == 0:
            occupancy[-1, -1], semantic[0, 0] = rng.integers(0, 3), rng.integers(0, NUM_CLASSES)
        mask = rng.random((37, 29)) < 0.05
        goal_map = np.where(mask, rng.normal(size=(2, 37, 29)), 0).astype(np.float32)
        check(occupancy, semantic, goal_map, mask)
        if step % 10 == 0:
            check(occupancy, semantic, goal_map, mask)  # nothing changed
    # Another shape starts afresh; the encoder keeps its own copy of the map.
    other = np.ones((16, 20), np.uint8)
    check(other, other, np.zeros((2, 16, 20), np.float32), np.zeros((16, 20), bool))
    other[3, 4] = 2
    check(other, other, np.zeros((2, 16, 20), np.float32), np.zeros((16, 20), bool))
    # Values out of range in a changed block are still refused.
    bad = other.copy()
    bad[5, 5] = 3
    with pytest.raises(NavkitError, match="occupancy values"):
        encode_inputs(bad, other, np.zeros((2, 16, 20), np.float32), config=config,
                      frontier_mask=np.zeros((16, 20), bool), encoder=encoder)
    # One map at a time.
    with pytest.raises(NavkitError, match="one map at a time"):
        encode_inputs(np.stack([other, other]), np.stack([other, other]), np.zeros((2, 2, 16, 20), np.float32),
                      config=config, encoder=encoder)


# --------------------------------------------------------------------------- test-time symmetries


def _goal_sample(rng, rows, cols):
    occupancy, semantic = random_map(rng, rows, cols)
    id_map = np.zeros((rows, cols), dtype=np.int32)
    id_map[2, 3:9] = 1
    id_map[5:12, cols - 3] = 2
    id_map[rows - 1, 0:3] = 3
    goal = np.zeros((2, rows, cols), dtype=np.float32)
    goal[:, id_map > 0] = rng.normal(size=(2, int((id_map > 0).sum()))) * 5
    return {"occupancy": occupancy, "semantic": semantic, "goal_map": goal, "ids": id_map}


@pytest.mark.parametrize("k", range(8))
def test_transform_input_moves_the_encoding_as_dihedral_moves_the_maps(k):
    from navkit.model import transform_input
    from navkit.training import dihedral

    rng = np.random.default_rng(k)
    sample = _goal_sample(rng, 16, 24)  # multiples of downsample: coarse cells map to coarse cells
    moved = dihedral(sample, k)
    expected = encode_inputs(moved["occupancy"], moved["semantic"], moved["goal_map"], config=TINY,
                             frontier_mask=moved["ids"] > 0)
    x = encode_inputs(sample["occupancy"], sample["semantic"], sample["goal_map"], config=TINY,
                      frontier_mask=sample["ids"] > 0)
    torch.testing.assert_close(transform_input(x, k), expected)


def test_symmetric_forward_is_the_plain_network_at_one_and_equivariant_at_eight():
    from navkit.model import symmetric_forward, transform_input, untransform_output

    model = tiny_model(seed=5)
    x = torch.rand(2, INPUT_CHANNELS, 8, 12)  # coarse sides multiples of 2**depth: no padding
    with torch.no_grad():
        torch.testing.assert_close(symmetric_forward(model, x, 1), model(x))
        base = symmetric_forward(model, x, 8)
        # By hand: the mean of the eight outputs, each moved back to x's cells.
        by_hand = sum(untransform_output(model(transform_input(x, k)), k) for k in range(8)) / 8
        torch.testing.assert_close(base, by_hand)
        assert not torch.allclose(base, model(x), atol=1e-4)  # the plain network is not symmetric
        for k in range(8):
            torch.testing.assert_close(untransform_output(symmetric_forward(model, transform_input(x, k), 8), k), base,
                                       atol=1e-5, rtol=1e-5)
        flips = symmetric_forward(model, x, 4)
        for k in range(4):
            torch.testing.assert_close(untransform_output(symmetric_forward(model, transform_input(x, k), 4), k), flips,
                                       atol=1e-5, rtol=1e-5)
    with pytest.raises(NavkitError, match="symmetries must be one of 1, 4, 8"):
        symmetric_forward(model, x, 3)


def test_predictions_over_eight_symmetries_do_not_depend_on_the_maps_orientation(tmp_path):
    from navkit.training import dihedral

    rng = np.random.default_rng(9)
    sample = _goal_sample(rng, 16, 24)  # coarse 8 x 12: no padding to break the symmetry
    model = tiny_model(seed=6)
    ids = [1, 2, 3]

    def predict(s):
        return predict_frontiers(model, s["occupancy"], s["semantic"], s["goal_map"], s["ids"], ids)

    plain = [predict(dihedral(sample, k)) for k in range(8)]
    assert not np.allclose(plain[0][0], plain[5][0], atol=1e-4)
    model.symmetries = 8
    reference = predict(sample)
    for k in range(1, 8):
        for a, b in zip(predict(dihedral(sample, k)), reference):
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    # The setting travels with the checkpoint; older ones (no key) read as the plain network.
    path = save_checkpoint(tmp_path / "m.pt", model)
    loaded, _ = load_checkpoint(path, device="cpu")
    assert loaded.symmetries == 8
    np.testing.assert_allclose(predict_frontiers(loaded, sample["occupancy"], sample["semantic"], sample["goal_map"],
                                                 sample["ids"], ids)[0], reference[0], rtol=1e-6)
    payload = torch.load(path, weights_only=True)
    del payload["symmetries"]
    torch.save(payload, tmp_path / "old.pt")
    assert load_checkpoint(tmp_path / "old.pt", device="cpu")[0].symmetries == 1
    payload["symmetries"] = 5
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(NavkitError, match="averages over 5 grid symmetries"):
        load_checkpoint(tmp_path / "bad.pt", device="cpu")
