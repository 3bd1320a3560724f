"""Reading measurement CSV files, streamed, for every robot family (format in :mod:`iwr_calib.measure.csvio`).

The file is read once, line by line, through a SHA-256 hash (:mod:`iwr_calib.measure.csv_stream`):
numbers go straight into a packed float64 buffer (8 bytes a cell), so reading a valid file needs
about its own size in memory, not a multiple of it.  Files larger than :data:`MAX_BYTES` or with
more than :data:`MAX_ROWS` data rows are refused with one line (a regular file by its size before
anything is read, a pipe or device as soon as the limit is passed).  Which columns are readings
is the family's :class:`~iwr_calib.measure.reading_columns.ReadingColumns` (default: the IWR's).

Blocks of lines that are plain numbers (empty cells allowed where a column may be empty: targets,
the wrench, a trailing delimiter's unnamed column) go through one ``np.loadtxt`` call
(:func:`_fast_block`); the first line that is not falls back to the careful path, which names the
row and column of the first bad cell.  Both give the same values bit for bit.
"""

from __future__ import annotations

import io
import itertools
import math
import operator
import os
import re
import warnings
from array import array
from collections.abc import Iterable, Mapping
from typing import Union

import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.measure.csv_assemble import assemble
from iwr_calib.measure.csv_cells import _number
from iwr_calib.measure.csv_columns import _KNOWN, STATION, UNITS, WRENCH, is_measurement_column, unnamed_with_data
from iwr_calib.measure.csv_header import map_header
from iwr_calib.measure.csv_stream import (
    BOM16,
    MAX_BYTES,
    MAX_ROWS,
    bad_byte_offset,
    open_measurement_file,
    records,
    sniff_delimiter,
)
from iwr_calib.measure.measurements import Measurements
from iwr_calib.measure.reading_columns import ReadingColumns, iwr_columns
from iwr_calib.measure.target_columns import drop_target1_copy

__all__ = ["MAX_BYTES", "MAX_ROWS", "read_measurements"]

PathLike = Union[str, "os.PathLike[str]"]

_NUM = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
# All the number cells of a row joined with NUL: one match instead of one per cell (fast path).
_ROW = re.compile(rf"(?:[ \t]*{_NUM}[ \t]*\x00)*[ \t]*{_NUM}[ \t]*", re.ASCII)
# Lines the vectorised reader may take (:func:`_fast_block`): digits, signs, '.', exponents, blanks.
_FAST_CHARS = {d: re.compile(rf"[0-9eE+\-. \t\r\n{re.escape(d)}]*", re.ASCII) for d in (",", ";", "\t")}
#: Lines handed to one ``np.loadtxt`` call (a few MiB of text).
FAST_LINES = 16384


def _records(src: str, lines: Iterable[str], delimiter: str, offset: int = 0):
    """:func:`~iwr_calib.measure.csv_stream.records` (the name other readers use)."""
    return records(src, lines, delimiter, offset)


def _sniff_delimiter(src: str, text: str) -> str:
    """The delimiter of a header with the IWR's column names (:func:`~iwr_calib.measure.csv_stream.sniff_delimiter`)."""
    return sniff_delimiter(src, text, _KNOWN)


class _HeaderNames:
    """The names a header line of ``spec``'s files may hold (for choosing the delimiter)."""

    def __init__(self, spec: ReadingColumns):
        self._names = spec.numbers

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and (name in self._names or is_measurement_column(name))


def _loadtxt(lines: list[str], delimiter: str) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return np.loadtxt(lines, delimiter=delimiter, dtype=float, comments=None, ndmin=2)


def _fill_empty_cells(text: str, d: str) -> str:
    """``text`` with each empty cell written ``nan`` (``text`` itself when it has none).  The text has
    no letter (:data:`_FAST_CHARS`), so every ``nan`` is an empty cell.  A cell of only blanks is
    left as it is (``np.loadtxt`` refuses it: the careful path then reads the block)."""
    if not (d + d in text or d + "\n" in text or d + "\r" in text or "\n" + d in text or "\r" + d in text
            or text.startswith(d) or text.endswith(d)):
        return text
    pair, filled = d + d, d + "nan" + d
    text = text.replace(pair, filled).replace(pair, filled)      # twice: runs of three or more
    text = text.replace(d + "\n", d + "nan\n").replace(d + "\r", d + "nan\r")
    text = text.replace("\n" + d, "\nnan" + d).replace("\r" + d, "\rnan" + d)
    if text.startswith(d):
        text = "nan" + text
    if text.endswith(d):
        text = text + "nan"
    return text


