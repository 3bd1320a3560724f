"""Reading measurement CSV files, streamed (format in :mod:`iwr_calib.measure.csvio`).

The file is read once, line by line, through a SHA-256 hash: numbers go straight into a packed
float64 buffer (8 bytes a cell), so reading a valid file needs about its own size in memory, not a
multiple of it.  Files larger than :data:`MAX_BYTES` or with more than :data:`MAX_ROWS` data rows
are refused with one line (a regular file by its size before anything is read, a pipe or device
as soon as the limit is passed).
"""

from __future__ import annotations

import codecs
import csv
import hashlib
import io
import itertools
import math
import operator
import os
import re
import stat
import warnings
from array import array
from collections.abc import Iterable, Iterator, Mapping
from typing import Union

import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.measure.csv_cells import (
    _check_ranges,
    _check_ranges_arg,
    _check_units,
    _extra_column,
    _normalize_quaternions,
    _number,
)
from iwr_calib.measure.csv_columns import (
    _ANGLES,
    _KNOWN,
    _L,
    _O,
    _P,
    _Q,
    _R,
    UNITS,
    _map_header,
    unnamed_with_data,
)
from iwr_calib.measure.measurements import Measurements

__all__ = ["MAX_BYTES", "MAX_ROWS", "read_measurements"]

PathLike = Union[str, "os.PathLike[str]"]

#: Largest measurement file accepted (bytes): 512 MiB, about 1.7 million full-pose rows.
MAX_BYTES = 512 * 2**20
#: Most data rows accepted in one measurement file.
MAX_ROWS = 2_000_000

_BOM16 = (b"\xff\xfe", b"\xfe\xff")
_NUM = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
# All the number cells of a row joined with NUL: one match instead of one per cell (fast path).
_ROW = re.compile(rf"(?:[ \t]*{_NUM}[ \t]*\x00)*[ \t]*{_NUM}[ \t]*", re.ASCII)
# Lines the vectorised reader may take (:func:`_fast_block`): digits, signs, '.', exponents, blanks.
_FAST_CHARS = {d: re.compile(rf"[0-9eE+\-. \t\r\n{re.escape(d)}]*", re.ASCII) for d in (",", ";", "\t")}
#: Lines handed to one ``np.loadtxt`` call (a few MiB of text).
FAST_LINES = 16384


def _mib(n: int) -> str:
    return f"{n / 2**20:.0f} MiB"


class _HashingReader(io.RawIOBase):
    """A raw binary stream that hashes what it reads and refuses more than ``limit`` bytes."""

    def __init__(self, raw: io.FileIO, src: str, limit: int):
        super().__init__()
        self._raw, self._src, self._limit = raw, src, limit
        self.sha = hashlib.sha256()
        self.count = 0

    def readable(self) -> bool:
        return True

    def readinto(self, b) -> int:
        n = self._raw.readinto(b)
        if n:
            self.sha.update(memoryview(b)[:n])
            self.count += n
            if self.count > self._limit:
                raise InputError(f"{self._src}: more than {_mib(self._limit)} of data, the limit for a "
                                 "measurement file; split the file")
        return n or 0

    def close(self) -> None:
        self._raw.close()
        super().close()


def _open(src: str, max_bytes: int) -> _HashingReader:
    try:
        raw = open(src, "rb", buffering=0)  # noqa: SIM115 (closed by the caller)
    except FileNotFoundError:
        raise InputError(f"{src}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{src}: is a directory, not a CSV file") from None
    except PermissionError:
        raise InputError(f"{src}: permission denied") from None
    except OSError as exc:
        raise InputError(f"{src}: cannot read ({exc.strerror or exc})") from None
    st = os.fstat(raw.fileno())
    if stat.S_ISDIR(st.st_mode):
        raw.close()
        raise InputError(f"{src}: is a directory, not a CSV file")
    if stat.S_ISREG(st.st_mode) and st.st_size > max_bytes:
        raw.close()
        raise InputError(f"{src}: {_mib(st.st_size)} is larger than {_mib(max_bytes)}, the limit for a "
                         "measurement file; split the file")
    return _HashingReader(raw, src, max_bytes)


def _bad_byte_offset(src: str, encoding: str) -> int | None:
    """File offset of the first byte that ``encoding`` cannot decode (a second pass, errors only)."""
    dec = codecs.getincrementaldecoder(encoding)()
    done = 0
    try:
        with open(src, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 16), b""):
                try:
                    dec.decode(chunk)
                except UnicodeDecodeError as exc:
                    pending = len(dec.getstate()[0]) if hasattr(dec, "getstate") else 0
                    return max(0, done - pending) + exc.start
                done += len(chunk)
            dec.decode(b"", final=True)
    except (OSError, UnicodeDecodeError):
        return None
    return None


