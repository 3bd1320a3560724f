"""Reading a file of desired poses (``iwr-calib compensate POSES.csv``).

Format (a contract): a CSV file with a header line and one row per desired pose, parsed like a
measurement file (:mod:`iwr_calib.measure.csvio`: separators, BOM, row numbering, messages).

=====================  =======================================================================
``x,y,z,qx,qy,qz,qw``  the desired pose of the tool frame T in the measurement frame M (m;
                       unit quaternion, scalar last), whatever targets the calibration has
``xk,yk,zk,qxk..qwk``  instead: the desired pose of target k (a declared *frame* target)
``q1,q2,q3,q4``        optional carriage readings (m, m, rad, rad): all four fix the carriage;
                       with ``keep`` only the named ones are fixed (the others, when present,
                       are the optimiser's starting point)
=====================  =======================================================================

Leg columns ``l1..l6`` and wires ``r1..r6`` are ignored (the legs are what is computed).  Any
other column is kept and written next to the commands.  With ``units="mm-deg"`` positions and
``q1,q2`` are millimetres and ``q3,q4`` degrees.

A target's desired pose ``X`` gives the tool pose ``T_M_T = X @ inv(placement)``
(:func:`tool_pose_of_target`, ``placement`` = pose of the target in T, as calibrated).  A
point target is refused: its position alone does not fix the tool's orientation.
"""

from __future__ import annotations

import io
import os
import re
from dataclasses import dataclass, field

import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.files import read_input_text
from iwr_calib.measure import csvio as C
from iwr_calib.model import se3

CARRIAGE = ("q1", "q2", "q3", "q4")
_POSE = ("x", "y", "z", "qx", "qy", "qz", "qw")
_IGNORED = tuple(f"l{i}" for i in range(1, 7)) + tuple(f"r{i}" for i in range(1, 7))
#: Largest pose file read (bytes).
MAX_BYTES = 64 * 2**20
_TARGET_COL = re.compile(r"(x|y|z|qx|qy|qz|qw)([1-9][0-9]*)")


@dataclass
class DesiredPoses:
    """Desired tool poses ``T_M_T (N, 4, 4)`` (in M), carriage readings ``q (N, 4)`` (nan = not
    given), the file's rows (1-based after the header) and its other columns."""

    T_M_T: np.ndarray
    q: np.ndarray
    rows: np.ndarray
    extra: dict = field(default_factory=dict)
    source: str = ""
    target: str = "tool"       # the frame the file gives: "tool" or a target's name
    ignored: tuple = ()

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def given(self) -> tuple[str, ...]:
        """Carriage columns present in the file."""
        return tuple(c for k, c in enumerate(CARRIAGE) if np.all(np.isfinite(self.q[:, k])))


def tool_pose_of_target(X_M_target: np.ndarray, placement: np.ndarray) -> np.ndarray:
    """Tool poses ``T_M_T = X_M_target @ inv(placement)`` from target poses ``(..., 4, 4)`` in M.

    ``placement (4, 4)``: the pose of the target in the tool frame T (targets API).
    """
    return np.asarray(X_M_target, dtype=float) @ se3.inv(np.asarray(placement, dtype=float))


def _pose_columns(src: str, names: list[str], targets) -> tuple[int, dict[str, str], np.ndarray, str]:
    """Which pose group the header gives: (target index, {file column: role}, placement, name)."""
    groups: dict[int, dict[str, str]] = {}
    for name in names:
        if name in _POSE:
            groups.setdefault(1, {})[name] = name
        else:
            m = _TARGET_COL.fullmatch(name)
            if m:
                groups.setdefault(int(m.group(2)), {})[name] = m.group(1)
    if not groups:
        raise InputError(f"{src}: header: the desired pose columns x,y,z,qx,qy,qz,qw are missing")
    if len(groups) > 1 or any(len({role for role in g.values()}) != len(g) for g in groups.values()):
        raise InputError(f"{src}: header: give the desired pose of one frame per file (found the columns of "
                         f"targets {', '.join(map(str, sorted(groups)))}); one pose fixes the tool")
    k, cols = next(iter(groups.items()))
    plain = set(cols) <= set(_POSE)
    suffix = "" if plain else str(k)
    missing = [r + suffix for r in _POSE if r not in cols.values()]
    if missing and not any(r in cols.values() for r in _POSE[3:]):
        raise InputError(f"{src}: header: orientation columns {','.join(missing)} are missing; a desired position "
                         "alone does not fix the tool's orientation (give the full pose, quaternion scalar last)")
    if missing:
        raise InputError(f"{src}: header: pose columns {','.join(missing)} are missing")
    if plain:                       # x,y,z,qx,qy,qz,qw: the tool frame itself (issue 20)
        return 0, cols, np.eye(4), "tool"
    declared = tuple(targets)
    match = [t for t in declared if int(t.index) == k]
    if not match:
        have = ", ".join(t.name for t in declared) or "none"
        raise InputError(f"{src}: header: columns of target {k}, but the robot declares no target {k} (targets: "
                         f"{have}); x,y,z,qx,qy,qz,qw is the tool pose")
    t = match[0]
    if t.kind != "frame":
        raise InputError(f"{src}: header: target {k} ({t.name}) is a point; a desired position alone does not fix "
                         "the tool's orientation (give a frame target or the tool pose x,y,z,qx,qy,qz,qw)")
    return k, cols, np.asarray(t.placement, dtype=float), t.name


