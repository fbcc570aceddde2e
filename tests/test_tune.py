"""Planner settings carried by a model (navkit tune): the checkpoint, eval's defaults, the tune
stage's grid, choice and resume, and the stages that drop the settings."""

import math
import os
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch
from click.testing import CliRunner

from conftest import FACING_MINUS_X, FACING_PLUS_X, ROOM_CENTRES, pointnav_episode
from navkit.artifacts import read_json, write_json
from navkit.errors import NavkitError
from navkit.model import FrontierUNet, ModelConfig, checkpoint_info, load_checkpoint, save_checkpoint
from navkit.stages.eval import NO_SETTING, format_summary, read_rows, run_eval
from navkit.stages.report import robustness_suffix, table_rows
from navkit.stages.tune import _folder, candidates, choose, describe, tune_checkpoint


@pytest.fixture(scope="module")
def setup(small_scene, tmp_path_factory):
    """The small hand-made scene, two episodes through its door, and a tiny untrained model."""
    root = tmp_path_factory.mktemp("tune")
    episodes = root / "episodes.json"
    write_json(episodes, {"episodes": [pointnav_episode("0", ROOM_CENTRES["B"], ROOM_CENTRES["A"], FACING_MINUS_X),
                                       pointnav_episode("1", ROOM_CENTRES["A"], ROOM_CENTRES["B"], FACING_PLUS_X)]})
    torch.manual_seed(0)
    model = save_checkpoint(root / "model.pt", FrontierUNet(ModelConfig(base_channels=4, depth=2)))
    return {"scenes_dir": str(small_scene.parent), "episodes": str(episodes), "model": model, "root": root}


def _with_settings(path, out, settings):
    payload = torch.load(path, map_location="cpu", weights_only=True)
    payload["planner"] = settings
    torch.save(payload, out)
    return out


def test_candidates_are_the_grid_product_in_its_order():
    grid = {"max_re": ("none", 20), "ps_bias": (3, 2, 3)}  # a repeated value is tried once
    got = candidates(grid)
    assert [(c["max_re"], c["ps_bias"]) for c in got] == [("none", 3.0), ("none", 2.0), (20.0, 3.0), (20.0, 2.0)]
    assert all(c["max_detour"] == NO_SETTING and c["fallback_after"] == NO_SETTING for c in got)
    assert all(c["replan_every"] == NO_SETTING for c in got)
    # Candidate folders name a setting added after the first four only when it is set, so a
    # tune run before it existed resumes.
    assert _folder(got[0]) == "ps_bias-3.0_max_re-none_max_detour-none_fallback_after-none"
    assert _folder({**got[0], "replan_every": 2.0}).endswith("_fallback_after-none_replan_every-2.0")
    assert describe({"ps_bias": 3.0, "max_re": 20.0, "max_detour": NO_SETTING}) == "P_S logit +3, R_E capped at 20 m"
    with pytest.raises(NavkitError, match="not a planner setting"):
        candidates({"temperature": (1,)})
    with pytest.raises(NavkitError, match="no values"):
        candidates({"ps_bias": ()})


def test_choose_takes_the_highest_spl_and_the_first_of_equals():
    assert choose([{"spl": 70.0}, {"spl": 71.5}, {"spl": 69.0}]) == 1
    assert choose([{"spl": 70.0}, {"spl": 70.0}]) == 0


def test_a_checkpoint_keeps_its_planner_settings_and_refuses_bad_ones(setup, tmp_path):
    model, _ = load_checkpoint(setup["model"], device="cpu")
    assert model.planner_settings == {} and model.planner_tuning is None
    model.planner_settings = {"ps_bias": -1.5, "max_re": 20}
    model.planner_tuning = {"criterion": "mean SPL"}
    path = save_checkpoint(tmp_path / "tuned.pt", model)
    again, _ = load_checkpoint(path, device="cpu")
    assert again.planner_settings == {"ps_bias": -1.5, "max_re": 20.0}
    assert checkpoint_info(path)["planner"] == {"ps_bias": -1.5, "max_re": 20.0}
    assert checkpoint_info(path)["planner_tuning"] == {"criterion": "mean SPL"}
    for bad, message in (({"ps_bias": math.nan}, "finite"), ({"temperature": 1.0}, "not a planner setting"),
                         ({"fallback_after": 0.5}, "at least 1"), ({"max_re": "20"}, "finite number"),
                         ({"replan_every": 1.5}, "whole number of steps"), ({"replan_every": 0.0}, "at least 1")):
        with pytest.raises(NavkitError, match=message):
            load_checkpoint(_with_settings(setup["model"], tmp_path / "bad.pt", bad), device="cpu")


