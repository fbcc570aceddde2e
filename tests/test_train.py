import itertools
import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from navkit.artifacts import write_artifact
from navkit.errors import NavkitError
from navkit.grid import GridSpec
from torch.utils.data import DataLoader

from navkit.calibration import Calibration, fit_calibration
from navkit.dataset import FrontierDataset
from navkit.model import FrontierUNet, ModelConfig, load_checkpoint, save_checkpoint
from navkit.stages.calibrate import calibrate_checkpoint
from navkit.stages.train import curves_path, metrics_path, train
from navkit.training import (
    batch_frontier_predictions,
    binary_accuracy,
    collate_samples,
    masked_loss,
    mean_absolute_error,
    roc_auc,
    validate,
)

# Base width 8: at 4 the tiny net loses too many units to dead ReLUs to overfit quickly.
TINY = ModelConfig(base_channels=8, depth=1, downsample=2)


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    # Tiny convolutions run faster on one thread than on two contended ones.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def make_sample(rng, rows, cols, success):
    """Known free space on the left, unknown on the right, one frontier column between them.

    The goal offset points right (+x) for successful frontiers and left otherwise, so the
    label is learnable from the goal channels.
    """
    occupancy = np.zeros((rows, cols), np.uint8)
    boundary = int(rng.integers(cols // 3, 2 * cols // 3))
    occupancy[:, :boundary] = 2
    occupancy[rng.random((rows, cols)) < 0.1] = 1
    semantic = np.where(occupancy == 1, 1, 0).astype(np.uint8)
    frontier = np.zeros((rows, cols), bool)
    top = int(rng.integers(0, rows // 2))
    frontier[top:top + rows // 3, boundary - 1] = True
    occupancy[frontier] = 2
    goal_map = np.zeros((2, rows, cols), np.float32)
    goal_map[0, frontier] = 4.0 if success else -4.0
    goal_map[1, frontier] = float(rng.uniform(-1, 1))
    sample = {
        "occupancy": occupancy, "semantic": semantic, "goal_map": goal_map,
        "label_ps": frontier * float(success), "label_rs": frontier * (6.0 if success else 0.0),
        "label_re": frontier * (0.0 if success else 3.0), "mask_ps": frontier,
        "mask_rs": frontier & success, "mask_re": frontier & (not success),
    }
    return {k: (v.astype(np.float32) if k.startswith("label") else v) for k, v in sample.items()}


def write_dataset(path, samples, *, num_samples=None, resolution=0.05, kind="dataset", schema=2):
    """A dataset artifact per docs/artifacts.md (section 8): written by the label stage's writer
    (schema 2, labels on frontier cells), or by hand with every map dense as schema-1 datasets
    are (``schema=1``, and any ``kind`` but ``dataset``)."""
    n = len(samples)
    rows, cols = samples[0]["occupancy"].shape if samples else (8, 8)
    grid = GridSpec(0.0, 0.0, resolution, rows, cols)
    if schema == 2 and kind == "dataset":
        from navkit.artifacts import open_artifact
        from navkit.dataset import append_samples, create_dataset, pack_sample

        create_dataset(path, grid, scene="synthetic", scene_path="", params={}, inputs=[])
        packed = [{**pack_sample(s), "robot": np.zeros(3), "goal": np.zeros(3), "episode": i, "step": 0,
                   "frontier_count": 1, "frontier_positive": int(np.any(s["mask_ps"] & (s["label_ps"] > 0.5)))}
                  for i, s in enumerate(samples)]
        with open_artifact(path, "dataset", mode="a") as artifact:
            append_samples(artifact, packed)
            artifact.set_attrs(num_samples=n if num_samples is None else num_samples, trials_done=n)
        return path
    with write_artifact(path, kind) as artifact:
        for name, dtype in [("occupancy", np.uint8), ("semantic", np.uint8), ("goal_map", np.float32),
                            ("label_ps", np.float32), ("label_rs", np.float32), ("label_re", np.float32),
                            ("mask_ps", bool), ("mask_rs", bool), ("mask_re", bool)]:
            shape = (n, 2, rows, cols) if name == "goal_map" else (n, rows, cols)
            data = np.stack([s[name] for s in samples]).astype(dtype) if samples else np.zeros(shape, dtype)
            artifact.create_array(name, data, chunks=(1,) + shape[1:])
        artifact.create_array("robot", np.zeros((n, 3), np.float32))
        artifact.create_array("goal", np.zeros((n, 3), np.float32))
        artifact.create_array("episode", np.arange(n, dtype=np.int32))
        artifact.create_array("step", np.zeros(n, np.int32))
        artifact.set_attrs(grid=grid.to_attrs(), num_samples=n if num_samples is None else num_samples, scene="synthetic")
    return path


def tiny_dataset(path, n, *, rows=12, cols=14, seed=0):
    rng = np.random.default_rng(seed)
    return write_dataset(path, [make_sample(rng, rows, cols, success=i % 2 == 0) for i in range(n)])


# --------------------------------------------------------------------------- loss


def test_masked_loss_ignores_unmasked_cells_and_matches_hand_value():
    torch.manual_seed(0)
    output = torch.randn(2, 3, 4, 5, requires_grad=True)
    targets = torch.rand(2, 3, 4, 5) * torch.tensor([1.0, 10.0, 10.0])[None, :, None, None]
    masks = torch.rand(2, 3, 4, 5) < 0.4
    loss, parts = masked_loss(output, targets, masks, distance_scale=10.0)
    loss.backward()
    assert torch.all(output.grad[~masks] == 0)
    assert torch.all(output.grad[masks] != 0)
    # Hand computation on the masked entries only.
    z, y = output[:, 0][masks[:, 0]].detach(), targets[:, 0][masks[:, 0]]
    bce = torch.mean(torch.clamp(z, min=0) - z * y + torch.log1p(torch.exp(-z.abs())))
    l1 = [torch.mean((output[:, c] * 10 - targets[:, c])[masks[:, c]].abs()).item() for c in (1, 2)]
    assert parts["bce"] == pytest.approx(float(bce), rel=1e-5)
    assert parts["l1_rs_m"] == pytest.approx(l1[0], rel=1e-5)
    assert parts["l1_re_m"] == pytest.approx(l1[1], rel=1e-5)
    assert float(loss.detach()) == pytest.approx(float(bce) + 0.01 * sum(l1), rel=1e-5)


def test_masked_loss_with_empty_masks_is_zero():
    output = torch.randn(1, 3, 2, 2, requires_grad=True)
    loss, _ = masked_loss(output, torch.zeros(1, 3, 2, 2), torch.zeros(1, 3, 2, 2, dtype=bool), distance_scale=10)
    loss.backward()
    assert float(loss.detach()) == 0 and torch.all(output.grad == 0)


# --------------------------------------------------------------------------- metrics


def brute_force_auc(scores, labels):
    pos = [s for s, l in zip(scores, labels) if l]
    neg = [s for s, l in zip(scores, labels) if not l]
    wins = sum(1.0 if p > n else 0.5 if p == n else 0.0 for p, n in itertools.product(pos, neg))
    return wins / (len(pos) * len(neg))


def test_metric_arithmetic():
    scores = np.array([0.9, 0.2, 0.6, 0.6, 0.4, 0.55, 0.1])
    labels = np.array([1, 0, 1, 0, 1, 0, 0])
    # thresholded at 0.5: 1 0 1 1 0 1 0 -> right on items 0, 1, 2, 6
    assert binary_accuracy(scores, labels) == pytest.approx(4 / 7)
    assert roc_auc(scores, labels) == pytest.approx(brute_force_auc(scores, labels))
    assert roc_auc(scores, labels) == pytest.approx((4 + 3.5 + 2) / 12)  # the 0.6 tie counts half
    rng = np.random.default_rng(0)
    s, l = rng.integers(0, 5, 40) / 4, rng.random(40) < 0.4
    assert roc_auc(s, l) == pytest.approx(brute_force_auc(s, l))
    assert np.isnan(roc_auc([0.1, 0.2], [1, 1]))
    assert mean_absolute_error([1.0, 4.0], [2.0, 1.0]) == pytest.approx(2.0)
    assert np.isnan(mean_absolute_error([], []))


def test_per_frontier_predictions_of_a_hand_made_batch():
    config = ModelConfig(downsample=2, distance_scale=10.0)
    mask_ps = np.zeros((1, 4, 6), bool)
    mask_ps[0, 0, 0:2] = True  # frontier A: coarse cell (0, 0)
    mask_ps[0, 3, 3:6] = True  # frontier B: coarse (1, 1) once, (1, 2) twice
    label_ps = np.where(mask_ps, 0.0, 0.0)
    label_ps[0, 0, 0:2] = 1.0
    mask_rs = label_ps > 0
    mask_re = mask_ps & ~mask_rs
    label_rs = np.where(mask_rs, 5.0, 0.0)
    label_re = np.where(mask_re, 2.0, 0.0)
    logits = np.zeros((1, 3, 2, 3), np.float32)
    logits[0, 0, 0, 0] = 2.0  # A: sigmoid(2)
    logits[0, 0, 1, 1], logits[0, 0, 1, 2] = 0.0, -1.0  # B: (0.5 + 2 sigmoid(-1)) / 3
    logits[0, 1, 0, 0] = 0.6  # A's R_S: 6 m
    logits[0, 2, 1, 1], logits[0, 2, 1, 2] = 0.3, 0.0  # B's R_E: (3 + 0 + 0) / 3 = 1 m
    batch = {"mask_ps": mask_ps, "label_ps": label_ps, "mask_rs": mask_rs, "label_rs": label_rs,
             "mask_re": mask_re, "label_re": label_re}
    got = batch_frontier_predictions(torch.from_numpy(logits), batch, config)
    sig = lambda v: 1 / (1 + np.exp(-v))  # noqa: E731
    np.testing.assert_allclose(got["ps"], [sig(2.0), (0.5 + 2 * sig(-1.0)) / 3], rtol=1e-6)
    np.testing.assert_allclose(got["ps_label"], [1, 0])
    np.testing.assert_allclose(got["rs"], [6.0], rtol=1e-6)
    np.testing.assert_allclose(got["rs_label"], [5.0])
    np.testing.assert_allclose(got["re"], [1.0], rtol=1e-6)
    np.testing.assert_allclose(got["re_label"], [2.0])


# --------------------------------------------------------------------------- data


def test_dataset_reads_lazily_across_shards_and_collates_different_sizes(tmp_path):
    rng = np.random.default_rng(0)
    a = write_dataset(tmp_path / "a.zarr", [make_sample(rng, 10, 12, True) for _ in range(3)], num_samples=2)
    b = write_dataset(tmp_path / "b.h5", [make_sample(rng, 7, 15, False)])
    dataset = FrontierDataset([a, b])
    assert len(dataset) == 3  # only committed samples of a count
    assert dataset.index == [(0, 0), (0, 1), (1, 0)]
    samples = [dataset[1], dataset[2]]
    batch = collate_samples(samples, config=TINY)
    assert batch["inputs"].shape == (2, 46, 5, 8)
    assert batch["mask_ps"].shape == (2, 10, 15)
    assert not batch["mask_ps"][1, 7:].any() and not batch["mask_ps"][0, :, 12:].any()
    # The padding is unknown space: coarse cells wholly beyond sample 1's 7 x 15 map.
    np.testing.assert_allclose(batch["inputs"][1, 0, 4].numpy(), 1.0)
    np.testing.assert_allclose(batch["targets"][0, 1][batch["masks"][0, 1]].numpy(), 6.0)


def test_bad_datasets_are_user_errors(tmp_path):
    rng = np.random.default_rng(0)
    good = [make_sample(rng, 8, 8, True)]
    with pytest.raises(NavkitError, match="expected 'dataset'"):
        train([write_dataset(tmp_path / "maps.zarr", good, kind="maps")], out=tmp_path / "m.pt", config=TINY,
              progress=False)
    with pytest.raises(NavkitError, match="no samples"):
        train([write_dataset(tmp_path / "empty.zarr", good, num_samples=0)], out=tmp_path / "m.pt", config=TINY,
              progress=False)
    failures = [make_sample(rng, 8, 8, False) for _ in range(2)]
    with pytest.raises(NavkitError, match="P_S = 1"):
        train([write_dataset(tmp_path / "fail.zarr", failures)], out=tmp_path / "m.pt", config=TINY, progress=False)
    with pytest.raises(NavkitError, match="resolution|cells"):
        train([write_dataset(tmp_path / "coarse.zarr", good, resolution=0.1)], out=tmp_path / "m.pt",
              config=TINY, progress=False)
    twice = write_dataset(tmp_path / "twice.zarr", good)
    with pytest.raises(NavkitError, match="twice.zarr is given twice; give each training dataset once"):
        train([twice, tmp_path / "." / "twice.zarr"], out=tmp_path / "m.pt", config=TINY, progress=False)
    assert not (tmp_path / "m.pt").exists()


def test_calibrate_refuses_to_write_inside_its_validation_store(tmp_path, capsys):
    from conftest import cli_error

    data = tiny_dataset(tmp_path / "d.zarr", 4)
    model = tmp_path / "m.pt"
    save_checkpoint(model, FrontierUNet(TINY))
    before = sorted(p.name for p in data.rglob("*"))
    line = cli_error(capsys, "calibrate", model, data, "-o", data / "x.pt")
    assert f"lies inside the Zarr store {data.resolve()} of the input {data}" in line
    assert sorted(p.name for p in data.rglob("*")) == before


def test_validating_on_a_training_dataset_is_said(tmp_path, capsys):
    """train --val on one of its own training datasets trains, and says that validation and
    calibration saw training samples (as validate and calibrate do)."""
    from conftest import run_main

    data, other = tiny_dataset(tmp_path / "d.zarr", 4), tiny_dataset(tmp_path / "o.zarr", 4, seed=1)
    common = ["--epochs", 1, "--batch-size", 4, "--depth", 1, "--width", 4, "--no-augment"]
    code, _, err = run_main(capsys, "train", data, "--val", data, "--val", other, *common, "-o", tmp_path / "m.pt")
    assert code == 0, err
    assert f"navkit: warning: 1 validation dataset ({data}) also in training" in err
    code, _, err = run_main(capsys, "train", data, "--val", other, *common, "-o", tmp_path / "n.pt")
    assert code == 0 and "also in training" not in err, err


# --------------------------------------------------------------------------- training


def test_tiny_model_overfits_tiny_dataset(tmp_path):
    data = tiny_dataset(tmp_path / "d.zarr", 4)
    out = tmp_path / "model.pt"
    metrics = train([data], out=out, val=[data], epochs=25, batch_size=4, lr=1e-2, lr_step=1000, config=TINY, augment=False,
                    progress=False)
    losses = [h["train_loss"] for h in metrics["history"]]
    assert losses[-1] <= 0.1 * losses[0]
    assert metrics["final"]["val_ps_accuracy"] == 1.0
    assert metrics["final"]["val_ps_auc"] == 1.0
    saved = json.loads(metrics_path(out).read_text())
    assert len(saved["history"]) == 25
    assert curves_path(out).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_resume_continues_from_the_saved_epoch_and_matches_an_uninterrupted_run(tmp_path):
    data = tiny_dataset(tmp_path / "d.h5", 6, seed=2)
    options = dict(batch_size=2, lr=1e-2, lr_step=1, lr_gamma=0.5, config=TINY, progress=False, seed=5)
    straight = tmp_path / "straight.pt"
    train([data], out=straight, epochs=3, **options)
    part = tmp_path / "part.pt"
    first = train([data], out=part, epochs=2, **options)
    assert [h["epoch"] for h in first["history"]] == [1, 2]
    with pytest.raises(NavkitError, match="already exists"):
        train([data], out=part, epochs=3, **options)
    # Other data or settings would make it another run than the one it continues: refused, the
    # checkpoint left as it was.
    with pytest.raises(NavkitError, match=r"written as \.pt; name it so \(e\.g\. part\.pt\)"):
        train([data], out=tmp_path / "part.zarr", epochs=1, **options)
    assert not (tmp_path / "part.zarr").exists()
    before = part.read_bytes()
    other = tiny_dataset(tmp_path / "other.h5", 6, seed=3)
    for changed, expected in (({"lr": 0.5}, "lr 0.01 (now 0.5)"), ({"batch_size": 3}, "batch_size 2 (now 3)"),
                              ({"seed": 6}, "seed 5 (now 6)"), ({"data": [data, other]}, "the training datasets"),
                              ({"val": [other]}, "the validation datasets")):
        kwargs = {**options, **changed}
        with pytest.raises(NavkitError, match=re.escape(expected)):
            train(kwargs.pop("data", [data]), out=part, epochs=3, resume=True, **kwargs)
    assert part.read_bytes() == before
    resumed = train([data], out=part, epochs=3, resume=True, **options)
    assert [h["epoch"] for h in resumed["history"]] == [1, 2, 3]
    assert resumed["history"][2]["lr"] == pytest.approx(1e-2 * 0.25)
    assert resumed["validation"].startswith("held-out 1 of 6")
    model_a, info_a = load_checkpoint(straight, device="cpu")
    model_b, info_b = load_checkpoint(part, device="cpu")
    assert info_b["epoch"] == 3 and info_b["datasets"] == [str(data)]
    for (name, a), b in zip(model_a.state_dict().items(), model_b.state_dict().values()):
        torch.testing.assert_close(a, b, msg=name)
    assert resumed["history"][2]["train_loss"] == pytest.approx(info_a["metrics"]["history"][2]["train_loss"])


def test_a_resume_that_spells_the_datasets_otherwise_continues_the_run(tmp_path, monkeypatch):
    """Relative, then absolute, then through a link: the same files, so the same run, and the
    checkpoint lists each dataset once (it listed both spellings, and refused every resume after)."""
    monkeypatch.chdir(tmp_path)
    tiny_dataset(tmp_path / "d.zarr", 6, seed=2)
    tiny_dataset(tmp_path / "v.zarr", 4, seed=3)
    (tmp_path / "link").symlink_to(tmp_path, target_is_directory=True)
    options = dict(batch_size=2, config=TINY, progress=False, augment=False)
    train(["d.zarr"], val=["v.zarr"], out=Path("m.pt"), epochs=1, **options)
    train([tmp_path / "d.zarr"], val=[tmp_path / "v.zarr"], out=Path("m.pt"), epochs=2, resume=True, **options)
    train(["link/d.zarr"], val=["./v.zarr"], out=Path("m.pt"), epochs=3, resume=True, **options)
    info = load_checkpoint(tmp_path / "m.pt", device="cpu")[1]
    assert info["epoch"] == 3 and info["datasets"] == [str(tmp_path / "link" / "d.zarr")]  # as the last run named it


def test_a_checkpoint_records_absolute_paths_that_hold_from_another_directory(tmp_path, monkeypatch):
    """Trained from one directory with relative paths, the run resumes from another with the
    same files spelled from there, and validate's leak check still finds its training data."""
    from navkit.stages.validate import trained_on

    monkeypatch.chdir(tmp_path)
    tiny_dataset(tmp_path / "d.zarr", 6, seed=2)
    tiny_dataset(tmp_path / "v.zarr", 4, seed=3)
    options = dict(batch_size=2, config=TINY, progress=False, augment=False)
    train(["d.zarr"], val=["v.zarr"], out=Path("m.pt"), epochs=1, **options)
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path / "sub")
    train(["../d.zarr"], val=["../v.zarr"], out=Path("../m.pt"), epochs=2, resume=True, **options)
    info = load_checkpoint(tmp_path / "m.pt", device="cpu")[1]
    assert info["epoch"] == 2 and info["training"]["val"] == [str(tmp_path / "v.zarr")]
    assert trained_on(info, ["../d.zarr", "../v.zarr"]) == ["../d.zarr"]


def test_training_ends_with_a_calibration_fitted_on_the_validation_frontiers(tmp_path):
    train_data = tiny_dataset(tmp_path / "t.zarr", 6, seed=3)
    val_data = tiny_dataset(tmp_path / "v.zarr", 6, seed=4)
    out = tmp_path / "model.pt"
    metrics = train([train_data], out=out, val=[val_data], epochs=2, batch_size=3, config=TINY, progress=False)
    report = metrics["calibration"]
    model, info = load_checkpoint(out, device="cpu")
    assert model.calibration.scale == pytest.approx(report["scale"])
    assert model.calibration.bias == pytest.approx(report["bias"])
    assert info["metrics"]["calibration"]["frontiers"] == report["frontiers"] > 0
    # Independently: the validation frontiers' raw P_S and labels refit to the same numbers.
    frontiers = {}
    model.calibration = Calibration()
    validate(model, DataLoader(FrontierDataset([val_data]), batch_size=3,
                               collate_fn=lambda s: collate_samples(s, config=TINY)), frontiers=frontiers)
    refit = fit_calibration(frontiers["ps"], frontiers["ps_label"])
    assert refit.scale == pytest.approx(report["scale"], rel=1e-4)
    assert refit.bias == pytest.approx(report["bias"], rel=1e-4, abs=1e-6)
    # The report train writes carries calibrate's flags of a degenerate fit, of the same frontiers.
    from navkit.calibration import separated

    assert report["at_bound"] == refit.at_bound()
    assert report["separated"] == separated(frontiers["ps"], frontiers["ps_label"])
    table = report["reliability_raw"]
    assert sum(row["frontiers"] for row in table) == report["frontiers"]
    assert all(0 <= row["success_rate"] <= 1 for row in table)


def test_calibrate_checkpoint_changes_only_the_calibration(tmp_path):
    data = tiny_dataset(tmp_path / "d.zarr", 6, seed=6)
    model = FrontierUNet(TINY)
    path = save_checkpoint(tmp_path / "m.pt", model, epoch=3)
    out = tmp_path / "calibrated.pt"
    report = calibrate_checkpoint(path, [data], out=out)
    assert load_checkpoint(path, device="cpu")[0].calibration == Calibration()  # the input is untouched
    calibrated, info = load_checkpoint(out, device="cpu")
    assert calibrated.calibration.scale == pytest.approx(report["scale"]) and info["epoch"] == 3
    for a, b in zip(model.state_dict().values(), calibrated.state_dict().values()):
        torch.testing.assert_close(a, b)
    with pytest.raises(NavkitError, match="already exists"):
        calibrate_checkpoint(path, [data], out=out)


def test_train_and_calibrate_refuse_an_unwritable_output_folder_before_any_work(tmp_path, make_read_only, monkeypatch):
    """Said before the first epoch or the calibration's pass, not by torch at the final save."""
    import navkit.stages.calibrate as calibrate_stage
    import navkit.stages.train as train_stage

    data = tiny_dataset(tmp_path / "d.zarr", 4, seed=3)
    folder = tmp_path / "models"
    folder.mkdir()
    path = save_checkpoint(folder / "m.pt", FrontierUNet(TINY), epoch=1)
    before = path.read_bytes()
    make_read_only(folder)
    monkeypatch.setattr(train_stage, "masked_loss", lambda *a, **k: pytest.fail("trained"))
    monkeypatch.setattr(calibrate_stage, "calibrate", lambda *a, **k: pytest.fail("calibrated"))
    for out in (folder / "new.pt", folder / "sub" / "new.pt"):
        with pytest.raises(NavkitError, match="models is not writable"):
            train([data], out=out, epochs=1, config=TINY, progress=False)
    with pytest.raises(NavkitError, match="models is not writable"):
        calibrate_checkpoint(path, [data])  # in place
    with pytest.raises(NavkitError, match="models is not writable"):
        calibrate_checkpoint(path, [data], out=folder / "cal.pt")
    assert sorted(p.name for p in folder.iterdir()) == ["m.pt"] and path.read_bytes() == before


def test_calibrate_command_with_overwrite_rewrites_the_model_and_prints_the_reliability_table(tmp_path, capsys):
    from click.testing import CliRunner

    from navkit.cli.main import cli, main

    data = tiny_dataset(tmp_path / "d.zarr", 6, seed=7)
    path = save_checkpoint(tmp_path / "m.pt", FrontierUNet(TINY))
    result = CliRunner().invoke(cli, ["calibrate", str(path), str(data), "--overwrite"])
    assert result.exit_code == 0, result.output
    assert "fitted on" in result.output and "raw: P_S bin" in result.output
    info = load_checkpoint(path, device="cpu")[1]
    assert info["metrics"]["calibration"]["val"] == [str(data)]
    # A file that is not a checkpoint: one error line, exit 1, nothing written.
    bogus = tmp_path / "bogus.pt"
    bogus.write_bytes(b"not a model")
    capsys.readouterr()
    assert main(["calibrate", str(bogus), str(data), "-o", str(tmp_path / "out.pt")]) == 1
    assert capsys.readouterr().err.startswith("navkit: error: ")
    assert not (tmp_path / "out.pt").exists()


def test_validate_command_gives_each_models_validation_metrics_side_by_side(tmp_path, capsys):
    from click.testing import CliRunner

    from navkit.cli.main import cli, main

    data = [tiny_dataset(tmp_path / "a.zarr", 4, seed=8), tiny_dataset(tmp_path / "b.zarr", 3, seed=9)]
    torch.manual_seed(0)
    first = save_checkpoint(tmp_path / "m1.pt", FrontierUNet(TINY))
    torch.manual_seed(1)
    second = save_checkpoint(tmp_path / "m2.pt", FrontierUNet(TINY))
    result = CliRunner().invoke(cli, ["validate", *map(str, data), "--model", str(first), "--model", str(second),
                                      "--json"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)  # the JSON is stdout; result.output mixes in stderr's progress bars
    assert [row["model"] for row in rows] == [str(first), str(second)] and rows[0]["samples"] == 7
    # Each row is what the trainer's validation gives that model on both datasets, in one pass.
    for row, path in zip(rows, (first, second)):
        model = load_checkpoint(path, device="cpu")[0]
        frontiers = {}
        loader = DataLoader(FrontierDataset(data), batch_size=8, collate_fn=lambda s: collate_samples(s, config=TINY))
        expected = validate(model, loader, frontiers=frontiers)
        assert row["frontiers"] == expected["frontiers"] == len(frontiers["ps"]) > 0
        for key in ("loss", "ps_auc", "rs_mae_m", "re_mae_m"):
            assert row[key] == pytest.approx(expected[key])
        assert row["ps_auc"] == pytest.approx(brute_force_auc(frontiers["ps"], frontiers["ps_label"]))
    assert rows[0]["loss"] != pytest.approx(rows[1]["loss"])  # two different models, not one twice
    table = CliRunner().invoke(cli, ["validate", *map(str, data), "--model", str(first), "--model", str(second)])
    assert table.exit_code == 0 and "P_S AUC" in table.output and f"[2] {second}" in table.output
    # A model file that is not a checkpoint: one error line naming the option, exit 1.
    bogus = tmp_path / "bogus.pt"
    bogus.write_bytes(b"not a model")
    capsys.readouterr()
    assert main(["validate", str(data[0]), "--model", str(bogus)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("navkit: error: --model") and err.count("\n") == 1
    # A dataset given twice would count its samples twice in every figure.
    assert main(["validate", str(data[0]), str(tmp_path / "." / "a.zarr"), "--model", str(first)]) == 1
    assert "a.zarr is given twice; give each validation dataset once" in capsys.readouterr().err


def test_validate_and_calibrate_warn_on_the_models_own_training_data(tmp_path, capsys, monkeypatch):
    """A dataset the checkpoint lists among its training datasets (by the path it was trained
    on, however the argument spells it) is named in a warning; a held-out one is not."""
    from navkit.cli.main import main

    monkeypatch.chdir(tmp_path)
    trained = tiny_dataset(tmp_path / "train.zarr", 4, seed=8)
    held_out = tiny_dataset(tmp_path / "held.zarr", 3, seed=9)
    model = save_checkpoint(tmp_path / "m.pt", FrontierUNet(TINY), datasets=["train.zarr"])
    capsys.readouterr()
    assert main(["validate", str(held_out), "--model", str(model)]) == 0
    assert "warning" not in capsys.readouterr().err
    assert main(["validate", str(held_out), "./train.zarr", "--model", str(model), "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)[0]["trained_on"] == ["train.zarr"]
    assert f"navkit: warning: {model} was trained on 1 of these datasets (train.zarr)" in captured.err
    assert main(["calibrate", str(model), str(trained), "-o", "cal.pt"]) == 0
    assert f"{model} was trained on 1 of these datasets ({trained})" in capsys.readouterr().err
    assert main(["calibrate", str(model), str(held_out), "-o", "cal2.pt"]) == 0
    assert "was trained on" not in capsys.readouterr().err


# --------------------------------------------------------------------------- degenerate calibration, progress


def _unbounded_platt_fit(ps, labels):
    """The maximum-likelihood Platt scale and bias with no bounds, by Newton's method on the
    logit (clipped as navkit.calibration clips it), centred so that the 2x2 system is well
    conditioned; None when the frontiers are separable (no finite maximum)."""
    p = np.clip(np.asarray(ps, float), 1e-6, 1 - 1e-6)
    z = np.log(p) - np.log1p(-p)
    y = np.asarray(labels, float) > 0.5
    if z[y].max() <= z[~y].min() or z[~y].max() <= z[y].min():
        return None
    centre = z.mean()
    x = np.stack([z - centre, np.ones_like(z)], axis=1)
    beta = np.zeros(2)
    for _ in range(200):
        q = 1 / (1 + np.exp(-x @ beta))
        gradient = x.T @ (y - q)
        beta = beta + np.linalg.solve((x * (q * (1 - q))[:, None]).T @ x, gradient)
    assert np.abs(gradient).max() < 1e-9, "Newton's method did not converge"
    return float(beta[0]), float(beta[1] - beta[0] * centre)


def _nll(ps, labels, scale, bias):
    """Mean Bernoulli NLL of ``labels`` under sigmoid(scale logit(ps) + bias), overflow-free."""
    margin = (scale * (np.log(ps) - np.log1p(-ps)) + bias) * np.where(labels, 1.0, -1.0)
    return float(np.mean(np.logaddexp(0.0, -margin)))


def test_a_calibration_fit_on_its_bounds_or_on_separable_frontiers_is_flagged():
    from navkit.calibration import BIAS_BOUNDS, SCALE_BOUNDS, calibration_report, degenerate_fit_warning

    def report_of(ps, labels):
        ps, labels = np.array(ps), np.array(labels, bool)
        return calibration_report({"ps": ps, "ps_label": labels}, fit_calibration(ps, labels))

    # Perfectly separable: along the separating direction the NLL falls towards 0 without end,
    # so no finite scale is the maximum-likelihood one.
    ps, labels = np.array([0.1, 0.2, 0.3, 0.6, 0.7, 0.8]), np.array([0, 0, 0, 1, 1, 1], bool)
    threshold = np.log(0.45 / 0.55)
    nlls = [_nll(ps, labels, a, -a * threshold) for a in (10, 100, 400)]
    assert nlls[0] > nlls[1] > nlls[2] and _unbounded_platt_fit(ps, labels) is None
    report = report_of(ps, labels)
    assert report["separated"] is True
    warning = degenerate_fit_warning(report, keep="m.pt")
    assert warning.startswith("the P_S calibration fitted on 6 frontiers ")
    assert "P_S separates their successes from their failures perfectly" in warning
    assert warning.endswith("calibrate on more validation samples (navkit label more trials), or keep using m.pt, "
                            "left as it was")
    # Overlapping but barely spread (as an untrained network's P_S): the maximum lies beyond
    # the upper bound of the scale, where the fit stops, as in the reported 100.000 logit(P_S).
    ps, labels = 0.5 + np.array([-3, -2, -1, 1, 2, 3]) * 1e-3, np.array([0, 0, 1, 0, 1, 1], bool)
    best = _unbounded_platt_fit(ps, labels)
    assert best[0] > SCALE_BOUNDS[1]
    report = report_of(ps, labels)
    assert report["scale"] == SCALE_BOUNDS[1] and report["at_bound"] == ["scale"] and report["separated"] is False
    warning = degenerate_fit_warning(report)
    assert warning.startswith("the P_S calibration fitted on 6 frontiers reached the bound of its scale (100): "
                              "the likelihood still rose beyond it")
    assert "close to a step" in warning and warning.endswith("before planning with this model")
    # Separable the wrong way round (the successes have the lowest P_S): the scale would be
    # negative and stops on its lower bound, leaving P_S' nearly constant.
    report = report_of([0.6, 0.7, 0.8, 0.1, 0.2, 0.3], [0, 0, 0, 1, 1, 1])
    assert report["at_bound"] == ["scale"] and report["scale"] == SCALE_BOUNDS[0] and report["separated"] is True
    assert "but the wrong way round" in degenerate_fit_warning(report)
    assert "nearly a constant" in degenerate_fit_warning(report)
    # Separable at a low P_S (logit about -4.2): scale * 4.2 on the bias would pass its bound.
    report = report_of([0.001, 0.003, 0.006, 0.02, 0.05, 0.1], [0, 0, 0, 1, 1, 1])
    assert report["at_bound"] == ["bias"] and report["bias"] == BIAS_BOUNDS[1] and report["separated"] is True
    assert "reached the bound of its bias (50)" in degenerate_fit_warning(report)
    # Well posed: the unbounded maximum lies inside the bounds, the fit finds it, nothing is flagged.
    ps, labels = np.array([0.1, 0.2, 0.3, 0.4, 0.6, 0.7]), np.array([0, 1, 0, 1, 0, 1], bool)
    scale, bias = _unbounded_platt_fit(ps, labels)
    assert SCALE_BOUNDS[0] < scale < SCALE_BOUNDS[1] and BIAS_BOUNDS[0] < bias < BIAS_BOUNDS[1]
    report = report_of(ps, labels)
    assert report["scale"] == pytest.approx(scale, rel=1e-3) and report["bias"] == pytest.approx(bias, rel=1e-3)
    assert report["at_bound"] == [] and report["separated"] is False and degenerate_fit_warning(report) is None
    # Too few to fit: the identity, not flagged.
    report = report_of([0.2, 0.9, 0.1], [0, 1, 0])
    assert report["scale"] == 1.0 and report["bias"] == 0.0
    assert report["at_bound"] == [] and report["separated"] is False and report["constant"] is False
    assert degenerate_fit_warning(report) is None
    # Every score equal (1.0 clips to logit 13.8; 0.3): the likelihood is flat along a line of
    # (scale, bias), so the scale stays 1 and the bias brings P_S' to the success rate, 2 in 4
    # and 2 in 5 (the maximum likelihood for one shared probability); flagged.
    for ps, labels, rate in (([1.0] * 4, [0, 1, 0, 1], 0.5), ([0.3] * 5, [0, 0, 1, 0, 1], 0.4)):
        report = report_of(ps, labels)
        calibration = Calibration.from_dict(report)
        assert calibration.scale == 1.0 and calibration.apply(np.array(ps)) == pytest.approx(rate, abs=1e-9)
        assert report["nll_after"] == pytest.approx(-(rate * np.log(rate) + (1 - rate) * np.log(1 - rate)))
        assert report["at_bound"] == [] and report["separated"] is False and report["constant"] is True
        assert degenerate_fit_warning(report, keep="m.pt") == (
            f"the model's P_S is the same on all {len(ps)} frontiers the calibration was fitted on: it tells "
            "none from another, so only the bias was fitted (to their success rate); train the model further, "
            "or keep using m.pt, left as it was")
        assert degenerate_fit_warning(report).endswith("train the model further before planning with it")
    # The flag is read off the numbers, so a checkpoint fitted before it existed is judged too.
    assert Calibration(scale=100.0, bias=17.671).at_bound() == ["scale"] and Calibration().at_bound() == []


def _frontiers_of(model, data):
    """The validation frontiers' raw P_S and labels, as the trainer's validation computes them."""
    frontiers = {}
    loader = DataLoader(FrontierDataset([data]), batch_size=8, collate_fn=lambda s: collate_samples(s, config=TINY))
    validate(model, loader, frontiers=frontiers)
    return frontiers["ps"], frontiers["ps_label"]


def test_calibrate_command_warns_when_the_fit_reaches_its_bound_and_still_writes_it(tmp_path, capsys):
    from conftest import run_main

    from navkit.calibration import SCALE_BOUNDS

    data = tiny_dataset(tmp_path / "d.zarr", 12, seed=7)
    torch.manual_seed(0)
    untrained = FrontierUNet(TINY)
    # Independently: the untrained network's P_S barely varies (about 0.498-0.499), so the
    # unbounded maximum-likelihood scale is far beyond the fit's bound.
    scale, _ = _unbounded_platt_fit(*_frontiers_of(untrained, data))
    assert scale > SCALE_BOUNDS[1]
    model = save_checkpoint(tmp_path / "m.pt", untrained)
    before = model.read_bytes()
    code, out, err = run_main(capsys, "calibrate", model, data, "-o", tmp_path / "cal.pt")
    assert code == 0, err
    lines = [line for line in err.splitlines() if line.startswith("navkit: warning: the P_S calibration fitted on")]
    assert len(lines) == 1, err
    assert lines[0].startswith("navkit: warning: the P_S calibration fitted on 12 frontiers reached the bound of "
                               "its scale (100)")
    assert lines[0].endswith(f"calibrate on more validation samples (navkit label more trials), or keep using {model}, "
                             "left as it was")
    # Written all the same (stdout as before), with the flag in the report it carries.
    assert "P_S' = sigmoid(100.000 logit(P_S) + " in out and "fitted on 12 frontiers" in out
    calibrated, info = load_checkpoint(tmp_path / "cal.pt", device="cpu")
    assert calibrated.calibration.scale == SCALE_BOUNDS[1] and model.read_bytes() == before
    assert info["metrics"]["calibration"]["at_bound"] == ["scale"]
    assert info["metrics"]["calibration"]["separated"] is False
    # In place there is no untouched model to keep.
    code, _, err = run_main(capsys, "calibrate", model, data, "--overwrite")
    assert code == 0 and "reached the bound of its scale (100)" in err
    assert "calibrate on more validation samples (navkit label more trials) before planning with this model" in err
    # The same network with its P_S logit sharpened 1000-fold spreads P_S over 0.001-0.04:
    # the unbounded maximum lies inside the bounds, the fit finds it, and nothing is said.
    with torch.no_grad():
        untrained.head.weight[0] *= 1000
        untrained.head.bias[0] *= 1000
    scale, bias = _unbounded_platt_fit(*_frontiers_of(untrained, data))
    assert SCALE_BOUNDS[0] < scale < SCALE_BOUNDS[1] and abs(bias) < 50
    sharp = save_checkpoint(tmp_path / "sharp.pt", untrained)
    code, out, err = run_main(capsys, "calibrate", sharp, data, "-o", tmp_path / "sharp-cal.pt")
    assert code == 0, err
    assert "P_S calibration fitted on" not in err and "bound" not in err, err
    report = load_checkpoint(tmp_path / "sharp-cal.pt", device="cpu")[1]["metrics"]["calibration"]
    assert report["at_bound"] == [] and report["separated"] is False
    assert report["scale"] == pytest.approx(scale, rel=1e-3) and report["bias"] == pytest.approx(bias, rel=1e-3)


def test_train_command_warns_of_a_degenerate_calibration_as_calibrate_does(tmp_path, capsys):
    from conftest import run_main

    from navkit.calibration import degenerate_fit_warning

    data = tiny_dataset(tmp_path / "d.zarr", 12, seed=7)
    # A learning rate of 1e-12 leaves the network as initialised: its P_S barely varies, so the
    # calibration fitted after the epoch stops on the bound of its scale.
    torch.manual_seed(0)
    code, out, err = run_main(capsys, "train", data, "--val", data, "--depth", 1, "--width", 4, "--epochs", 1,
                              "--lr", 1e-12, "-o", tmp_path / "m.pt")
    assert code == 0, err
    report = load_checkpoint(tmp_path / "m.pt", device="cpu")[1]["metrics"]["calibration"]
    assert report["at_bound"] == ["scale"], report
    lines = [line for line in err.splitlines() if line.startswith("navkit: warning: ")]
    assert lines[0] == f"navkit: warning: {degenerate_fit_warning(report)}"
    assert len(lines) == 2 and "also in training" in lines[1]  # (--val is the training dataset)
    assert "reached the bound of its scale (100)" in lines[0] and "wrote" in out
    # Without --val there is no calibration, and nothing to say.
    code, _, err = run_main(capsys, "train", data, "--depth", 1, "--width", 4, "--epochs", 1, "-o", tmp_path / "n.pt")
    assert code == 0 and "warning" not in err, err


def test_validate_and_calibrate_commands_draw_their_progress_on_stderr_only(tmp_path, capsys):
    from conftest import run_main

    from navkit.stages.validate import validate_checkpoints

    data = tiny_dataset(tmp_path / "d.zarr", 9, seed=7)  # two batches of at most 8
    model = save_checkpoint(tmp_path / "m.pt", FrontierUNet(TINY))
    code, out, err = run_main(capsys, "validate", data, "--model", model, "--json")
    assert code == 0, err
    assert "validate [1] m.pt: 100%" in err and "2/2" in err
    # stdout is the JSON alone, the same rows as the library's quiet call (which draws nothing).
    rows = validate_checkpoints([data], models=[model], progress=False)
    assert capsys.readouterr().err == ""
    from navkit.artifacts import strict_json

    assert out == strict_json(rows, indent=2) + "\n"
    code, out, err = run_main(capsys, "validate", data, "--model", model)
    assert code == 0 and "validate [1] m.pt: 100%" in err
    assert out.startswith("validation on 1 dataset(s), 9 samples\n") and "%|" not in out and "\r" not in out
    assert all(line.startswith("  ") for line in out.splitlines()[1:])
    code, out, err = run_main(capsys, "calibrate", model, data, "-o", tmp_path / "cal.pt")
    assert code == 0, err
    assert "calibrate m.pt: 100%" in err and "2/2" in err
    report = load_checkpoint(tmp_path / "cal.pt", device="cpu")[1]["metrics"]["calibration"]
    lines = out.splitlines()
    assert lines[0].startswith(f"wrote {tmp_path / 'cal.pt'}: ") and "%|" not in out and "\r" not in out
    assert len(lines) == 1 + 2 + len(report["reliability_raw"]) + len(report["reliability_calibrated"])
    calibrate_checkpoint(model, [data], out=tmp_path / "quiet.pt", progress=False)
    assert capsys.readouterr().err == ""


# --------------------------------------------------------------------------- augmentation


def _world_transform(k, rows, cols):
    """The symmetry ``k`` of dihedral() as a map of cells and of world offsets, written out
    separately: transpose, then flip rows, then flip columns."""
    def cell(r, c):
        if k & 4:
            r, c = c, r
            n_rows, n_cols = cols, rows
        else:
            n_rows, n_cols = rows, cols
        if k & 2:
            r = n_rows - 1 - r
        if k & 1:
            c = n_cols - 1 - c
        return r, c
    return cell


def test_dihedral_matches_the_goal_map_rebuilt_in_the_transformed_world():
    from navkit.frontiers import Frontier
    from navkit.grid import GridSpec
    from navkit.model_inputs import goal_offset_map
    from navkit.training import dihedral

    rows, cols = 7, 10
    grid = GridSpec(0.0, 0.0, 0.5, rows, cols)
    cells = np.array([[1, 2], [1, 3], [2, 3]])
    other = np.array([[5, 8], [6, 8]])
    frontiers = [Frontier(1, cells, 3, (1, 3), True), Frontier(2, other, 2, (5, 8), True)]
    goal = (4.2, 0.9)  # world x, z
    sample = {"goal_map": goal_offset_map(frontiers, goal, grid),
              "label_rs": np.arange(rows * cols, dtype=np.float32).reshape(rows, cols),
              "mask_ps": np.isin(np.arange(rows * cols).reshape(rows, cols), [1 * cols + 2, 5 * cols + 8])}
    for k in range(8):
        out = dihedral(sample, k)
        cell = _world_transform(k, rows, cols)
        shape = (cols, rows) if k & 4 else (rows, cols)
        new_grid = GridSpec(0.0, 0.0, 0.5, *shape)
        # The goal in the new world: its position in continuous grid coordinates, transformed the same way.
        gr, gc = goal[1] / 0.5 - 0.5, goal[0] / 0.5 - 0.5  # continuous (row, col) of the goal, cell-centre units
        if k & 4:
            gr, gc = gc, gr
        if k & 2:
            gr = shape[0] - 1 - gr
        if k & 1:
            gc = shape[1] - 1 - gc
        new_goal = ((gc + 0.5) * 0.5, (gr + 0.5) * 0.5)
        moved = [Frontier(f.id, np.array([cell(r, c) for r, c in f.cells]), f.size, cell(*f.subgoal_cell), True)
                 for f in frontiers]
        expected = goal_offset_map(moved, new_goal, new_grid)
        np.testing.assert_allclose(out["goal_map"], expected, atol=1e-5, err_msg=f"k={k}")
        assert out["label_rs"].shape == shape
        for r in range(rows):
            for c in range(cols):
                assert out["label_rs"][cell(r, c)] == sample["label_rs"][r, c]
                assert out["mask_ps"][cell(r, c)] == sample["mask_ps"][r, c]
    # The eight are distinct and 0 is the identity.
    images = {dihedral(sample, k)["label_rs"].tobytes() + bytes([k & 4]) for k in range(8)}
    assert len(images) == 8
    np.testing.assert_array_equal(dihedral(sample, 0)["goal_map"], sample["goal_map"])
    with pytest.raises(NavkitError):
        dihedral(sample, 8)


def test_augmented_dataset_draws_per_epoch_and_repeats_for_a_seed():
    from navkit.training import AugmentedDataset, dihedral

    base = [{"label_rs": np.arange(12, dtype=np.float32).reshape(3, 4)} for _ in range(64)]
    a, b = AugmentedDataset(base, seed=3), AugmentedDataset(base, seed=3)
    first = [a.symmetry(i) for i in range(64)]
    assert first == [b.symmetry(i) for i in range(64)]
    assert len(set(first)) == 8  # every symmetry is drawn (fixed by the seed)
    a.epoch = 1
    assert [a.symmetry(i) for i in range(64)] != first
    np.testing.assert_array_equal(a[5]["label_rs"], dihedral(base[5], a.symmetry(5))["label_rs"])


def test_augmentation_accepts_any_seed_and_resume_keeps_the_setting(tmp_path):
    from navkit.training import AugmentedDataset

    assert 0 <= AugmentedDataset([None], seed=-1).symmetry(0) < 8
    data = tiny_dataset(tmp_path / "d.zarr", 4)
    out = tmp_path / "plain.pt"
    options = dict(batch_size=4, config=TINY, progress=False)
    train([data], out=out, epochs=1, augment=False, **options)
    train([data], out=out, epochs=2, resume=True, **options)  # augment defaults to True
    _, info = load_checkpoint(out, device="cpu")
    assert info["training"]["augment"] is False


def test_init_starts_from_a_checkpoint_with_a_fresh_run(tmp_path):
    import hashlib

    data = tiny_dataset(tmp_path / "d.zarr", 4, seed=6)
    base = tmp_path / "base.pt"
    train([data], out=base, epochs=3, batch_size=4, lr=1e-2, config=TINY, progress=False, augment=False)
    tuned = tmp_path / "tuned.pt"
    # With a vanishing learning rate the fine-tuned weights stay those of the start checkpoint,
    # while a fresh model of the same seed is far from them.
    metrics = train([data], out=tuned, epochs=1, batch_size=4, lr=1e-12, progress=False, augment=False, init=base,
                    config=ModelConfig(base_channels=4))  # ignored: the architecture comes from init
    start, _ = load_checkpoint(base, device="cpu")
    model, info = load_checkpoint(tuned, device="cpu")
    assert info["config"] == start.config
    torch.manual_seed(0)
    fresh = FrontierUNet(TINY)
    for (name, a), b, c in zip(start.named_parameters(), model.parameters(), fresh.parameters()):
        torch.testing.assert_close(b, a, atol=1e-6, rtol=0, msg=name)
        assert (c - a).abs().max() > 1e-3, name
    assert [h["epoch"] for h in metrics["history"]] == [1]
    assert info["training"]["init"]["sha256"] == hashlib.sha256(base.read_bytes()).hexdigest()
    with pytest.raises(NavkitError, match="not both"):
        train([data], out=tuned, epochs=2, init=base, resume=True, progress=False)
    with pytest.raises(NavkitError, match="also the output"):
        train([data], out=base, epochs=1, init=base, overwrite=True, progress=False)


# --------------------------------------------------------------------------- samples with no successful frontier


@pytest.mark.parametrize("schema", [2, 1])
def test_skip_no_success_keeps_exactly_the_samples_with_a_positive_frontier(tmp_path, schema):
    """Read from the per-sample ``frontier_positive`` (schema 2) or from the labels (schema 1)."""
    rng = np.random.default_rng(11)
    success = [True, False, False, True, False, True]
    samples = [make_sample(rng, 9, 12, s) for s in success]
    # A positive label outside the frontier mask does not count (the schema-1 fallback reads both).
    samples[1]["label_ps"][0, 0] = 1.0
    a = write_dataset(tmp_path / "a.zarr", samples[:4], schema=schema)
    b = write_dataset(tmp_path / "b.zarr", samples[4:], schema=schema)
    dataset = FrontierDataset([a, b], skip_no_success=True)
    assert dataset.index == [(0, 0), (0, 3), (1, 1)]
    assert dataset.skipped == 3 and len(FrontierDataset([a, b])) == 6
    assert all(np.any(dataset[i]["mask_ps"] & (dataset[i]["label_ps"] > 0.5)) for i in range(len(dataset)))


def test_training_with_skip_no_success_trains_validates_and_calibrates_on_the_kept_samples(tmp_path):
    rng = np.random.default_rng(12)
    train_flags = [True, False, True, False, False, True, True, False]
    val_flags = [False, True, True, False, True, False]
    train_data = write_dataset(tmp_path / "t.zarr", [make_sample(rng, 10, 12, s) for s in train_flags])
    val_samples = [make_sample(rng, 10, 12, s) for s in val_flags]
    # A second frontier in every validation sample, so the kept ones hold negatives too.
    for sample in val_samples:
        sample["mask_ps"][-1, 1:4] = True
        sample["occupancy"][-1, 1:4] = 2
    val_data = write_dataset(tmp_path / "v.zarr", val_samples)
    out = tmp_path / "model.pt"
    metrics = train([train_data], out=out, val=[val_data], epochs=1, batch_size=2, config=TINY, progress=False,
                    skip_no_success=True)
    assert metrics["train_samples"] == sum(train_flags) and metrics["val_samples"] == sum(val_flags)
    assert metrics["skipped_no_success"] == (len(train_flags) - sum(train_flags)) + (len(val_flags) - sum(val_flags))
    # Two frontiers (the column and the bottom strip) in each kept validation sample.
    assert metrics["calibration"]["frontiers"] == 2 * sum(val_flags)
    _, info = load_checkpoint(out, device="cpu")
    assert info["training"]["skip_no_success"] is True
    # A resumed run keeps the setting it started with.
    more = train([train_data], out=out, val=[val_data], epochs=2, batch_size=2, config=TINY, progress=False,
                 resume=True)
    assert more["train_samples"] == sum(train_flags)
    assert load_checkpoint(out, device="cpu")[1]["training"]["skip_no_success"] is True
    # The default keeps every sample.
    plain = train([train_data], out=tmp_path / "plain.pt", val=[val_data], epochs=1, batch_size=2, config=TINY,
                  progress=False)
    assert plain["train_samples"] == len(train_flags) and "skipped_no_success" not in plain
    assert plain["calibration"]["frontiers"] == 2 * len(val_flags)


def test_skip_no_success_with_nothing_left_is_a_user_error(tmp_path):
    rng = np.random.default_rng(13)
    data = write_dataset(tmp_path / "d.zarr", [make_sample(rng, 8, 10, False) for _ in range(3)])
    with pytest.raises(NavkitError, match="none of the 3 training samples"):
        train([data], out=tmp_path / "m.pt", epochs=1, config=TINY, progress=False, skip_no_success=True)
    kept = write_dataset(tmp_path / "kept.zarr", [make_sample(rng, 8, 10, True) for _ in range(2)])
    with pytest.raises(NavkitError, match="none of the 3 validation samples .*; train on more samples"):
        train([kept], out=tmp_path / "m.pt", val=[data], epochs=1, config=TINY, progress=False, skip_no_success=True)
    path = save_checkpoint(tmp_path / "c.pt", FrontierUNet(TINY))
    with pytest.raises(NavkitError, match="none of the 3 validation samples"):
        calibrate_checkpoint(path, [data], skip_no_success=True)
    assert not (tmp_path / "m.pt").exists()


def test_calibrate_command_skip_no_success_fits_on_the_kept_frontiers(tmp_path):
    from click.testing import CliRunner

    from navkit.cli.main import cli

    rng = np.random.default_rng(14)
    samples = [make_sample(rng, 8, 10, s) for s in (True, False, False, True)]
    data = write_dataset(tmp_path / "d.zarr", samples)
    path = save_checkpoint(tmp_path / "m.pt", FrontierUNet(TINY))
    # Two positive frontiers and nothing else: too few to fit, said in one line, not a crash.
    result = CliRunner().invoke(cli, ["calibrate", str(path), str(data), "--skip-no-success", "--overwrite"])
    assert result.exit_code == 0, result.output
    assert "2 frontiers hold too few successes or failures" in result.output
    report = load_checkpoint(path, device="cpu")[1]["metrics"]["calibration"]
    assert report["frontiers"] == 2 and report["skip_no_success"] is True and report["scale"] == 1.0
    # A negative strip in every sample: the kept two samples give 2 positives and 2 negatives.
    for sample in samples:
        sample["mask_ps"][-1, 1:4] = True
        sample["occupancy"][-1, 1:4] = 2
    data = write_dataset(tmp_path / "e.zarr", samples)
    result = CliRunner().invoke(cli, ["calibrate", str(path), str(data), "--skip-no-success", "--overwrite"])
    assert result.exit_code == 0 and "fitted on 4 frontiers" in result.output, result.output


def test_training_with_symmetries_calibrates_on_the_averaged_predictions(tmp_path):
    train_data = tiny_dataset(tmp_path / "t.zarr", 6, seed=21)
    val_data = tiny_dataset(tmp_path / "v.zarr", 6, seed=22)
    out = tmp_path / "model.pt"
    metrics = train([train_data], out=out, val=[val_data], epochs=4, batch_size=3, config=TINY, progress=False,
                    symmetries=8)
    model, info = load_checkpoint(out, device="cpu")
    assert model.symmetries == 8 and info["training"]["symmetries"] == 8
    report = metrics["calibration"]
    # Independently: the averaged raw P_S of the validation frontiers refit to the same numbers,
    # and the plain network's fit to others.
    loader = DataLoader(FrontierDataset([val_data]), batch_size=3, collate_fn=lambda s: collate_samples(s, config=TINY))
    model.calibration = Calibration()
    fits = {}
    for symmetries in (8, 1):
        frontiers = {}
        model.symmetries = symmetries
        validate(model, loader, frontiers=frontiers)
        fits[symmetries] = fit_calibration(frontiers["ps"], frontiers["ps_label"])
    assert fits[8].scale == pytest.approx(report["scale"], rel=1e-4)
    assert fits[8].bias == pytest.approx(report["bias"], rel=1e-4, abs=1e-6)
    assert (fits[1].scale, fits[1].bias) != pytest.approx((report["scale"], report["bias"]), rel=1e-3)
    assert report["frontiers"] == metrics["history"][-1]["val_frontiers"]
    # calibrate_checkpoint changes the setting only when asked.
    again = calibrate_checkpoint(out, [val_data], out=tmp_path / "same.pt")
    assert again["symmetries"] == 8 and load_checkpoint(tmp_path / "same.pt", device="cpu")[0].symmetries == 8
    four = calibrate_checkpoint(out, [val_data], out=tmp_path / "four.pt", symmetries=4)
    assert four["symmetries"] == 4 and load_checkpoint(tmp_path / "four.pt", device="cpu")[0].symmetries == 4
    with pytest.raises(NavkitError, match="symmetries must be one of"):
        train([train_data], out=tmp_path / "x.pt", epochs=1, config=TINY, progress=False, symmetries=2)


def test_train_device_is_chosen_checked_and_recorded(tmp_path, capsys):
    """--device picks the torch device (auto: CUDA when torch sees it); one this machine lacks, or
    a name that is no device, is a usage error before anything is written."""
    from navkit.cli.main import main

    data = tiny_dataset(tmp_path / "d.zarr", 4)
    out = tmp_path / "m.pt"
    train([data], out=out, epochs=1, config=TINY, progress=False, device="cpu")
    _, checkpoint = load_checkpoint(out)
    assert checkpoint["training"]["device"] == "cpu"
    for bad, says in (("cuda:99", "is not available here"), ("banana", "is not a torch device")):
        capsys.readouterr()
        assert main(["train", str(data), "--device", bad, "-o", str(tmp_path / "x.pt")]) == 2
        err = capsys.readouterr().err
        assert "Invalid value for '--device'" in err and says in err
        assert not (tmp_path / "x.pt").exists()
    auto = train([data], out=tmp_path / "a.pt", epochs=1, config=TINY, progress=False, device="auto")
    assert auto is not None
    _, checkpoint = load_checkpoint(tmp_path / "a.pt")
    assert checkpoint["training"]["device"] == ("cuda" if torch.cuda.is_available() else "cpu")


def test_a_sample_cut_to_its_frontiers_window_gives_the_whole_maps_outputs_there():
    """The trainer cuts each sample to its frontiers' receptive window: the network in
    evaluation mode must give on every labelled cell what it gives on the whole map, and the
    loss and frontier metrics must be the same, on a far smaller input."""
    torch.manual_seed(0)
    config = ModelConfig(base_channels=4, depth=2, downsample=2)  # radius 24 coarse cells, stride 8
    model = FrontierUNet(config).eval()
    rng = np.random.default_rng(3)
    rows, cols = 260, 300
    occupancy = rng.choice(np.array([0, 1, 2], np.uint8), size=(rows, cols), p=[0.4, 0.2, 0.4])
    semantic = rng.integers(0, 41, (rows, cols)).astype(np.uint8)
    mask = np.zeros((rows, cols), bool)
    mask[101:109, 141:143] = True  # frontier A
    mask[120, 150:161] = True  # frontier B
    goal_map = np.zeros((2, rows, cols), np.float32)
    goal_map[:, mask] = rng.normal(size=(2, int(mask.sum())))
    success = np.zeros((rows, cols), bool)
    success[101:109, 141:143] = True
    sample = {"occupancy": occupancy, "semantic": semantic, "goal_map": goal_map,
              "label_ps": success.astype(np.float32), "label_rs": np.where(success, 5.0, 0).astype(np.float32),
              "label_re": np.where(mask & ~success, 2.0, 0).astype(np.float32), "mask_ps": mask,
              "mask_rs": success, "mask_re": mask & ~success}
    whole = collate_samples([sample], config=config, crop=False)
    cut = collate_samples([sample], config=config)
    # Frontier cells span rows 101..120 and columns 141..160; 48 map cells of margin, corners
    # on multiples of 8: rows 48..176, columns 88..216.
    assert cut["mask_ps"].shape == (1, 128, 128) and whole["mask_ps"].shape == (1, rows, cols)
    np.testing.assert_array_equal(cut["mask_ps"][0], mask[48:176, 88:216])
    with torch.no_grad():
        out_whole, out_cut = model(whole["inputs"]), model(cut["inputs"])
    coarse = whole["masks"][0, 0].numpy()
    np.testing.assert_array_equal(cut["masks"][0, 0].numpy(), coarse[24:88, 44:108])
    np.testing.assert_allclose(out_cut[0][:, cut["masks"][0, 0]].numpy(), out_whole[0][:, whole["masks"][0, 0]].numpy(),
                               rtol=1e-5, atol=1e-6)
    loss_whole = masked_loss(out_whole, whole["targets"], whole["masks"], distance_scale=config.distance_scale)
    loss_cut = masked_loss(out_cut, cut["targets"], cut["masks"], distance_scale=config.distance_scale)
    np.testing.assert_allclose(float(loss_cut[0]), float(loss_whole[0]), rtol=1e-5)
    for key, value in loss_whole[1].items():
        np.testing.assert_allclose(loss_cut[1][key], value, rtol=1e-5)
    got, want = batch_frontier_predictions(out_cut, cut, config), batch_frontier_predictions(out_whole, whole, config)
    for key in want:
        np.testing.assert_allclose(got[key], want[key], rtol=1e-5)
    # A window cut off the stride grid would not give the same outputs: the pooling grid moves.
    shifted = collate_samples([{k: v[..., 4:, :] for k, v in sample.items()}], config=config, crop=False)
    with torch.no_grad():
        out_shifted = model(shifted["inputs"])
    assert not np.allclose(out_shifted[0][:, shifted["masks"][0, 0]].numpy(), out_whole[0][:, whole["masks"][0, 0]].numpy(),
                           rtol=1e-5, atol=1e-6)
    # Without frontier cells a sample keeps one stride block.
    empty = {k: (np.zeros_like(v) if k.startswith(("mask", "label")) else v) for k, v in sample.items()}
    assert collate_samples([empty], config=config)["mask_ps"].shape == (1, 8, 8)


def test_size_grouped_batches_cover_every_sample_once_and_keep_sizes_together():
    from navkit.training import SizeGroupedBatches

    # 60 small windows and 20 large ones; batches of 4 sorted within runs of 2 x 4 samples.
    areas = np.array([100] * 60 + [10_000] * 20)
    sampler = SizeGroupedBatches(areas, 4, generator=torch.Generator().manual_seed(0), group=2)
    batches = list(sampler)
    assert len(batches) == len(sampler) == 20
    assert sorted(i for b in batches for i in b) == list(range(80))
    # Within a run of 8 the 4 smallest share a batch, so at most one batch a run mixes sizes:
    # with random runs, brute force over the order says how many mixed batches there are.
    order = torch.randperm(80, generator=torch.Generator().manual_seed(0)).numpy()
    mixed = sum(len({areas[i] for i in sorted(run, key=lambda i: areas[i])[k:k + 4]}) > 1
                for run in (order[s:s + 8] for s in range(0, 80, 8)) for k in (0, 4))
    plain = sum(len(set(areas[order[s:s + 4]])) > 1 for s in range(0, 80, 4))  # unsorted batches of 4
    assert sum(len({areas[i] for i in b}) > 1 for b in batches) == mixed < plain
    # Same generator seed, same batches; another seed, another order.
    again = list(SizeGroupedBatches(areas, 4, generator=torch.Generator().manual_seed(0), group=2))
    other = list(SizeGroupedBatches(areas, 4, generator=torch.Generator().manual_seed(1), group=2))
    assert again == batches and other != batches
    # A short last run: 10 samples in runs of 8 make batches of 4, 4 and 2.
    assert sorted(map(len, SizeGroupedBatches(np.arange(10), 4, group=2))) == [2, 4, 4]


def test_window_areas_read_through_subsets_and_augmentation(tmp_path):
    from navkit.training import AugmentedDataset, window_areas

    rng = np.random.default_rng(0)
    samples = [make_sample(rng, 12, 14, True), make_sample(rng, 10, 12, False)]
    samples[1] = {k: (np.zeros_like(v) if k.startswith(("mask", "label")) else v) for k, v in samples[1].items()}
    path = write_dataset(tmp_path / "d.zarr", samples[:1] + [{k: np.pad(v, [(0, 0)] * (v.ndim - 2) + [(0, 2), (0, 2)])
                                                              for k, v in samples[1].items()}])
    dataset = FrontierDataset([path])
    # TINY's window (radius 10 coarse = 20 map cells) covers the 12 x 14 map; no frontier: 0.
    np.testing.assert_array_equal(window_areas(dataset, TINY), [12 * 14, 0])
    subset = torch.utils.data.Subset(AugmentedDataset(dataset), [1, 0])
    np.testing.assert_array_equal(window_areas(AugmentedDataset(subset), TINY), [0, 12 * 14])


def test_train_command_depth_and_width_shape_a_new_model_only(tmp_path, capsys):
    from conftest import run_main

    data = tiny_dataset(tmp_path / "d.zarr", 4, seed=2)
    out = tmp_path / "deep.pt"
    code, _, err = run_main(capsys, "train", data, "--depth", 2, "--width", 4, "--epochs", 1, "--batch-size", 4,
                            "-o", out)
    assert code == 0, err
    model, info = load_checkpoint(out, device="cpu")
    assert (info["config"].depth, info["config"].base_channels) == (2, 4)
    # Level widths 4, 8, 16: the deepest block's last convolution has 16 x 16 x 3 x 3 weights.
    assert model.down[1][3].weight.shape == (16, 16, 3, 3)
    code, _, err = run_main(capsys, "train", data, "--init", out, "--depth", 4, "-o", tmp_path / "tuned.pt")
    assert code == 2 and "keeps its checkpoint's architecture" in err
    assert not (tmp_path / "tuned.pt").exists()


def test_band_errors_split_the_distance_error_by_the_labels_band():
    from navkit.training import band_errors

    # Labels 1, 4 (band 0-5), 7 (5-10), 50 (40+); predictions off by 1, 3, 2, 10.
    got = band_errors([2.0, 1.0, 9.0, 40.0], [1.0, 4.0, 7.0, 50.0])
    assert list(got) == ["0-5", "5-10", "10-20", "20-40", "40+"]
    assert got["0-5"] == {"frontiers": 2, "mae_m": 2.0}
    assert got["5-10"] == {"frontiers": 1, "mae_m": 2.0}
    assert got["40+"] == {"frontiers": 1, "mae_m": 10.0}
    assert got["10-20"]["frontiers"] == 0 and np.isnan(got["10-20"]["mae_m"])
    # A label on an edge belongs to the band above it.
    edge = band_errors([6.0], [5.0], edges=(5.0,))
    assert edge["0-5"]["frontiers"] == 0 and edge["5+"] == {"frontiers": 1, "mae_m": 1.0}


def test_decision_metrics_rank_frontiers_within_each_sample():
    from navkit.training import decision_metrics, frontier_metrics

    # Sample 0: the top frontier is a dead end (top-1 0), the one way to the goal scores lowest
    # (AUC 0). Sample 1: a tie for the top between a success and a failure (top-1 1/2); the
    # success beats one failure and ties the other (AUC 3/4). Sample 2 has no success and does
    # not count. Sample 3 is ranked right (1 and 1).
    scores = [0.9, 0.2, 0.5, 0.7, 0.7, 0.1, 0.4, 0.6, 0.3, 0.8]
    labels = [0, 1, 0, 1, 0, 0, 0, 0, 0, 1]
    samples = [0, 0, 0, 1, 1, 1, 2, 2, 3, 3]
    got = decision_metrics(scores, labels, samples)
    assert got["decisions"] == 3
    assert got["ps_top1"] == pytest.approx((0 + 0.5 + 1) / 3)
    assert got["ps_auc_within"] == pytest.approx((0 + 0.75 + 1) / 3)
    # Pooled over samples the same scores rank otherwise: the within-sample figures are not the AUC.
    pooled = frontier_metrics({"ps": np.array(scores), "ps_label": np.array(labels), "sample": np.array(samples),
                               **{k: np.zeros(0) for k in ("rs", "rs_label", "re", "re_label")}})
    assert pooled["ps_top1"] == got["ps_top1"] and pooled["decisions"] == 3
    assert pooled["ps_auc"] == pytest.approx(roc_auc(scores, labels))
    assert np.isnan(decision_metrics([0.5], [1], [0])["ps_top1"])


def test_validation_numbers_each_sample_once_whatever_the_batch_size(tmp_path):
    rng = np.random.default_rng(31)
    samples = []
    for i in range(7):
        # One frontier (a success in even samples) plus, in all but the last, a dead end on the
        # bottom row, apart from it: decisions in six samples, of three kinds of outcome mix.
        sample = make_sample(rng, 12, 14, success=i % 2 == 0)
        if i < 6:
            dead = np.zeros((12, 14), bool)
            dead[11, 0:3] = True
            sample["mask_ps"] = sample["mask_ps"] | dead
            sample["mask_re"] = sample["mask_re"] | dead
            sample["label_re"] = np.where(dead, 3.0, sample["label_re"]).astype(np.float32)
            sample["goal_map"][0, dead] = -4.0
        samples.append(sample)
    data = write_dataset(tmp_path / "v.zarr", samples)
    model = FrontierUNet(TINY)
    found = {}
    for batch_size in (1, 3):
        frontiers = {}
        loader = DataLoader(FrontierDataset([data]), batch_size=batch_size,
                            collate_fn=lambda s: collate_samples(s, config=TINY))
        found[batch_size] = (validate(model, loader, frontiers=frontiers), frontiers)
    (one, per_one), (three, per_three) = found[1], found[3]
    np.testing.assert_array_equal(per_one["sample"], per_three["sample"])
    assert per_one["sample"].max() <= 6 and len(np.unique(per_one["sample"])) > 1
    for key in ("ps_top1", "ps_auc_within", "decisions"):
        assert one[key] == pytest.approx(three[key], nan_ok=True)
    # Independently: the top-1 from the per-frontier arrays, sample by sample.
    wins = [per_one["ps_label"][per_one["sample"] == s][np.argmax(per_one["ps"][per_one["sample"] == s])]
            for s in np.unique(per_one["sample"])
            if 0 < per_one["ps_label"][per_one["sample"] == s].sum() < (per_one["sample"] == s).sum()]
    assert one["decisions"] == len(wins) > 0
    assert one["ps_top1"] == pytest.approx(np.mean(wins))


def test_rank_loss_is_minus_log_the_softmax_mass_on_the_cells_that_lead_to_the_goal():
    from navkit.training import rank_loss

    logits = torch.tensor([[[2.0, -1.0], [0.5, 9.0]],  # sample 0: d is not a frontier cell
                           [[1.0, 3.0], [0.0, 0.0]],  # sample 1: successes only, left out
                           [[0.0, 1.0], [2.0, 4.0]]])  # sample 2: two successes of four
    mask = torch.tensor([[[True, True], [True, False]], [[True, True], [False, False]],
                         [[True, True], [True, True]]])
    ps = torch.tensor([[[1.0, 0.0], [0.0, 1.0]], [[1.0, 1.0], [0.0, 0.0]], [[0.0, 1.0], [0.0, 1.0]]])
    # By hand: log(sum exp over frontier cells) - log(sum exp over the successful ones).
    first = np.log(np.exp(2.0) + np.exp(-1.0) + np.exp(0.5)) - 2.0
    third = np.log(np.exp(0.0) + np.exp(1.0) + np.exp(2.0) + np.exp(4.0)) - np.log(np.exp(1.0) + np.exp(4.0))
    assert float(rank_loss(logits, ps, mask)) == pytest.approx((first + third) / 2, rel=1e-6)
    # Raising a success's logit lowers it, raising a failure's raises it.
    up = logits.clone()
    up[0, 0, 0] += 1.0
    assert float(rank_loss(up, ps, mask)) < float(rank_loss(logits, ps, mask))
    up = logits.clone()
    up[0, 1, 0] += 1.0
    assert float(rank_loss(up, ps, mask)) > float(rank_loss(logits, ps, mask))
    # No sample of both outcomes: 0, with a gradient of zeros.
    only = logits[1:2].clone().requires_grad_(True)
    value = rank_loss(only, ps[1:2], mask[1:2])
    value.backward()
    assert float(value.detach()) == 0.0 and torch.count_nonzero(only.grad) == 0


def test_masked_loss_adds_the_weighted_rank_term():
    output = torch.randn(2, 3, 4, 5, generator=torch.Generator().manual_seed(0))
    masks = torch.zeros(2, 3, 4, 5, dtype=torch.bool)
    masks[:, 0, 1:3, 1:4] = True
    targets = torch.zeros(2, 3, 4, 5)
    targets[:, 0, 1, 1:4] = 1.0
    masks[:, 1] = masks[:, 0] & (targets[:, 0] > 0)
    masks[:, 2] = masks[:, 0] & ~masks[:, 1]
    targets[:, 1], targets[:, 2] = 4.0 * masks[:, 1], 2.0 * masks[:, 2]
    plain, parts = masked_loss(output, targets, masks, distance_scale=10.0)
    ranked, ranked_parts = masked_loss(output, targets, masks, distance_scale=10.0, rank_weight=0.5)
    from navkit.training import rank_loss

    assert parts["rank"] == 0.0
    assert ranked_parts["rank"] == pytest.approx(float(rank_loss(output[:, 0], targets[:, 0], masks[:, 0])))
    assert float(ranked - plain) == pytest.approx(0.5 * ranked_parts["rank"], rel=1e-5)


def test_training_records_the_rank_weight_and_a_resumed_run_keeps_it(tmp_path):
    data = tiny_dataset(tmp_path / "d.zarr", 6, seed=41)
    out = tmp_path / "m.pt"
    metrics = train([data], out=out, epochs=1, batch_size=3, config=TINY, progress=False, rank_weight=0.5)
    assert "train_rank" in metrics["history"][0]
    resumed = train([data], out=out, epochs=2, batch_size=3, config=TINY, progress=False, resume=True)
    _, info = load_checkpoint(out, device="cpu")
    assert info["training"]["rank_weight"] == 0.5 and "train_rank" in resumed["history"][1]
    plain = train([data], out=tmp_path / "p.pt", epochs=1, batch_size=3, config=TINY, progress=False)
    assert "train_rank" not in plain["history"][0]


# --------------------------------------------------------------------------- windows cut as read


def _far_frontier_samples(rng, rows=70, cols=95):
    """Maps several windows wide, whose frontier cells sit off-centre (so that each symmetry
    moves the window to another part of the map), and one sample with no frontier cell."""
    samples = []
    for top, left in ((3, 5), (40, 60), (20, 71)):
        sample = make_sample(rng, rows, cols, True)
        sample = {k: np.zeros_like(v) if k.startswith(("mask", "label", "goal")) else v for k, v in sample.items()}
        mask = np.zeros((rows, cols), bool)
        mask[top:top + 6, left] = True
        mask[top + 5, left:left + 9] = True
        success = mask & (np.arange(cols)[None, :] % 2 == 0)
        sample.update(mask_ps=mask, mask_rs=success, mask_re=mask & ~success,
                      label_ps=success.astype(np.float32), label_rs=np.where(success, 4.5, 0).astype(np.float32),
                      label_re=np.where(mask & ~success, 2.25, 0).astype(np.float32))
        sample["goal_map"] = np.where(mask, rng.uniform(-3, 3, (2, rows, cols)), 0).astype(np.float32)
        samples.append(sample)
    empty = make_sample(rng, rows, cols, False)
    samples.append({k: np.zeros_like(v) if k.startswith(("mask", "label", "goal")) else v for k, v in empty.items()})
    return samples


@pytest.mark.parametrize("schema", [2, 1])
def test_windows_cut_as_read_equal_the_whole_sample_turned_and_cut(tmp_path, schema):
    """frontier_sample builds only the window and turns it: the same arrays, to the bit, as
    turning the whole sample and then cutting it, for every symmetry, through a Subset; the
    window is a proper part of the map, and cutting it again changes nothing."""
    from navkit.training import crop_to_frontiers, dihedral, frontier_sample, symmetric_window

    samples = _far_frontier_samples(np.random.default_rng(21))
    path = write_dataset(tmp_path / "w.zarr", samples, schema=schema)
    dataset = torch.utils.data.Subset(FrontierDataset([path]), [3, 1, 0, 2])
    for item in range(4):
        for k in range(8):
            want = crop_to_frontiers(dihedral(dataset[item], k), TINY)
            got = frontier_sample(dataset, item, TINY, k)
            assert set(got) == set(want)
            for name in want:
                assert got[name].dtype == want[name].dtype, name
                np.testing.assert_array_equal(got[name], want[name], err_msg=f"{name}, item {item}, symmetry {k}")
            assert got["occupancy"].size < samples[0]["occupancy"].size  # the window is a part of the map
            again = crop_to_frontiers(got, TINY)
            assert all(np.array_equal(again[name], got[name]) for name in got)
    # The window in the sample's frame, worked out by hand for the transpose: the transposed
    # map is 95 x 70 and sample 0's cells rows 5..13, cols 3..8 there; a margin of 20 cells and
    # the stride of 4 give rows 0..36 and cols 0..32 in that frame, so cols 0..36, rows 0..32.
    cells = np.argwhere(samples[0]["mask_ps"])
    assert symmetric_window(cells, (70, 95), 4, TINY) == (slice(0, 32), slice(0, 36))


def test_loaders_give_the_batches_of_the_whole_sample_path(tmp_path):
    """data_loader reads through FrontierWindows: its batches equal collating the whole,
    turned samples (AugmentedDataset's symmetries for the epoch)."""
    from navkit.training import AugmentedDataset, data_loader

    samples = _far_frontier_samples(np.random.default_rng(22))
    dataset = FrontierDataset([write_dataset(tmp_path / "w.zarr", samples)])
    augmented = AugmentedDataset(dataset, seed=3)
    augmented.epoch = 2
    for view in (dataset, augmented):
        got = list(data_loader(view, batch_size=2, workers=0, config=TINY, shuffle=False))
        want = [collate_samples([view[i] for i in range(j, min(j + 2, len(view)))], config=TINY)
                for j in range(0, len(view), 2)]
        assert len(got) == len(want) == 2
        for a, b in zip(got, want):
            assert set(a) == set(b)
            for name in a:
                np.testing.assert_array_equal(np.asarray(a[name]), np.asarray(b[name]), err_msg=name)


def test_a_run_in_a_project_moved_whole_resumes_and_still_knows_its_data(tmp_path, monkeypatch):
    from navkit.stages.validate import trained_on

    first = tmp_path / "p1"
    tiny_dataset(first / "data" / "d.zarr", 6, seed=2)
    tiny_dataset(first / "data" / "v.zarr", 4, seed=3)
    monkeypatch.chdir(first)
    options = dict(batch_size=2, config=TINY, progress=False, augment=False)
    train(["data/d.zarr"], val=["data/v.zarr"], out=Path("models/m.pt"), epochs=1, **options)
    monkeypatch.chdir(tmp_path)
    first.rename(tmp_path / "p2")
    monkeypatch.chdir(tmp_path / "p2")
    train(["data/d.zarr"], val=["data/v.zarr"], out=Path("models/m.pt"), epochs=2, resume=True, **options)
    info = load_checkpoint(tmp_path / "p2" / "models" / "m.pt", device="cpu")[1]
    assert info["epoch"] == 2 and info["datasets"] == [str(tmp_path / "p2" / "data" / "d.zarr")]
    assert info["training"]["datasets_relative"] == ["../data/d.zarr"]
    tmp_path.joinpath("p2").rename(tmp_path / "p3")
    monkeypatch.chdir(tmp_path / "p3")
    assert trained_on(info, ["data/d.zarr", "data/v.zarr"], base=Path("models")) == ["data/d.zarr"]


def test_a_diverging_run_stops_at_the_first_non_finite_loss_and_saves_nothing(tmp_path):
    """At a learning rate of 1e30 the first step sends the weights past float32's range, and the
    next loss is NaN: training stops there, with what to do, instead of saving NaN weights."""
    data = tiny_dataset(tmp_path / "t.zarr", 6, seed=1)
    out = tmp_path / "m.pt"
    with pytest.raises(NavkitError, match=r"loss became nan in epoch 1 .*nothing was saved.*lower --lr"):
        train([data], out=out, val=[data], epochs=2, batch_size=2, lr=1e30, config=TINY, progress=False,
              augment=False)
    assert not out.exists()


def test_a_run_diverging_on_its_last_step_saves_nothing(tmp_path):
    """Two samples, batch 2: the epoch's one step sends the weights to about 1e30, finite, yet
    the network's outputs overflow and the validation loss is NaN: refused, not saved."""
    data = tiny_dataset(tmp_path / "t.zarr", 2, seed=1)
    with pytest.raises(NavkitError, match=r"validation loss after epoch 1 is nan .*nothing was saved.*lower --lr"):
        train([data], out=tmp_path / "m.pt", val=[data], epochs=1, batch_size=2, lr=1e30, config=TINY,
              progress=False, augment=False)
    assert not (tmp_path / "m.pt").exists()


def test_a_checkpoint_with_a_nan_weight_is_refused_where_it_is_loaded(tmp_path, capsys):
    from navkit.cli.main import main

    data = tiny_dataset(tmp_path / "t.zarr", 6, seed=1)
    good = tmp_path / "good.pt"
    train([data], out=good, val=[data], epochs=1, batch_size=2, config=TINY, progress=False, augment=False)
    payload = torch.load(good, map_location="cpu", weights_only=False)
    name = next(key for key, value in payload["state_dict"].items() if value.is_floating_point())
    weights = payload["state_dict"][name].clone()
    weights[(0,) * weights.dim()] = float("nan")
    payload["state_dict"][name] = weights
    bad = tmp_path / "bad.pt"
    torch.save(payload, bad)
    load_checkpoint(good, device="cpu")
    with pytest.raises(NavkitError, match=rf"bad.pt holds weights that are not finite .*1 tensors such as {name}"):
        load_checkpoint(bad, device="cpu")
    assert main(["validate", str(data), "--model", str(bad)]) != 0
    assert "not finite" in capsys.readouterr().err


def test_an_interrupted_runs_checkpoint_is_flagged_where_it_is_used(tmp_path, capsys):
    """Killed after its first of four epochs, train leaves that epoch's checkpoint (whole, not
    calibrated): inspect says it is unfinished and every stage taking a model warns of it."""
    import json

    from navkit.cli.main import main

    data = tiny_dataset(tmp_path / "t.zarr", 6, seed=1)
    done = tmp_path / "done.pt"
    train([data], out=done, val=[data], epochs=1, batch_size=2, config=TINY, progress=False, augment=False)
    payload = torch.load(done, map_location="cpu", weights_only=False)
    payload["training"]["epochs"] = 4  # what an interrupt after epoch 1 of 4 leaves on disk: no calibration yet
    payload["metrics"].pop("calibration")
    payload["calibration"] = None
    stopped = tmp_path / "stopped.pt"
    torch.save(payload, stopped)
    assert main(["inspect", str(stopped), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["hint"].startswith("unfinished (epoch 1 of 4, its P_S not calibrated)")
    assert main(["inspect", str(done), "--json"]) == 0
    assert "hint" not in json.loads(capsys.readouterr().out)
    assert main(["validate", str(data), "--model", str(done), "--model", str(stopped), "--json"]) == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if "unfinished" in line]
    assert warned == [f"navkit: warning: --model {stopped} is an unfinished training run (epoch 1 of 4, its P_S not "
                      "calibrated); to finish it, rerun its navkit train command with --resume"]
    # Calibrated since (navkit calibrate), it is meant for use: no warning; a fine-tune resumes in place of --init.
    assert main(["calibrate", str(stopped), str(data), "-o", str(tmp_path / "cal.pt")]) == 0
    capsys.readouterr()
    assert main(["inspect", str(tmp_path / "cal.pt"), "--json"]) == 0
    assert "hint" not in json.loads(capsys.readouterr().out)
    payload["training"]["init"] = {"path": str(done), "sha256": "0" * 64}
    torch.save(payload, tmp_path / "tuning.pt")
    assert main(["inspect", str(tmp_path / "tuning.pt"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["hint"].endswith("with --resume in place of --init")
