import json

import pytest

from navkit.model import FrontierUNet, ModelConfig, save_checkpoint
from navkit.report import write_report


def _summary(path, planner, map_kind, spl):
    path.parent.mkdir(parents=True, exist_ok=True)
    metric = {"mean": spl, "ci_low": spl - 1.0, "ci_high": spl + 1.0}
    path.write_text(json.dumps({"planner": planner, "map": map_kind, "num_valid": 20, "num_invalid": 0,
                                "success": {"mean": 100.0, "ci_low": 100.0, "ci_high": 100.0}, "spl": metric,
                                "softspl": metric}))
    return path


@pytest.mark.parametrize("symmetries", [1, 8])
def test_report_orders_rows_and_says_how_the_model_predicts(tmp_path, symmetries):
    model = FrontierUNet(ModelConfig(base_channels=4, depth=1, downsample=2))
    model.symmetries = symmetries
    checkpoint = save_checkpoint(tmp_path / "model.pt", model, metrics={"train_samples": 123}, epoch=2)
    paths = [_summary(tmp_path / "lsp" / "summary.json", "lsp", "built", 80.0),
             _summary(tmp_path / "opt" / "summary.json", "optimistic", "built", 90.0)]
    rows = write_report(paths, tmp_path / "out", model=checkpoint)
    assert [row["name"] for row in rows] == ["Optimistic", "LSP-UNet"]
    assert rows[1]["spl"] == 80.0 and rows[1]["spl_ci"] == [79.0, 81.0]
    table = (tmp_path / "out" / "table1.md").read_text()
    assert "| LSP-UNet | built | 20 | 100.0 [100.0, 100.0] | 80.0 [79.0, 81.0] |" in table
    assert "trained on 123 samples for 2 epochs" in table
    assert ("averaged over 8 grid symmetries" in table) == (symmetries == 8)
    assert json.loads((tmp_path / "out" / "table1.json").read_text()) == rows
