"""navkit compare: paired differences of eval runs, checked against figures worked out by hand
on hand-written episode rows."""

import itertools
import json
import re

import numpy as np

import pytest

from conftest import run_main
from navkit.errors import NavkitError
from navkit.stages.compare import compare_runs, group_of


def write_run(folder, rows, episodes_sha="abc"):
    folder.mkdir(parents=True)
    (folder / "episodes.jsonl").write_text("".join(json.dumps(row) + "\n" for row in rows))
    (folder / "run.json").write_text(json.dumps({"kind": "eval_run", "inputs": [{"path": "e.json.gz",
                                                                                 "sha256": episodes_sha}]}))
    return folder


def row(scene, episode, success, spl, softspl=None, **extra):
    return {"scene_id": scene, "episode_id": str(episode), "success": success, "spl": spl,
            "softspl": spl if softspl is None else softspl, **extra}


@pytest.fixture
def runs(tmp_path):
    base = write_run(tmp_path / "opt", [row("home-1", 0, 1.0, 0.80), row("home-1", 1, 1.0, 0.60),
                                        row("campus-2", 2, 0.0, 0.00), row("campus-2", 3, 1.0, 0.90)])
    # Listed in another order, as a resumed run writes them: pairing is by (scene_id, episode_id).
    lsp = write_run(tmp_path / "lsp", [row("campus-2", 3, 1.0, 0.85), row("home-1", 0, 1.0, 0.90),
                                       row("campus-2", 2, 1.0, 0.70), row("home-1", 1, 1.0, 0.605)])
    return base, lsp


def test_paired_means_counts_and_groups(runs):
    base, lsp = runs
    result = compare_runs([base, lsp], group="(home|campus)")
    figures = result["comparisons"][0]["all"]
    assert result["episodes"] == 4 and not result["warnings"]
    # SPL differences by hand: +10, +0.5, +70, -5 points.
    assert figures["base"]["spl"] == pytest.approx(57.5)
    assert figures["run"]["spl"] == pytest.approx(76.375)
    assert figures["delta"]["spl"]["mean"] == pytest.approx(18.875)
    assert figures["delta"]["success"]["mean"] == pytest.approx(25.0)
    # The exact bootstrap distribution of a mean of 4 differences: all 4^4 equally likely resamples.
    resampled = np.array(list(itertools.product([10.0, 0.5, 70.0, -5.0], repeat=4))).mean(axis=1)
    exact = np.quantile(resampled, [0.025, 0.975])
    low, high = figures["delta"]["spl"]["ci_low"], figures["delta"]["spl"]["ci_high"]
    assert (low, high) == pytest.approx(tuple(exact), abs=2.0)  # 10,000 draws of 256 outcomes
    assert (figures["ahead"], figures["behind"]) == (2, 1)  # +0.5 points is within the 1-point margin
    home, campus = (result["comparisons"][0]["groups"][name] for name in ("home", "campus"))
    assert home["episodes"] == campus["episodes"] == 2
    assert home["delta"]["spl"]["mean"] == pytest.approx(5.25)
    assert campus["delta"]["spl"]["mean"] == pytest.approx(32.5)
    assert compare_runs([base, lsp], margin=0.001)["comparisons"][0]["all"]["ahead"] == 3


def test_a_constant_difference_has_a_point_interval(tmp_path):
    a = write_run(tmp_path / "a", [row("s", i, 1.0, 0.5 + 0.1 * i) for i in range(4)])
    b = write_run(tmp_path / "b", [row("s", i, 1.0, 0.6 + 0.1 * i) for i in range(4)])
    delta = compare_runs([a, b])["comparisons"][0]["all"]["delta"]["spl"]
    assert (delta["mean"], delta["ci_low"], delta["ci_high"]) == pytest.approx((10.0, 10.0, 10.0))
    copy = write_run(tmp_path / "copy", [row("s", i, 1.0, 0.5 + 0.1 * i) for i in range(4)])
    same = compare_runs([a, copy])["comparisons"][0]["all"]
    assert same["delta"]["spl"]["ci_low"] == same["delta"]["spl"]["ci_high"] == 0.0
    assert same["ahead"] == same["behind"] == 0