def test_eval_takes_the_models_settings_unless_told_otherwise(setup, tmp_path):
    import navkit.stages.eval as stage

    tuned = _with_settings(setup["model"], tmp_path / "tuned.pt", {"ps_bias": 3.0, "max_re": 20.0})
    common = dict(scenes_dir=setup["scenes_dir"], episodes=setup["episodes"], model=tuned, max_steps=60,
                  progress=False)
    summary = run_eval("lsp", output=tmp_path / "a", **common)
    planner = stage._WORKER["planner"]  # one worker: the planner ran in this process
    assert (planner.ps_bias, planner.max_re, planner.max_detour) == (3.0, 20.0, None)
    assert summary["ps_bias"] == 3.0 and summary["max_re"] == 20.0 and summary["from_model"] == ["max_re", "ps_bias"]
    assert robustness_suffix(summary) == ""  # part of the model, so the row is plain "LSP-UNet"
    assert table_rows([summary])[0]["name"] == "LSP-UNet" and table_rows([summary])[0]["ps_bias"] == 3.0
    assert "the model's tuned settings (navkit tune): R_E capped at 20 m, P_S logit +3" in format_summary(summary)
    # Given values win; "none" runs without the model's one.
    summary = run_eval("lsp", output=tmp_path / "b", ps_bias=1.0, max_re=NO_SETTING, **common)
    planner = stage._WORKER["planner"]
    assert (planner.ps_bias, planner.max_re) == (1.0, None)
    assert summary["ps_bias"] == 1.0 and "max_re" not in summary and "from_model" not in summary
    assert robustness_suffix(summary) == ", P_S logit +1"
    # A run given the tuned values by hand is the same run: it resumes the one that took them.
    rows = read_rows(tmp_path / "a" / "episodes.jsonl")
    run_eval("lsp", output=tmp_path / "a", ps_bias=3.0, max_re=20.0, **common)
    assert read_rows(tmp_path / "a" / "episodes.jsonl") == rows
    # lsp-truth's estimates are not the model's: it takes none of the model's settings.
    summary = run_eval("lsp-truth", output=tmp_path / "c", truth=("rs",), **common)
    assert "ps_bias" not in summary and stage._WORKER["planner"].ps_bias is None
    with pytest.raises(NavkitError, match="a number or 'none'"):
        run_eval("lsp", output=tmp_path / "d", max_re="off", **common)
    with pytest.raises(NavkitError, match="must be a finite number"):
        run_eval("lsp", output=tmp_path / "d", max_re=float("nan"), **common)
    assert not (tmp_path / "d").exists()
    # From the command line: --max-re none against the tuned model runs without the cap.
    from navkit.cli.main import cli

    result = CliRunner().invoke(cli, ["eval", "--planner", "lsp", "--model", str(tuned), "--max-re", "none",
                                      "--max-steps", "60", "--scenes-dir", setup["scenes_dir"], "--episodes",
                                      setup["episodes"], "-o", str(tmp_path / "e")])
    assert result.exit_code == 0, result.output
    summary = read_json(tmp_path / "e" / "summary.json")
    assert summary["from_model"] == ["ps_bias"] and "max_re" not in summary and "tuned_map" not in summary
    assert "the model's tuned settings (navkit tune): P_S logit +3" in result.output
    # A model that says how it was tuned: the printed summary says with which map.
    payload = torch.load(tuned, map_location="cpu", weights_only=True)
    payload["planner_tuning"] = {"map": "oracle", "candidates": []}
    torch.save(payload, tmp_path / "tuned-oracle.pt")
    summary = run_eval("lsp", output=tmp_path / "f", **{**common, "model": tmp_path / "tuned-oracle.pt"})
    assert summary["tuned_map"] == "oracle" and summary["map"] == "built"
    assert "the model's tuned settings (navkit tune, oracle map): R_E capped at 20 m, P_S logit +3" in \
        format_summary(summary)


