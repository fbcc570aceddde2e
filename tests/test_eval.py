"""The eval stage on the small hand-made scene: outputs, resume, workers, invalid episodes."""

import json
import time
from pathlib import Path
from dataclasses import replace

import numpy as np
import pytest

from conftest import FACING_MINUS_X, FACING_PLUS_X, PNG_MAGIC, ROOM_CENTRES, pointnav_episode
from navkit.artifacts import read_json, write_json
from navkit.errors import NavkitError
from navkit.stages.eval import EvalConfig, evaluate_planner, format_summary, read_rows

A = ROOM_CENTRES["A"]
B = ROOM_CENTRES["B"]


def episodes():
    malformed = pointnav_episode("4", A, B, FACING_PLUS_X)
    del malformed["goals"]
    return [
        pointnav_episode("0", B, A, FACING_MINUS_X),  # straight through the door, 12 steps
        pointnav_episode("1", A, B, FACING_PLUS_X),
        pointnav_episode("2", A, B, FACING_PLUS_X, scene_id="no_such_scene"),
        pointnav_episode("3", [3.05, 0.0, 0.5], B, FACING_PLUS_X),  # starts inside the A-B wall
        malformed,
    ]


VALID = {"0", "1"}


@pytest.fixture(scope="module")
def config(small_scene, tmp_path_factory):
    path = tmp_path_factory.mktemp("episodes") / "episodes.json"
    write_json(path, {"episodes": episodes()})  # raw: write_episodes would refuse the malformed one
    return EvalConfig(planner="optimistic", scenes_dir=str(small_scene.parent), episodes=str(path), max_steps=60)


@pytest.fixture(scope="module")
def first_run(config, tmp_path_factory):
    out = tmp_path_factory.mktemp("results") / "run"
    summary = evaluate_planner(config, out, workers=1, progress=False)
    return out, summary


def strip(rows):
    """Rows without their timing, sorted, for comparing two runs."""
    return sorted(({k: v for k, v in r.items() if k != "wall_time_s"} for r in rows), key=lambda r: r["episode_id"])


def test_outputs(first_run, config):
    out, summary = first_run
    rows = read_rows(out / "episodes.jsonl")
    assert sorted(r["episode_id"] for r in rows) == ["0", "1", "2", "3", "4"]
    by_id = {r["episode_id"]: r for r in rows}
    for key in VALID:
        row = by_id[key]
        assert row["valid"] is True and row["success"] == 1.0 and row["end_reason"] == "stopped"
        for name in ("spl", "softspl", "steps", "path_length", "d0", "d_final", "collisions", "wall_time_s"):
            assert name in row
        assert row["d0"] == pytest.approx(3.1, abs=1e-3)  # straight through the door
    # 12 forward steps and STOP, after the initial scan: 9 left turns sweep the circle and leave
    # the agent facing 270 degrees round, 3 right turns face the door again.
    assert by_id["0"]["steps"] == 9 + 3 + 13
    assert by_id["0"]["path_length"] == pytest.approx(12 * 0.25)  # turns cost no path length, so
    assert by_id["0"]["spl"] == pytest.approx(1.0)  # d0 / max(d0, 3.0 m) = 1
    # The run's configuration is stored beside the results.
    run = read_json(out / "run.json")
    assert run["config"] == config.comparable() and run["num_episodes"] == 5  # the valid and the invalid
    # One PNG per valid episode, named scene__id.
    pngs = sorted(p.name for p in (out / "episodes").iterdir())
    assert pngs == ["small__0.png", "small__1.png"]
    for name in pngs:
        assert (out / "episodes" / name).read_bytes()[:8] == PNG_MAGIC
    on_disk = read_json(out / "summary.json")
    assert on_disk == json.loads(json.dumps(summary))
    assert summary["num_episodes"] == 5 and summary["num_valid"] == 2 and summary["num_invalid"] == 3
    assert summary["success"]["mean"] == pytest.approx(100.0)
    expected_spl = 100 * sum(by_id[k]["spl"] for k in VALID) / 2
    assert summary["spl"]["mean"] == pytest.approx(expected_spl)
    assert summary["planner"] == "optimistic" and summary["map"] == "built"
    assert "optimistic (built map): 2 valid episodes, 3 invalid" in format_summary(summary)


def test_invalid_episodes_are_recorded_with_a_reason(first_run):
    out, summary = first_run
    by_id = {r["episode_id"]: r for r in read_rows(out / "episodes.jsonl")}
    for key in ("2", "3", "4"):
        assert by_id[key]["valid"] is False
        assert "success" not in by_id[key]
    assert "no_such_scene" in by_id["2"]["invalid_reason"]
    assert "not navigable" in by_id["3"]["invalid_reason"]
    assert by_id["4"]["invalid_reason"] == "malformed episode: missing key 'goals'"
    assert {(i["episode_id"], i["reason"]) for i in summary["invalid"]} == \
        {(k, by_id[k]["invalid_reason"]) for k in ("2", "3", "4")}


