"""Commands over the perception stages: render, map, frontiers, show."""

import click

from navkit.cli.options import XZ, FiniteFloat, output_opt, overwrite_opt, run_stage


@click.command("render")
@click.argument("scene_dir", type=click.Path(exists=True, file_okay=False))
@click.option("--poses", "poses_path", type=click.Path(exists=True, dir_okay=False), required=True,
              help='JSON list of {"position": [x,y,z], "rotation": [x,y,z,w]} (or "yaw" in radians).')
@click.option("--width", type=click.IntRange(min=8), default=256, show_default=True, help="Image width (px).")
@click.option("--height", type=click.IntRange(min=8), default=256, show_default=True, help="Image height (px).")
@click.option("--hfov", type=FiniteFloat(1.0, 179.0), default=90.0, show_default=True,
              help="Horizontal field of view (degrees).")
@click.option("--batch-size", type=click.IntRange(min=1), default=64, show_default=True,
              help="Frames per ray cast.")
@output_opt("Frames artifact (.zarr, or .h5 for HDF5).")
@overwrite_opt
def render_command(scene_dir, poses_path, width, height, hfov, batch_size, output, overwrite):
    """Render RGB, depth and semantic frames of a scene at the given agent poses.

    Poses are Habitat agent positions on the floor; the camera sits 1.25 m above.

    \b
    Example:
      navkit render scenes/apt0 --poses walk.json -o frames.zarr
    """
    from navkit.stages.render import render_frames

    count = run_stage(render_frames, scene_dir, poses_path, output, width=width, height=height, hfov=hfov,
                      batch_size=batch_size, overwrite=overwrite)
    click.echo(f"wrote {count} frames to {output}")


@click.command("map")
@click.argument("frames", type=click.Path(exists=True))
@click.option("--oracle", "oracle_scene", type=click.Path(exists=True, file_okay=False), default=None,
              help="Oracle mapping: observed cells take this scene's ground-truth values.")
@click.option("--scene", "scene_dir", type=click.Path(exists=True, file_okay=False), default=None,
              help="Map on this scene's grid (default: the scene recorded in the frames, if present).")
@click.option("--every-step", is_flag=True, help="Store the map after every frame, not only the last.")
@output_opt("Maps artifact (.zarr or .h5).")
@overwrite_opt
def map_command(frames, oracle_scene, scene_dir, every_step, output, overwrite):
    """Build occupancy and semantic maps (5 cm cells) from rendered frames.

    \b
    Example:
      navkit map frames.zarr -o maps.zarr
      navkit map frames.zarr --oracle scenes/apt0 -o oracle_maps.zarr
    """
    from navkit.stages.map import build_maps

    state = run_stage(build_maps, frames, output, oracle=oracle_scene, scene=scene_dir, every_step=every_step,
                      overwrite=overwrite)
    click.echo(f"wrote {output} ({state.grid.rows} x {state.grid.cols} cells, "
               f"{100 * state.observed.mean():.1f}% observed)")
    if oracle_scene is None and scene_dir is None:
        from navkit.stages.map import recorded_scene

        gone = recorded_scene(frames, missing=True)
        if gone:
            click.echo(f"navkit: warning: the scene the frames were rendered in, {gone} (the path render was "
                       "given), is not found from here, so the map lies on a grid around the poses, not on the "
                       "scene's; pass --scene DIR to map on its grid", err=True)


@click.command("frontiers")
@click.argument("maps", type=click.Path(exists=True))
@click.option("--robot", type=XZ(), default=None, help="Robot position x,z (default: the last pose in the maps).")
@click.option("--min-size", type=click.IntRange(min=1), default=1, show_default=True,
              help="Drop frontiers with fewer cells.")
@click.option("--inflation", type=click.IntRange(min=0), default=None,
              show_default="the agent radius in cells: 2 on 5 cm cells",
              help="Obstacle inflation (cells) for the reachability test.")
@click.option("--step", type=int, default=-1, show_default=True, help="Step of an --every-step maps artifact.")
@output_opt("Frontiers artifact (.zarr or .h5).")
@overwrite_opt
def frontiers_command(maps, robot, min_size, inflation, step, output, overwrite):
    """Extract frontiers (free cells next to unknown, 8-connected) and their subgoal points.

    \b
    Example:
      navkit frontiers maps.zarr --robot 1.5,-2.0 -o frontiers.zarr
    """
    from navkit.stages.frontiers import compute_frontiers

    frontier_set = run_stage(compute_frontiers, maps, output, robot=robot, min_size=min_size,
                             inflation_cells=inflation, step=step, overwrite=overwrite)
    reachable = sum(f.reachable for f in frontier_set.frontiers)
    click.echo(f"wrote {output}: {len(frontier_set.frontiers)} frontiers, {reachable} reachable")
    if frontier_set.cramped:
        click.echo("navkit: warning: the inflation leaves no cell of the robot's free space clear of obstacles, so "
                   "every cell of that free space counted as reachable; give a smaller --inflation for a "
                   "reachability test at the robot's size", err=True)


@click.command("show")
@click.argument("path", type=click.Path(exists=True))
@click.option("--index", type=click.IntRange(min=0), default=None,
              help="Dataset sample (default 0) or frame (default: 8 spread over the run) to draw.")
@click.option("--frontiers", type=click.Path(exists=True), default=None, help="Frontiers to overlay on a map.")
@click.option("--step", type=int, default=-1, show_default=True, help="Step of an --every-step maps artifact.")
@output_opt("PNG to write.")
@overwrite_opt
def show_command(path, index, frontiers, step, output, overwrite):
    """Draw an artifact as a PNG: scene, frames, maps (with frontiers) or a dataset sample.

    \b
    Example:
      navkit show scenes/apt0 -o apt0.png
      navkit show maps.zarr --frontiers frontiers.zarr -o map.png
    """
    from navkit.stages.show import show

    run_stage(show, path, output, index=index, frontiers=frontiers, step=step, overwrite=overwrite)
    click.echo(f"wrote {output}")