def _records(src: str, lines: Iterable[str], delimiter: str, offset: int = 0) -> Iterator[tuple[int, list[str]]]:
    """Yield ``(line number, cells)`` of the non-blank records of ``lines`` (``offset`` lines precede them)."""
    reader = csv.reader(lines, delimiter=delimiter)
    while True:
        try:
            cells = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            raise InputError(f"{src}: line {offset + reader.line_num}: not valid CSV ({exc})") from None
        if any(c.strip().strip(",;\t") for c in cells):  # a line of separators is blank
            yield offset + reader.line_num, cells


def _fast_block(lines: list[str], delimiter: str, ncols: int) -> np.ndarray | None:
    """The numbers of ``lines`` ``(n, ncols)`` when every line (but blank lines at the end) is a row of
    ``ncols`` plain finite ASCII numbers (``_NUM``, spaces around them allowed), else None (the careful path then
    reads these lines and names the first bad cell).  One ``np.loadtxt`` call instead of a csv
    record, a regular-expression match and ``float`` per row: the same values (both round
    correctly), about 10x faster."""
    k = len(lines)
    while k and not lines[k - 1].strip():   # blank lines at the end (of the file) give no rows
        k -= 1
    lines = lines[:k]
    chars = _FAST_CHARS.get(delimiter)
    if not lines or chars is None or not chars.fullmatch("".join(lines)):
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            block = np.loadtxt(lines, delimiter=delimiter, dtype=float, comments=None, ndmin=2)
    except ValueError:
        return None
    # loadtxt skips blank lines: a row count that differs would shift the row numbers
    if block.shape != (len(lines), ncols) or not np.isfinite(block).all():
        return None
    return block


def _sniff_delimiter(src: str, text: str) -> str:
    """Pick ',', ';' or tab: the one whose header yields most known names (ties: most cells)."""
    best, best_score = ",", (-1, -1)
    for delimiter in (",", ";", "\t"):
        try:
            first = next(_records(src, io.StringIO(text, newline=""), delimiter), None)
        except InputError:
            continue
        if first is None:
            continue
        names = [c.strip() for c in first[1]]
        score = (sum(name in _KNOWN for name in names), len(names))
        if score > best_score:
            best, best_score = delimiter, score
    return best