def test_second_call_resumes_without_rerunning(first_run, config):
    out, summary = first_run
    before = (out / "episodes.jsonl").read_bytes()
    started = time.perf_counter()
    again = evaluate_planner(config, out, workers=1, progress=False)
    assert time.perf_counter() - started < 3.0  # a run of the two episodes takes longer than this
    assert (out / "episodes.jsonl").read_bytes() == before  # nothing appended, nothing rerun
    assert again == summary


def test_a_rerun_that_spells_its_paths_otherwise_resumes(first_run, config, tmp_path, monkeypatch):
    """--scenes-dir and --episodes given relative where the run had them absolute (or through
    a link) name the same folder and file: the run resumes, nothing rerun."""
    import os
    import shutil

    out = tmp_path / "run"
    shutil.copytree(first_run[0], out)
    before = (out / "episodes.jsonl").read_bytes()
    (tmp_path / "link").symlink_to(Path(config.scenes_dir), target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    respelled = replace(config, scenes_dir="link", episodes=os.path.relpath(config.episodes, tmp_path))
    evaluate_planner(respelled, out, workers=1, progress=False)
    assert (out / "episodes.jsonl").read_bytes() == before


def test_a_run_begun_in_one_directory_resumes_from_another(small_scene, tmp_path, monkeypatch):
    """run.json records absolute paths, so the same files spelled from another working
    directory are the same run: it resumes, nothing rerun (it was refused as another
    configuration when the record kept the first directory's relative spelling)."""
    import os

    from navkit.stages.eval import run_eval

    write_json(tmp_path / "eps.json", {"episodes": episodes()[:2]})
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path)
    common = dict(max_steps=60, progress=False, workers=1)
    run_eval("optimistic", scenes_dir=os.path.relpath(small_scene.parent), episodes="eps.json", output="run", **common)
    assert read_json(tmp_path / "run" / "run.json")["config"]["episodes"] == str(tmp_path / "eps.json")
    before = (tmp_path / "run" / "episodes.jsonl").read_bytes()
    monkeypatch.chdir(tmp_path / "sub")
    run_eval("optimistic", scenes_dir=os.path.relpath(small_scene.parent), episodes="../eps.json", output="../run",
             **common)
    assert (tmp_path / "run" / "episodes.jsonl").read_bytes() == before


def test_a_run_in_a_project_moved_whole_resumes(small_scene, tmp_path, monkeypatch):
    """run.json records its inputs' paths from the run folder too: after `mv p1 p2` (or a
    cluster node mounting the project elsewhere) the run resumes instead of starting over."""
    import shutil

    from navkit.stages.eval import run_eval

    first = tmp_path / "p1"
    shutil.copytree(small_scene.parent, first / "scenes", symlinks=True)
    write_json(first / "eps.json", {"episodes": episodes()[:2]})
    monkeypatch.chdir(first)
    common = dict(scenes_dir="scenes", episodes="eps.json", output="runs/a", max_steps=60, progress=False)
    run_eval("optimistic", **common)
    rows = (first / "runs" / "a" / "episodes.jsonl").read_text().splitlines()
    (first / "runs" / "a" / "episodes.jsonl").write_text(rows[0] + "\n")  # one episode left to run
    monkeypatch.chdir(tmp_path)
    first.rename(tmp_path / "p2")
    monkeypatch.chdir(tmp_path / "p2")
    run_eval("optimistic", **common)
    after = (tmp_path / "p2" / "runs" / "a" / "episodes.jsonl").read_text().splitlines()
    assert after[0] == rows[0] and len(after) == len(rows)  # resumed: the kept row is the first still


def test_a_resume_killed_before_its_end_leaves_no_summary_of_the_earlier_pass(first_run, config, tmp_path,
                                                                             monkeypatch, capsys):
    """summary.json is a finished run's: a resume removes it before its first episode, so one
    killed part-way leaves the folder unfinished for inspect and report, not summarised."""
    import shutil

    import navkit.stages.eval as stage
    from navkit.cli.main import main

    out = tmp_path / "run"
    shutil.copytree(first_run[0], out)
    assert (out / "summary.json").is_file()
    rows = (out / "episodes.jsonl").read_text().splitlines()
    kept = [row for row in rows if json.loads(row)["episode_id"] != "0"]  # a valid one: it must run again
    (out / "episodes.jsonl").write_text("\n".join(kept) + "\n")

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(stage, "run_episode", killed)
    with pytest.raises(KeyboardInterrupt):
        evaluate_planner(config, out, workers=1, progress=False)
    assert not (out / "summary.json").exists()
    assert main(["inspect", str(out), "--json"]) == 0
    hint = json.loads(capsys.readouterr().out)["hint"]
    assert hint.startswith(f"unfinished ({len(rows) - 1} of {len(rows)} episodes)")