def _fast_block(lines: list[str], delimiter: str, ncols: int, may_be_empty: np.ndarray | None = None) -> np.ndarray | None:
    """The numbers of ``lines`` ``(n, ncols)`` when every line (but blank lines at the end) is a row of
    ``ncols`` plain finite ASCII numbers (``_NUM``, spaces around them allowed), else None (the careful
    path then reads these lines and names the first bad cell).  ``may_be_empty (ncols,)``: columns whose
    cells may be empty (NaN in the result: a target, the wrench, a column without a name).  One
    ``np.loadtxt`` call instead of a csv record, a regular-expression match and ``float`` per row: the
    same values (both round correctly), several times faster."""
    k = len(lines)
    while k and not lines[k - 1].strip():   # blank lines at the end (of the file) give no rows
        k -= 1
    lines = lines[:k]
    chars = _FAST_CHARS.get(delimiter)
    if not lines or chars is None:
        return None
    text = "".join(lines)
    if not chars.fullmatch(text):
        return None
    empty_ok = may_be_empty is not None and bool(may_be_empty.any())
    try:
        block = _loadtxt(lines, delimiter)
    except ValueError:            # an empty cell (a column that may be empty: filled with nan), or not numbers
        filled = _fill_empty_cells(text, delimiter) if empty_ok else text
        if filled == text:
            return None
        lines = filled.splitlines()
        try:
            block = _loadtxt(lines, delimiter)
        except ValueError:
            return None
    # loadtxt skips blank lines: a row count that differs would shift the row numbers
    if block.shape != (len(lines), ncols):
        return None
    if not empty_ok:
        return block if np.isfinite(block).all() else None
    assert may_be_empty is not None
    nan = np.isnan(block)
    if np.isinf(block).any() or nan[:, ~may_be_empty].any():
        return None
    return block


def read_measurements(
    path: PathLike,
    *,
    units: str = "si",
    require_legs: bool = True,
    ranges: Mapping[str, tuple[float, float]] | None = None,
    range_tolerance: float = 1e-6,
    max_bytes: int = MAX_BYTES,
    max_rows: int = MAX_ROWS,
    columns: ReadingColumns | None = None,
) -> Measurements:
    """Read a measurement CSV file (format in :mod:`iwr_calib.measure.csvio`) into SI units.

    Parameters
    ----------
    path
        The CSV file; the string form is used in messages and as ``Measurements.source``.
    units
        ``"si"`` (m, rad) or ``"mm-deg"`` (lengths in mm, angles in deg: the IWR's q1, q2, l*, x,
        y, z, r* in mm and q3, q4 in deg).  The wrench is N and N m in both.
    require_legs
        When False, files without l1..l6 are accepted (``legs`` is then None).  The IWR only.
    ranges
        Allowed reading intervals ``{name: (low, high)}`` for names among q1..q4 and l1..l6,
        **always in SI** (m, rad) whatever ``units``, e.g. the leg stroke ``{"l1": (0.30,
        0.55), ...}``.  A reading outside ``[low - range_tolerance, high + range_tolerance]``
        is an error.  Keys for columns that are absent are ignored.  The IWR only.
    range_tolerance
        Slack on ``ranges``, SI (m or rad).
    max_bytes, max_rows
        Size limits (bytes of the file, data rows); larger files are refused.
    columns
        The robot family's reading columns (names, units, limits, groups); default the IWR's
        from ``require_legs``, ``ranges`` and ``range_tolerance`` (which must keep their defaults
        when ``columns`` is given).  A serial robot's: :func:`iwr_calib.serial.csvdata.serial_columns`.

    Raises
    ------
    InputError
        For anything wrong with the file; the one-line message names the file, the row
        (1-based, counted after the header) and the column.
    ValueError
        For a bad ``units`` value or a malformed ``ranges`` argument (programming errors).
    """
    if units not in UNITS:
        raise ValueError(f"units must be one of {UNITS}, got {units!r}")
    if columns is None:
        columns = iwr_columns(require_legs, ranges, range_tolerance)
    elif ranges is not None or not require_legs or range_tolerance != 1e-6:
        raise ValueError("give either columns or require_legs/ranges/range_tolerance, not both")
    src = os.fspath(path)
    if isinstance(src, bytes):
        src = os.fsdecode(src)
    hashing = open_measurement_file(src, max_bytes)
    buffered = io.BufferedReader(hashing, 1 << 16)
    encoding = "utf-16" if buffered.peek(2)[:2] in BOM16 else "utf-8-sig"
    text = io.TextIOWrapper(buffered, encoding=encoding, newline="")
    try:
        with text:
            cols, rows, text_cells = _parse(src, text, columns, max_rows)
            sha = hashing.sha.hexdigest()
    except UnicodeDecodeError:
        at = bad_byte_offset(src, encoding)
        where = f" (undecodable byte at offset {at})" if at is not None else ""
        raise InputError(f"{src}: not UTF-8 text{where}; save the file as UTF-8 CSV") from None
    except OSError as exc:
        raise InputError(f"{src}: cannot read ({exc.strerror or exc})") from None
    return assemble(src, units, columns, cols, rows, text_cells, sha)


def _cell_value(src: str, row: int, name: str, text: str, may_be_empty: bool) -> float:
    """A number cell; an empty cell of a column that may be empty is NaN."""
    if not may_be_empty:
        return _number(src, row, name, text)
    if not text.strip():
        return math.nan
    try:
        return _number(src, row, name, text)
    except InputError as err:
        hint = "leave all six wrench cells empty for no load" if name in WRENCH else \
            "an empty cell means the target was not seen"
        raise InputError(f"{err} ({hint})") from None


