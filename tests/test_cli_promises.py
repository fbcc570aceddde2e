"""What the command line promises a newcomer (issue 26): no silent successes, inputs checked
before any output exists, reruns that resume or say exactly what differs, Ctrl-C exit 130,
``--debug`` anywhere, and help that says what every option and number means.

Commands run in-process through ``main([...])`` (exit codes, stderr) or ``CliRunner``, on the
small hand-made scene of conftest.py (rooms A and B joined by a door, dead-end room C).
"""

import gzip
import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import FACING_PLUS_X, ROOM_CENTRES, cli_error, pointnav_episode, run_main
from navkit.artifacts import write_json
from navkit.cli.main import cli, main

A = ROOM_CENTRES["A"]
B = ROOM_CENTRES["B"]
IN_THE_WALL = [3.05, 0.0, 0.5]


def episodes_file(path, episodes):
    write_json(path, {"episodes": episodes})  # raw: write_episodes would refuse invalid ones
    return path


@pytest.fixture(scope="module")
def maps(room_a_views):
    """A built map of four views from the middle of room A."""
    return room_a_views / "maps.zarr"


@pytest.fixture
def not_a_model(tmp_path):
    path = tmp_path / "model.pt"
    path.write_text("these are notes, not a checkpoint\n")
    return path


# --------------------------------------------------------------------------- eval says why


def test_eval_with_scenes_dir_one_folder_too_deep_is_refused_before_any_output(small_scene, tmp_path, capsys):
    episodes = episodes_file(tmp_path / "e.json", [pointnav_episode("0", B, A, FACING_PLUS_X),
                                                   pointnav_episode("1", A, B, FACING_PLUS_X)])
    out = tmp_path / "results"
    line = cli_error(capsys, "eval", "--planner", "optimistic", "--scenes-dir", small_scene,
                     "--episodes", episodes, "-o", out, prefix=None)
    assert f"none of the 1 scene the episodes name ('small') is under {small_scene};" in line
    assert f"(did you mean --scenes-dir {small_scene.parent}/? {small_scene} is a scene directory itself)" in line
    assert not out.exists()


def test_episodes_sharing_a_scene_and_an_id_are_refused_before_any_output(small_scene, tmp_path, capsys):
    """Runs, resumes and comparisons know an episode by scene and id: a merged file that
    repeats one (ids 0, 1, 0) would resume as done and draw one picture over another."""
    episodes = episodes_file(tmp_path / "e.json", [pointnav_episode("0", B, A, FACING_PLUS_X),
                                                   pointnav_episode("1", A, B, FACING_PLUS_X),
                                                   pointnav_episode("0", A, B, FACING_PLUS_X)])
    out = tmp_path / "results"
    line = cli_error(capsys, "eval", "--planner", "optimistic", "--scenes-dir", small_scene.parent,
                     "--episodes", episodes, "--limit", 2, "-o", out)
    assert "episodes 0 and 2 of scene 'small' share the id '0'" in line
    assert not out.exists()


def test_eval_prints_one_line_per_kind_of_invalid_episode(small_scene, tmp_path, capsys):
    malformed = pointnav_episode("4", A, B, FACING_PLUS_X)
    del malformed["goals"]
    episodes = episodes_file(tmp_path / "e.json", [
        pointnav_episode("0", B, A, FACING_PLUS_X), pointnav_episode("1", [3.05, 0.0, 0.6], B, FACING_PLUS_X),
        pointnav_episode("2", IN_THE_WALL, B, FACING_PLUS_X),
        pointnav_episode("3", A, B, FACING_PLUS_X, scene_id="no_such_scene"), malformed,
        *[{**pointnav_episode(str(i), B, A, FACING_PLUS_X), "info": {"geodesic_distance": d}}
          for i, d in ((5, 20.0), (6, 25.0))]])  # recorded on another scene: the door is about 5 m off
    code, out, err = run_main(capsys, "eval", "--planner", "optimistic", "--scenes-dir", small_scene.parent,
                              "--episodes", episodes, "--max-steps", 60, "-o", tmp_path / "results")
    assert code == 0, err
    assert "1 valid episode, 6 invalid" in out
    warnings = [line for line in err.splitlines() if line.startswith("navkit: warning: ")]
    assert len(warnings) == 4, err
    other = next(w for w in warnings if "made on another scene" in w)
    assert other.startswith("navkit: warning: 2 episodes invalid: the recorded geodesic distance 20.00 m is ")
    assert other.endswith("(and alike); the other episodes of small were run there too, and their figures "
                          "are suspect")
    # The two starts in the wall are one kind, counted, shown by the first.
    assert warnings[0].startswith("navkit: warning: 2 episodes invalid: start [3.05, 0.0, 0.6] is not navigable")
    assert warnings[0].endswith("(and alike)")
    assert any("1 episode invalid: scene 'no_such_scene' not found under" in w for w in warnings)
    assert any("1 episode invalid: malformed episode: missing key 'goals'" in w for w in warnings)
    # The progress bar's SPL is the running mean, and says so.
    assert "mean SPL" in err


