"""The docs stay true to the code: docs/artifacts.md names every array the stages write, and
no file of the repository points outside it for its design."""

import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from conftest import ROOM_CENTRES, run_cli, write_poses
from navkit.artifacts import open_artifact
from navkit.stages.label import LabelOptions, label_scene

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def written(small_scene, tmp_path_factory):
    """Every artifact kind, written by its stage on the small scene: {kind: path}."""
    out, runner = tmp_path_factory.mktemp("docs"), CliRunner()
    write_poses(out / "poses.json", [{"position": ROOM_CENTRES["A"], "yaw": 0.0},
                                     {"position": ROOM_CENTRES["A"], "yaw": 3.14}])
    run_cli(runner, "render", small_scene, "--poses", out / "poses.json", "--width", 32, "--height", 32,
            "-o", out / "frames.zarr")
    run_cli(runner, "map", out / "frames.zarr", "-o", out / "maps.zarr")
    run_cli(runner, "frontiers", out / "maps.zarr", "-o", out / "frontiers.zarr")
    label_scene(small_scene, out / "dataset.zarr", LabelOptions(trials=1, save_prob=1.0, max_steps=6, seed=0),
                progress=False)
    return {"scene_maps": small_scene / "gt_maps.zarr", "frames": out / "frames.zarr", "maps": out / "maps.zarr",
            "frontiers": out / "frontiers.zarr", "dataset": out / "dataset.zarr"}


def documented_names() -> set[str]:
    """Every `backticked` word of docs/artifacts.md, and the array names of its layout trees
    (the first word of an indented line in a fenced block, as ``    occupancy  (R, C)  uint8``)."""
    text = (ROOT / "docs" / "artifacts.md").read_text()
    names = set(re.findall(r"`([^`\s]+)`", text))
    for block in re.findall(r"```\n(.*?)```", text, flags=re.S):
        names |= set(re.findall(r"^\s+([\w/.-]+)\s+\(", block, flags=re.M))
    return names


@pytest.mark.parametrize("kind", ["scene_maps", "frames", "maps", "frontiers", "dataset"])
def test_artifacts_md_names_every_array(written, kind):
    with open_artifact(written[kind], kind) as artifact:
        names = artifact.array_names()
    assert names, kind
    documented = documented_names()
    missing = [name for name in names if name not in documented and name.split("/")[-1] not in documented]
    assert not missing, f"docs/artifacts.md does not name these {kind} arrays: {missing}"


def test_no_file_points_outside_the_repository_for_its_design():
    tracked = [p for p in ROOT.rglob("*") if p.is_file() and p.suffix in {".py", ".md", ".yaml", ".sh", ".toml"}
               and not any(part.startswith(".") or part in {"out", "work"} for part in p.relative_to(ROOT).parts)]
    offenders = [str(p.relative_to(ROOT)) for p in tracked
                 if re.search(r"\.\./shared|/work/shared|(?<![/\w])DESIGN\.md", p.read_text(errors="replace"))
                 and p.name != "test_docs.py"]
    assert not offenders, offenders