@pytest.mark.parametrize("spl_of_bias", [{"none": 70.0, 3.0: 85.0, 2.0: 60.0}, {"none": 90.0, 3.0: 85.0, 2.0: 60.0}])
def test_tune_writes_the_candidate_with_the_highest_spl_into_the_checkpoint(setup, tmp_path, monkeypatch, spl_of_bias):
    # Given SPLs per candidate (the small scene's episodes score every setting alike): the
    # checkpoint's planner settings are those of the candidate that scored highest.
    def fake_eval(planner, *, output, ps_bias, **_):
        spl = spl_of_bias[ps_bias]
        return {"num_valid": 2, "success": {"mean": 100.0}, "spl": {"mean": spl, "ci_low": spl - 1, "ci_high": spl + 1}}

    monkeypatch.setattr("navkit.stages.tune.run_eval", fake_eval)
    out = tmp_path / "tuned.pt"
    record = tune_checkpoint(setup["model"], scenes_dir=setup["scenes_dir"], episodes=setup["episodes"], output=out,
                             grid={"ps_bias": ("none", 3.0, 2.0)}, progress=False)
    want = {} if spl_of_bias["none"] == 90.0 else {"ps_bias": 3.0}
    assert [row["spl"] for row in record["candidates"]] == list(spl_of_bias.values())
    assert record["chosen"] == want and record["chosen_spl"] == max(spl_of_bias.values())
    assert load_checkpoint(out, device="cpu")[0].planner_settings == want


def test_tune_runs_its_candidates_at_the_turn_angle_given_and_records_it(setup, tmp_path, monkeypatch):
    from navkit.cli.main import cli

    seen = []

    def fake_eval(planner, *, output, turn_angle, **_):
        seen.append(turn_angle)
        return {"num_valid": 2, "success": {"mean": 100.0}, "spl": {"mean": 90.0, "ci_low": 89.0, "ci_high": 91.0}}

    monkeypatch.setattr("navkit.stages.tune.run_eval", fake_eval)
    base = ["tune", str(setup["model"]), "--scenes-dir", setup["scenes_dir"], "--episodes", setup["episodes"],
            "--ps-bias", "none,2"]
    result = CliRunner().invoke(cli, base + ["--turn-angle", "10", "-o", str(tmp_path / "ten.pt")])
    assert result.exit_code == 0, result.output
    assert seen == [10.0, 10.0]  # every candidate's run turns 10 degrees, as eval --turn-angle 10
    assert load_checkpoint(tmp_path / "ten.pt", device="cpu")[0].planner_tuning["turn_angle"] == 10.0
    shown = CliRunner().invoke(cli, ["inspect", str(tmp_path / "ten.pt")])
    assert "turn_angle: 10" in shown.output
    # The default, 30 as eval's, is not named: a record of before the option reads the same.
    seen.clear()
    result = CliRunner().invoke(cli, base + ["-o", str(tmp_path / "thirty.pt")])
    assert result.exit_code == 0 and seen == [30.0, 30.0]
    assert "turn_angle" not in load_checkpoint(tmp_path / "thirty.pt", device="cpu")[0].planner_tuning
    result = CliRunner().invoke(cli, base + ["--turn-angle", "0", "-o", str(tmp_path / "zero.pt")])
    assert result.exit_code == 2 and "--turn-angle" in result.output and not (tmp_path / "zero.pt").exists()