def test_eval_with_no_valid_episode_exits_non_zero(small_scene, tmp_path, capsys):
    episodes = episodes_file(tmp_path / "e.json", [pointnav_episode("0", IN_THE_WALL, B, FACING_PLUS_X),
                                                   pointnav_episode("1", IN_THE_WALL, A, FACING_PLUS_X)])
    code, out, err = run_main(capsys, "eval", "--planner", "optimistic", "--scenes-dir", small_scene.parent,
                              "--episodes", episodes, "-o", tmp_path / "results")
    assert code == 1
    assert "navkit: warning: 2 episodes invalid: start [3.05, 0.0, 0.5] is not navigable in scene small" in err
    assert err.strip().splitlines()[-1].startswith("navkit: error: no episode was valid (2 invalid")
    assert "0 valid episodes, 2 invalid" in out


def test_eval_rerun_with_other_settings_names_the_keys_that_differ(small_scene, tmp_path, capsys):
    episodes = episodes_file(tmp_path / "e.json", [pointnav_episode("0", B, A, FACING_PLUS_X)])
    args = ["eval", "--planner", "optimistic", "--scenes-dir", small_scene.parent, "--episodes", episodes,
            "-o", tmp_path / "results"]
    assert run_main(capsys, *args, "--max-steps", 60)[0] == 0
    line = cli_error(capsys, *args, "--max-steps", 59, "--oracle-map", prefix=None)
    assert "another configuration (oracle_map False (recorded) vs True (now); max_steps 60 (recorded) vs 59 (now))" \
        in line
    assert "planner" not in line.split("another configuration")[1]  # not the whole configuration
    # The same settings resume.
    assert run_main(capsys, *args, "--max-steps", 60)[0] == 0


def test_label_rerun_with_other_settings_names_the_keys_that_differ(small_scene, tmp_path, capsys):
    args = ["label", small_scene, "--trials", 1, "--max-steps", 5, "-o", tmp_path / "d.zarr"]
    assert run_main(capsys, *args)[0] == 0
    line = cli_error(capsys, *args, "--save-prob", 0.5, "--map", "oracle", prefix=None)
    assert "other settings (save_prob 0.2 (recorded) vs 0.5 (now); map 'built' (recorded) vs 'oracle' (now))" in line


def test_label_asked_for_fewer_trials_than_its_dataset_holds_says_so(small_scene, tmp_path, capsys):
    args = ["label", small_scene, "--max-steps", 5, "-o", tmp_path / "d.zarr"]
    code, out, err = run_main(capsys, *args, "--trials", 2)
    assert code == 0 and "after 2 trials (" in out and "warning" not in err
    code, out, err = run_main(capsys, *args, "--trials", 1)
    assert code == 0 and "after 2 trials (0 new)" in out
    assert "navkit: warning: " in err and "already held 2 trials, more than the 1 asked for" in err


# --------------------------------------------------------------------------- plan goal, calibrate in place


def test_plan_with_a_goal_off_the_map_is_refused(maps, untrained_model_path, tmp_path, capsys):
    line = cli_error(capsys, "plan", maps, "--goal", "30,40", "--model", untrained_model_path,
                     "-o", tmp_path / "plan.json", prefix=None)
    assert line.startswith("navkit: error: --goal 30.00,40.00 is off the map, ")
    assert "m beyond its edge (the map covers x " in line and line.endswith("give a goal on the map")
    assert not (tmp_path / "plan.json").exists()
    # A goal on the map, in unexplored room B, plans.
    code, out, err = run_main(capsys, "plan", maps, "--goal", "4.6,1.5", "--model", untrained_model_path,
                              "-o", tmp_path / "plan.json")
    assert code == 0, err
    assert (tmp_path / "plan.json").exists()


