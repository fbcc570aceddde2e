"""navkit compare: paired differences of eval runs, checked against figures worked out by hand
on hand-written episode rows."""

import json
import re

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
    low, high = figures["delta"]["spl"]["ci_low"], figures["delta"]["spl"]["ci_high"]
    assert -5.0 <= low <= 18.875 <= high <= 70.0 and low < high  # within the least and largest difference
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
    same = compare_runs([a, a])["comparisons"][0]["all"]
    assert same["delta"]["spl"]["ci_low"] == same["delta"]["spl"]["ci_high"] == 0.0
    assert same["ahead"] == same["behind"] == 0


def test_missing_and_invalid_episodes_are_left_out_with_a_warning(tmp_path):
    a = write_run(tmp_path / "a", [row("s", 0, 1.0, 0.5), row("s", 1, 1.0, 0.5), row("s", 2, 1.0, 0.5)])
    b = write_run(tmp_path / "b", [row("s", 0, 1.0, 0.7), {"scene_id": "s", "episode_id": "1", "valid": False}],
                  episodes_sha="def")
    result = compare_runs([a, b])
    assert result["episodes"] == 1
    assert result["comparisons"][0]["all"]["delta"]["spl"]["mean"] == pytest.approx(20.0)
    text = " ".join(result["warnings"])
    assert "different episodes files" in text and "1 episodes that another run lacks" in text
    assert "1 episodes invalid" in text


def test_group_of():
    assert group_of("real/10-0", re.compile(r"^([^/]+)/")) == "real"
    assert group_of("gen-home-0002", re.compile("home|campus")) == "home"
    assert group_of("apartment", re.compile("(home|campus)")) == "(other)"


def test_bad_input_is_one_line(tmp_path, runs, capsys):
    base, lsp = runs
    with pytest.raises(NavkitError, match="at least two"):
        compare_runs([base])
    with pytest.raises(NavkitError, match="not an eval run"):
        compare_runs([base, tmp_path])
    other = write_run(tmp_path / "other", [row("elsewhere", 9, 1.0, 0.5)])
    with pytest.raises(NavkitError, match="share no episode"):
        compare_runs([base, other])
    code, _, err = run_main(capsys, "compare", base, lsp, "--group", "(home")
    assert code == 2 and "not a regular expression" in err
    code, out, _ = run_main(capsys, "compare", base, lsp, "--group", "(home|campus)")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("4 episodes valid in every run")
    assert any(line.startswith("group home (2 episodes)") for line in lines)
    assert any(str(lsp) in line and "+18.9 [" in line for line in lines)
    code, out, _ = run_main(capsys, "compare", base, lsp, "--json")
    assert code == 0 and json.loads(out)["comparisons"][0]["all"]["ahead"] == 2


def test_png_is_written_once(runs, tmp_path, capsys):
    base, lsp = runs
    png = tmp_path / "paired.png"
    code, _, _ = run_main(capsys, "compare", base, lsp, "--group", "(home|campus)", "--png", png)
    assert code == 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    before = png.read_bytes()
    code, _, err = run_main(capsys, "compare", base, lsp, "--png", png)
    assert code == 1 and "--overwrite" in err and png.read_bytes() == before
    assert run_main(capsys, "compare", base, lsp, "--png", png, "--overwrite")[0] == 0
