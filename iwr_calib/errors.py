"""Errors that are the user's to fix.

Every error a user can cause (a bad file, a bad option, data that cannot support the requested
fit) is raised as a :class:`UserError`, whose message is one line that says what is wrong and
where.  The command line prints that line and exits with status 2; anything else is a bug and
shows a traceback.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


class UserError(Exception):
    """A problem with the user's input; ``str(err)`` is one self-contained line."""

    exit_code = 2


class InputError(UserError):
    """A data file (CSV) is malformed; the message names the file, row and column."""


class ConfigError(UserError):
    """A robot configuration or calibration file is malformed, of another version or robot."""


class DataError(UserError):
    """The data are well formed but cannot support the requested computation."""


class ClosureError(UserError):
    """The kinematic loops of a configuration could not be closed (outside the workspace)."""


class OutputError(UserError):
    """An output would overwrite an input or an existing file (use ``--force``)."""


@contextlib.contextmanager
def about(path) -> Iterator[None]:
    """Name the data file ``path`` in the messages of errors about what its data cannot support
    (:class:`DataError`, :class:`ClosureError` raised inside the block), unless they name it already."""
    try:
        yield
    except (DataError, ClosureError) as err:
        msg = str(err).strip()
        if str(path) in msg:
            raise
        raise type(err)(f"{path}: {msg}") from None