def test_tune_runs_each_candidate_chooses_by_spl_and_resumes(setup, tmp_path, monkeypatch):
    out = tmp_path / "tuned.pt"
    grid = {"ps_bias": ("none", 3.0), "max_re": (20.0,)}
    record = tune_checkpoint(setup["model"], scenes_dir=setup["scenes_dir"], episodes=setup["episodes"], output=out,
                             grid=grid, max_steps=60, progress=False)
    assert [row["settings"] for row in record["candidates"]] == [{"max_re": 20.0}, {"ps_bias": 3.0, "max_re": 20.0}]
    for row in record["candidates"]:  # each row is its own eval run, its SPL the mean of that run's episodes
        episodes = [r for r in read_rows(Path(row["run"]) / "episodes.jsonl") if r["valid"]]
        assert len(episodes) == row["episodes"] == 2
        assert row["spl"] == pytest.approx(100 * sum(r["spl"] for r in episodes) / 2)
        assert read_json(os.path.join(row["run"], "run.json"))["config"].get("max_re") == 20.0
    best = choose(record["candidates"])
    assert record["chosen"] == record["candidates"][best]["settings"] and record["map"] == "built"
    model, _ = load_checkpoint(out, device="cpu")
    assert model.planner_settings == record["chosen"] and model.planner_tuning["candidates"] == record["candidates"]
    assert model.planner_tuning["episodes"]["path"] == setup["episodes"]
    # The model's weights are the input's, untouched.
    source, _ = load_checkpoint(setup["model"], device="cpu")
    assert all(torch.equal(a, b) for a, b in zip(source.state_dict().values(), model.state_dict().values()))
    # A rerun into the same work folder resumes every candidate instead of running it again.
    stamps = [os.stat(os.path.join(row["run"], "episodes.jsonl")).st_mtime_ns for row in record["candidates"]]
    before = out.read_bytes()
    import datetime as real

    class Later(real.datetime):  # the rerun happens a day later
        @classmethod
        def now(cls, tz=None):
            return real.datetime.fromisoformat(record["tuned_at"]) + real.timedelta(days=1)

    monkeypatch.setattr("navkit.stages.tune.datetime", Later)
    again = tune_checkpoint(setup["model"], scenes_dir=setup["scenes_dir"], episodes=setup["episodes"], output=out,
                            grid=grid, work=out.with_suffix(".tune"), max_steps=60, progress=False, overwrite=True)
    assert again["candidates"] == record["candidates"]
    assert stamps == [os.stat(os.path.join(row["run"], "episodes.jsonl")).st_mtime_ns for row in record["candidates"]]
    # The same choice writes the same bytes (the earlier time stamp kept), so evals with it resume.
    assert again["tuned_at"] == record["tuned_at"] and out.read_bytes() == before
    with pytest.raises(NavkitError, match="already exists"):
        tune_checkpoint(setup["model"], scenes_dir=setup["scenes_dir"], episodes=setup["episodes"], output=out,
                        grid=grid, max_steps=60, progress=False)
    with pytest.raises(NavkitError, match="is the model itself"):
        tune_checkpoint(out, scenes_dir=setup["scenes_dir"], episodes=setup["episodes"], output=out,
                        grid=grid, max_steps=60, progress=False)
    # The candidates' runs go under --work: never into the scenes (or a folder holding the episodes).
    for work in (setup["scenes_dir"], Path(setup["episodes"]).parent):
        with pytest.raises(NavkitError, match="holds the input|is the input"):
            tune_checkpoint(setup["model"], scenes_dir=setup["scenes_dir"], episodes=setup["episodes"],
                            output=tmp_path / "other.pt", work=work, grid=grid, max_steps=60, progress=False)
    assert not (tmp_path / "other.pt").exists()


