"""The header and rows of a small input file (desired poses, ISO 9283 positions, loads): one reading.

The file format is that of every input file (:mod:`iwr_calib.measure.csvio`): ``,``, ``;`` or tab
between cells, UTF-8 with an optional BOM or UTF-16 with a BOM, blank lines allowed; rows are
numbered from 1 after the header, blank lines counted, so that a message's row is the row a user
counts in a spreadsheet.  Each problem is one :class:`~iwr_calib.errors.InputError` line naming
the file (and, where there is one, the row and column).
"""

from __future__ import annotations

import io
from collections.abc import Container, Iterator
from dataclasses import dataclass

from iwr_calib.errors import InputError
from iwr_calib.files import read_input_text
from iwr_calib.measure.csv_columns import _KNOWN
from iwr_calib.measure.csv_stream import records, sniff_delimiter

__all__ = ["MAX_BYTES", "Table", "column_index", "read_table", "table_rows"]

#: The size limit of a small input file (desired poses, ISO 9283 positions), bytes.
MAX_BYTES = 64 * 2**20


@dataclass(frozen=True)
class Table:
    """A file's header line number, its header cells as read, and its rows ``(line, cells)``."""

    header_line: int
    header: list[str]
    rows: Iterator[tuple[int, list[str]]]


def table_rows(src: str, expected: str, *, limit: int, what: str = "a CSV file", known: Container[str] = _KNOWN,
               empty: str = "and rows") -> Table:
    """The header and the (lazily read) rows of ``src``, at most ``limit`` bytes; ``known`` column
    names choose the delimiter.  An empty file is refused (``expected`` and ``empty`` say what the
    file should hold); rows are not counted here."""
    text = read_input_text(src, limit=limit, what=what)
    recs = iter(records(src, io.StringIO(text, newline=""), sniff_delimiter(src, text, known))) \
        if text.strip() else iter(())
    first = next(recs, None)
    if first is None:   # empty, or only separators
        raise InputError(f"{src}: the file is empty; expected a header line ({expected}) {empty}")
    return Table(first[0], first[1], recs)


def column_index(src: str, names: list[str]) -> dict[str, int]:
    """``{name: column index}`` of stripped header names; a name given twice is refused."""
    seen: dict[str, int] = {}
    for j, name in enumerate(names):
        if name in seen and name:
            raise InputError(f"{src}: header: column {name!r} appears twice (columns {seen[name] + 1} and {j + 1})")
        seen[name] = j
    return seen


def read_table(src: str, expected: str, *, limit: int = MAX_BYTES) -> tuple[int, list[str], list[str], dict[str, int], list]:
    """The header and rows of a small input file: ``(header line number, header cells, column
    names (stripped), {name: column index}, [(line, cells), ...])``; :class:`InputError` for an
    empty file, a header without rows or a column named twice (``expected`` names the header in
    the message)."""
    table = table_rows(src, expected, limit=limit)
    body = list(table.rows)
    if not body:
        raise InputError(f"{src}: the file has a header line but no data rows")
    names = [c.strip() for c in table.header]
    return table.header_line, table.header, names, column_index(src, names), body
