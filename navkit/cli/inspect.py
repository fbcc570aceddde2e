"""``navkit inspect``: the schema of any artifact, as text or JSON."""

import click

from navkit.cli.options import run_stage


@click.command("inspect")
@click.argument("path", type=click.Path(exists=True))
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
def inspect_command(path, as_json):
    """Print an artifact's tree: arrays (shape, dtype, chunks) and attributes.

    Works on Zarr/HDF5 artifacts, scene directories, model checkpoints (.pt), episode files
    (.json.gz) and results folders.

    \b
    Example:
      navkit inspect frames.zarr
      navkit inspect model.pt --json | jq .config
    """
    from navkit.stages.inspect import inspect

    click.echo(run_stage(inspect, path, as_json=as_json))