def test_missing_invalid_and_repeated_episodes_are_left_out_with_a_warning(tmp_path):
    a = write_run(tmp_path / "a", [row("s", 0, 1.0, 0.5), row("s", 1, 1.0, 0.5), row("s", 2, 1.0, 0.5),
                                   {"scene_id": "s", "episode_id": "3", "valid": False}])
    b = write_run(tmp_path / "b", [row("s", 0, 0.0, 0.0), row("s", 0, 1.0, 0.7),
                                   {"scene_id": "s", "episode_id": "1", "valid": False}, row("s", 3, 1.0, 0.9)],
                  episodes_sha="def")
    c = write_run(tmp_path / "c", [row("s", i, 1.0, 0.6) for i in range(4)])
    result = compare_runs([a, b, c])
    assert result["episodes"] == 1  # only episode 0 is in every run and valid in all
    assert [entry["all"]["delta"]["spl"]["mean"] for entry in result["comparisons"]] == pytest.approx([20.0, 10.0])
    text = " | ".join(result["warnings"])
    assert "different episodes files" in text
    assert f"{tmp_path / 'b'}: 1 row repeating an earlier episode" in text  # the last row of it is used
    assert f"{tmp_path / 'a'}: 1 episode that another run lacks" in text
    assert "2 episodes invalid in some run" in text  # 1 (invalid in b) and 3 (in a)


def test_other_episodes_under_the_same_ids_are_refused(tmp_path):
    a = write_run(tmp_path / "a", [row("s", 0, 1.0, 0.5, d0=4.0), row("s", 1, 1.0, 0.5, d0=7.25)])
    b = write_run(tmp_path / "b", [row("s", 0, 1.0, 0.5, d0=4.0), row("s", 1, 1.0, 0.5, d0=9.5)])
    with pytest.raises(NavkitError, match=r"differs in 1 episode, first s #1"):
        compare_runs([a, b])


def test_runs_of_the_two_scene_id_forms_pair_and_a_run_given_twice_is_refused(runs, tmp_path):
    """navkit episodes --scene-id-form habitat writes "home-1/mesh.glb" for "home-1": the same
    episodes, so they pair; comparing a run with itself would read 0 everywhere."""
    base, _ = runs
    habitat = write_run(tmp_path / "habitat", [row("home-1/mesh.glb", 0, 1.0, 0.70), row("home-1/mesh.glb", 1, 1.0, 0.60),
                                               row("campus-2/mesh.glb", 2, 1.0, 0.50),
                                               row("campus-2/mesh.glb", 3, 1.0, 0.90)])
    result = compare_runs([base, habitat])
    assert result["episodes"] == 4
    assert result["comparisons"][0]["all"]["delta"]["spl"]["mean"] == pytest.approx(10.0)  # (-10 + 0 + 50 + 0) / 4
    with pytest.raises(NavkitError, match="opt is given twice; give each run once"):
        compare_runs([base, base / "episodes.jsonl", habitat])


def test_group_of():
    assert group_of("real/10-0", re.compile(r"^([^/]+)/")) == "real"
    assert group_of("gen-home-0002", re.compile("home|campus")) == "home"
    assert group_of("apartment", re.compile("(home|campus)")) == "(other)"
    assert group_of("apartment", re.compile("(home)?")) == "(other)"  # an optional group that took no part


def test_bad_input_is_one_line(tmp_path, runs, capsys):
    base, lsp = runs
    code, _, err = run_main(capsys, "compare", base)
    assert code == 2 and "at least two" in err
    with pytest.raises(NavkitError, match="not an eval run"):
        compare_runs([base, tmp_path])
    (base / "m.pt").write_bytes(b"PK")
    with pytest.raises(NavkitError, match="m.pt is a model checkpoint, not an eval run"):
        compare_runs([base, base / "m.pt"])
    other = write_run(tmp_path / "other", [row("elsewhere", 9, 1.0, 0.5)])
    with pytest.raises(NavkitError, match="share no episode"):
        compare_runs([base, other])
    code, _, err = run_main(capsys, "compare", base, lsp, "--group", "(home")
    assert code == 2 and "not a regular expression" in err
    code, out, _ = run_main(capsys, "compare", base, lsp, "--group", "(home|campus)")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("4 episodes valid in every run")
    titles = [line for line in lines if line.startswith(("all episodes", "group "))]
    assert titles == ["all episodes (4 episodes)", "group campus (2 episodes)", "group home (2 episodes)"]
    assert any(line.split()[:1] == ["lsp"] and "+18.9 [" in line for line in lines)  # the folder's name
    code, out, _ = run_main(capsys, "compare", base, lsp, "--json")
    assert code == 0 and json.loads(out)["comparisons"][0]["all"]["ahead"] == 2
    code, _, err = run_main(capsys, "compare", base, lsp, "--png", tmp_path / "paired.jpg")
    assert code == 1 and "a picture is written as .png" in err and not (tmp_path / "paired.jpg").exists()


