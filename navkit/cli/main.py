"""Entry point: ``navkit [--debug] COMMAND ...``.

Exit codes: 0 success, 1 failure (a user error prints one line), 2 usage error.
"""

import os
import sys
import traceback

import click

from navkit import __version__
from navkit.errors import NavkitError


class OrderedGroup(click.Group):
    """List commands in pipeline order rather than alphabetically."""

    def list_commands(self, ctx):
        return list(self.commands)


@click.group(cls=OrderedGroup, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, prog_name="navkit")
@click.option("--debug", is_flag=True, help="Show full tracebacks (same as NAVKIT_DEBUG=1).")
@click.pass_context
def cli(ctx, debug):
    """navkit: learning-augmented PointGoal navigation as stages over files.

    \b
    scene -> episodes -> render -> map -> frontiers -> label -> train -> plan -> eval
    inspect / show look at any artifact.

    \b
    Example:
      navkit scene generate --style apartment --seed 0 -o scenes/apt0
      navkit show scenes/apt0 -o apt0.png
    """
    if debug:
        os.environ["NAVKIT_DEBUG"] = "1"


def _register():
    from navkit.cli import commands

    for command in commands.COMMANDS:
        cli.add_command(command)


_register()


def main(argv=None):
    """Run the CLI, turning user errors into one line on stderr and exit code 1."""
    debug = os.environ.get("NAVKIT_DEBUG") == "1" or "--debug" in (argv if argv is not None else sys.argv[1:])
    try:
        cli.main(args=argv, prog_name="navkit", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.Abort:
        click.echo("navkit: aborted", err=True)
        return 1
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except NavkitError as exc:
        if debug:
            traceback.print_exc()
        click.echo(f"navkit: error: {exc}", err=True)
        return 1
    except KeyboardInterrupt:
        click.echo("navkit: interrupted; no partial output was left at the target path", err=True)
        return 130
    except Exception as exc:  # a bug: say so in one line unless asked for the traceback
        if debug:
            raise
        click.echo(f"navkit: internal error: {exc.__class__.__name__}: {exc} (rerun with --debug for the traceback)",
                   err=True)
        return 1
    return 0


def entry():
    sys.exit(main())
