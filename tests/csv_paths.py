"""The measurement reader's two paths in the tests: the same read with its fast block path and without."""

from __future__ import annotations

from iwr_calib.errors import InputError
from iwr_calib.measure import csv_read


def fast_and_careful(monkeypatch, read, fast_lines: int | None = None):
    """``(fast outcome, careful outcome, blocks the fast path took)`` of ``read()``: its result, or the
    text of its InputError, once with ``csv_read``'s fast block path (``fast_lines``: its block size)
    and once with the careful path alone."""
    out, used = [], []
    real = csv_read._fast_block

    def spy(*a):
        block = real(*a)
        used.append(block is not None)
        return block
    for fast in (True, False):
        with monkeypatch.context() as m:
            m.setattr(csv_read, "_fast_block", spy if fast else (lambda *a: None))
            if fast_lines is not None:
                m.setattr(csv_read, "FAST_LINES", fast_lines)
            try:
                out.append(read())
            except InputError as exc:
                out.append(str(exc))
    return out[0], out[1], sum(used)