def test_calibrate_never_rewrites_the_model_without_overwrite(tmp_path, capsys):
    from test_train import TINY, tiny_dataset

    from navkit.model import FrontierUNet, save_checkpoint

    data = tiny_dataset(tmp_path / "d.zarr", 6, seed=7)
    model = save_checkpoint(tmp_path / "m.pt", FrontierUNet(TINY))
    before = model.read_bytes()
    code, out, err = run_main(capsys, "calibrate", model, data)
    assert code == 2 and "'-o'" in err and "--overwrite to rewrite" in err, err
    assert model.read_bytes() == before
    # -o writes the calibrated copy, and says how few frontiers it was fitted on.
    code, out, err = run_main(capsys, "calibrate", model, data, "-o", tmp_path / "cal.pt")
    assert code == 0, err
    assert model.read_bytes() == before and (tmp_path / "cal.pt").exists()
    assert f"wrote {tmp_path / 'cal.pt'}" in out
    assert "navkit: warning: the calibration was fitted on 6 frontiers, fewer than 100" in err
    # An existing -o needs --overwrite too; --overwrite alone rewrites MODEL in place.
    line = cli_error(capsys, "calibrate", model, data, "-o", tmp_path / "cal.pt", prefix=None)
    assert "already exists; pass --overwrite" in line
    code, out, err = run_main(capsys, "calibrate", model, data, "--overwrite")
    assert code == 0 and model.read_bytes() != before, err


# --------------------------------------------------------------------------- models checked up front


def test_a_non_checkpoint_model_is_refused_before_any_output(small_scene, maps, not_a_model, tmp_path, capsys):
    episodes = episodes_file(tmp_path / "e.json", [pointnav_episode("0", B, A, FACING_PLUS_X)])
    runs = {
        "eval": ["eval", "--planner", "lsp", "--model", not_a_model, "--scenes-dir", small_scene.parent,
                 "--episodes", episodes, "-o", tmp_path / "out-eval"],
        "plan": ["plan", maps, "--goal", "4.6,1.5", "--model", not_a_model, "-o", tmp_path / "out-plan.json"],
        "label": ["label", small_scene, "--planner", "lsp", "--model", not_a_model, "-o", tmp_path / "out-label.zarr"],
        "train": ["train", maps, "--init", not_a_model, "-o", tmp_path / "out-train.pt"],
        "calibrate": ["calibrate", not_a_model, maps, "-o", tmp_path / "out-calibrate.pt"],
    }
    for name, args in runs.items():
        line = cli_error(capsys, *args, prefix=None)
        option = {"train": "--init", "calibrate": "MODEL"}.get(name, "--model")
        assert line.startswith(f"navkit: error: {option} {not_a_model} is not a navkit model checkpoint"), line
        assert "pass a .pt file written by navkit train" in line and "retrain" not in line
        assert not (tmp_path / f"out-{name}").exists() and not list(tmp_path.glob(f"out-{name}*")), name


# --------------------------------------------------------------------------- scene generate resumes


