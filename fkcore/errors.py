"""Exceptions raised by fkcore.

The library never prints or exits; the command line (``cli.main``) is the one
place that turns these into ``fk: error: FILE: message`` and exit code 2.
"""

from __future__ import annotations


class FkError(Exception):
    """Base class of every error fkcore raises on purpose."""


class _SourcedMessage:
    """``message`` and the ``source`` it is about; ``str()`` is both, as
    ``"FILE: problem"``, so a script that prints one says where to look."""

    def __init__(self, message: str, source: str | None = None):
        super().__init__(message)
        self.message = message
        self.source = source

    def __str__(self) -> str:
        return f"{self.source}: {self.message}" if self.source else self.message


class InputError(_SourcedMessage, FkError, ValueError):
    """A file or value given to fk is unusable: ``source`` names the file
    (or ``<stdin>``, ``--set``) the problem is in, ``message`` the problem."""

    def with_source(self, source: str) -> "InputError":
        if self.source is None:
            self.source = source
        return self


class InputWarning(_SourcedMessage, UserWarning):
    """Something in an input fk reads, but reads one way of several (the
    command line prints it as ``fk: warning: FILE: message``)."""


class Interrupted(KeyboardInterrupt):
    """A termination signal (SIGINT, SIGTERM, SIGHUP), raised where the
    program is so that every with-block cleans up; ``signum`` says which."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class StackUnderflowError(FkError, IndexError):
    """``MatrixStack.pop`` on a stack holding only its last entry."""
