"""Entry point: ``navkit [--debug] COMMAND ... [--debug]``.

Exit codes: 0 success, 1 failure (a user error prints one line), 2 usage error, 130
interrupted (Ctrl-C), 143 terminated (SIGTERM, as a job scheduler or ``kill`` sends it).
``--debug`` (show tracebacks) is accepted before the command and by every command, so
``navkit map --debug ...`` works as well as ``navkit --debug map ...``.
"""

import errno
import os
import signal
import sys
import traceback

import click

from navkit import __version__
from navkit.cli.options import WholeHelpGroup
from navkit.errors import NavkitError


class OrderedGroup(WholeHelpGroup):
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
    validate / calibrate / tune: check and adjust a model on validation data
    report / compare: tabulate and pair eval runs
    inspect describes any artifact, run or model; show draws scenes, frames, maps, datasets

    \b
    Example:
      navkit scene generate --style apartment --seed 0 -o scenes/apt0
      navkit show scenes/apt0 -o apt0.png
    """
    if debug:
        os.environ["NAVKIT_DEBUG"] = "1"


def _set_debug(ctx, param, value):
    if value:
        os.environ["NAVKIT_DEBUG"] = "1"


def _add_debug_option(command):
    """Give ``command`` (and, for a group, every command under it) a ``--debug`` flag, so it
    may follow the subcommand too; done here so commands added later get it without asking."""
    if not any(param.name == "debug" for param in command.params):
        command.params.append(click.Option(["--debug"], is_flag=True, expose_value=False, callback=_set_debug,
                                           help="Show full tracebacks (same as NAVKIT_DEBUG=1)."))
    for sub in getattr(command, "commands", {}).values():
        _add_debug_option(sub)


def _register():
    from navkit.cli import commands

    for command in commands.COMMANDS:
        _add_debug_option(command)
        cli.add_command(command)


_register()


INTERRUPTED = ("navkit: {how}; outputs are written whole or not at all (a train checkpoint holds its last finished "
               "epoch); eval, label, tune and scene generate --count resume when rerun with the same arguments, "
               "train when rerun with --resume")


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the process is, so that it stops as it does on Ctrl-C: worker pools
    terminated and joined, partial outputs removed, and a resumable run left resumable."""


def _terminate(signum, frame):
    raise Terminated()


def main(argv=None):
    """Run the CLI, turning user errors into one line on stderr and exit code 1 (130 on Ctrl-C,
    143 on SIGTERM)."""
    args = list(argv if argv is not None else sys.argv[1:])
    before = os.environ.get("NAVKIT_DEBUG")
    try:
        return _outcome(args)
    finally:  # --debug sets NAVKIT_DEBUG for this run only (main may be called again in-process)
        if before is None:
            os.environ.pop("NAVKIT_DEBUG", None)
        else:
            os.environ["NAVKIT_DEBUG"] = before


def _end_progress_bars() -> None:
    """Close the progress bars a failed stage left open, so that its error starts a line of its
    own: a bar is redrawn on one line without a newline until it closes, and one the error
    left behind would otherwise close (and be drawn again) after the message."""
    module = sys.modules.get("tqdm")
    for bar in list(getattr(getattr(module, "tqdm", None), "_instances", ())):
        bar.close()


def _run(args):
    try:
        cli.main(args=args, prog_name="navkit", standalone_mode=False)
    except BaseException:
        _end_progress_bars()
        raise


#: OS errors that are the machine's state, not a bug: one line, with what to do.
_USER_OS_ERRORS = {
    errno.EACCES: "check its permissions, or choose another path",
    errno.EPERM: "check its permissions, or choose another path",
    errno.EROFS: "the file system is read-only; choose another path",
    errno.ENOSPC: "free some space, or write to another disk",
    errno.EDQUOT: "free some space, or write to another disk",
}


def _outcome(args):
    debug = os.environ.get("NAVKIT_DEBUG") == "1" or "--debug" in args
    try:
        _run(args)
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.Abort as exc:
        # click turns Ctrl-C (and EOF at a prompt) into Abort when not in standalone mode.
        if isinstance(exc.__cause__, KeyboardInterrupt):
            return _interrupted(exc.__cause__)
        click.echo("navkit: aborted", err=True)
        return 1
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except NavkitError as exc:
        if debug:
            traceback.print_exc()
        click.echo(f"navkit: error: {exc.render(cli=True)}", err=True)
        return 1
    except KeyboardInterrupt as exc:
        return _interrupted(exc)
    except Exception as exc:  # a bug: say so in one line unless asked for the traceback
        if debug:
            raise
        if isinstance(exc, OSError) and exc.errno in _USER_OS_ERRORS:
            where = f"{exc.filename}: " if exc.filename else ""
            click.echo(f"navkit: error: {where}{exc.strerror}; {_USER_OS_ERRORS[exc.errno]}", err=True)
            return 1
        click.echo(f"navkit: internal error: {exc.__class__.__name__}: {exc} (rerun with --debug for the traceback)",
                   err=True)
        return 1
    return 0


def _interrupted(exc):
    terminated = isinstance(exc, Terminated)
    click.echo(INTERRUPTED.format(how="terminated" if terminated else "interrupted"), err=True)
    return 128 + signal.SIGTERM if terminated else 130


def entry():
    # Python's default SIGTERM ends the process at once: worker pools were left to the
    # resource tracker ("leaked semaphore objects") and their workers wrote broken-pipe tracebacks.
    signal.signal(signal.SIGTERM, _terminate)
    sys.exit(main())