def test_a_resume_without_a_name_keeps_the_row_name_the_run_was_given(first_run, config, tmp_path):
    import shutil

    out = tmp_path / "run"
    shutil.copytree(first_run[0], out)
    assert "name" not in read_json(out / "summary.json")
    assert evaluate_planner(config, out, workers=1, progress=False, name="Mine")["name"] == "Mine"
    rows = (out / "episodes.jsonl").read_text().splitlines()
    (out / "episodes.jsonl").write_text("\n".join(r for r in rows if json.loads(r)["episode_id"] != "0") + "\n")
    assert evaluate_planner(config, out, workers=1, progress=False)["name"] == "Mine"
    assert len((out / "episodes.jsonl").read_text().splitlines()) == len(rows)  # the dropped episode ran again
    assert evaluate_planner(config, out, workers=1, progress=False, name="Other")["name"] == "Other"
    assert read_json(out / "summary.json")["name"] == read_json(out / "run.json")["name"] == "Other"


def test_resume_after_a_torn_line(first_run, config, tmp_path):
    """A run killed while writing leaves a partial last line: the rerun drops it, reruns only that
    episode, and every line of the file is whole JSON again."""
    import shutil

    out = tmp_path / "run"
    shutil.copytree(first_run[0], out)
    lines = (out / "episodes.jsonl").read_text().splitlines()
    kept = [line for line in lines if json.loads(line)["episode_id"] != "1"]
    torn = next(line for line in lines if json.loads(line)["episode_id"] == "1")[:40]
    (out / "episodes.jsonl").write_text("\n".join(kept) + "\n" + torn)
    summary = evaluate_planner(config, out, workers=1, progress=False)
    text = (out / "episodes.jsonl").read_text()
    rows = [json.loads(line) for line in text.splitlines()]  # raises on any torn line left
    assert sorted(r["episode_id"] for r in rows) == ["0", "1", "2", "3", "4"]
    assert strip(rows) == strip(read_rows(first_run[0] / "episodes.jsonl"))
    assert summary["num_valid"] == 2 and summary["success"] == first_run[1]["success"]


def test_two_workers_give_the_same_rows(first_run, config, tmp_path):
    summary = evaluate_planner(config, tmp_path / "run2", workers=2, progress=False)
    rows2 = read_rows(tmp_path / "run2" / "episodes.jsonl")
    rows1 = read_rows(first_run[0] / "episodes.jsonl")
    assert len(rows2) == 5
    assert strip(rows2) == strip(rows1)
    for name in ("num_valid", "num_invalid", "success", "spl", "softspl", "invalid"):
        assert summary[name] == first_run[1][name]


def test_other_configuration_in_the_same_folder_raises(first_run, config):
    out, _ = first_run
    with pytest.raises(NavkitError, match="another configuration"):
        evaluate_planner(replace(config, max_steps=59), out, progress=False)
    with pytest.raises(NavkitError, match="another configuration"):
        evaluate_planner(replace(config, oracle_map=True), out, progress=False)
    # The refusal left the folder as it was.
    assert read_json(out / "run.json")["config"] == config.comparable()


def test_overwrite_replaces_the_run(first_run, config, tmp_path):
    import shutil

    out = tmp_path / "run"
    shutil.copytree(first_run[0], out)
    other = replace(config, max_steps=59)
    summary = evaluate_planner(other, out, overwrite=True, limit=0, progress=False)
    assert summary["num_episodes"] == 0
    assert read_json(out / "run.json")["config"] == other.comparable()
    assert read_rows(out / "episodes.jsonl") == []
    assert not (out / "episodes").exists()


def test_an_output_that_holds_something_else_is_refused_and_left_alone(config, tmp_path):
    """A results folder is written into only when it is empty or holds an eval run: a map's
    store, a scene or a file given as -o by mistake stays as it was."""
    other = tmp_path / "maps.zarr"
    other.mkdir()
    (other / "zarr.json").write_text("{}")
    with pytest.raises(NavkitError, match="holds no eval run.*overwrite"):
        evaluate_planner(config, other, limit=0, progress=False)
    assert sorted(p.name for p in other.iterdir()) == ["zarr.json"]
    a_file = tmp_path / "walk.json"
    a_file.write_text("{}")
    with pytest.raises(NavkitError, match="is a file"):
        evaluate_planner(config, a_file, limit=0, progress=False)
    assert a_file.read_text() == "{}"
    # An empty folder is taken, and overwrite replaces the file.
    (tmp_path / "empty").mkdir()
    assert evaluate_planner(config, tmp_path / "empty", limit=0, progress=False)["num_episodes"] == 0
    evaluate_planner(config, a_file, limit=0, overwrite=True, progress=False)
    assert read_json(a_file / "run.json")["num_episodes"] == 0  # the --limit's, not the file's


def test_video_shows_the_egocentric_view_beside_the_map(config, tmp_path):
    import cv2

    out = tmp_path / "video"
    evaluate_planner(replace(config, video=True), out, workers=1, limit=1, progress=False)
    videos = sorted((out / "videos").iterdir())
    assert len(videos) == 1 and videos[0].suffix in (".mp4", ".gif")
    row = read_rows(out / "episodes.jsonl")[0]
    capture = cv2.VideoCapture(str(videos[0]))
    frames = 0
    ok, frame = capture.read()
    while ok:
        if frames == 0:
            height, width = frame.shape[:2]
        frames += 1
        ok, frame = capture.read()
    assert frames == row["steps"]  # one frame per action, the last one the STOP
    assert height == 256 and width > 256  # the 256 px camera view with the map beside it


