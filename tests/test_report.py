import json

import pytest

from navkit.model import FrontierUNet, ModelConfig, save_checkpoint
from navkit.stages.report import write_report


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


def test_rows_of_lsp_with_some_true_estimates_are_named_by_them(tmp_path):
    full = _summary(tmp_path / "a" / "summary.json", "lsp-truth", "built", 95.0)
    ps = json.loads(_summary(tmp_path / "b" / "summary.json", "lsp-truth", "oracle", 94.0).read_text())
    ps["truth"] = ["ps"]
    (tmp_path / "b" / "summary.json").write_text(json.dumps(ps))
    distances = json.loads(_summary(tmp_path / "c" / "summary.json", "lsp-truth", "built", 89.0).read_text())
    distances["truth"] = ["rs", "re"]
    (tmp_path / "c" / "summary.json").write_text(json.dumps(distances))
    rows = write_report([tmp_path / "c" / "summary.json", tmp_path / "b" / "summary.json", full], tmp_path / "out")
    assert [row["name"] for row in rows] == ["LSP, true P_S/R_S/R_E", "LSP, true R_S/R_E", "LSP*, true P_S"]
    assert rows[1]["truth"] == ["rs", "re"] and "truth" not in rows[0]


def test_rows_with_ps_noise_or_a_detour_bound_say_so(tmp_path):
    noisy = json.loads(_summary(tmp_path / "a" / "summary.json", "lsp-truth", "oracle", 90.0).read_text())
    noisy["ps_noise"] = 2.0
    noisy["max_detour"] = 1.0
    noisy["fallback_after"] = 3.0
    noisy["max_re"] = 20.0
    noisy["ps_bias"] = 2.0
    noisy["estimate_once"] = True
    (tmp_path / "a" / "summary.json").write_text(json.dumps(noisy))
    plain = _summary(tmp_path / "b" / "summary.json", "lsp-truth", "oracle", 95.0)
    rows = write_report([tmp_path / "a" / "summary.json", plain], tmp_path / "out")
    by_name = {row["name"]: row for row in rows}
    noisy_name = ("LSP*, true P_S/R_S/R_E, P_S noise 2, detour bound 1, optimistic after 3x, R_E capped at 20 m, "
                  "P_S logit +2, estimated once per frontier")
    assert set(by_name) == {noisy_name, "LSP*, true P_S/R_S/R_E"}
    assert by_name[noisy_name]["ps_noise"] == 2.0 and by_name[noisy_name]["max_detour"] == 1.0
    assert by_name[noisy_name]["fallback_after"] == 3.0 and by_name[noisy_name]["max_re"] == 20.0
    plain_row = by_name["LSP*, true P_S/R_S/R_E"]
    assert "ps_noise" not in plain_row and "max_detour" not in plain_row and plain_row["spl"] == 95.0
    assert "fallback_after" not in plain_row and "max_re" not in plain_row
    assert by_name[noisy_name]["estimate_once"] is True and "estimate_once" not in plain_row
    assert by_name[noisy_name]["ps_bias"] == 2.0 and "ps_bias" not in plain_row


def test_add_puts_named_rows_into_an_earlier_table_and_keeps_its_note(tmp_path):
    model = save_checkpoint(tmp_path / "model.pt", FrontierUNet(ModelConfig(base_channels=4, depth=1, downsample=2)),
                            metrics={"train_samples": 7}, epoch=1)
    out = tmp_path / "out"
    write_report([_summary(tmp_path / "opt" / "summary.json", "optimistic", "built", 90.0),
                  _summary(tmp_path / "lsp" / "summary.json", "lsp", "built", 80.0)], out, model=model)
    note = "Model: " + str(model) + " (trained on 7 samples for 1 epoch)."
    assert (out / "table1.md").read_text().rstrip().endswith(note)
    tuned = save_checkpoint(tmp_path / "ft.pt", FrontierUNet(ModelConfig(base_channels=4, depth=1, downsample=2)),
                            metrics={"train_samples": 8}, epoch=2, training={"init": {"path": "model.pt"}})
    write_report([tmp_path / "lsp"], tmp_path / "ft-out", model=tuned)
    assert (tmp_path / "ft-out" / "table1.md").read_text().rstrip().endswith(
        f"Model: {tuned} (fine-tuned from model.pt on 8 samples for 2 epochs).")
    # A better LSP run replaces the row of its name where it stands; a new row follows.
    rows = write_report([_summary(tmp_path / "lsp2" / "summary.json", "lsp", "built", 85.0),
                         _summary(tmp_path / "ft" / "summary.json", "lsp", "oracle", 88.0)], out, add=True,
                        names=["LSP-UNet", "LSP-UNet*, fine-tuned"])
    assert [(row["name"], row["spl"]) for row in rows] == [("Optimistic", 90.0), ("LSP-UNet", 85.0),
                                                            ("LSP-UNet*, fine-tuned", 88.0)]
    assert json.loads((out / "table1.json").read_text()) == rows
    table = (out / "table1.md").read_text()
    assert "| LSP-UNet*, fine-tuned | oracle | 20 | 100.0 [100.0, 100.0] | 88.0 [87.0, 89.0] |" in table
    assert "80.0 [79.0, 81.0]" not in table and table.rstrip().endswith(note)


