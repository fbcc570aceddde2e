"""Options shared by several commands, and small parsers.

- ``overwrite_opt``: every command that writes an output (scene, render, map, frontiers,
  episodes, label, train, plan, eval).
- ``output_opt``: the output path, ``-o/--output``, same commands.
- ``workers_opt``: commands that fan out over processes (eval, label, train).
- ``seed_opt``: commands that sample (scene generate, episodes, label, train).
- ``check_model``: the callback of every model argument but train's (eval, plan, label,
  validate, calibrate, tune), so a file that is not a checkpoint is refused while the arguments
  are parsed, before any output exists, and an unfinished training run is warned of.
- ``Setting`` / ``SettingList``: an LSP planner setting (a number or ``none``), one or a list
  (eval's and tune's ``--max-re`` and the like).
- ``run_stage``: how a command makes its one library call.
- ``WholeHelpGroup``: a command group whose listing keeps each command's first sentence whole.
- ``FiniteFloat``: every real-valued option: click's ``FloatRange`` that also refuses NaN and
  infinity (which compare false with any bound and so pass it).
"""

import math

import click


class FiniteFloat(click.FloatRange):
    """A float option in an optional range, refusing ``nan``, ``inf`` and ``-inf``.

    >>> FiniteFloat(min=0.0).convert("2.5", None, None)
    2.5
    >>> FiniteFloat(min=0.0).convert("nan", None, None)
    Traceback (most recent call last):
    ...
    click.exceptions.BadParameter: 'nan' is not a finite number.
    """

    def convert(self, value, param, ctx):
        number = click.FLOAT.convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number.", param, ctx)
        return super().convert(number, param, ctx)


overwrite_opt = click.option("--overwrite", is_flag=True, help="Replace the output if it already exists.")
workers_opt = click.option("--workers", type=click.IntRange(min=0), default=1, show_default=True,
                           help="Parallel worker processes (0 or 1: all in this process).")
seed_opt = click.option("--seed", type=int, default=0, show_default=True, help="Random seed.")


def check_model(ctx, param, value):
    """Click callback: refuse a path that is not a readable navkit model checkpoint, naming the
    option (``--model model.txt is not a navkit model checkpoint ...``), and warn of one whose
    training stopped before its last epoch. ``value`` may be one path or several (``multiple``)."""
    if value is None or value == ():
        return value
    from navkit.errors import NavkitError
    from navkit.model import finish_training_hint, require_checkpoint, unfinished_training

    name = param.opts[0] if isinstance(param, click.Option) else param.human_readable_name
    for path in (value if isinstance(value, (tuple, list)) else [value]):
        try:  # a file of the wrong content, like an artifact of the wrong kind: exit 1
            info = require_checkpoint(path, param.name, device="cpu")[1]
        except NavkitError as exc:
            exc.cli_names = {param.name: name}
            raise
        stopped = unfinished_training(info)
        if stopped is not None:  # an intermediate epoch may be wanted; a forgotten interrupt is not
            click.echo(f"navkit: warning: {name} {path} is an unfinished training run (epoch {stopped[0]} of "
                       f"{stopped[1]}, its P_S not calibrated); to finish it, {finish_training_hint(info)}", err=True)
    return value


def output_opt(help_text="Output path.", required=True):
    return click.option("-o", "--output", "output", type=click.Path(dir_okay=True), required=required, help=help_text)


def parse_xz(value: str, param_hint: str) -> tuple[float, float]:
    """Parse ``"x,z"`` into two floats, or raise ``click.BadParameter`` naming the option."""
    try:
        x, z = (float(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(f"expected two numbers 'x,z' in metres, got {value!r}", param_hint=param_hint) from None
    if not all(map(lambda v: v == v and abs(v) != float("inf"), (x, z))):
        raise click.BadParameter(f"coordinates must be finite, got {value!r}", param_hint=param_hint)
    return x, z


class XZ(click.ParamType):
    """A world point on the floor, written ``x,z`` (metres)."""

    name = "x,z"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        return parse_xz(value, f"'--{param.name}'" if param else "x,z")


class Setting(click.ParamType):
    """A planner setting: a number (at least ``least`` when given) or ``none`` (run without it,
    whatever the model carries); ``none`` comes through as the string ``"none"``."""

    name = "number|none"

    def __init__(self, least: float | None = None, *, whole: bool = False):
        self.least = least
        self.whole = whole

    def convert(self, value, param, ctx):
        if value is None or isinstance(value, (int, float)) and not isinstance(value, bool):
            number = value
        elif str(value).strip().lower() == "none":
            return "none"
        else:
            try:
                number = float(value)
            except ValueError:
                self.fail(f"expected a number or 'none', got {value!r}", param, ctx)
        if number is not None and self.least is not None and number < self.least:
            self.fail(f"must be at least {self.least:g}, or none for none, got {number:g}", param, ctx)
        if number is not None and self.whole and not float(number).is_integer():
            self.fail(f"must be a whole number, or none for none, got {number:g}", param, ctx)
        return number


class SettingList(click.ParamType):
    """Comma-separated :class:`Setting` values (``none,20``), as a tuple."""

    name = "list"

    def __init__(self, least: float | None = None, *, whole: bool = False):
        self.setting = Setting(least, whole=whole)

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        items = str(value).split(",")
        if not all(item.strip() for item in items):  # "2,," or ",": an empty item is a typo
            self.fail(f"expected comma-separated numbers or 'none', got {value!r}", param, ctx)
        return tuple(self.setting.convert(item.strip(), param, ctx) for item in items)


def run_stage(function, /, *args, **kwargs):
    """Call ``function`` (a command's one library call) with the command's click context at hand.

    A :class:`~navkit.errors.BadArgument` becomes click's usage error for the option it names
    (exit 2); any other :class:`~navkit.errors.NavkitError` goes on, knowing the command's
    option names, so the CLI prints ``--true`` where the library's parameter is ``truth``.
    """
    from navkit.errors import BadArgument, NavkitError, option_name

    ctx = click.get_current_context()
    names = {p.name: (p.opts[0] if isinstance(p, click.Option) else p.human_readable_name)
             for p in ctx.command.params}
    try:
        return function(*args, **kwargs)
    except BadArgument as exc:
        exc.cli_names = names
        hint = names.get(exc.argument, option_name(exc.argument))
        raise click.BadParameter(exc.render(cli=True), ctx=ctx,
                                 param_hint=hint if not hint.startswith("-") else f"'{hint}'") from None
    except NavkitError as exc:
        exc.cli_names = names
        raise


class WholeHelpGroup(click.Group):
    """A group that lists each command with the whole first sentence of its help (wrapped),
    where click cuts it at the line's end with "..."."""

    def format_commands(self, ctx, formatter):
        rows = [(name, self.commands[name].get_short_help_str(limit=200)) for name in self.list_commands(ctx)
                if not self.commands[name].hidden]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)
