"""Errors that mean "the user gave us something we cannot use".

The CLI turns a :class:`NavkitError` into one line on stderr and exit code 1; any other
exception is a bug and keeps its traceback (shown with ``--debug`` / ``NAVKIT_DEBUG=1``).
"""


class NavkitError(Exception):
    """A user-facing error: the message says what is wrong and how to fix it."""


class ArtifactError(NavkitError):
    """An artifact is missing, of the wrong kind, from a newer schema, or damaged."""