def test_tune_from_the_command_line_and_its_usage_errors(setup, tmp_path):
    from navkit.cli.main import cli

    out = tmp_path / "tuned.pt"
    base = ["tune", str(setup["model"]), "--scenes-dir", setup["scenes_dir"], "--episodes", setup["episodes"],
            "--max-steps", "60"]
    result = CliRunner().invoke(cli, base + ["--ps-bias", "none,2", "-o", str(out)])
    assert result.exit_code == 0, result.output
    record = load_checkpoint(out, device="cpu")[0].planner_tuning
    marked = [line for line in result.output.splitlines() if line.startswith("* ")]
    assert len(marked) == 1 and marked[0].split()[1] == ("none" if not record["chosen"] else "P_S")
    assert f"wrote {out}" in result.output
    shown = CliRunner().invoke(cli, ["inspect", str(out)])  # the table again, from the checkpoint
    assert shown.exit_code == 0 and "candidates (* chosen):" in shown.output
    assert [line.strip() for line in shown.output.splitlines() if line.strip().startswith("* ")] == \
        [line.strip() for line in marked]
    assert load_checkpoint(out, device="cpu")[0].planner_tuning["candidates"][1]["settings"] == {"ps_bias": 2.0}
    for option, value, message in (("--ps-bias", "2,x", "a number or 'none'"), ("--max-re", "-1", "at least 0"),
                                   ("--fallback-after", "0.5", "at least 1"), ("--ps-bias", ",", "comma-separated"), ("--ps-bias", "2,,", "comma-separated"),
                                   ("--max-re", "20,inf", "finite"), ("--ps-bias", "nan", "finite"),
                                   ("--replan-every", "2,2.5", "whole number"), ("--replan-every", "0", "at least 1")):
        result = CliRunner().invoke(cli, base + [option, value, "-o", str(tmp_path / "x.pt")])
        assert result.exit_code == 2 and option in result.output and message in result.output
        assert not (tmp_path / "x.pt").exists()
    result = CliRunner().invoke(cli, ["eval", "--planner", "lsp", "--model", str(out), "--max-re", "many",
                                      "--scenes-dir", setup["scenes_dir"], "--episodes", setup["episodes"],
                                      "-o", str(tmp_path / "e")])
    assert result.exit_code == 2 and "--max-re" in result.output and not (tmp_path / "e").exists()


def test_tune_refuses_a_bad_episodes_file_or_output_in_one_line_before_it_starts(setup, tmp_path, capsys):
    from conftest import cli_error

    base = ["tune", setup["model"], "--scenes-dir", setup["scenes_dir"], "--max-steps", "60"]
    line = cli_error(capsys, *base, "--episodes", setup["model"], "-o", tmp_path / "t.pt")
    assert "model.pt is a model checkpoint, not JSON" in line
    (tmp_path / "t.pt").write_bytes(b"x")
    assert "already exists" in cli_error(capsys, *base, "--episodes", setup["episodes"], "-o", tmp_path / "t.pt")
    assert not (tmp_path / "t.tune").exists()


def test_training_and_recalibrating_drop_the_settings(setup, tmp_path, monkeypatch):
    from navkit.stages.calibrate import calibrate_checkpoint
    from navkit.stages import train as train_stage

    tuned = _with_settings(setup["model"], tmp_path / "tuned.pt", {"ps_bias": 3.0})
    # Recalibrating: the report lists what was dropped. The calibration fit itself is tested elsewhere.
    monkeypatch.setattr("navkit.stages.calibrate.validation_dataset",
                        lambda val, **k: SimpleNamespace(paths=[Path(p) for p in val]))
    monkeypatch.setattr("navkit.stages.calibrate.data_loader", lambda *a, **k: None)
    monkeypatch.setattr("navkit.stages.calibrate.calibrate", lambda *a, **k: {"frontiers": 0, "nll_before": None})
    report = calibrate_checkpoint(tuned, ["val.zarr"], out=tmp_path / "cal.pt")
    assert report["dropped_planner_settings"] == {"ps_bias": 3.0}
    with pytest.raises(NavkitError, match=r"cal.json: a model checkpoint is written as \.pt"):
        calibrate_checkpoint(tuned, ["val.zarr"], out=tmp_path / "cal.json")
    assert load_checkpoint(tmp_path / "cal.pt", device="cpu")[0].planner_settings == {}
    # Fine-tuning from it: the model that starts the run has no settings.
    seen = {}

    class Stop(Exception):
        pass

    def dataset(*args, **kwargs):
        raise Stop

    monkeypatch.setattr(train_stage, "FrontierDataset", dataset)

    def spy_on(name, key):
        """Record the model ``train_stage.<name>`` loads, as ``seen[key]``."""
        original = getattr(train_stage, name)

        def spy(*args, **kwargs):
            result = original(*args, **kwargs)
            seen[key] = result[0]
            return result

        monkeypatch.setattr(train_stage, name, spy)

    spy_on("require_checkpoint", "model")
    with pytest.raises(Stop):
        train_stage.train(["train.zarr"], out=tmp_path / "fine.pt", init=tuned, epochs=1)
    assert seen["model"].planner_settings == {} and seen["model"].planner_tuning is None
    # Resuming it for more epochs (on its own data and settings): the same.
    began = load_checkpoint(tuned, device="cpu")[1]
    settings = {k: v for k, v in (began.get("training") or {}).items()
                if k in ("val", "batch_size", "lr", "lr_step", "lr_gamma", "seed")}
    spy_on("load_checkpoint", "resumed")
    with pytest.raises(Stop):
        train_stage.train(began.get("datasets") or ["train.zarr"], out=tuned, resume=True, epochs=2, **settings)
    assert seen["resumed"].planner_settings == {} and seen["resumed"].planner_tuning is None


