"""Measurement CSV columns: the known names, and mapping a header line to columns.

The format is described in :mod:`iwr_calib.measure.csvio`."""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable

from iwr_calib.errors import InputError

#: Accepted values of the ``units`` option of :func:`read_measurements`.
UNITS: tuple[str, ...] = ("si", "mm-deg")

_Q = ("q1", "q2", "q3", "q4")
_L = ("l1", "l2", "l3", "l4", "l5", "l6")
_P = ("x", "y", "z")
_O = ("qx", "qy", "qz", "qw")
_R = ("r1", "r2", "r3", "r4", "r5", "r6")
_KNOWN = _Q + _L + _P + _O + _R
_RANGE_KEYS = _Q + _L
_ANGLES = frozenset(("q3", "q4"))

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
_NONFINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.ASCII | re.IGNORECASE)


def _cell(text: str, limit: int = 40) -> str:
    """``repr`` of a cell or name, shortened, for a one-line message."""
    r = repr(text)
    return r if len(r) <= limit else r[: limit - 4] + "...'"


def _norm_name(name: str) -> str:
    return re.sub(r"[^0-9a-z]", "", name.lower())


def _suggest(unknown: list[str], wanted: Iterable[str]) -> str:
    """Hints such as "column 'l_3' is not known; did you mean 'l3'?", with a leading "; "."""
    wanted = list(wanted)
    hints = []
    for name in unknown:
        exact = [w for w in wanted if _norm_name(w) == _norm_name(name)]
        close = exact or difflib.get_close_matches(name.lower(), wanted, n=1, cutoff=0.6)
        if close:
            hints.append(f"column {_cell(name)} is not known; did you mean {close[0]!r}?")
    return ("; " + "; ".join(hints)) if hints else ""


def _map_header(
    src: str, header: list[str], line: int, require_legs: bool
) -> tuple[dict[str, int], dict[str, int], tuple[int, ...]]:
    """Map known names and extra names to column indices; check groups are complete.

    Also returns the (0-based) indices of the columns without a name: their cells must be empty
    (the reader checks each row, see :func:`unnamed_with_data`).
    """
    names = [c.strip() for c in header]
    if all(_NUMBER.fullmatch(n) or _NONFINITE.fullmatch(n) for n in names):
        raise InputError(
            f"{src}: line {line}: the first line holds numbers, not column names; "
            "a header line (q1,q2,q3,q4,l1,...) is required"
        )
    seen: dict[str, int] = {}
    unnamed: list[int] = []
    for j, name in enumerate(names):
        if name == "":
            unnamed.append(j)
            continue
        if name in seen:
            raise InputError(
                f"{src}: header: column {_cell(name)} appears twice "
                f"(columns {seen[name] + 1} and {j + 1})"
            )
        seen[name] = j
    known = {name: j for name, j in seen.items() if name in _KNOWN}
    extra = {name: j for name, j in seen.items() if name not in _KNOWN}
    unknown = list(extra)

    def missing_message(missing: list[str], what: str) -> str:
        cols = ", ".join(missing)
        verb = "is" if len(missing) == 1 else "are"
        msg = f"{src}: header: {what} column{'s' if len(missing) > 1 else ''} {cols} {verb} missing"
        hint = _suggest(unknown, missing)
        if not hint and len(names) == 1 and len(names[0]) > 4:
            hint = (f"; the header is a single column {_cell(names[0])}: "
                    "separate the columns with ',' (or ';')")
        return msg + hint

    required = list(_Q) + (list(_L) if require_legs else [])
    missing = [c for c in required if c not in known]
    if missing:
        raise InputError(missing_message(missing, "required"))

    groups = (("leg", _L), ("position", _P), ("orientation", _O), ("wire", _R))
    for what, group in groups:
        present = [c for c in group if c in known]
        if present and len(present) < len(group):
            missing = [c for c in group if c not in known]
            msg = missing_message(missing, what)
            raise InputError(msg + f" (give all of {','.join(group)} or none)")
        if not present:
            # An absent group whose names appear with another case or punctuation ('X', 'Q_W')
            # would be dropped silently: say so instead.
            for name in unknown:
                match = [c for c in group if _norm_name(name) == c]
                if match:
                    raise InputError(
                        f"{src}: header: column {_cell(name)} is not known; did you mean "
                        f"{match[0]!r}? (column names are case-sensitive)"
                    )
    if "qx" in known and "x" not in known:
        raise InputError(
            f"{src}: header: orientation columns qx,qy,qz,qw need the position columns x,y,z"
        )
    return known, extra, tuple(unnamed)


def unnamed_with_data(src: str, unnamed: tuple[int, ...], cells: list[str]) -> None:
    """Raise :class:`InputError` when a row has data in a column without a name."""
    for j in unnamed:
        if j < len(cells) and cells[j].strip():
            raise InputError(f"{src}: header: column {j + 1} has no name but holds data")
