"""The bytes of a measurement file: opened once, size-limited, hashed while read, split into records.

A regular file larger than :data:`MAX_BYTES` is refused by its size before anything is read; a
pipe or a device (``/dev/zero``) as soon as more than the limit has been read.  The SHA-256 of the
bytes read is computed on the way (:class:`HashingReader`), so a file is read once.  Records are
numbered by their line in the file (:func:`records`), which gives every reader the same row
numbers: row = line number - the header's line number (blank lines counted).
"""

from __future__ import annotations

import codecs
import csv
import hashlib
import io
import os
import stat
from collections.abc import Container, Iterable, Iterator

from iwr_calib.errors import InputError
from iwr_calib.files import unreadable

__all__ = ["MAX_BYTES", "MAX_ROWS", "HashingReader", "open_measurement_file", "records", "sniff_delimiter"]

#: Largest measurement file accepted (bytes): 512 MiB, about 1.7 million full-pose rows.
MAX_BYTES = 512 * 2**20
#: Most data rows accepted in one measurement file.
MAX_ROWS = 2_000_000

BOM16 = (b"\xff\xfe", b"\xfe\xff")


def mib(n: int) -> str:
    return f"{n / 2**20:.0f} MiB"


class HashingReader(io.RawIOBase):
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
                raise InputError(f"{self._src}: more than {mib(self._limit)} of data, the limit for a "
                                 "measurement file; split the file")
        return n or 0

    def close(self) -> None:
        self._raw.close()
        super().close()


def open_measurement_file(src: str, max_bytes: int) -> HashingReader:
    """The file ``src`` as a :class:`HashingReader`; one-line InputError for a missing file, a
    directory, no permission, or a regular file larger than ``max_bytes``."""
    try:
        raw = open(src, "rb", buffering=0)  # noqa: SIM115 (closed by the caller)
    except OSError as exc:
        raise unreadable(src, exc, "a CSV file") from None
    st = os.fstat(raw.fileno())
    if stat.S_ISDIR(st.st_mode):
        raw.close()
        raise InputError(f"{src}: is a directory, not a CSV file")
    if stat.S_ISREG(st.st_mode) and st.st_size > max_bytes:
        raw.close()
        raise InputError(f"{src}: {mib(st.st_size)} is larger than {mib(max_bytes)}, the limit for a "
                         "measurement file; split the file")
    return HashingReader(raw, src, max_bytes)


def bad_byte_offset(src: str, encoding: str) -> int | None:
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


def records(src: str, lines: Iterable[str], delimiter: str, offset: int = 0) -> Iterator[tuple[int, list[str]]]:
    """Yield ``(line number, cells)`` of the non-blank records of ``lines`` (``offset`` lines precede them).

    The line number is ``csv``'s (a quoted line break counts); a line of only blanks and separators
    is blank."""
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


def sniff_delimiter(src: str, text: str, known: Container[str]) -> str:
    """Pick ',', ';' or tab: the one whose header yields most ``known`` names (ties: most cells)."""
    best, best_score = ",", (-1, -1)
    for delimiter in (",", ";", "\t"):
        try:
            first = next(records(src, io.StringIO(text, newline=""), delimiter), None)
        except InputError:
            continue
        if first is None:
            continue
        names = [c.strip() for c in first[1]]
        score = (sum(name in known for name in names), len(names))
        if score > best_score:
            best, best_score = delimiter, score
    return best