def declared_targets(geometry) -> tuple:
    """The targets of a geometry (``Geometry.targets``, ``target_kinds``, ``target_names``) as
    :class:`~iwr_calib.measure.targets.Target` objects (index from the name ``target<k>``)."""
    from iwr_calib.measure.targets import Target

    P = np.asarray(getattr(geometry, "targets", np.zeros((0, 4, 4))), dtype=float).reshape(-1, 4, 4)
    kinds = tuple(getattr(geometry, "target_kinds", ()))
    names = tuple(getattr(geometry, "target_names", ())) or tuple(f"target{j + 1}" for j in range(len(kinds)))
    out = []
    for j, (kind, name) in enumerate(zip(kinds, names)):
        m = re.fullmatch(r"target([1-9][0-9]*)", name)
        out.append(Target(name=name, index=int(m.group(1)) if m else j + 1, kind=kind, placement=P[j]))
    return tuple(out)


def read_table(src: str, expected: str) -> tuple[int, list[str], list[str], dict[str, int], list]:
    """The header and rows of a poses file (both families): ``(header line number, header cells,
    column names (stripped), {name: column index}, [(line, cells), ...])``; :class:`InputError` for an empty file, a header
    without rows or a column named twice (``expected`` names the header in the message)."""
    text = read_input_text(src, limit=MAX_BYTES)
    records = iter(C._records(src, io.StringIO(text, newline=""), C._sniff_delimiter(src, text))) \
        if text.strip() else iter(())
    first = next(records, None)
    if first is None:   # empty, or only separators
        raise InputError(f"{src}: the file is empty; expected a header line ({expected}) and rows")
    header_line, header = first
    body = list(records)
    if not body:
        raise InputError(f"{src}: the file has a header line but no data rows")
    names = [c.strip() for c in header]
    seen: dict[str, int] = {}
    for j, name in enumerate(names):
        if name in seen and name:
            raise InputError(f"{src}: header: column {name!r} appears twice (columns {seen[name] + 1} and {j + 1})")
        seen[name] = j
    return header_line, header, names, seen, body


def read_poses(path, *, units: str = "si", keep: tuple[str, ...] = (), targets=()) -> DesiredPoses:
    """Read a desired-pose file (format in the module docstring) into SI units.

    ``keep``: carriage columns that must be present (they are held fixed by the caller).
    ``targets``: the declared targets (:func:`declared_targets` of the geometry), if any.  Raises
    :class:`~iwr_calib.errors.InputError` naming the file, row and column for any problem.
    """
    if units not in C.UNITS:
        raise ValueError(f"units must be one of {C.UNITS}, got {units!r}")
    src = os.fsdecode(os.fspath(path))
    header_line, header, names, seen, body = read_table(src, "x,y,z,qx,qy,qz,qw[,q1..q4]")
    k, cols, placement, target = _pose_columns(src, names, targets)
    present_q = [c for c in CARRIAGE if c in seen]
    for c in keep:
        if c not in seen:
            raise InputError(f"{src}: header: column {c} is missing (--keep {','.join(keep)} holds it at the "
                             "file's values)")
    if present_q and len(present_q) < 4 and not keep:
        raise InputError(f"{src}: header: carriage columns {','.join(c for c in CARRIAGE if c not in seen)} are "
                         f"missing; give all of q1..q4, or name the ones to hold with --keep")
    role_col = {role: name for name, role in cols.items()}
    numeric = [role_col[r] for r in _POSE] + present_q
    ignored = tuple(n for n in names if n in _IGNORED)
    extra_names = [n for n in names if n and n not in numeric and n not in ignored and n not in cols]
    ncols = len(header)
    vals: dict[str, list[float]] = {n: [] for n in numeric}
    extra_cells: dict[str, list[str]] = {n: [] for n in extra_names}
    row_list: list[int] = []
    for line, cells in body:
        row = line - header_line
        if len(cells) < ncols or (len(cells) > ncols and any(c.strip() for c in cells[ncols:])):
            raise InputError(f"{src}: row {row}: {len(cells)} cells, but the header has {ncols} columns")
        for n in numeric:
            vals[n].append(C._number(src, row, n, cells[seen[n]]))
        for n in extra_names:
            extra_cells[n].append(cells[seen[n]].strip())
        row_list.append(row)
    rows = np.array(row_list, dtype=np.int64)
    p = np.column_stack([vals[role_col[r]] for r in _POSE[:3]])
    quat = C._normalize_quaternions(src, np.column_stack([vals[role_col[r]] for r in _POSE[3:]]), rows)
    q = np.full((len(rows), 4), np.nan)
    for j, c in enumerate(CARRIAGE):
        if c in vals:
            q[:, j] = vals[c]
    if units == "mm-deg":
        p = p / 1000.0
        q[:, :2] /= 1000.0
        q[:, 2:] = np.deg2rad(q[:, 2:])
    elif np.any(np.abs(p) > C._MAX_LENGTH_M):
        i = int(np.argwhere(np.abs(p) > C._MAX_LENGTH_M)[0, 0])
        raise InputError(f"{src}: row {rows[i]}: position {p[i].tolist()} m is not plausible (above "
                         f"{C._MAX_LENGTH_M:g} m); the file looks like millimetres; use --units mm-deg")
    X = se3.pose_from_position_quat(p, quat)
    T = X if target == "tool" else tool_pose_of_target(X, placement)
    return DesiredPoses(T_M_T=T, q=q, rows=rows, extra={n: C._extra_column(v) for n, v in extra_cells.items()},
                        source=src, target=target, ignored=ignored)
