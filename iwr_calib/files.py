"""Writing outputs safely: never over an input, never a partial file.

:func:`check_output_path` refuses to overwrite an input (never allowed, even with ``force``)
or an existing file (unless ``force``); :func:`atomic_write_text` / :func:`atomic_write_bytes`
write through a temporary file in the destination directory and ``os.replace``, so a reader
never sees a partial file.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import secrets
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import Union

from iwr_calib.errors import InputError, OutputError

PathLike = Union[str, "os.PathLike[str]"]

__all__ = ["check_output_path", "atomic_write_text", "atomic_write_bytes", "file_sha256", "json_ready", "write_json"]


def _same_file(a: str, b: str) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)  # hard links, case-insensitive file systems
    except OSError:  # one of them does not exist (or cannot be inspected)
        return False


_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a directory"))


def _kind(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def check_output_path(
    path: PathLike, *, inputs: Iterable[PathLike] = (), force: bool = False
) -> Path:
    """Return ``Path(path)`` if it may be written, else raise :class:`OutputError`.

    Refused, even with ``force``: the path of any of ``inputs`` (after resolving symbolic links,
    and the same file under another name or hard link); anything that exists and is not a regular
    file (a directory, device, FIFO or socket, also behind a symbolic link); a name ending with a
    path separator (a directory name).  Refused without ``force``: an existing file.

    Missing parent directories are created when the file is written (the same rule for every
    output); refused here is a parent path that runs into an existing non-directory, or whose
    nearest existing directory is not writable.
    """
    out = os.fspath(path)
    if isinstance(out, bytes):
        out = os.fsdecode(out)
    if out == "":
        raise OutputError("an output file name is empty")
    if out.endswith((os.sep, "/")) or (os.altsep and out.endswith(os.altsep)):
        raise OutputError(f"{out}: names a directory (ends with {out[-1]!r}); give a file name")
    for inp in inputs:
        inp_s = os.fspath(inp)
        if _same_file(out, inp_s):
            raise OutputError(f"{out}: refusing to overwrite the input file {inp_s}")
    try:
        st = os.stat(out)  # follows symbolic links: what a write would reach
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        raise OutputError(f"{out}: a parent of this path is not a directory") from None
    except OSError as exc:
        raise OutputError(f"{out}: cannot inspect ({exc.strerror or exc})") from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{out}: is a directory")
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise OutputError(f"{out}: is {_kind(st.st_mode)}, not a regular file; refusing to replace it "
                          "(not even with --force)")
    if os.path.lexists(out) and not force:
        raise OutputError(f"{out}: already exists; use --force to overwrite it")
    _check_parent(out)
    return Path(out)


def _check_parent(out: str) -> None:
    """The nearest existing ancestor of ``out`` must be a writable directory."""
    parent = os.path.dirname(os.path.abspath(out))
    while not os.path.lexists(parent):
        up = os.path.dirname(parent)
        if up == parent:
            break
        parent = up
    if not os.path.isdir(parent):
        raise OutputError(f"{out}: cannot create the file: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{out}: cannot write in {parent} (permission denied)")


def atomic_write_bytes(
    path: PathLike, data: bytes, *, force: bool = False, inputs: Iterable[PathLike] = ()
) -> Path:
    """Write ``data`` to ``path`` atomically; return the path.

    After :func:`check_output_path`, missing parent directories are created, the data go to a
    temporary file in the same directory, which is flushed, fsynced and renamed over ``path``
    with ``os.replace``.  On any failure the temporary file is removed and ``path`` is left as
    it was.  A new file gets the usual permissions (umask applies); an overwritten one keeps
    its mode.  OS failures raise :class:`OutputError`.
    """
    out = check_output_path(path, inputs=inputs, force=force)
    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        reason = exc.strerror or exc
        raise OutputError(f"{out}: cannot create directory {parent} ({reason})") from None
    try:
        mode = stat.S_IMODE(os.stat(out).st_mode)
    except OSError:
        mode = None
    tmp = None
    fd = -1
    try:
        for _ in range(100):
            cand = parent / f".{out.name}.{secrets.token_hex(6)}.tmp"
            try:
                fd = os.open(cand, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            except FileExistsError:
                continue
            tmp = cand
            break
        else:  # pragma: no cover - 100 random name collisions
            raise OutputError(f"{out}: cannot create a temporary file in {parent}")
        with os.fdopen(fd, "wb") as fh:
            fd = -1  # now owned by fh
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        if mode is not None:
            os.chmod(tmp, mode)
        os.replace(tmp, out)
        tmp = None
    except OSError as exc:
        raise OutputError(f"{out}: cannot write ({exc.strerror or exc})") from None
    finally:
        if fd >= 0:
            os.close(fd)
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    _fsync_dir(parent)
    return out


def _fsync_dir(directory: Path) -> None:
    """Make a rename durable (best effort; not possible on every platform)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_text(
    path: PathLike, text: str, *, force: bool = False, inputs: Iterable[PathLike] = ()
) -> Path:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` atomically; see
    :func:`atomic_write_bytes`."""
    return atomic_write_bytes(path, text.encode("utf-8"), force=force, inputs=inputs)


def json_ready(x):
    """``x`` as plain JSON values: numpy arrays and scalars as lists, floats, ints and bools (nested
    in dicts, lists and tuples), non-finite floats as None (JSON ``null``)."""
    import numpy as np

    if isinstance(x, dict):
        return {k: json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_ready(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_ready(x.tolist())
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def write_json(path: PathLike, obj, *, force: bool = False, inputs: Iterable[PathLike] = ()) -> Path:
    """Write ``obj`` (:func:`json_ready`) as indented JSON, atomically, never over an input."""
    import json

    return atomic_write_text(path, json.dumps(json_ready(obj), indent=1) + "\n", force=force, inputs=inputs)


def unreadable(src: str, exc: OSError, what: str = "") -> InputError:
    """The one-line :class:`InputError` of an input file that could not be opened or read (``exc``):
    missing, a directory (``what`` it should have been), no permission, or another OS error."""
    if isinstance(exc, FileNotFoundError):
        return InputError(f"{src}: no such file")
    if isinstance(exc, IsADirectoryError):
        return InputError(f"{src}: is a directory" + (f", not {what}" if what else ""))
    if isinstance(exc, PermissionError):
        return InputError(f"{src}: permission denied")
    return InputError(f"{src}: cannot read ({exc.strerror or exc})")


def file_sha256(path: PathLike) -> str:
    """SHA-256 (hex) of a file's bytes; :class:`InputError` if it cannot be read."""
    src = os.fspath(path)
    h = hashlib.sha256()
    try:
        with open(src, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    except OSError as exc:
        raise unreadable(src, exc) from None
    return h.hexdigest()


def read_input_text(src: str, *, limit: int | None = None, what: str = "a CSV file") -> str:
    """The text of a small input file (UTF-8 with an optional BOM, or UTF-16 with a BOM).

    Every problem is an :class:`InputError` naming the file: missing, a directory, unreadable,
    larger than ``limit`` bytes, not text.
    """
    try:
        with open(src, "rb") as fh:
            data = fh.read() if limit is None else fh.read(limit + 1)
    except OSError as exc:
        raise unreadable(src, exc, what) from None
    if limit is not None and len(data) > limit:
        raise InputError(f"{src}: larger than {limit >> 20} MiB, the limit for this input; split the file")
    try:
        if data.startswith((b"\xff\xfe", b"\xfe\xff")):
            return data.decode("utf-16")
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{src}: not UTF-8 text (undecodable byte at offset {exc.start}); save the file as "
                         f"UTF-8{' CSV' if 'CSV' in what else ''}") from None