def test_the_report_names_the_tuned_settings_once_or_per_row():
    from navkit.stages.report import markdown, tuned_note

    def summary(planner, map_kind, **bounds):
        entry = {"mean": 80.0, "ci_low": 70.0, "ci_high": 90.0}
        return {"planner": planner, "map": map_kind, "num_valid": 2, "num_invalid": 0, "success": entry,
                "spl": entry, "softspl": entry, **bounds}

    tuned = dict(ps_bias=3.0, max_detour=1.0, from_model=["max_detour", "ps_bias"])
    same = [summary("optimistic", "built"), summary("lsp", "built", **tuned), summary("lsp", "oracle", **tuned)]
    assert [row["name"] for row in table_rows(same)] == ["Optimistic", "LSP-UNet", "LSP-UNet*"]
    note = tuned_note(same)
    assert note == "LSP rows plan with their model's tuned settings (navkit tune): detour bound 1, P_S logit +3."
    assert note in markdown(table_rows(same), model_note=note)
    other = summary("lsp", "oracle", ps_bias=2.0, from_model=["ps_bias"])
    names = [row["name"] for row in table_rows([same[1], other])]
    assert names == ["LSP-UNet, tuned: detour bound 1, P_S logit +3", "LSP-UNet*, tuned: P_S logit +2"]
    assert tuned_note([summary("lsp", "built")]) == ""
    # An LSP row of an untuned model beside a tuned one: the note cannot speak for both rows.
    mixed = [summary("lsp", "built", name="A"), summary("lsp", "oracle", **tuned)]
    assert [row["name"] for row in table_rows(mixed)] == ["A", "LSP-UNet*, tuned: detour bound 1, P_S logit +3"]
    assert tuned_note(mixed) == ("Rows marked 'tuned' plan with their model's tuned settings (navkit tune), named "
                                 "in the row.")
    # A tuned row named by eval --name keeps its name, so the note names its settings; with no
    # row marked 'tuned', no sentence speaks of marked rows (the demo's shipped-model rows).
    named = [summary("lsp", "built"), summary("lsp", "built", name="LSP-UNet, shipped", **tuned),
             summary("lsp", "oracle", name="LSP-UNet*, shipped", **tuned)]
    assert [row["name"] for row in table_rows(named)] == ["LSP-UNet", "LSP-UNet, shipped", "LSP-UNet*, shipped"]
    assert tuned_note(named) == ("Rows 'LSP-UNet, shipped' and 'LSP-UNet*, shipped' plan with their model's tuned "
                                 "settings (navkit tune): detour bound 1, P_S logit +3.")
    both = [*named, summary("lsp", "oracle", ps_bias=2.0, from_model=["ps_bias"])]
    assert tuned_note(both) == ("Rows marked 'tuned' plan with their model's tuned settings (navkit tune), named in "
                                "the row. Rows 'LSP-UNet, shipped' and 'LSP-UNet*, shipped' plan with their model's "
                                "tuned settings (navkit tune): detour bound 1, P_S logit +3.")
    one = [summary("lsp", "built"), summary("lsp", "oracle", name="Mine", ps_bias=2.0, from_model=["ps_bias"])]
    assert tuned_note(one) == "Row 'Mine' plans with its model's tuned settings (navkit tune): P_S logit +2."


