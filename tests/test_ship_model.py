"""pipelines/ship_model.py: a hand-made model shipped with its recipe, its data, the data's
licence and the lineage of the models it was fine-tuned from."""

import hashlib
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch

from navkit.artifacts import write_artifact

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def ship_model():
    spec = importlib.util.spec_from_file_location("ship_model", ROOT / "pipelines" / "ship_model.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _dataset(path, scene, samples, trials, planner="optimistic"):
    with write_artifact(path, "dataset", params={"planner": planner}) as artifact:
        artifact.create_array("step", np.zeros(samples, np.int32))
        artifact.set_attrs(num_samples=samples, trials_done=trials, scene=scene)
    return str(path)


def _checkpoint(path, **payload):
    torch.save({"config": {"depth": 1}, "state_dict": {"w": torch.zeros(2)}, **payload}, path)
    return {"path": str(path), "sha256": hashlib.sha256(Path(path).read_bytes()).hexdigest()}


def test_a_twice_fine_tuned_model_ships_with_its_lineage_and_licence(ship_model, tmp_path):
    shipped = _checkpoint(tmp_path / "base.pt", provenance={"pipeline_config": "paper", "training_samples": 99})
    first = _checkpoint(tmp_path / "ft1.pt", training={"init": shipped},
                        datasets=[_dataset(tmp_path / "a.zarr", "a", 5, 2), _dataset(tmp_path / "b.zarr", "b", 7, 3)])
    _checkpoint(tmp_path / "ft2.pt", training={"init": first},
                datasets=[_dataset(tmp_path / "a2.zarr", "a", 4, 1), _dataset(tmp_path / "c.zarr", "c", 6, 2, "lsp")])
    licence = tmp_path / "LICENCE"
    licence.write_text("MIT License\nCopyright (c) the plans' authors\n")
    target = tmp_path / "shipped.pt"
    ship_model.main(["--checkpoint", str(tmp_path / "ft2.pt"), "--recipe", "two epochs by hand",
                     "--data-licence", str(licence), "--to", str(target)])
    payload = torch.load(target, weights_only=True)
    assert torch.equal(payload["state_dict"]["w"], torch.zeros(2))
    provenance = payload["provenance"]
    assert provenance["recipe"] == "two epochs by hand"
    assert provenance["data_licence"] == licence.read_text()
    assert (provenance["training_scenes"], provenance["training_trials"], provenance["training_samples"]) == (2, 3, 10)
    assert provenance["training_samples_by_planner"] == {"optimistic": 4, "lsp": 6}
    parent = provenance["fine_tuned_from"]
    assert parent["sha256"] == first["sha256"]
    assert (parent["training_scenes"], parent["training_trials"], parent["training_samples"]) == (2, 5, 12)
    assert parent["fine_tuned_from"] == {"sha256": shipped["sha256"],
                                         "provenance": {"pipeline_config": "paper", "training_samples": 99}}
    assert len(provenance["git_commit"]) == 40 and provenance["shipped_at"]


def test_shipping_refuses_when_the_model_it_came_from_changed(ship_model, tmp_path):
    base = _checkpoint(tmp_path / "base.pt")
    _checkpoint(tmp_path / "ft.pt", training={"init": base}, datasets=[_dataset(tmp_path / "a.zarr", "a", 1, 1)])
    _checkpoint(tmp_path / "base.pt", provenance={"changed": True})
    with pytest.raises(SystemExit, match="is not there as it was"):
        ship_model.main(["--checkpoint", str(tmp_path / "ft.pt"), "--recipe", "r", "--to", str(tmp_path / "s.pt")])
    assert not (tmp_path / "s.pt").exists()


def test_a_model_whose_base_has_moved_ships_with_base_where_it_lies_now(ship_model, tmp_path):
    """The shipped model it was fine-tuned from was replaced in the package and kept under
    another name: --base finds it there, by its sha256, and nothing else will do."""
    base = _checkpoint(tmp_path / "model.pt", provenance={"pipeline_config": "paper"})
    _checkpoint(tmp_path / "ft.pt", training={"init": base}, datasets=[_dataset(tmp_path / "a.zarr", "a", 3, 1)])
    (tmp_path / "model.pt").rename(tmp_path / "model-old.pt")
    _checkpoint(tmp_path / "model.pt", provenance={"pipeline_config": "a newer model"})
    args = ["--checkpoint", str(tmp_path / "ft.pt"), "--recipe", "r", "--to", str(tmp_path / "s.pt")]
    with pytest.raises(SystemExit, match="pass --base where it lies now"):
        ship_model.main(args)
    with pytest.raises(SystemExit, match="is not the file it was fine-tuned from"):
        ship_model.main([*args, "--base", str(tmp_path / "model.pt")])
    assert not (tmp_path / "s.pt").exists()
    ship_model.main([*args, "--base", str(tmp_path / "model-old.pt")])
    provenance = torch.load(tmp_path / "s.pt", weights_only=True)["provenance"]
    assert provenance["fine_tuned_from"] == {"sha256": base["sha256"], "provenance": {"pipeline_config": "paper"}}
    # A model that was not fine-tuned has no base to name.
    _checkpoint(tmp_path / "scratch.pt", datasets=[_dataset(tmp_path / "b.zarr", "b", 2, 1)])
    with pytest.raises(SystemExit, match="was not fine-tuned"):
        ship_model.main(["--checkpoint", str(tmp_path / "scratch.pt"), "--recipe", "r", "--to", str(tmp_path / "t.pt"),
                         "--base", str(tmp_path / "model-old.pt")])