def test_a_changed_input_is_not_resumed_and_replace_stale_starts_over(config, tmp_path, capsys):
    episodes_path = tmp_path / "episodes.json"
    write_json(episodes_path, {"episodes": episodes()[:2]})
    ours = replace(config, episodes=str(episodes_path))
    out = tmp_path / "run"
    evaluate_planner(ours, out, limit=1, progress=False)
    first_rows = read_rows(out / "episodes.jsonl")
    assert [r["episode_id"] for r in first_rows] == ["0"]
    # Same settings, same contents: replace_stale resumes (nothing rerun, the row kept as it was),
    # and says so when it shows its progress.
    capsys.readouterr()
    evaluate_planner(ours, out, limit=1, replace_stale=True, progress=True)
    assert read_rows(out / "episodes.jsonl") == first_rows
    assert f"eval: resuming {out}: 1 of 1 episodes already done" in capsys.readouterr().err
    # Same path, other contents: the old rows would be stale, so the run is refused ...
    changed = episodes()[:2]
    changed[0]["goals"][0]["position"] = [1.6, 0.0, 1.5]
    write_json(episodes_path, {"episodes": changed}, overwrite=True)
    with pytest.raises(NavkitError, match="content has changed"):
        evaluate_planner(ours, out, limit=1, progress=False)
    assert read_rows(out / "episodes.jsonl") == first_rows  # untouched
    # ... or, with replace_stale, started over on the new contents, which it says.
    summary = evaluate_planner(ours, out, limit=1, replace_stale=True, progress=True)
    assert (f"eval: starting over in {out}: it held a run with inputs whose content has changed since it began"
            in capsys.readouterr().err)
    rows = read_rows(out / "episodes.jsonl")
    assert len(rows) == 1 and rows[0]["d0"] != first_rows[0]["d0"]
    assert summary["num_episodes"] == 1
    # Another configuration is replaced too.
    evaluate_planner(replace(ours, max_steps=59), out, limit=1, replace_stale=True, progress=False)
    assert read_json(out / "run.json")["config"]["max_steps"] == 59


def test_lsp_truth_with_one_true_estimate_runs_records_and_validates(config, tmp_path):
    from click.testing import CliRunner

    from navkit.cli.main import cli
    from navkit.stages.eval import format_summary
    from navkit.model import FrontierUNet, ModelConfig, save_checkpoint

    assert "truth" not in config.comparable()  # runs recorded before partial truth still resume
    model = save_checkpoint(tmp_path / "model.pt", FrontierUNet(ModelConfig(base_channels=4, depth=2)))
    partial = replace(config, planner="lsp-truth", truth=("ps",), model=str(model))
    out = tmp_path / "run"
    summary = evaluate_planner(partial, out, progress=False)
    assert summary["truth"] == ["ps"] and summary["planner"] == "lsp-truth"
    assert summary["num_valid"] == len(VALID)
    assert read_json(out / "run.json")["config"]["truth"] == ["ps"]
    assert "lsp-truth with true ps (built map)" in format_summary(summary)
    rows = read_rows(out / "episodes.jsonl")
    assert all(r.get("planning_ms") for r in rows if r.get("valid"))
    # The same run with all three true is another configuration.
    with pytest.raises(NavkitError, match="another configuration"):
        evaluate_planner(replace(partial, truth=None, model=None), out, progress=False)
    with pytest.raises(NavkitError, match="only the lsp-truth planner takes true estimates"):
        evaluate_planner(replace(config, truth=("ps",)), tmp_path / "x", progress=False)
    with pytest.raises(NavkitError, match="from a model"):
        evaluate_planner(replace(partial, model=None), tmp_path / "y", progress=False)
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
    result = CliRunner().invoke(cli, ["eval", "--planner", "optimistic", "--true", "ps", "--scenes-dir",
                                      config.scenes_dir, "--episodes", config.episodes, "-o", str(tmp_path / "z")])
    assert result.exit_code == 2 and "only the lsp-truth planner takes true estimates" in result.output


