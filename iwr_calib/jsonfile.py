"""Reading a JSON input file (CAL.json, a simulation truth): encodings, size and depth limits.

:func:`read_json_file` accepts what the CSV and YAML readers accept (UTF-8 with or without a
byte-order mark, UTF-16 with one; :func:`iwr_calib.files.read_input_text`) and refuses, with a
:class:`~iwr_calib.errors.ConfigError` naming the file: a file above :data:`MAX_BYTES`, text that
is not JSON, and a document nested deeper than :data:`MAX_DEPTH` (Python's parser would run out of
stack: a ``RecursionError``, an internal error, before).  No iwr-calib file is nested more than
about 6 levels.
"""

from __future__ import annotations

import json
from pathlib import Path

from iwr_calib.errors import ConfigError, InputError

#: Largest JSON input read (bytes).
MAX_BYTES = 64 * 2**20
#: Deepest nesting of arrays and objects accepted.
MAX_DEPTH = 64


def depth(doc) -> int:
    """Nesting depth of a parsed JSON document (a number or string: 0, ``[]``: 1, ``[[1]]``: 2);
    iterative, so any depth the parser produced can be measured."""
    deepest, stack = 0, [(doc, 1)]
    while stack:
        x, d = stack.pop()
        if isinstance(x, (list, dict)):
            deepest = max(deepest, d)
            stack.extend((v, d + 1) for v in (x.values() if isinstance(x, dict) else x))
    return deepest


def read_json_file(path: str | Path, what: str = "calibration file"):
    """The parsed JSON document of ``path`` (``what`` names the file in messages).

    A missing file is ``FileNotFoundError`` (the callers name what they missed); every other
    problem is a one-line :class:`ConfigError` ``PATH: not a readable <what> (...)``.
    """
    p = Path(path)
    if not p.exists() and not p.is_symlink():
        raise FileNotFoundError(str(p))
    try:
        text = _read_text(p, what)
    except InputError as err:       # "PATH: not UTF-8 text ...", "PATH: is a directory ..."
        reason = str(err).removeprefix(f"{p}: ")
        raise ConfigError(f"{p}: not a readable {what} ({reason})") from None
    try:
        doc = json.loads(text)
    except RecursionError:
        raise ConfigError(f"{p}: not a readable {what} (nested deeper than {MAX_DEPTH} levels)") from None
    except json.JSONDecodeError as err:
        raise ConfigError(f"{p}: not a readable {what} ({err})") from None
    n = depth(doc)
    if n > MAX_DEPTH:
        raise ConfigError(f"{p}: not a readable {what} (nested {n} levels deep; the limit is {MAX_DEPTH})")
    return doc


def _read_text(p: Path, what: str) -> str:
    from iwr_calib.files import read_input_text

    if p.is_file() and p.stat().st_size > MAX_BYTES:
        raise InputError(f"{p}: {p.stat().st_size / 2**20:.0f} MiB is too large for a {what} "
                         f"(limit {MAX_BYTES >> 20} MiB)")
    return read_input_text(str(p), limit=MAX_BYTES, what=f"a {what}")
