"""The header line of a measurement file: which column is what, for a robot family's readings.

The columns (format in :mod:`iwr_calib.measure.csvio`) fall into five kinds, :class:`HeaderMap`:
numbers every row gives (the readings, the IWR's tool pose and wires), numbers whose empty cell is
meaningful (targets: not seen; the wrench: no load), the ``station`` label, columns kept as they
are (``extra``), and columns without a name (their cells must be empty: a trailing delimiter).
"""

from __future__ import annotations

from dataclasses import dataclass

from iwr_calib.errors import InputError
from iwr_calib.measure.csv_columns import (
    _NONFINITE,
    _NUMBER,
    _O,
    _P,
    _R,
    STATION,
    TARGET_COLUMN,
    WRENCH,
    _cell,
    _norm_name,
    _suggest,
)
from iwr_calib.measure.reading_columns import ReadingColumns
from iwr_calib.measure.target_columns import PLAIN_TARGET, target1_copy, target_groups

__all__ = ["HeaderMap", "map_header"]


@dataclass(frozen=True)
class HeaderMap:
    """Column indices (0-based) by kind (module docstring)."""

    names: tuple[str, ...]
    numbers: dict[str, int]
    nullable: dict[str, int]
    station: int | None
    extra: dict[str, int]
    unnamed: tuple[int, ...]
    #: ``{x1: x, ...}``: target 1 written both plain and indexed (checked equal, read once)
    copies: dict[str, str]

    @property
    def wrench(self) -> bool:
        return WRENCH[0] in self.nullable


def _is_target(name: str, spec: ReadingColumns) -> bool:
    if TARGET_COLUMN.fullmatch(name):
        return True
    return not spec.pose_is_tool and PLAIN_TARGET.fullmatch(name) is not None


def map_header(src: str, header: list[str], line: int, spec: ReadingColumns) -> HeaderMap:
    """Map the header cells to columns; check that the groups are complete (one-line InputError)."""
    names = [c.strip() for c in header]
    if all(_NUMBER.fullmatch(n) or _NONFINITE.fullmatch(n) for n in names):
        raise InputError(f"{src}: line {line}: the first line holds numbers, not column names; "
                         f"a header line ({spec.example}) is required")
    seen: dict[str, int] = {}
    unnamed: list[int] = []
    for j, name in enumerate(names):
        if name == "":
            unnamed.append(j)
            continue
        if name in seen:
            raise InputError(f"{src}: header: column {_cell(name)} appears twice "
                             f"(columns {seen[name] + 1} and {j + 1})")
        seen[name] = j
    strict = spec.numbers
    numbers = {n: j for n, j in seen.items() if n in strict}
    nullable = {n: j for n, j in seen.items() if n not in strict and (n in WRENCH or _is_target(n, spec))}
    station = seen.get(STATION)
    extra = {n: j for n, j in seen.items() if n not in numbers and n not in nullable and n != STATION}
    unknown = list(extra)
    present = set(numbers) | set(nullable) | ({STATION} if station is not None else set())

    def missing_message(missing: list[str], what: str) -> str:
        cols = ", ".join(missing)
        if what == "required" and spec.missing_hint is not None:
            msg = f"{src}: header: missing joint column(s) {cols} ({spec.missing_hint})"
        else:
            verb = "is" if len(missing) == 1 else "are"
            msg = f"{src}: header: {what} column{'s' if len(missing) > 1 else ''} {cols} {verb} missing"
        hint = _suggest(unknown, missing)
        if not hint and len(names) == 1 and len(names[0]) > 4:
            hint = (f"; the header is a single column {_cell(names[0])}: "
                    "separate the columns with ',' (or ';')")
        return msg + hint

    required = [c for g in spec.groups if g.required for c in g.names]
    missing = [c for c in required if c not in numbers]
    if missing:
        raise InputError(missing_message(missing, "required"))

    groups: list[tuple[str, tuple[str, ...], bool]] = [(g.label, g.names, True) for g in spec.groups[1:]]
    groups += [("position", _P, spec.pose_is_tool), ("orientation", _O, spec.pose_is_tool)]
    groups += [("wire", _R, True)] if spec.wires else []
    groups += [("wrench", WRENCH, True), ("station", (STATION,), False)]
    for what, group, complete in groups:
        have = [c for c in group if c in present]
        if complete and have and len(have) < len(group):
            missing = [c for c in group if c not in present]
            raise InputError(missing_message(missing, what) + f" (give all of {','.join(group)} or none)")
        if not have:
            # An absent group whose names appear with another case or punctuation ('X', 'Q_W', 'FX')
            # would be dropped silently: say so instead.
            for name in unknown:
                match = [c for c in group if _norm_name(name) == c]
                if match:
                    raise InputError(f"{src}: header: column {_cell(name)} is not known; did you mean "
                                     f"{match[0]!r}? (column names are case-sensitive)")
    if spec.pose_is_tool and "qx" in numbers and "x" not in numbers:
        raise InputError(f"{src}: header: orientation columns qx,qy,qz,qw need the position columns x,y,z")
    plain = [n for n in (_P + _O) if n in seen] if spec.pose_is_tool else []
    copies = target1_copy(list(nullable) + plain)
    target_groups(src, [n for n in list(nullable) + plain if n not in copies])   # complete, each target once
    return HeaderMap(names=tuple(names), numbers=numbers, nullable=nullable, station=station, extra=extra,
                     unnamed=tuple(unnamed), copies=copies)