def test_lsp_estimating_once_runs_records_and_is_refused_elsewhere(config, tmp_path):
    from click.testing import CliRunner

    import navkit.stages.eval as stage
    from navkit.cli.main import cli
    from navkit.stages.eval import format_summary
    from navkit.model import FrontierUNet, ModelConfig, save_checkpoint

    assert "estimate_once" not in config.comparable()  # runs recorded before the option still resume
    model = save_checkpoint(tmp_path / "model.pt", FrontierUNet(ModelConfig(base_channels=4, depth=2)))
    once = replace(config, planner="lsp", model=str(model), estimate_once=True)
    out = tmp_path / "run"
    summary = evaluate_planner(once, out, progress=False)
    assert summary["estimate_once"] is True and summary["num_valid"] == len(VALID)
    planner = stage._WORKER["planner"]  # one worker: the planner ran in this process
    assert planner.estimate_once and planner.predictions.once
    assert read_json(out / "run.json")["config"]["estimate_once"] is True
    assert "lsp, estimated once per frontier (built map)" in format_summary(summary)
    with pytest.raises(NavkitError, match="another configuration"):
        evaluate_planner(replace(once, estimate_once=False), out, progress=False)
    with pytest.raises(NavkitError, match="only the lsp planner estimates frontiers with its network"):
        evaluate_planner(replace(config, planner="lsp-truth", estimate_once=True), tmp_path / "x", progress=False)
    assert not (tmp_path / "x").exists()
    result = CliRunner().invoke(cli, ["eval", "--planner", "optimistic", "--estimate-once", "--scenes-dir",
                                      config.scenes_dir, "--episodes", config.episodes, "-o", str(tmp_path / "z")])
    assert result.exit_code == 2 and "only the lsp planner estimates frontiers" in result.output
    assert "--estimate-once" in result.output and not (tmp_path / "z").exists()


def test_a_non_finite_ps_bias_is_refused_before_anything_is_written(config, tmp_path):
    from click.testing import CliRunner

    from navkit.cli.main import cli

    with pytest.raises(NavkitError, match="must be a finite logit shift"):
        evaluate_planner(replace(config, planner="lsp-truth", ps_bias=float("inf")), tmp_path / "x", progress=False)
    result = CliRunner().invoke(cli, ["eval", "--planner", "lsp-truth", "--ps-bias", "nan", "--scenes-dir",
                                      config.scenes_dir, "--episodes", config.episodes, "-o", str(tmp_path / "z")])
    assert result.exit_code == 2 and "--ps-bias" in result.output and "finite logit shift" in result.output
    assert not (tmp_path / "x").exists() and not (tmp_path / "z").exists()


def _assert_refused_for_other_planners(config, tmp_path, planner, field, message):
    """``planner`` with the lsp-only option ``field`` set to 1: a usage error (exit 2) naming
    the option from the CLI, and the same rule for a configuration built in Python, both
    refused before anything is written."""
    from click.testing import CliRunner

    from navkit.cli.main import cli

    flag = "--" + field.replace("_", "-")
    result = CliRunner().invoke(cli, ["eval", "--planner", planner, flag, "1", "--scenes-dir", config.scenes_dir,
                                      "--episodes", config.episodes, "-o", str(tmp_path / "z")])
    assert result.exit_code == 2 and message in result.output
    assert flag in result.output and not (tmp_path / "z").exists()
    with pytest.raises(NavkitError, match=message):
        evaluate_planner(replace(config, **{field: 1.0}), tmp_path / "w", progress=False)
    assert not (tmp_path / "w").exists()


def test_lsp_truth_with_ps_noise_runs_records_and_is_refused_elsewhere(config, tmp_path):
    import navkit.stages.eval as stage
    from navkit.stages.eval import format_summary

    assert "ps_noise" not in config.comparable()  # runs recorded before the option still resume
    noisy = replace(config, planner="lsp-truth", ps_noise=2.0)
    out = tmp_path / "run"
    summary = evaluate_planner(noisy, out, progress=False)
    assert summary["ps_noise"] == 2.0 and summary["num_valid"] == len(VALID)
    assert stage._WORKER["planner"].noise.sigma == 2.0  # one worker: the planner ran in this process
    assert read_json(out / "run.json")["config"]["ps_noise"] == 2.0
    assert "lsp-truth (built map)" not in format_summary(summary)
    assert "lsp-truth, P_S noise 2 (built map)" in format_summary(summary)
    with pytest.raises(NavkitError, match="another configuration"):
        evaluate_planner(replace(noisy, ps_noise=0.0), out, progress=False)
    _assert_refused_for_other_planners(config, tmp_path, "optimistic", "ps_noise",
                                       "only the lsp and lsp-truth planners estimate P_S")


