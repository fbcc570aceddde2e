"""``navkit scene generate``, ``import-mp3d``, ``import-floorplan``, ``stats`` and ``export-glb``:
each one call of :mod:`navkit.stages.scene`."""

import click

from navkit.cli.options import FiniteFloat, WholeHelpGroup, output_opt, overwrite_opt, run_stage
from navkit.scene.generate import SUITE_STYLES


@click.group(cls=WholeHelpGroup)
def scene():
    """Create scene directories (mesh + ground-truth maps).

    \b
    Example:
      navkit scene generate --style office --seed 3 -o scenes/office3
      navkit scene generate --count 90 --split 61:11:18 -o scenes/
    """


@scene.command("generate")
@click.option("--style", type=click.Choice(SUITE_STYLES), default="apartment", show_default=True,
              help="Building style; for suites, 'mixed' alternates apartment and office, 'home-campus' home and "
                   "campus (the benchmark's mix).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed; the same seed gives the same building.")
@click.option("--count", type=click.IntRange(min=1), default=None,
              help="Write a suite of this many scenes into the output folder, with train/val/test lists; "
                   "rerun with the same arguments to resume an interrupted suite (other ones are refused: "
                   "they would deal the lists anew; --overwrite replaces the suite, removing the old suite's scenes).")
@click.option("--split", default=None, help="Suite split TRAIN:VAL:TEST (scaled to --count). [default: 61:11:18]")
@output_opt("Scene directory (or, with --count, the folder of scenes).")
@overwrite_opt
def generate(style, seed, count, split, output, overwrite):
    """Generate a procedural multi-room building with mpcat40 semantics.

    \b
    Example:
      navkit scene generate --style apartment --seed 0 -o scenes/apt0
    """
    from navkit.stages.scene import generate_scenes

    result = run_stage(generate_scenes, output, style=style, seed=seed, count=count, split=split, overwrite=overwrite)
    if count is None:
        click.echo(f"wrote {output}")
    else:
        kept = f" ({result['kept']} kept from an earlier run)" if result.get("kept") else ""
        click.echo(f"wrote {count} scene{'s' if count != 1 else ''}{kept} and train/val/test lists to {output}")


@scene.command("import-mp3d")
@click.argument("scan_dir", type=click.Path(exists=True, file_okay=False))
@click.option("--level", type=click.IntRange(min=0), default=None, help="Keep only this level of the .house file.")
@output_opt("Scene directory to write.")
@overwrite_opt
def import_mp3d_command(scan_dir, level, output, overwrite):
    """Import a Matterport3D scan in Habitat's layout (<scan>_semantic.ply + <scan>.house).

    \b
    Example:
      navkit scene import-mp3d data/mp3d/17DRP5sb8fy -o scenes/17DRP5sb8fy --level 0
    """
    from navkit.stages.scene import import_mp3d

    run_stage(import_mp3d, scan_dir, output, level=level, overwrite=overwrite)
    click.echo(f"wrote {output}")


@scene.command("import-floorplan")
@click.argument("plans", nargs=-1, required=True, metavar="MAP.yaml|FOLDER...")
@click.option("--labels", type=click.Path(dir_okay=False), default=None,
              help="Label image of a single plan. [default: NAME.labels.png beside NAME.yaml, if there]")
@click.option("--label-names", type=click.Path(dir_okay=False), default=None,
              help="labels.json naming the label values. [default: labels.json beside the label image, else "
                   "0 background, 1 clutter, 2 door, 3 hallway, 4 room, 5 unknown]")
@click.option("--wall-height", type=FiniteFloat(min=0.0, min_open=True), default=2.5, show_default=True, help="Wall and ceiling height (m).")
@click.option("--split-by-building", "split", default=None,
              help="Write a suite with about TRAIN:VAL:TEST floors per split, no building (the name before its "
                   "last '-') in two. [default with several plans: 61:11:18, scaled]")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the clutter heights and the split.")
@click.option("--source-note", default=None, help="Text kept in scene.json's import section (a licence, a citation).")
@output_opt("Scene directory (or, with several plans or --split-by-building, the suite folder).")
@overwrite_opt
def import_floorplan_command(plans, labels, label_names, wall_height, split, seed, source_note, output, overwrite):
    """Import 2D floor plans in the ROS map_server layout (NAME.yaml + NAME.png; a folder
    stands for the YAMLs in it).

    Occupied cells become walls, free cells floor under a ceiling; with a label image,
    clutter cells become furniture boxes and door cells get door frames. Image row 0 is the
    map's far (+y) edge; world x = map x, world z = -map y.

    \b
    Example:
      navkit scene import-floorplan plans/hall-1.yaml -o scenes/hall-1
      navkit scene import-floorplan plans/*.yaml --split-by-building 29:4:8 -o scenes/real/
    """
    from navkit.stages.scene import import_floorplans

    result = run_stage(import_floorplans, plans, output, labels=labels, label_names=label_names,
                       wall_height=wall_height, split=split, seed=seed, source_note=source_note, overwrite=overwrite,
                       progress=lambda name: click.echo(f"imported {name}"))
    if not isinstance(result, dict):
        click.echo(f"wrote {output}")
        return
    counts = ", ".join(f"{len(result[k])} {k}" for k in ("train", "val", "test"))
    total = sum(len(result[k]) for k in ("train", "val", "test"))
    click.echo(f"wrote {total} scene{'s' if total != 1 else ''} ({counts}) and train/val/test lists to {output}")


@scene.command("stats")
@click.argument("scenes", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print a JSON document (per scene and for the set) instead.")
@click.option("--pairs", type=click.IntRange(min=1), default=1000, show_default=True,
              help="Start-goal pairs sampled per scene for the geodesic/Euclidean ratios.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the pair sampling.")
def stats_command(scenes, as_json, pairs, seed):
    """Size, rooms, doors, hallway share and geodesic/Euclidean ratios of scenes (docs/scenes.md).

    SCENES are scene directories or suite folders. '-' marks a value a scene has no
    metadata for (an MP3D import has no room list).

    \b
    Example:
      navkit scene stats scenes/ --pairs 2000
      navkit scene stats scenes/real scenes/gen --json > stats.json
    """
    from navkit.artifacts import strict_json
    from navkit.scene.stats import format_table
    from navkit.stages.scene import collect_stats

    report = run_stage(collect_stats, scenes, pairs=pairs, seed=seed, progress=True)
    click.echo(strict_json(report, indent=2) if as_json else format_table(report))


@scene.command("export-glb")
@click.argument("scenes", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False))
@overwrite_opt
def export_glb_command(scenes, overwrite):
    """Write mesh.glb and mesh.stage_config.json, for Habitat, into scene directories.

    New scenes have them already; this adds them to scenes written before navkit wrote them.
    SCENES are scene directories or suite folders. See docs/habitat.md. A scene that has both
    is skipped (--overwrite rewrites them); one that has only one of them is refused, as the
    two are written together.

    \b
    Example:
      navkit scene export-glb scenes/
      navkit episodes scenes/ --split test --scene-id-form habitat -o test.json.gz
    """
    from navkit.errors import counted
    from navkit.stages.scene import export_glb

    result = run_stage(export_glb, scenes, overwrite=overwrite, progress=lambda path: click.echo(f"wrote {path}"))
    skipped = len(result["skipped"])
    if skipped:
        click.echo(f"skipped {counted(skipped, 'scene')} that {'has' if skipped == 1 else 'have'} mesh.glb and "
                   "mesh.stage_config.json already (--overwrite rewrites them)")
