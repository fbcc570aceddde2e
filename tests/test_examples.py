"""The shell scripts in examples/ run as written (the short one; the long one is run by hand)."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_render_and_map_example_runs(tmp_path):
    bin_dir = Path(sys.executable).parent
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}", NAVKIT=str(bin_dir / "navkit"))
    result = subprocess.run(["bash", str(ROOT / "examples" / "render_and_map.sh"), str(tmp_path / "out")],
                            capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr[-2000:]
    for name in ("scene.png", "frames.png", "map.png", "frames.zarr", "maps.zarr", "frontiers.zarr"):
        assert (tmp_path / "out" / name).exists(), name
    assert "kind: frontiers" in result.stdout