@pytest.mark.parametrize("field, value, in_planner, named, other, refusal", [
    # 0 is a bound, not "none"
    ("max_detour", 0.0, lambda p: p.max_detour, "detour bound 0", "known",
     "only the lsp and lsp-truth planners weigh frontiers"),
    # What the budget does is tested on the planner: these episodes are straight runs through
    # a door, which never spend it.
    ("fallback_after", 1.0, lambda p: p._travel.factor, "optimistic after 1x", "optimistic",
     "only the lsp and lsp-truth planners can fall back"),
    ("max_re", 0.0, lambda p: p.max_re, "R_E capped at 0 m", "known",
     "only the lsp and lsp-truth planners estimate R_E"),
    # 0 is a shift, not "none"
    ("ps_bias", 0.0, lambda p: p.ps_bias, "P_S logit +0", "optimistic",
     "only the lsp and lsp-truth planners estimate P_S, so only they take a P_S bias"),
    ("replan_every", 2.0, lambda p: p.replan_every, "a decision every 2 steps", "known",
     "only the lsp and lsp-truth planners make decisions they can keep"),
])
def test_lsp_truth_with_a_bound_runs_records_and_is_refused_elsewhere(config, tmp_path, field, value, in_planner,
                                                                     named, other, refusal):
    import navkit.stages.eval as stage
    from navkit.stages.eval import format_summary

    assert field not in config.comparable()
    bounded = replace(config, planner="lsp-truth", **{field: value})
    out = tmp_path / "run"
    summary = evaluate_planner(bounded, out, progress=False)
    assert summary[field] == value and summary["num_valid"] == len(VALID)
    assert in_planner(stage._WORKER["planner"]) == value
    assert read_json(out / "run.json")["config"][field] == value
    assert f"lsp-truth, {named} (built map)" in format_summary(summary)
    with pytest.raises(NavkitError, match="another configuration"):
        evaluate_planner(replace(bounded, **{field: None}), out, progress=False)
    _assert_refused_for_other_planners(config, tmp_path, other, field, refusal)


def test_an_output_folder_holding_an_input_is_refused_even_with_overwrite(config, tmp_path):
    """--overwrite deletes the output folder first: one that holds the episodes file, or is the
    scenes folder, would take the eval's own inputs with it."""
    from dataclasses import replace

    import shutil

    from navkit.errors import ArtifactError

    episodes = tmp_path / "inputs" / "episodes.json"
    episodes.parent.mkdir()
    shutil.copy(config.episodes, episodes)
    moved = replace(config, episodes=str(episodes))
    for out, what in ((episodes.parent, episodes), (Path(config.scenes_dir), config.scenes_dir)):
        with pytest.raises(ArtifactError, match=f"the output {out} (holds|is) the input {what}; write the output "
                                                "elsewhere"):
            evaluate_planner(moved, out, overwrite=True, progress=False)
    assert episodes.read_bytes() == Path(config.episodes).read_bytes()
    assert (Path(config.scenes_dir) / "small" / "scene.json").is_file()


def test_a_run_in_a_folder_whose_parent_is_read_only_resumes_and_is_never_half_removed(first_run, config,
                                                                                       tmp_path, make_read_only):
    """Resuming writes inside the run's folder only; starting over removes the folder, which its
    parent must allow: refused up front, every file kept (rmtree would empty it, then fail)."""
    import shutil

    from navkit.errors import ArtifactError

    run = tmp_path / "shared" / "run"
    shutil.copytree(first_run[0], run.parent / "run")
    files = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    make_read_only(run.parent)
    assert evaluate_planner(config, run, progress=False) == first_run[1]
    with pytest.raises(ArtifactError, match="shared is not writable"):
        evaluate_planner(config, run, overwrite=True, progress=False)
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}.keys() == files.keys()
    assert (run / "episodes.jsonl").read_bytes() == files[run / "episodes.jsonl"]


def test_a_smaller_limit_than_the_folder_holds_is_refused(first_run, config, tmp_path, monkeypatch, capsys):
    """The summary covers the first --limit episodes and compare pairs every finished one, so a
    rerun with a smaller limit than the folder's finished episodes reach is refused, untouched; a
    larger one (or none) resumes."""
    import shutil

    from navkit.errors import BadArgument

    out = tmp_path / "run"
    shutil.copytree(first_run[0], out)
    rows = (out / "episodes.jsonl").read_bytes()
    with pytest.raises(BadArgument, match="holds 5 finished episodes, reaching past the first 2; pass a limit "
                                          "of at least 5 .or none. to resume it") as raised:
        evaluate_planner(config, out, workers=1, limit=2, progress=False)
    assert raised.value.argument == "limit"
    assert (out / "episodes.jsonl").read_bytes() == rows
    assert read_json(out / "summary.json") == json.loads(json.dumps(first_run[1]))
    assert evaluate_planner(config, out, workers=1, limit=5, progress=False) == first_run[1]
    # A workflow's --replace-stale keeps the first 2 episodes' rows instead (a pipeline's lowered
    # limit), running none of them again.
    import navkit.stages.eval as stage

    monkeypatch.setattr(stage, "_run_one", lambda *a: pytest.fail("an episode was run again"))
    drawn = {f"{r['scene_id']}__{r['episode_id']}" for r in map(json.loads, rows.decode().splitlines())
             if r["valid"]}  # an invalid episode has no picture
    assert {p.stem for p in (out / "episodes").glob("*.png")} == drawn == {"small__0", "small__1"}
    # Episodes 2 to 4 are invalid here, so stand-ins give them a picture and a video as a
    # valid episode would have had.
    (out / "videos").mkdir()
    for name in ("no_such_scene__2", "small__3", "small__4"):
        (out / "episodes" / f"{name}.png").write_bytes(b"png")
        (out / "videos" / f"{name}.mp4").write_bytes(b"mp4")
    (out / "videos" / "small__0.gif").write_bytes(b"gif")
    lowered = evaluate_planner(config, out, workers=1, limit=2, replace_stale=True, progress=True)
    kept = [line for line in rows.decode().splitlines() if json.loads(line)["index"] < 2]
    assert lowered["num_episodes"] == 2 and len(kept) == 2
    assert (out / "episodes.jsonl").read_text().splitlines() == kept
    # The dropped episodes' pictures and videos go with their rows; the kept ones' stay.
    assert sorted(p.name for p in (out / "episodes").iterdir()) == ["small__0.png", "small__1.png"]
    assert sorted(p.name for p in (out / "videos").iterdir()) == ["small__0.gif"]
    assert "eval: dropped the rows of 3 episodes beyond the first 2" in capsys.readouterr().err
    monkeypatch.undo()
    # A run of the first 2 grows to 3 with a larger limit.
    part = tmp_path / "part"
    evaluate_planner(config, part, workers=1, limit=2, progress=False)
    grown = evaluate_planner(config, part, workers=1, limit=3, progress=False)
    assert grown["num_episodes"] == 3 and len(read_rows(part / "episodes.jsonl")) == 3