def test_add_needs_a_table_and_names_must_match_the_summaries(tmp_path):
    from navkit.errors import BadArgument, NavkitError

    one = _summary(tmp_path / "a" / "summary.json", "optimistic", "built", 90.0)
    with pytest.raises(NavkitError, match="holds no table to add to"):
        write_report([one], tmp_path / "empty", add=True)
    with pytest.raises(BadArgument, match=r"one name per summary \(1 summaries, 2 names\)"):
        write_report([one], tmp_path / "out", names=["a", "b"])
    assert not (tmp_path / "empty").exists() and not (tmp_path / "out").exists()


def test_what_is_not_a_run_with_valid_episodes_is_refused_before_anything_is_written(tmp_path):
    from navkit.errors import NavkitError

    good = _summary(tmp_path / "opt" / "summary.json", "optimistic", "built", 90.0)
    episodes = tmp_path / "test.json"
    episodes.write_text(json.dumps({"episodes": [{"episode_id": "0"}]}))
    empty = tmp_path / "empty" / "summary.json"
    empty.parent.mkdir()
    empty.write_text(json.dumps({"planner": "optimistic", "map": "built", "num_valid": 0, "num_invalid": 3,
                                 "success": None, "spl": None, "softspl": None}))
    (tmp_path / "bare").mkdir()
    # Stopped before its last episode: no summary yet, or one left by an earlier, shorter run.
    stopped = tmp_path / "stopped"
    stopped.mkdir()
    (stopped / "run.json").write_text(json.dumps({"kind": "eval_run", "num_episodes": 3}))
    (stopped / "episodes.jsonl").write_text('{"episode_id": "0"}\n{"episode_id": "1"}\n')
    resumed = _summary(tmp_path / "resumed" / "summary.json", "optimistic", "built", 90.0).parent
    (resumed / "run.json").write_text(json.dumps({"kind": "eval_run", "num_episodes": 3}))
    (resumed / "episodes.jsonl").write_text('{"episode_id": "0"}\n')
    (tmp_path / "m.pt").write_bytes(b"\x80\x02binary")
    cases = [([stopped], r"stopped is an unfinished eval run \(2 of 3 episodes\); rerun its navkit eval"),
             ([good, resumed / "summary.json"], r"resumed is an unfinished eval run \(1 of 3 episodes\)"),
             ([tmp_path / "m.pt"], "m.pt is a model checkpoint; pass it with --model"),
             ([good, episodes], "test.json is not an eval summary; pass the results folder"),
             ([empty], r"holds no valid episode \(3 invalid"),
             ([tmp_path / "bare"], "bare holds no summary.json"),
             ([good, tmp_path / "opt"], "opt/summary.json is given twice")]
    for paths, message in cases:
        with pytest.raises(NavkitError, match=message):
            write_report(paths, tmp_path / "out")
        assert not (tmp_path / "out").exists()