def test_interrupted_suite_resumes_keeping_the_scenes_written(tmp_path, capsys, monkeypatch):
    import navkit.scene.generate as generate

    real = generate.generate_scene_with_maps
    calls = []

    def interrupted_on_the_second(**kwargs):
        calls.append(kwargs["seed"])
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(**kwargs)

    out = tmp_path / "suite"
    args = ["scene", "generate", "--count", 2, "--style", "office", "--split", "1:0:1", "-o", out]
    monkeypatch.setattr(generate, "generate_scene_with_maps", interrupted_on_the_second)
    code, _, err = run_main(capsys, *args)
    assert code == 130 and err.strip().startswith("navkit: interrupted;"), err
    assert (out / "gen-office-0000" / "scene.json").exists() and not (out / "gen-office-0001").exists()
    assert not (out / "train.txt").exists()
    first = (out / "gen-office-0000" / "mesh.ply").stat().st_mtime_ns
    # The rerun keeps the finished scene and makes only the missing one.
    monkeypatch.setattr(generate, "generate_scene_with_maps", lambda **kw: (calls.append(kw["seed"]), real(**kw))[1])
    code, stdout, err = run_main(capsys, *args)
    assert code == 0, err
    assert "wrote 2 scenes (1 kept from an earlier run)" in stdout
    assert len(calls) == 3 and calls[2] == calls[1]
    assert (out / "gen-office-0000" / "mesh.ply").stat().st_mtime_ns == first
    assert sorted((out / "train.txt").read_text().split() + (out / "test.txt").read_text().split()) == \
        ["gen-office-0000", "gen-office-0001"]
    # Other settings would deal the lists anew (scenes moving between splits): refused, nothing
    # changed; another seed would also mix its scenes into this suite.
    lists = {name: (out / name).read_text() for name in ("train.txt", "val.txt", "test.txt")}
    for other in (["--seed", 1], ["--count", 3], ["--split", "1:1:0"], ["--style", "apartment"]):
        changed = list(args[:-2])
        if other[0] in changed:
            changed[changed.index(other[0]) + 1] = other[1]
        else:
            changed += other
        line = cli_error(capsys, *changed, "-o", out, prefix=None)
        assert f"{out} holds a suite generated with other settings" in line and "--overwrite" in line, line
        assert other[0].lstrip("-") in line
    assert {name: (out / name).read_text() for name in lists} == lists
    assert sorted(p.name for p in out.iterdir()) == sorted(["gen-office-0000", "gen-office-0001", "suite.json", *lists])
    # The same command once more keeps everything.
    code, stdout, err = run_main(capsys, *args)
    assert code == 0 and "2 kept from an earlier run" in stdout, err
    # A folder holding lists that navkit scene generate did not write (an imported suite) is refused.
    imported = tmp_path / "imported"
    imported.mkdir()
    (imported / "test.txt").write_text("floor-1\n")
    line = cli_error(capsys, *args[:-1], imported, prefix=None)
    assert "already holds a suite (test.txt) that navkit scene generate did not write" in line, line
    assert sorted(p.name for p in imported.iterdir()) == ["test.txt"]
    # With --overwrite a suite of other settings replaces it.
    code, _, err = run_main(capsys, *args[:-2], "--seed", 1, "-o", out, "--overwrite")
    assert code == 0, err


# --------------------------------------------------------------------------- Ctrl-C and --debug


def test_ctrl_c_exits_130(small_scene, tmp_path, capsys, monkeypatch):
    import navkit.stages.show

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(navkit.stages.show, "show", interrupted)
    code, out, err = run_main(capsys, "show", small_scene, "-o", tmp_path / "x.png")
    assert code == 130
    assert err.strip().startswith("navkit: interrupted;") and "Traceback" not in err


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_before_or_after_the_command_shows_the_traceback(tmp_path, capsys, where):
    bogus = tmp_path / "notes.txt"
    bogus.write_text("x")
    args = ["--debug", "inspect", bogus] if where == "before" else ["inspect", bogus, "--debug"]
    before = os.environ.get("NAVKIT_DEBUG")
    code, out, err = run_main(capsys, *args)
    assert code == 1
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith("navkit: error: ")
    assert os.environ.get("NAVKIT_DEBUG") == before  # for this run only
    # Without it: the one line.
    assert "Traceback" not in run_main(capsys, "inspect", bogus)[2]


def test_every_command_takes_debug(capsys):
    from test_cli import COMMAND_PATHS

    for path in COMMAND_PATHS:
        if path:
            result = CliRunner().invoke(cli, [*path, "--help"])
            assert result.exit_code == 0 and "--debug" in result.output, path
    assert main(["map", "--debug", "--help"]) == 0


# --------------------------------------------------------------------------- help


def test_every_option_of_every_command_has_a_description():
    from test_cli import COMMAND_PATHS

    for path in COMMAND_PATHS:
        command = cli
        for name in path:
            command = command.commands[name]
        for param in command.params:
            if param.param_type_name == "option":
                assert param.help, (path, param.opts)
    result = CliRunner().invoke(cli, ["train", "--help"])
    text = " ".join(result.output.split())
    for option, words in (("--epochs", "Passes over the training samples"), ("--batch-size", "Samples per optimizer"),
                          ("--lr", "learning rate")):
        assert option in text and words in text, option