def test_tune_warns_when_every_candidate_scores_zero(setup, tmp_path):
    """Two steps reach no goal: every candidate's SPL is 0, and the record (kept in the
    checkpoint) says the choice means nothing. A checkpoint named for another format is refused
    before any run."""
    out = tmp_path / "tuned.pt"
    record = tune_checkpoint(setup["model"], scenes_dir=setup["scenes_dir"], episodes=setup["episodes"], output=out,
                             grid={"ps_bias": ("none", 3.0)}, max_steps=2, progress=False)
    assert [row["spl"] for row in record["candidates"]] == [0.0, 0.0]
    assert "every candidate scored SPL 0" in record["warning"]
    assert load_checkpoint(out, device="cpu")[0].planner_tuning["warning"] == record["warning"]
    good = tune_checkpoint(setup["model"], scenes_dir=setup["scenes_dir"], episodes=setup["episodes"],
                           output=tmp_path / "good.pt", grid={"ps_bias": ("none",)}, max_steps=60, progress=False)
    assert good["candidates"][0]["spl"] > 0 and "warning" not in good
    with pytest.raises(NavkitError, match=r"a model checkpoint is written as \.pt"):
        tune_checkpoint(setup["model"], scenes_dir=setup["scenes_dir"], episodes=setup["episodes"],
                        output=tmp_path / "other.tune", grid={"ps_bias": ("none",)}, max_steps=2, progress=False)
    assert not (tmp_path / "other.tune").exists()


def test_eval_warns_when_the_models_settings_were_tuned_at_another_turn_angle(setup, tmp_path, capsys):
    from conftest import run_main

    payload = torch.load(setup["model"], map_location="cpu", weights_only=True)
    payload["planner"] = {"ps_bias": 2.0}
    payload["planner_tuning"] = {"criterion": "mean SPL", "map": "built", "turn_angle": 10.0, "candidates": [],
                                 "chosen": {"ps_bias": 2.0}}
    tuned = tmp_path / "tuned10.pt"
    torch.save(payload, tuned)
    base = ["eval", "--planner", "lsp", "--model", tuned, "--scenes-dir", setup["scenes_dir"], "--episodes",
            setup["episodes"], "--limit", 1, "--max-steps", 30]
    code, _, err = run_main(capsys, *base, "-o", tmp_path / "at30")
    assert code == 0, err
    assert ("navkit: warning: the model's planner settings were tuned at 10 degree turns and this run turns 30; "
            "tune at this angle (navkit tune --turn-angle 30) or evaluate at that one") in err
    assert read_json(tmp_path / "at30" / "summary.json")["tuned_turn_angle"] == 10.0
    code, _, err = run_main(capsys, *base, "--turn-angle", 10, "-o", tmp_path / "at10")
    assert code == 0 and "tuned at" not in err, err
    assert "tuned_turn_angle" not in read_json(tmp_path / "at10" / "summary.json")
    # A record without the angle was tuned at 30: no warning at 30.
    del payload["planner_tuning"]["turn_angle"]
    torch.save(payload, tuned)
    code, _, err = run_main(capsys, *base, "-o", tmp_path / "old")
    assert code == 0 and "tuned at" not in err, err


def test_tune_says_which_episodes_were_invalid_and_records_them(setup, tmp_path):
    """An episode whose scene is missing counts in no candidate's mean: the command warns of it,
    as eval does, and planner_tuning keeps the lines; a clean episode file records none."""
    from navkit.cli.main import cli

    episodes = tmp_path / "episodes.json"
    good = read_json(setup["episodes"])["episodes"]
    write_json(episodes, {"episodes": good + [{**good[0], "episode_id": "9", "scene_id": "no_such_scene"}]})
    out = tmp_path / "tuned.pt"
    result = CliRunner().invoke(cli, ["tune", str(setup["model"]), "--scenes-dir", setup["scenes_dir"], "--episodes",
                                      str(episodes), "--max-steps", "60", "--ps-bias", "none,2", "-o", str(out)])
    assert result.exit_code == 0, result.output
    warned = [line for line in result.output.splitlines() if line.startswith("navkit: warning: 1 episode invalid")]
    assert len(warned) == 1 and "no_such_scene" in warned[0]
    record = load_checkpoint(out, device="cpu")[0].planner_tuning
    assert len(record["invalid"]) == 1 and "no_such_scene" in record["invalid"][0]
    assert [row["episodes"] for row in record["candidates"]] == [2, 2]
    assert "invalid" not in tune_checkpoint(setup["model"], scenes_dir=setup["scenes_dir"], episodes=setup["episodes"],
                                            output=tmp_path / "clean.pt", grid={"ps_bias": ("none",)}, max_steps=60,
                                            progress=False)