def read_measurements(
    path: PathLike,
    *,
    units: str = "si",
    require_legs: bool = True,
    ranges: Mapping[str, tuple[float, float]] | None = None,
    range_tolerance: float = 1e-6,
    max_bytes: int = MAX_BYTES,
    max_rows: int = MAX_ROWS,
) -> Measurements:
    """Read a measurement CSV file (format in :mod:`iwr_calib.measure.csvio`) into SI units.

    Parameters
    ----------
    path
        The CSV file; the string form is used in messages and as ``Measurements.source``.
    units
        ``"si"`` (m, rad) or ``"mm-deg"`` (q1, q2, l*, x, y, z, r* in mm; q3, q4 in deg).
    require_legs
        When False, files without l1..l6 are accepted (``legs`` is then None).
    ranges
        Allowed reading intervals ``{name: (low, high)}`` for names among q1..q4 and l1..l6,
        **always in SI** (m, rad) whatever ``units``, e.g. the leg stroke ``{"l1": (0.30,
        0.55), ...}``.  A reading outside ``[low - range_tolerance, high + range_tolerance]``
        is an error.  Keys for columns that are absent are ignored.
    range_tolerance
        Slack on ``ranges``, SI (m or rad).
    max_bytes, max_rows
        Size limits (bytes of the file, data rows); larger files are refused.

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
    _check_ranges_arg(ranges)
    src = os.fspath(path)
    if isinstance(src, bytes):
        src = os.fsdecode(src)
    hashing = _open(src, max_bytes)
    buffered = io.BufferedReader(hashing, 1 << 16)
    encoding = "utf-16" if buffered.peek(2)[:2] in _BOM16 else "utf-8-sig"
    text = io.TextIOWrapper(buffered, encoding=encoding, newline="")
    try:
        with text:
            cols, rows, extra_cells = _parse(src, text, require_legs, max_rows)
            sha = hashing.sha.hexdigest()
    except UnicodeDecodeError:
        at = _bad_byte_offset(src, encoding)
        where = f" (undecodable byte at offset {at})" if at is not None else ""
        raise InputError(f"{src}: not UTF-8 text{where}; save the file as UTF-8 CSV") from None
    except OSError as exc:
        raise InputError(f"{src}: cannot read ({exc.strerror or exc})") from None
    return _assemble(src, units, cols, rows, extra_cells, sha, ranges, range_tolerance)


def _parse(src: str, text: Iterable[str], require_legs: bool, max_rows: int):
    """Stream the records: ``({name: (column, file index)}, buffer...)``; see :func:`read_measurements`."""
    lines = iter(text)
    head: list[str] = []
    for line in lines:  # blank lines, then the header line
        head.append(line)
        if line.strip(" \t\r\n,;\ufeff"):
            break
    if not "".join(head).strip():
        raise InputError(
            f"{src}: the file is empty; expected a header line (q1,q2,q3,q4,l1,...) and data rows"
        )
    delimiter = _sniff_delimiter(src, "".join(head))
    records = _records(src, itertools.chain(head, lines), delimiter)
    first = next(records, None)
    if first is None:
        raise InputError(
            f"{src}: the file has no header line; expected q1,q2,q3,q4,l1,... and data rows"
        )
    header_line, header = first
    second = next(records, None)
    if second is None:
        raise InputError(f"{src}: the file has a header line but no data rows")
    known, extra_cols, unnamed = _map_header(src, header, header_line, require_legs)

    ncols = len(header)
    order = sorted(known.items(), key=lambda item: item[1])  # file order: leftmost error first
    names = [name for name, _ in order]
    pick = operator.itemgetter(*[j for _, j in order])
    extra_items = list(extra_cols.items())
    extra_cells: dict[str, list[str]] = {name: [] for name in extra_cols}
    buf = array("d")
    rows = array("q")
    join, match, isfinite = "\x00".join, _ROW.fullmatch, math.isfinite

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
            if values is None:  # the slow path names the cell (or accepts spaces around numbers)
                values = [_number(src, row, name, t) for name, t in zip(names, texts)]
            buf.extend(values)
            for name, j in extra_items:
                extra_cells[name].append(cells[j].strip())
            rows.append(row)
            if len(rows) > max_rows:
                raise InputError(f"{src}: more than {max_rows} data rows, the limit for a measurement file; "
                                 "split the file")

    careful((second,))
    if extra_items or unnamed or len(names) != ncols:
        careful(records)
    else:  # only named number columns: blocks of lines through np.loadtxt while they are plain numbers
        line_no = second[0]
        while True:
            block_lines = list(itertools.islice(lines, FAST_LINES))
            if not block_lines:
                break
            block = _fast_block(block_lines, delimiter, ncols)
            if block is None:  # from here on line by line: the message names the row and the column
                careful(_records(src, itertools.chain(block_lines, lines), delimiter, offset=line_no))
                break
            n_ok = min(len(block), max_rows + 1 - len(rows))
            buf.frombytes(block[:n_ok].tobytes())
            rows.extend(range(line_no + 1 - header_line, line_no + 1 - header_line + n_ok))
            line_no += len(block_lines)
            if len(rows) > max_rows:
                raise InputError(f"{src}: more than {max_rows} data rows, the limit for a measurement file; "
                                 "split the file")
    data = np.frombuffer(buf, dtype=float).reshape(len(rows), len(names)) if rows else np.empty((0, len(names)))
    cols = {name: (data[:, k], known[name]) for k, name in enumerate(names)}
    return cols, np.frombuffer(rows, dtype=np.int64).copy(), extra_cells


def _assemble(src, units, cols, row_arr, extra_cells, sha, ranges, range_tolerance) -> Measurements:
    known = {name: j for name, (_, j) in cols.items()}
    raw = {name: v for name, (v, _) in cols.items()}
    si: dict[str, np.ndarray] = {}
    for name, v in raw.items():
        if units == "mm-deg" and name not in _O:
            v = np.deg2rad(v) if name in _ANGLES else v / 1000.0
        si[name] = v

    _check_units(src, units, si, raw, row_arr, known)
    _check_ranges(src, units, si, raw, row_arr, ranges or {}, range_tolerance)

    def stack(group: tuple[str, ...]) -> np.ndarray | None:
        if group[0] not in si:
            return None
        return np.column_stack([si[c] for c in group])

    quat = stack(_O)
    if quat is not None:
        quat = _normalize_quaternions(src, quat, row_arr)
    q = stack(_Q)
    assert q is not None   # q1..q4 are required columns (_map_header)
    return Measurements(
        q=q,
        legs=stack(_L),
        position=stack(_P),
        quat=quat,
        wires=stack(_R),
        rows=row_arr,
        extra={name: _extra_column(cells) for name, cells in extra_cells.items()},
        source=src,
        sha256=sha,
    )
