"""What native code (C++ libraries) writes on the process's standard error, caught at the file descriptor.

Messages of C/C++ libraries (urdfdom's ``Error: ...`` lines printed while Pinocchio parses a URDF)
bypass ``sys.stderr``: they go straight to file descriptor 2.  :func:`native_stderr` points that
descriptor to a temporary file for the duration of a block and hands back the text, so that the
command line can put the reason into its own one-line message instead of leaking the library's.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from typing import Iterator


class Captured:
    """The text written on file descriptor 2 inside a :func:`native_stderr` block (after it ends)."""

    text: str = ""

    def first_error(self) -> str:
        """The first line of the capture that says something (``Error:`` prefixes dropped), or ''."""
        for line in self.text.splitlines():
            line = line.strip()
            if line.lower().startswith("error:"):
                line = line[6:].strip()
            if line and not line.startswith("at line "):
                return line
        return ""


@contextlib.contextmanager
def native_stderr() -> Iterator[Captured]:
    """Catch everything written on file descriptor 2 inside the block (native code included).

    Python's own ``sys.stderr`` is flushed before and after.  When descriptor 2 cannot be
    duplicated (closed), nothing is caught and the block runs as is.
    """
    cap = Captured()
    with contextlib.suppress(Exception):
        sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:
        yield cap
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield cap
        finally:
            with contextlib.suppress(Exception):
                sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            cap.text = tmp.read(1 << 20).decode("utf-8", errors="replace")