def test_seen_scenes_names_the_real_buildings_a_model_was_trained_or_validated_on(tmp_path):
    """A floor plan's or a scan's scene named like one of the model's training or validation
    datasets is reported; a generated scene of the same name (names repeat across suites) is not."""
    import torch

    from navkit.model import FrontierUNet, save_checkpoint
    from navkit.stages.eval import seen_scenes

    for name, source in (("33-3", "floorplan"), ("W11-1", "floorplan"), ("17DRP5sb8fy", "mp3d"),
                         ("gen-home-0000", "generated"), ("54-6", "floorplan")):
        (tmp_path / "scenes" / name).mkdir(parents=True)
        (tmp_path / "scenes" / name / "scene.json").write_text(json.dumps({"name": name, "source": source}))
    torch.manual_seed(0)
    model = tmp_path / "model.pt"
    save_checkpoint(model, FrontierUNet(), datasets=["/data/train/33-3.zarr", "/data/train/gen-home-0000.zarr"],
                    training={"val": ["/data/val/17DRP5sb8fy.h5", "/data/val/W11-2.zarr"]})
    ids = ["33-3", "54-6", "mp3d/17DRP5sb8fy/17DRP5sb8fy.glb", "gen-home-0000", "missing", "33-3"]
    assert seen_scenes(model, ids, tmp_path / "scenes") == ["17DRP5sb8fy", "33-3"]
    assert seen_scenes(model, ["54-6", "W11-1"], tmp_path / "scenes") == []