def test_inspect_of_an_episodes_file_names_min_mean_max(small_scene, tmp_path, capsys):
    path = tmp_path / "e.json.gz"
    assert main(["episodes", str(small_scene), "-n", "4", "-o", str(path)]) == 0
    geodesic = [e["info"]["geodesic_distance"] for e in json.loads(gzip.open(path).read())["episodes"]]
    code, out, _ = run_main(capsys, "inspect", path)
    assert code == 0
    line = next(line for line in out.splitlines() if line.startswith("geodesic_m:"))
    assert line == f"geodesic_m: min {min(geodesic):.2f}, mean {np.mean(geodesic):.2f}, max {max(geodesic):.2f}"
    code, out, _ = run_main(capsys, "inspect", path, "--json")
    assert json.loads(out)["geodesic_m"] == {"min": pytest.approx(min(geodesic)),
                                             "mean": pytest.approx(np.mean(geodesic)),
                                             "max": pytest.approx(max(geodesic))}


def test_one_episodes_file_over_two_suites(small_scene, tmp_path, capsys):
    """episodes --scenes-dir writes scene ids as paths under it, so one file can hold two suites,
    even with a scene name in both; each scene's episodes are those of a file of its own suite,
    and eval resolves every id under that folder. Without it the same call is refused, unwritten."""
    suites = tmp_path / "suites"
    for suite in ("real", "generated"):
        (suites / suite).mkdir(parents=True)
        (suites / suite / "small").symlink_to(small_scene, target_is_directory=True)
        (suites / suite / "val.txt").write_text("small\n")
    alone = tmp_path / "alone.json.gz"
    assert main(["episodes", str(small_scene), "-n", "3", "--seed", "4", "-o", str(alone)]) == 0
    mixed = tmp_path / "mixed.json.gz"
    code, _, err = run_main(capsys, "episodes", suites / "real", suites / "generated", "--split", "val", "-n", "3",
                            "--seed", "4", "-o", mixed)
    assert code == 2 and "2 folders" in err and "--scenes-dir" in err and not mixed.exists()
    code, _, err = run_main(capsys, "episodes", small_scene, "-n", "3", "--scenes-dir", suites, "-o", mixed)
    assert code == 2 and "not under it" in err and not mixed.exists()
    assert main(["episodes", str(suites / "real"), str(suites / "generated"), "--split", "val", "-n", "3",
                 "--seed", "4", "--scenes-dir", str(suites), "-o", str(mixed)]) == 0
    own = json.loads(gzip.open(alone).read())["episodes"]
    both = json.loads(gzip.open(mixed).read())["episodes"]
    assert [e["scene_id"] for e in both] == ["real/small"] * 3 + ["generated/small"] * 3
    assert [e["episode_id"] for e in both] == [str(i) for i in range(6)]
    drop = ("episode_id", "scene_id")
    assert [{k: v for k, v in e.items() if k not in drop} for e in both] == \
        [{k: v for k, v in e.items() if k not in drop} for e in own] * 2
    out = tmp_path / "known"
    assert main(["eval", "--planner", "known", "--scenes-dir", str(suites), "--episodes", str(mixed), "-o",
                 str(out)]) == 0
    rows = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert sorted(r["scene_id"] for r in rows) == sorted(e["scene_id"] for e in both)
    assert all(r["success"] for r in rows)
    # Through a link to the suites folder, and in Habitat's form: the ids are paths of mesh.glb.
    (tmp_path / "link").symlink_to(suites, target_is_directory=True)
    habitat = tmp_path / "habitat.json.gz"
    assert main(["episodes", str(suites / "real"), str(suites / "real" / "small"), "-n", "3",
                 "--seed", "4", "--scenes-dir", str(tmp_path / "link"), "--scene-id-form", "habitat",
                 "-o", str(habitat)]) == 0
    ids = [e["scene_id"] for e in json.loads(gzip.open(habitat).read())["episodes"]]
    assert ids == ["real/small/mesh.glb"] * 3  # the scene given twice is sampled once