def _parse(src: str, text: Iterable[str], spec: ReadingColumns, max_rows: int):
    """Stream the records: ``({name: (column values, file index)}, rows, {text column: (cells, file index)})``."""
    lines = iter(text)
    head: list[str] = []
    for line in lines:  # blank lines, then the header line
        head.append(line)
        if line.strip(" \t\r\n,;\ufeff"):
            break
    if not "".join(head).strip():
        raise InputError(f"{src}: the file is empty; expected a header line ({spec.example}) and data rows")
    delimiter = sniff_delimiter(src, "".join(head), _HeaderNames(spec))
    recs = records(src, itertools.chain(head, lines), delimiter)
    first = next(recs, None)
    if first is None:
        raise InputError(f"{src}: the file has no header line; expected {spec.example} and data rows")
    header_line, header = first
    second = next(recs, None)
    if second is None:
        raise InputError(f"{src}: the file has a header line but no data rows")
    hm = map_header(src, header, header_line, spec)

    ncols = len(header)
    order = sorted([*hm.numbers.items(), *hm.nullable.items()], key=lambda item: item[1])  # file order
    names = [name for name, _ in order]
    index = [j for _, j in order]
    empty_ok = [name in hm.nullable for name in names]
    pick = operator.itemgetter(*index)
    text_items = ([(STATION, hm.station)] if hm.station is not None else []) + list(hm.extra.items())
    text_cells: dict[str, list[str]] = {name: [] for name, _ in text_items}
    station = hm.station
    unnamed = hm.unnamed
    buf = array("d")
    rows = array("q")
    join, match, isfinite = "\x00".join, _ROW.fullmatch, math.isfinite

    def too_many() -> InputError:
        return InputError(f"{src}: more than {max_rows} data rows, the limit for a measurement file; split the file")

    def careful(records_: Iterable[tuple[int, list[str]]]) -> None:
        for line_no, cells in records_:
            row = line_no - header_line
            if len(cells) != ncols and (len(cells) < ncols or any(c.strip() for c in cells[ncols:])):
                raise InputError(f"{src}: row {row}: {len(cells)} cells, but the header has {ncols} columns")
            if unnamed:
                unnamed_with_data(src, unnamed, cells)
            texts = pick(cells)
            if len(names) == 1:
                texts = (texts,)
            values = None
            if match(join(texts)):
                try:
                    values = list(map(float, texts))
                except ValueError:
                    values = None
                if values is not None and not isfinite(sum(values)):
                    values = None
            if values is None:  # the slow path names the cell (or accepts spaces, empty target cells)
                values = [_cell_value(src, row, name, t, e) for name, t, e in zip(names, texts, empty_ok)]
            if station is not None and not cells[station].strip():
                raise InputError(f"{src}: row {row}, column {STATION}: empty cell (every row names the tracker "
                                 "station it is measured from: an integer or a name)")
            buf.extend(values)
            for name, j in text_items:
                text_cells[name].append(cells[j].strip())
            rows.append(row)
            if len(rows) > max_rows:
                raise too_many()

    careful((second,))
    if text_items:
        careful(recs)
    else:  # only number columns: blocks of lines through np.loadtxt while they are plain numbers
        may_be_empty = np.zeros(ncols, dtype=bool)
        may_be_empty[[j for j, e in zip(index, empty_ok) if e]] = True
        may_be_empty[list(unnamed)] = True
        keep = None if index == list(range(ncols)) else index
        line_no = second[0]
        while True:
            block_lines = list(itertools.islice(lines, FAST_LINES))
            if not block_lines:
                break
            block = _fast_block(block_lines, delimiter, ncols, may_be_empty)
            if block is not None and unnamed and not np.isnan(block[:, list(unnamed)]).all():
                block = None       # data under no name: the careful path says where
            if block is None:  # from here on line by line: the message names the row and the column
                careful(records(src, itertools.chain(block_lines, lines), delimiter, offset=line_no))
                break
            n_ok = min(len(block), max_rows + 1 - len(rows))
            part = block[:n_ok] if keep is None else block[:n_ok, keep]
            buf.frombytes(np.ascontiguousarray(part).tobytes())
            rows.extend(range(line_no + 1 - header_line, line_no + 1 - header_line + n_ok))
            line_no += len(block_lines)
            if len(rows) > max_rows:
                raise too_many()
    data = np.frombuffer(buf, dtype=float).reshape(len(rows), len(names)) if rows else np.empty((0, len(names)))
    cols = {name: (data[:, k], j) for k, (name, j) in enumerate(order)}
    row_numbers = np.frombuffer(rows, dtype=np.int64).copy()
    drop_target1_copy(src, cols, row_numbers, hm.copies)
    texts_out = {name: (text_cells[name], j) for name, j in text_items}
    return cols, row_numbers, texts_out
