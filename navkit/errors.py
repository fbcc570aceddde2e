"""Errors that mean "the user gave us something we cannot use".

The CLI turns a :class:`NavkitError` into one line on stderr and exit code 1; any other
exception is a bug and keeps its traceback (shown with ``--debug`` / ``NAVKIT_DEBUG=1``).

The library does not know the command line: where a message names the argument to change, it
names it as a ``{field}`` listed in ``options`` (or ``flags``, for on/off arguments). Read from
Python, the field is the parameter (``model``, ``overwrite=True``); the CLI shows it as the
command's option (``--model``, ``--overwrite``), whose name is the parameter's with ``-`` for
``_``.

>>> error = NavkitError("out.zarr already exists; pass {overwrite} to replace it", flags=["overwrite"])
>>> str(error)
'out.zarr already exists; pass overwrite=True to replace it'
>>> error.render(cli=True)
'out.zarr already exists; pass --overwrite to replace it'
>>> NavkitError("{step} 7 is out of range", options=["step"]).render(cli=True)
'--step 7 is out of range'
"""

from __future__ import annotations


def option_name(parameter: str) -> str:
    """The CLI option of a library parameter: ``label_names`` -> ``--label-names``."""
    return "--" + parameter.replace("_", "-")


class NavkitError(Exception):
    """A user-facing error: the message says what is wrong and how to fix it."""

    def __init__(self, message: str, *, options=(), flags=()):
        super().__init__(message)
        self.template = message
        self.options = tuple(options)
        self.flags = tuple(flags)

    #: The CLI's option for each parameter where it is not ``option_name(parameter)`` (set by
    #: :func:`navkit.cli.options.run_stage` from the command's own click parameters).
    cli_names: dict | None = None

    def render(self, *, cli: bool = False) -> str:
        """The message with its argument fields named for Python (default) or for the CLI."""
        text = self.template
        for name in self.options + self.flags:
            if cli:
                shown = (self.cli_names or {}).get(name) or option_name(name)
            else:
                shown = f"{name}=True" if name in self.flags else name
            text = text.replace("{" + name + "}", shown)
        return text

    def __str__(self) -> str:
        return self.render()


class BadArgument(NavkitError):
    """One argument's value is one the stage cannot take (``argument`` names the parameter).

    The CLI shows it as click shows a bad option value (``Invalid value for '--true': ...``,
    exit code 2), so a rule can live in the library and still read as a usage error.

    >>> BadArgument("must be below {max_geodesic}", "min_geodesic", options=["max_geodesic"]).render(cli=True)
    'must be below --max-geodesic'
    """

    def __init__(self, message: str, argument: str, *, options=(), flags=()):
        super().__init__(message, options=options, flags=flags)
        self.argument = argument


class ArtifactError(NavkitError):
    """An artifact is missing, of the wrong kind, from a newer schema, or damaged."""


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``n`` and ``noun`` in the number it takes, for messages.

    >>> counted(1, "trial"), counted(3, "trial"), counted(0, "valid episode")
    ('1 trial', '3 trials', '0 valid episodes')
    """
    return f"{n} {noun if n == 1 else (plural or noun + 's')}"
