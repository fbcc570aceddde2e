"""The README's tour pastes: its lines run in order, as a script, from a fresh working folder.

The test makes the sizes smaller still (one episode per test scene, one trial a scene, short
trials, one epoch, two episodes an eval) so that it costs a minute or two; every command and
every option of the tour is run as written otherwise.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: (pattern, replacement) applied to the tour: smaller sizes, same commands.
SMALLER = [
    (r"--count 6 --split 3:1:2", "--count 4 --split 2:1:1"),
    (r"(episodes suite/ --split test) -n 3", r"\1 -n 1"),
    (r"--trials \d+", "--trials 1"),
    (r"--max-steps \d+", "--max-steps 40"),
    (r"--epochs \d+", "--epochs 1"),
    (r"(navkit eval [^\n]*)", r"\1 --limit 2 --max-steps 80"),
    (r"(navkit tune \S+)", r"\1 --limit 1 --max-steps 60"),
]


def tour_script() -> str:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- tour:begin -->\s*```sh\n(.*?)```\s*<!-- tour:end -->", text, flags=re.S)
    assert block, "README.md has no tour block between <!-- tour:begin --> and <!-- tour:end -->"
    script = block.group(1)
    for pattern, replacement in SMALLER:
        script, count = re.subn(pattern, replacement, script)
        assert count, f"the tour no longer has {pattern!r}; update SMALLER"
    return script


def test_the_readme_tour_runs_in_order(tmp_path):
    script = tour_script()
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    bin_dir = Path(sys.executable).parent
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}")
    result = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=tmp_path, env=env,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["examples", "out"]  # the clone's root stays clean
    tour = tmp_path / "out" / "tour"
    for name in ("apt0.png", "frames.png", "map.png", "sample.png", "plan.png", "model.pt", "model-r1.pt",
                 "model-s8.pt", "model-tuned.pt", "results/table1.md", "results/table1.png", "scenes/office/scene.json"):
        assert (tour / name).exists(), name
    table = (tour / "results" / "table1.md").read_text()
    for row in ("| Optimistic |", "| LSP-UNet |", "| Optimistic* |", "| Known map (upper bound) |",
                "| LSP, true P_S/R_S/R_E |", "| LSP, true P_S |"):
        assert row in table, row