def test_rows_need_their_own_names_and_the_note_a_model_that_made_one(tmp_path):
    """Two runs of one planner on one map make two rows of one name, which --add could not tell
    apart: refused, as is an empty --name. A --model that none of the runs recorded (run.json)
    would describe a checkpoint that made no row: refused; one of several models is kept."""
    from navkit.artifacts import describe_input, write_json
    from navkit.errors import BadArgument, NavkitError

    twice = [_summary(tmp_path / "a" / "summary.json", "optimistic", "built", 90.0),
             _summary(tmp_path / "b" / "summary.json", "optimistic", "built", 91.0)]
    with pytest.raises(NavkitError, match=r"the runs .*a and .*b would both make the row 'Optimistic'") as info:
        write_report(twice, tmp_path / "out")
    assert not isinstance(info.value, BadArgument)  # no --name was given, so none is blamed
    # The runs named are the clashing ones, whatever the table's order of rows.
    known = _summary(tmp_path / "k" / "summary.json", "known", "oracle", 99.0)
    with pytest.raises(NavkitError, match=r"the runs \S*/a and \S*/b would both make") as info:
        write_report([known, *twice], tmp_path / "out")
    assert "/k " not in str(info.value)
    third = _summary(tmp_path / "c" / "summary.json", "optimistic", "built", 92.0)
    with pytest.raises(NavkitError, match=r"the runs \S*/a, \S*/b and \S*/c would all make the row 'Optimistic'"):
        write_report([*twice, known, third], tmp_path / "out")
    with pytest.raises(BadArgument, match="two runs make rows named 'Same'"):
        write_report(twice, tmp_path / "out", names=["Same", "Same"])
    with pytest.raises(NavkitError, match="must not be empty"):
        write_report(twice, tmp_path / "out", names=["Optimistic, val", " "])
    assert not (tmp_path / "out").exists()
    write_report(twice, tmp_path / "out", names=["Optimistic, test", "Optimistic, val"])

    used = save_checkpoint(tmp_path / "used.pt", FrontierUNet(ModelConfig(base_channels=4, depth=1, downsample=2)))
    other = save_checkpoint(tmp_path / "other.pt", FrontierUNet(ModelConfig(base_channels=2, depth=1, downsample=2)))
    lsp = _summary(tmp_path / "lsp" / "summary.json", "lsp", "built", 80.0)
    write_json(tmp_path / "lsp" / "run.json", {"config": {"model": str(used)}, "inputs": [describe_input(used)]})
    opt = _summary(tmp_path / "opt" / "summary.json", "optimistic", "built", 90.0)
    with pytest.raises(NavkitError, match=r"other.pt made none of these rows \(the run in .*lsp used .*used.pt\)"):
        write_report([lsp, opt], tmp_path / "t1", model=other)
    assert not (tmp_path / "t1").exists()
    write_report([lsp, opt], tmp_path / "t2", model=used)
    assert "Model: " in (tmp_path / "t2" / "table1.md").read_text() and " used " not in \
        (tmp_path / "t2" / "table1.md").read_text()
    # A row of another model is named in the note, with the model it used.
    ft = _summary(tmp_path / "ft" / "summary.json", "lsp", "oracle", 85.0)
    write_json(tmp_path / "ft" / "run.json", {"config": {"model": str(other)}, "inputs": [describe_input(other)]})
    write_report([lsp, opt, ft], tmp_path / "t3", model=used)
    assert f"Row 'LSP-UNet*' used {other}." in (tmp_path / "t3" / "table1.md").read_text()
    # Names that hold commas stay readable: each is quoted.
    from navkit.stages.report import _other_models

    assert _other_models("a", [("m.pt", "b"), ("m.pt", "b"), ("n.pt", "c")],
                         ["LSP-UNet, shipped", "LSP-UNet*, shipped", "X"]) == \
        " Rows 'LSP-UNet, shipped' and 'LSP-UNet*, shipped' used m.pt. Row 'X' used n.pt."


def _run_record(folder, episodes_path, sha):
    (folder / "run.json").write_text(json.dumps({"kind": "eval_run", "config": {"episodes": str(episodes_path)},
                                                 "inputs": [{"path": str(episodes_path), "sha256": sha}]}))


