"""Library messages: warnings through :mod:`logging`, progress through :mod:`tqdm`.

The library never prints.  It logs to the ``iwr_calib`` logger (warnings about the data, such
as rows whose loops cannot be closed) and reports progress of long computations through a
callback ``progress(done, total, value=None)``; :func:`progress_bar` makes such a callback from
a tqdm bar.  The command line installs :func:`console_handler` (``iwr-calib: warning: ...`` on
stderr) and sets the level from ``-v``/``-q``.
"""

from __future__ import annotations

import logging
import sys
from typing import Any
from collections.abc import Iterable

logger = logging.getLogger("iwr_calib")

#: At most this many per-row warnings are logged for one problem (then a count).
MAX_ROW_WARNINGS = 20


def warn(message: str) -> None:
    """Log one warning."""
    logger.warning(message)


def warn_rows(source, rows: Iterable[int], what: str) -> None:
    """One warning per data row (1-based file rows), at most :data:`MAX_ROW_WARNINGS`, then a count."""
    rows = [int(r) for r in rows]
    for r in rows[:MAX_ROW_WARNINGS]:
        logger.warning(f"{source}: row {r}: {what}")
    if len(rows) > MAX_ROW_WARNINGS:
        logger.warning(f"{source}: ... and {len(rows) - MAX_ROW_WARNINGS} more rows ({len(rows)} in all): {what}")


class _StderrHandler(logging.StreamHandler):
    """A handler writing to the *current* ``sys.stderr`` (which tests and callers may redirect)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:  # set by StreamHandler.__init__; ignored
        pass


class _Format(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        level = {logging.WARNING: "warning", logging.ERROR: "error"}.get(record.levelno)
        prefix = f"iwr-calib: {level}: " if level else "iwr-calib: "
        return prefix + record.getMessage()


def console_handler(level: int = logging.WARNING) -> logging.Handler:
    """Install (once) the console handler of the command line on the ``iwr_calib`` logger."""
    for h in logger.handlers:
        if isinstance(h, _StderrHandler):
            h.setLevel(level)
            logger.setLevel(min(level, logging.WARNING))
            return h
    h = _StderrHandler()
    h.setFormatter(_Format())
    h.setLevel(level)
    logger.addHandler(h)
    logger.setLevel(min(level, logging.WARNING))
    logger.propagate = False
    return h


class progress_bar:
    """A progress callback ``(done, total, value=None)`` drawing a tqdm bar on stderr.

    ``enabled=False`` gives a callback that does nothing.  Use as a context manager (closes the bar).
    """

    def __init__(self, label: str, enabled: bool = True):
        self.label, self.enabled = label, enabled
        self._bar: Any = None   # a tqdm bar, created on the first call

    def __call__(self, done: int, total: int, value: float | None = None) -> None:
        if not self.enabled or total <= 0:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=self.label, file=sys.stderr, leave=True, mininterval=0.5,
                             dynamic_ncols=True)
        if value is not None:
            self._bar.set_postfix_str(f"best {value:.4g}", refresh=False)
        self._bar.update(max(0, min(done, total) - self._bar.n))

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> "progress_bar":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
