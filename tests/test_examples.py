"""The shell scripts in examples/ run as written: the short one here, the long ones by hand, with
every command and option they call checked against the CLI here."""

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


def _invocations(script: Path):
    """(words, options) of each ``$NAVKIT ...`` call in a shell script, continuation lines
    joined: the words after ``$NAVKIT`` and the long options among them."""
    text = script.read_text().replace("\\\n", " ")
    for line in text.splitlines():
        at = line.find("$NAVKIT ")
        if at < 0:
            continue
        words = line[at:].split()[1:]
        yield words, [w.split("=")[0] for w in words if w.startswith("--")]


def _problems(script: Path) -> tuple[list[str], int]:
    """Calls of ``script`` to a command or option the CLI lacks, and how many calls it checked."""
    import click

    from navkit.cli.main import cli

    problems, checked = [], 0
    for words, options in _invocations(script):
        command, path = cli, []
        while isinstance(command, click.Group):
            path.append(words[len(path)] if len(path) < len(words) else "")
            command = command.get_command(None, path[-1])
        if command is None:
            problems.append(f"{script.name}: no command navkit {' '.join(path)}")
            continue
        known = {opt for param in command.params for opt in (*param.opts, *param.secondary_opts)}
        problems += [f"{script.name}: navkit {' '.join(path)} has no {o}" for o in options if o not in known]
        checked += 1
    return problems, checked


def test_every_example_calls_real_commands_and_options():
    """The long examples are run by hand; this keeps each of their calls in step with the CLI:
    a renamed command or option fails here, not on a user's machine."""
    scripts = sorted((ROOT / "examples").glob("*.sh"))
    assert len(scripts) >= 3
    checked = 0
    for script in scripts:
        problems, n = _problems(script)
        assert not problems
        checked += n
    assert checked >= 20


def test_the_check_catches_a_wrong_command_or_option(tmp_path):
    bad = tmp_path / "bad.sh"
    bad.write_text('$NAVKIT train data/*.zarr --epochz 2 \\\n  -o m.pt\n$NAVKIT scene generate --count 2 -o s\n'
                   '$NAVKIT trian x.zarr -o m.pt\n')
    assert [options for _, options in _invocations(bad)] == [["--epochz"], ["--count"], []]
    problems, checked = _problems(bad)
    assert problems == ["bad.sh: navkit train has no --epochz", "bad.sh: no command navkit trian"]
    assert checked == 2