def test_an_unfinished_run_and_a_group_matching_nothing_are_warned_of(runs, tmp_path):
    base, lsp = runs
    (lsp / "run.json").write_text(json.dumps({"kind": "eval_run", "inputs": [{"path": "e.json.gz", "sha256": "abc"}],
                                              "num_episodes": 6}))
    result = compare_runs([base, lsp], group="(office)")
    assert f"{lsp} is unfinished (4 of 6 episodes); rerun its navkit eval to finish it" in result["warnings"]
    assert any("--group '(office)' matches no scene_id" in w for w in result["warnings"])
    (lsp / "run.json").write_text(json.dumps({"kind": "eval_run", "inputs": [], "num_episodes": 4}))
    assert compare_runs([base, lsp], group="(home|campus)")["warnings"] == []


def test_png_is_written_once(runs, tmp_path, capsys):
    base, lsp = runs
    png = tmp_path / "paired.png"
    code, out, _ = run_main(capsys, "compare", base, lsp, "--group", "(home|campus)", "--png", png)
    assert code == 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.endswith(f"wrote {png}\n")
    before = png.read_bytes()
    code, _, err = run_main(capsys, "compare", base, lsp, "--png", png)
    assert code == 1 and "--overwrite" in err and png.read_bytes() == before
    assert run_main(capsys, "compare", base, lsp, "--png", png, "--overwrite")[0] == 0


def test_short_names():
    from navkit.stages.compare import short_names

    assert short_names(["a/opt", "b/lsp"]) == ["opt", "lsp"]
    assert short_names(["exp1/lsp", "exp2/lsp"]) == ["exp1/lsp", "exp2/lsp"]  # same folder names: paths


@pytest.mark.parametrize("margin", [float("nan"), float("inf"), 1.0, 5.0, -0.01])
def test_a_margin_that_is_not_a_fraction_of_spl_is_refused(runs, margin):
    from navkit.errors import BadArgument

    base, lsp = runs[:2]
    with pytest.raises(BadArgument, match="SPL being a fraction"):
        compare_runs([base, lsp], margin=margin)


def test_the_picture_of_many_runs_wraps_its_panels_and_keeps_every_label_on_it(runs, tmp_path, capsys, monkeypatch):
    """Six runs against the base: panels three a row, the figure's title clear of the panels'
    titles and each row's x labels clear of the next row's titles."""
    import shutil

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    base, lsp = runs
    others = []
    for k in range(6):
        others.append(tmp_path / f"lsp-variant-{k}")
        shutil.copytree(lsp, others[-1])
    kept = []
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    code, _, err = run_main(capsys, "compare", base, *others, "--png", tmp_path / "many.png")
    assert code == 0, err
    (fig,) = kept
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == 6 and len({round(ax.get_position().y0, 3) for ax in shown}) == 2  # two rows of three
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    title = fig._suptitle.get_window_extent(renderer)
    for ax in shown:  # the figure's title above every panel's, and each x label above the next row's title
        assert title.y0 >= ax.title.get_window_extent(renderer).y1 - 1
    top_row = [ax for ax in shown if ax.get_position().y0 > 0.5]
    bottom_row = [ax for ax in shown if ax.get_position().y0 < 0.5]
    for upper, lower in zip(top_row, bottom_row):
        assert upper.xaxis.label.get_window_extent(renderer).y0 > lower.title.get_window_extent(renderer).y1
    assert fig.get_size_inches()[0] < 16  # not 27 inches wide
    plt.close(fig)