def test_episodes_none_of_which_is_well_formed_are_refused_before_any_output(config, tmp_path):
    path = tmp_path / "bad.json"
    write_json(path, {"episodes": [{"foo": 1}, {"episode_id": "0"}]})
    with pytest.raises(NavkitError, match=r"none of the 2 episodes of .*bad.json is well formed \(the first: "
                                          r"missing key 'episode_id'\)"):
        evaluate_planner(replace(config, episodes=str(path)), tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_sigterm_stops_a_pooled_run_as_ctrl_c_does(small_scene, tmp_path):
    """``kill`` (SIGTERM) during ``eval --workers 2``: exit 143 and one line saying the run
    resumes, the pool terminated by navkit rather than left to the resource tracker ("leaked
    semaphore objects"), no worker tracebacks, and only whole episode lines on disk."""
    import signal
    import subprocess
    import sys

    many = [pointnav_episode(str(i), *((B, A, FACING_MINUS_X) if i % 2 else (A, B, FACING_PLUS_X)))
            for i in range(400)]  # far more than run before the signal
    write_json(tmp_path / "episodes.json", {"episodes": many})
    out = tmp_path / "run"
    child = subprocess.Popen([sys.executable, "-c", "from navkit.cli.main import entry; entry()", "eval",
                              "--planner", "optimistic", "--scenes-dir", str(small_scene.parent), "--episodes",
                              str(tmp_path / "episodes.json"), "--max-steps", "60", "--workers", "2",
                              "-o", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = out / "episodes.jsonl"
    deadline = time.monotonic() + 120
    while not (lines.exists() and lines.read_text().count("\n") >= 2) and time.monotonic() < deadline:
        assert child.poll() is None, child.communicate()
        time.sleep(0.05)
    child.send_signal(signal.SIGTERM)
    _, err = child.communicate(timeout=60)
    assert child.returncode == 128 + signal.SIGTERM, err
    assert "navkit: terminated;" in err and "resume" in err
    assert "leaked" not in err and "Traceback" not in err, err
    rows = [json.loads(line) for line in lines.read_text().splitlines()]  # raises on a torn line
    assert 2 <= len(rows) < len(many)


def test_an_episodes_file_without_episodes_is_refused_before_any_output(config, tmp_path):
    write_json(tmp_path / "none.json", {"episodes": []})
    with pytest.raises(NavkitError, match="holds no episodes; write some with navkit episodes"):
        evaluate_planner(replace(config, episodes=str(tmp_path / "none.json")), tmp_path / "run", workers=1,
                         progress=False)
    assert not (tmp_path / "run").exists()


def test_an_episode_picture_is_cropped_to_what_was_seen_and_travelled_and_says_whose_run(small_scene, tmp_path,
                                                                                         monkeypatch):
    """The final map seen only round room A (a 2 x 2 m patch of the 7.3 x 5.8 m grid): the panel
    shows that patch, the path and the goal in B plus a metre, not the whole grid, with a legend
    of the map's cells and the markers, and the run named in the title."""
    from types import SimpleNamespace

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from navkit.scene.io import load_scene
    from navkit.stages.eval import draw_episode

    kept = []
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    scene = load_scene(small_scene)
    grid = scene.gt.grid
    seen = np.zeros(grid.shape, np.uint8)
    r0, c0 = grid.world_to_cell(0.5, 0.5)
    r1, c1 = grid.world_to_cell(2.5, 2.5)
    seen[r0:r1 + 1, c0:c1 + 1] = 2  # free
    record = SimpleNamespace(final_occupancy=seen, positions=[(1.5, 1.5), (2.0, 1.5), (2.4, 1.6)],
                             subgoals=[None, (2.4, 1.5)])
    episode = pointnav_episode("7", A, B, FACING_PLUS_X)
    draw_episode(scene, episode, record, tmp_path / "e.png", {"success": 0.0, "spl": 0.0, "end_reason": "max_steps"},
                 run="lsp, oracle map")
    (fig,) = kept
    ax = fig.axes[0]
    assert ax.get_title() == "small #7 (lsp, oracle map): success 0, SPL 0.00, out of steps"
    x0, x1 = sorted(ax.get_xlim())
    z0, z1 = sorted(ax.get_ylim())
    # The seen patch (0.5 to 2.5 m) and the goal at x = 4.6 m, plus a metre: not the grid's extent.
    assert x0 == pytest.approx(0.5 - 1.0, abs=0.06) and x1 == pytest.approx(4.6 + 1.0, abs=0.06)
    assert z0 == pytest.approx(0.5 - 1.0, abs=0.06) and z1 == pytest.approx(2.5 + 1.0, abs=0.06)
    right, bottom = grid.origin_x + grid.cols * grid.resolution, grid.origin_z + grid.rows * grid.resolution
    assert x1 < right - 1.0 and z1 < bottom - 1.5  # (the grid reaches 6.7 m and 5.2 m)
    names = [t.get_text() for t in ax.get_legend().get_texts()]
    assert names == ["free", "occupied", "unknown", "path", "subgoals chosen", "start", "end", "goal"]
    assert (tmp_path / "e.png").stat().st_size > 0
    plt.close(fig)


def test_videos_of_scenes_named_with_dots_keep_one_file_an_episode(tmp_path):
    """A Habitat scene id (apt0/mesh.glb) names its episodes' outputs apt0_mesh.glb__K: each
    episode's video is its own file (the suffix added, not swapped in for ".glb__K"), and a
    lowered limit's clean-up finds it."""
    from types import SimpleNamespace

    from navkit.stages.eval import _drop_outputs, _output_name, write_video

    record = SimpleNamespace(frames=[np.zeros((8, 8, 3), np.uint8)] * 2, maps=[np.zeros((4, 4), np.uint8)] * 2)
    rows = [{"scene_id": "apt0/mesh.glb", "episode_id": str(k)} for k in range(3)]
    written = [write_video(record, tmp_path / "videos" / _output_name(row), None) for row in rows]
    assert [p.name for p in written] == [f"apt0_mesh.glb__{k}{written[0].suffix}" for k in range(3)]
    assert written[0].suffix in (".mp4", ".gif") and all(p.exists() for p in written)
    _drop_outputs(tmp_path, rows[1:])
    assert sorted(p.name for p in (tmp_path / "videos").iterdir()) == [written[0].name]


def test_episodes_made_on_other_scenes_are_one_warning_over_every_scene():
    from navkit.stages.eval import format_invalid

    invalid = [{"episode_id": "0", "scene_id": f"s{i}",
                "reason": f"the recorded geodesic distance {5 + i}.00 m is {9 + i}.50 m in scene s{i}: the episode was "
                          "made on another scene of that name (or before the scene changed); pass the --scenes-dir "
                          "it was made with, or make the episodes again"} for i in range(5)]
    invalid.append({"episode_id": "1", "scene_id": "s0", "reason": "start [1.0, 0.0, 2.0] is not navigable in scene s0"})
    lines = format_invalid({"invalid": invalid})
    assert len(lines) == 2 and lines[0].startswith("5 episodes invalid: the recorded geodesic distance 5.00 m is 9.50 m")
    assert lines[0].endswith("(and alike); the other episodes of s0, s1, s2, ... were run there too, and their "
                             "figures are suspect")
