"""Which readings a robot family's measurement file has: names, units, allowed ranges, groups.

A :class:`ReadingColumns` tells the one measurement reader (:func:`~iwr_calib.measure.csvio.read_measurements`)
what the readings of a file are, for any robot family:

* the reading names, in order, split into groups that become arrays of
  :class:`~iwr_calib.measure.measurements.Measurements` (``q``, and ``legs`` for the IWR);
* which readings are angles (rad; degrees with ``units="mm-deg"``), the others are lengths (m; mm);
* the allowed interval of each reading in SI, with its slack (:class:`ReadingLimit`);
* which groups are required;
* which optional measurement groups the family has besides the ones every family has (pose or
  targets, the wrench ``fx..mz``, ``station``): the IWR also has the wires ``r1..r6`` and reads a
  plain ``x,y,z[,qx..qw]`` as the measured tool frame; a serial robot reads it as target 1.

:func:`iwr_columns` is the IWR's specification (the limits: its config's joint ranges and leg
stroke with an absolute slack, by default 1e-6 m or rad).  A serial robot's is built from its URDF
by :func:`iwr_calib.serial.csvdata.serial_columns` (5 % of a joint's range beyond a limit, a
continuous joint unlimited, a locked joint at its value within :data:`READING_SLACK`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.measure.csv_columns import MAX_LEG_M, MAX_LENGTH_M
from iwr_calib.measure.csv_columns import _ANGLES, _L, _P, _Q, _R, _RANGE_KEYS

__all__ = ["READING_SLACK", "ReadingColumns", "ReadingGroup", "ReadingLimit", "IWR_COLUMNS", "iwr_columns"]

#: Readings beyond a limit by less than this (m or rad) always pass: a locked joint's (lower = upper)
#: value read back from a file written rounded, or in degrees to 6 digits (1e-6 deg is 1.7e-8 rad).
READING_SLACK = 1e-6


@dataclass(frozen=True)
class ReadingLimit:
    """The allowed interval of one reading, SI (m or rad): ``[lo - slack, hi + slack]``.

    ``what``: how messages name the interval (``"the joint range"``, ``"the leg stroke"``, or
    ``"urdf"`` for the URDF-limit wording of serial robots); ``locked``: lower = upper, the joint
    stays at that value (the message then says so).
    """

    lo: float
    hi: float
    slack: float
    what: str = "the joint range"
    locked: bool = False


@dataclass(frozen=True)
class ReadingGroup:
    """Reading columns that become one array of :class:`~iwr_calib.measure.measurements.Measurements`.

    ``attr``: ``"q"`` or ``"legs"``; ``label``: the group in messages (``"leg"``); ``required``: a
    file without these columns is refused (an optional group is all of its columns or none)."""

    attr: str
    names: tuple[str, ...]
    required: bool = True
    label: str = "required"


@dataclass(frozen=True, eq=False)
class ReadingColumns:
    """The reading columns of a robot family's measurement file (module docstring).

    Attributes
    ----------
    groups
        The reading groups, the first is ``q`` (required).
    angles
        Reading names that are angles (rad; degrees under ``units="mm-deg"``); the others are lengths.
    limits
        ``{name: ReadingLimit}`` SI; readings without an entry are unlimited.
    wires
        The file may have the wire lengths ``r1..r6`` (the IWR's 3-2-1 system).
    pose_is_tool
        A plain ``x,y,z[,qx..qw]`` is the measured tool frame T (IWR: every cell a number); else it
        is target 1 (serial robots: empty cells mean "not seen", like ``x1,y1,z1``).
    plausible
        Unit plausibility checks in SI: ``(what, names, largest |value|)``; a value above it reads as
        millimetres taken for metres.
    turns
        Angle readings more than one turn (2 pi) of which read as degrees taken for radians.
    metre_check
        With ``units="mm-deg"``: when all of these readings are below 5 mm the file looks like metres.
    missing_hint
        ``None``: missing required readings are "required columns ... are missing" (the IWR);
        else "missing joint column(s) ... (<missing_hint>)".
    example
        The start of a header line, for messages (``"q1,q2,q3,q4,l1,..."``).
    limit_hint
        ``(si, mm-deg)``: the hint closing a limit message of the ``"urdf"`` kind.
    """

    groups: tuple[ReadingGroup, ...]
    angles: frozenset[str] = frozenset()
    limits: Mapping[str, ReadingLimit] = field(default_factory=dict)
    wires: bool = False
    pose_is_tool: bool = False
    plausible: tuple[tuple[str, tuple[str, ...], float], ...] = ()
    turns: tuple[str, ...] = ()
    metre_check: tuple[str, ...] = ()
    missing_hint: str | None = None
    example: str = "q1,q2,q3,q4,l1,..."
    limit_hint: tuple[str, str] = ("", "")

    @property
    def names(self) -> tuple[str, ...]:
        """Every reading name, groups in order."""
        return tuple(n for g in self.groups for n in g.names)

    @property
    def q_names(self) -> tuple[str, ...]:
        """The names of the ``q`` group (the first)."""
        return self.groups[0].names

    def group(self, attr: str) -> ReadingGroup | None:
        """The group that fills ``attr`` (``"q"``, ``"legs"``), or None."""
        return next((g for g in self.groups if g.attr == attr), None)

    @property
    def numbers(self) -> frozenset[str]:
        """The columns read as numbers that every row must give: readings, a tool pose, wires."""
        out = set(self.names)
        if self.pose_is_tool:
            out |= set(_P + ("qx", "qy", "qz", "qw"))
        if self.wires:
            out |= set(_R)
        return frozenset(out)

    def is_angle(self, name: str) -> bool:
        return name in self.angles

    def check_limits(self, src: str, units: str, si: Mapping[str, np.ndarray], raw: Mapping[str, np.ndarray],
                     rows: np.ndarray) -> None:
        """:class:`InputError` for the first reading (in reading order, then row order) outside its
        limit: ``si``/``raw`` the columns in SI and as written, ``rows`` the file's row numbers."""
        for name in self.names:
            limit = self.limits.get(name)
            if limit is None or name not in si:
                continue
            v = si[name]
            bad = np.flatnonzero((v < limit.lo - limit.slack) | (v > limit.hi + limit.slack))
            if bad.size:
                raise InputError(self._limit_message(src, units, name, limit, v, raw[name], rows, bad))

    def _limit_message(self, src, units, name, limit, v, raw, rows, bad) -> str:
        i = int(bad[0])
        if limit.what != "urdf":
            unit = _unit(name, units, self.angles)
            flo, fhi = (_to_file_units(name, b, units, self.angles) for b in (limit.lo, limit.hi))
            return (f"{src}: row {rows[i]}, column {name}: {raw[i]:.6g} {unit} is outside "
                    f"{limit.what} [{flo:.6g}, {fhi:.6g}] {unit}")
        unit = "rad" if name in self.angles else "m"
        hint = self.limit_hint[units == "mm-deg"]
        where = (f"but joint {name} is locked at {limit.lo:.6g} {unit} in the URDF (lower = upper)" if limit.locked
                 else f"is outside the limits [{limit.lo:.6g}, {limit.hi:.6g}] {unit} of joint {name} in the URDF")
        return f"{src}: row {rows[i]}, column {name}: {v[i]:.6g} {unit} {where} ({bad.size} such row(s); {hint})"


def _unit(name: str, units: str, angles) -> str:
    if name in angles:
        return "deg" if units == "mm-deg" else "rad"
    return "mm" if units == "mm-deg" else "m"


def _to_file_units(name: str, value: float, units: str, angles) -> float:
    if units == "si":
        return value
    return math.degrees(value) if name in angles else value * 1000.0


def iwr_columns(require_legs: bool = True, ranges: Mapping[str, tuple[float, float]] | None = None,
                tolerance: float = 1e-6) -> ReadingColumns:
    """The IWR's reading columns: ``q1..q4`` (m, m, rad, rad) required, ``l1..l6`` (m) required unless
    ``require_legs=False``; ``ranges`` ``{name: (low, high)}`` SI for names among q1..q4, l1..l6 (the
    config's joint ranges and leg stroke), allowed with the absolute slack ``tolerance`` (m or rad).

    Raises ValueError for a malformed ``ranges`` (a programming error)."""
    limits = {}
    for key, bounds in (ranges or {}).items():
        if key not in _RANGE_KEYS:
            raise ValueError(f"ranges key {key!r} is not one of {', '.join(_RANGE_KEYS)}")
        lo, hi = bounds
        if not (lo <= hi):
            raise ValueError(f"ranges[{key!r}] = {bounds!r} is not a (low, high) pair")
        limits[key] = ReadingLimit(float(lo), float(hi), float(tolerance),
                                   "the leg stroke" if key in _L else "the joint range")
    return ReadingColumns(
        groups=(ReadingGroup("q", _Q), ReadingGroup("legs", _L, required=require_legs, label="leg")),
        angles=_ANGLES, limits=limits, wires=True, pose_is_tool=True,
        plausible=(("leg length", _L, MAX_LEG_M), ("position", _P, MAX_LENGTH_M),
                   ("wire length", _R, MAX_LENGTH_M), ("carriage position", ("q1", "q2"), MAX_LENGTH_M)),
        turns=("q3", "q4"), metre_check=_L)


#: The IWR's reading columns with the legs required and no ranges.
IWR_COLUMNS = iwr_columns()