def test_rows_run_on_different_episode_files_are_warned_of(tmp_path, capsys):
    """Each row records the episodes file its run.json names (and its hash); a table whose rows
    were run on different files says so, naming each file's rows, also when --add brings them
    together; rows of one file (or runs that record none) do not."""
    from conftest import run_main

    opt = _summary(tmp_path / "opt" / "summary.json", "optimistic", "built", 90.0)
    lsp = _summary(tmp_path / "lsp" / "summary.json", "lsp", "built", 80.0)
    old = _summary(tmp_path / "old" / "summary.json", "known", "known", 96.0)  # records no run.json
    _run_record(opt.parent, "test.json.gz", "a" * 64)
    _run_record(lsp.parent, "test.json.gz", "a" * 64)
    code, _, err = run_main(capsys, "report", opt, lsp, old, "-o", tmp_path / "same")
    assert code == 0 and "warning" not in err
    rows = json.loads((tmp_path / "same" / "table1.json").read_text())
    by_name = {row["name"]: row for row in rows}
    assert by_name["Optimistic"]["episodes_file"] == "test.json.gz"
    assert by_name["LSP-UNet"]["episodes_sha256"] == "a" * 64
    assert "episodes_sha256" not in by_name["Known map (upper bound)"]

    _run_record(lsp.parent, "val.json.gz", "b" * 64)
    code, _, err = run_main(capsys, "report", opt, lsp, "-o", tmp_path / "mixed")
    assert code == 0
    assert ("navkit: warning: the rows were run on 2 different episode files: test.json.gz (Optimistic); "
            "val.json.gz (LSP-UNet)") in err
    # --add: the new row's file differs from the kept rows' file.
    other = _summary(tmp_path / "ft" / "summary.json", "lsp", "oracle", 85.0)
    _run_record(other.parent, "val.json.gz", "b" * 64)
    code, _, err = run_main(capsys, "report", other, "--add", "-o", tmp_path / "same")
    assert code == 0
    assert "2 different episode files: test.json.gz (Optimistic, LSP-UNet); val.json.gz (LSP-UNet*)" in err


def test_rows_of_other_episode_counts_and_rows_replaced_by_add_are_warned_of(tmp_path, capsys):
    from conftest import run_main

    opt = _summary(tmp_path / "opt" / "summary.json", "optimistic", "built", 90.0)
    short = _summary(tmp_path / "short" / "summary.json", "lsp", "built", 80.0)
    short.write_text(json.dumps({**json.loads(short.read_text()), "num_valid": 3, "num_invalid": 1}))
    code, _, err = run_main(capsys, "report", opt, "-o", tmp_path / "t")
    assert code == 0 and "warning" not in err
    code, _, err = run_main(capsys, "report", short, "--add", "-o", tmp_path / "t")
    assert code == 0 and "the rows cover different numbers of episodes (Optimistic 20, LSP-UNet 4)" in err
    assert "replaced" not in err
    again = _summary(tmp_path / "again" / "summary.json", "lsp", "built", 81.0)
    code, _, err = run_main(capsys, "report", again, "--add", "-o", tmp_path / "t")
    assert code == 0 and "--add replaced the table's row 'LSP-UNet' (3 valid episodes) with this run's (20)" in err
    assert [row["name"] for row in json.loads((tmp_path / "t" / "table1.json").read_text())] == \
        ["Optimistic", "LSP-UNet"] and "different numbers" not in err


def test_an_existing_table_is_refused_before_anything_is_written(tmp_path, capsys):
    from conftest import run_main

    opt = _summary(tmp_path / "opt" / "summary.json", "optimistic", "built", 90.0)
    out = tmp_path / "out"
    out.mkdir()
    (out / "table1.png").write_bytes(b"an earlier picture")
    code, stdout, err = run_main(capsys, "report", opt, "-o", out)
    assert code == 1 and "table1.png already exists; pass --overwrite" in err
    assert stdout == ""  # no table printed for a refused run
    assert sorted(p.name for p in out.iterdir()) == ["table1.png"]
    assert run_main(capsys, "report", opt, "-o", out, "--overwrite")[0] == 0


def test_inspect_reads_a_table_a_row_a_line(tmp_path, capsys):
    from conftest import run_main

    write_report([_summary(tmp_path / "opt" / "summary.json", "optimistic", "built", 90.0),
                  _summary(tmp_path / "lsp" / "summary.json", "lsp", "built", 80.5)], tmp_path / "out")
    code, out, _ = run_main(capsys, "inspect", tmp_path / "out" / "table1.json")
    assert code == 0 and "kind: report_table" in out
    assert "  LSP-UNet: success 100.0, SPL 80.5, SoftSPL 80.5 (%) on 20 episodes" in out
    assert "table1.md holds the table" in out
    # The report's folder reads as its table.
    code, folder_out, _ = run_main(capsys, "inspect", tmp_path / "out")
    assert code == 0 and f"path: {tmp_path / 'out'}\n" in folder_out and "kind: report_table" in folder_out
    assert "  LSP-UNet: success 100.0, SPL 80.5, SoftSPL 80.5 (%) on 20 episodes" in folder_out

