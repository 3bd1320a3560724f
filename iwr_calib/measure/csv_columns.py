"""Measurement CSV columns: the known names and the reserved ones (:func:`is_measurement_column`).

Mapping a header line to columns is :mod:`iwr_calib.measure.csv_header`.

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
_KNOWN = _Q + _L + _P + _O + _R    # the IWR's columns read as numbers (readings, pose, wires)
_RANGE_KEYS = _Q + _L
_ANGLES = frozenset(("q3", "q4"))

#: The wrench on the tool (IWR) or tip (serial robot) frame T: force (N) and moment about T's origin
#: (N m), components in T; all six columns or none, never unit-converted.
WRENCH: tuple[str, ...] = ("fx", "fy", "fz", "mx", "my", "mz")
#: The tracker station a row is measured from (integers or names, kept as text).
STATION = "station"
#: Indexed target columns ``xk,yk,zk`` (position, m) and ``qxk..qwk`` (orientation) of target k >= 1.
TARGET_COLUMN = re.compile(r"(x|y|z|qx|qy|qz|qw)([1-9][0-9]*)")
_MEASUREMENT_COLUMN = re.compile(
    r"(?:x|y|z|qx|qy|qz|qw)(?:[1-9][0-9]*)?|tip_(?:x|y|z|qx|qy|qz|qw)|fx|fy|fz|mx|my|mz|station")
#: Plausibility limits (SI) that tell a wrong unit system: a leg longer than this (m) is millimetres
#: read as metres; so is a position, wire or linear carriage joint beyond :data:`MAX_LENGTH_M`.
MAX_LEG_M = 5.0
MAX_LENGTH_M = 50.0
#: The names :func:`is_measurement_column` reserves, as said in messages.
MEASUREMENT_COLUMNS_TEXT = "x,y,z, qx..qw, xk..qwk, tip_x..tip_qw, fx..mz, station"

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
_NONFINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.ASCII | re.IGNORECASE)


def is_measurement_column(name: str) -> bool:
    """True when ``name`` is a column a measurement, readings or prediction file of any robot family
    gives a meaning to besides the readings: the measured pose ``x,y,z,qx..qw``, a target's
    ``xk..qwk``, predict's ``tip_x..tip_qw``, the wrench ``fx..mz`` or ``station``.

    A robot's reading (joint) may not have such a name: its column would be read as a coordinate,
    a load or a station, or clash with one (serial robots refuse such joint names when loaded or
    when a file is read for them).  The IWR's own reading and wire names are fixed (``q1..q4``,
    ``l1..l6``, ``r1..r6``) and are not included."""
    return _MEASUREMENT_COLUMN.fullmatch(name) is not None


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


def unnamed_with_data(src: str, unnamed: tuple[int, ...], cells: list[str]) -> None:
    """Raise :class:`InputError` when a row has data in a column without a name."""
    for j in unnamed:
        if j < len(cells) and cells[j].strip():
            raise InputError(f"{src}: header: column {j + 1} has no name but holds data")
