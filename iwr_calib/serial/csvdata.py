"""Measurement CSV files of serial robots (a contract, the targets contract of issue 11).

One row per measured configuration, a header line, SI values (m, rad) unless ``units="mm-deg"``
(mm for prismatic joints and positions, degrees for revolute/continuous joints):

=======================================  ==========================================================
``<joint name>``                          one column per moving joint, named as in the URDF; required
``xk,yk,zk``                              measured position of target ``k`` (1, 2, ...) in M (m)
``qxk,qyk,qzk,qwk``                       its orientation (unit quaternion, scalar last): a *frame*
                                          target; without them the target is a *point*
``x,y,z[,qx,qy,qz,qw]``                   the same for target 1
=======================================  ==========================================================

Empty target cells mean "not seen in this pose" (a group is all empty or all filled).  Other
columns are kept unconverted (:attr:`SerialData.extra`).  Rows are numbered from 1 after the
header; every problem raises :class:`~iwr_calib.errors.InputError` naming file, row and column.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass, field

import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.files import read_input_text
from iwr_calib.measure.csv_cells import _extra_column, _normalize_quaternions, _number
from iwr_calib.model import se3
from iwr_calib.serial.robot import SerialRobot

_TARGET = re.compile(r"(x|y|z|qx|qy|qz|qw)([1-9][0-9]*)?")
_POS, _ROT = ("x", "y", "z"), ("qx", "qy", "qz", "qw")


@dataclass
class SerialData:
    """Readings ``q (N, n_joints)``, targets ``p (N, K, 3)`` / ``R (N, K, 3, 3)`` (NaN where unseen)."""

    q: np.ndarray
    p: np.ndarray
    R: np.ndarray | None
    kinds: list[str]                       # "point" | "frame" per target
    target_numbers: list[int]              # k of the columns xk.. (1-based)
    rows: np.ndarray
    extra: dict = field(default_factory=dict)
    path: str = ""

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def n_targets(self) -> int:
        return self.p.shape[1]

    def subset(self, idx) -> SerialData:
        idx = np.asarray(idx)
        return SerialData(self.q[idx], self.p[idx], None if self.R is None else self.R[idx], list(self.kinds),
                          list(self.target_numbers), self.rows[idx], {k: v[idx] for k, v in self.extra.items()},
                          self.path)


def _records(src: str, text: str, delimiter: str) -> list[tuple[int, list[str]]]:
    """``(line number, cells)`` of the non-blank records of ``text``."""
    out = []
    reader = csv.reader(io.StringIO(text, newline=""), delimiter=delimiter)
    try:
        for cells in reader:
            if any(c.strip() for c in cells):
                out.append((reader.line_num, cells))
    except csv.Error as exc:
        raise InputError(f"{src}: line {reader.line_num}: not valid CSV ({exc})") from None
    return out


def _delimiter(text: str) -> str:
    first = text.splitlines()[0] if text else ""
    return max((",", ";", "\t"), key=first.count)


def read_serial_csv(path, robot: SerialRobot, units: str = "si", need_targets: bool = True) -> SerialData:
    """Read a serial-robot measurement CSV for ``robot`` (see the module docstring)."""
    src = str(path)
    text = read_input_text(src)
    records = list(_records(src, text, _delimiter(text)))
    if not records:
        raise InputError(f"{src}: empty file (expected a header line)")
    line0, header = records[0]
    names = [c.strip() for c in header]
    seen: dict[str, int] = {}
    for i, nm in enumerate(names):
        if not nm:
            raise InputError(f"{src}: header, column {i + 1}: empty column name")
        if nm in seen:
            raise InputError(f"{src}: header: column {nm!r} appears twice")
        seen[nm] = i
    missing = [j for j in robot.joint_names if j not in seen]
    if missing:
        raise InputError(f"{src}: header: missing joint column(s) {', '.join(missing)} (one column per moving "
                         f"joint of {robot.name!r}, named as in the URDF: {', '.join(robot.joint_names)})")
    groups: dict[int, dict[str, int]] = {}
    extra_cols = []
    for nm, i in seen.items():
        m = _TARGET.fullmatch(nm)
        if nm in robot.joint_names:
            continue
        if m:
            groups.setdefault(int(m.group(2) or 1), {})
            g = groups[int(m.group(2) or 1)]
            if m.group(1) in g:
                raise InputError(f"{src}: header: target {m.group(2) or 1} is given twice ({nm!r} and "
                                 f"{names[g[m.group(1)]]!r})")
            g[m.group(1)] = i
        else:
            extra_cols.append(nm)
    numbers = sorted(groups)
    kinds = []
    for k in numbers:
        g = groups[k]
        if not all(c in g for c in _POS):
            raise InputError(f"{src}: header: target {k} needs all of x{k},y{k},z{k} "
                             f"(has {', '.join(names[i] for i in g.values())})")
        has_rot = [c in g for c in _ROT]
        if any(has_rot) and not all(has_rot):
            raise InputError(f"{src}: header: target {k} needs all of qx{k},qy{k},qz{k},qw{k} or none")
        kinds.append("frame" if all(has_rot) else "point")
    if need_targets and not numbers:
        raise InputError(f"{src}: header: no measured target columns (x1,y1,z1 or x,y,z; see the serial CSV format)")
    body = records[1:]
    if not body:
        raise InputError(f"{src}: no data rows after the header")
    N, K = len(body), len(numbers)
    rows = np.arange(1, N + 1)
    ang = np.array([kind != "prismatic" for kind in robot.kinds])
    q = np.empty((N, robot.n_joints))
    p = np.full((N, K, 3), np.nan)
    quat = np.full((N, K, 4), np.nan)
    extra_cells: dict[str, list[str]] = {nm: [] for nm in extra_cols}
    for r, (_line, cells) in enumerate(body, start=1):
        if len(cells) != len(names):
            raise InputError(f"{src}: row {r}: {len(cells)} cells, the header has {len(names)} columns")
        for k, jn in enumerate(robot.joint_names):
            q[r - 1, k] = _number(src, r, jn, cells[seen[jn]])
        for t, num in enumerate(numbers):
            g = groups[num]
            cols = list(_POS) + (list(_ROT) if kinds[t] == "frame" else [])
            texts = [cells[g[c]].strip() for c in cols]
            if all(x == "" for x in texts):
                continue
            empty = [names[g[c]] for c, x in zip(cols, texts) if x == ""]
            if empty:
                raise InputError(f"{src}: row {r}, column {empty[0]}: empty cell (target {num} is seen in this row: "
                                 "fill all its cells or none)")
            vals = [_number(src, r, names[g[c]], cells[g[c]]) for c in cols]
            p[r - 1, t] = vals[:3]
            if kinds[t] == "frame":
                quat[r - 1, t] = vals[3:]
        for nm in extra_cols:
            extra_cells[nm].append(cells[seen[nm]].strip())
    if units == "mm-deg":
        q[:, ang] = np.deg2rad(q[:, ang])
        q[:, ~ang] /= 1000.0
        p /= 1000.0
    elif units != "si":
        raise InputError(f"{src}: unknown units {units!r} (si or mm-deg)")
    _check_limits(src, robot, q, rows, units)
    R = None
    if "frame" in kinds:
        R = np.full((N, K, 3, 3), np.nan)
        for t, kind in enumerate(kinds):
            if kind != "frame":
                continue
            ok = np.all(np.isfinite(quat[:, t]), axis=1)
            if ok.any():
                try:
                    qn = _normalize_quaternions(src, quat[ok, t], rows[ok])
                except InputError as err:        # name this target's columns, not plain qx,qy,qz,qw
                    k = numbers[t]
                    raise InputError(str(err).replace("columns qx,qy,qz,qw", f"columns qx{k},qy{k},qz{k},qw{k}")) \
                        from None
                R[ok, t] = se3.quat_to_matrix(qn)
    if need_targets and not np.isfinite(p).any():
        raise InputError(f"{src}: no target is seen in any row (every target cell is empty)")
    extra = {nm: _extra_column(v) for nm, v in extra_cells.items()}
    return SerialData(q=q, p=p, R=R, kinds=kinds, target_numbers=numbers, rows=rows, extra=extra, path=src)


#: Readings beyond a URDF limit by more than this fraction of the joint's range are refused.
LIMIT_MARGIN = 0.05


def _check_limits(src: str, robot: SerialRobot, q: np.ndarray, rows: np.ndarray, units: str) -> None:
    """Readings (SI) outside the URDF limits of a joint (beyond :data:`LIMIT_MARGIN` of its range, and
    beyond :data:`~iwr_calib.serial.robot.READING_SLACK`; a locked joint, lower = upper, only has the
    slack): InputError naming the row and column (degrees read as radians, millimetres as metres...)."""
    from iwr_calib.serial.robot import READING_SLACK

    lo = np.asarray(robot.model.lowerPositionLimit[robot.idx_q], dtype=float)
    hi = np.asarray(robot.model.upperPositionLimit[robot.idx_q], dtype=float)
    for k, (name, kind, limit) in enumerate(zip(robot.joint_names, robot.kinds, robot.limit_kinds())):
        if limit == "none":
            continue
        tol = max(LIMIT_MARGIN * (hi[k] - lo[k]), READING_SLACK)
        bad = np.flatnonzero((q[:, k] < lo[k] - tol) | (q[:, k] > hi[k] + tol))
        if bad.size:
            i = int(bad[0])
            unit = "m" if kind == "prismatic" else "rad"
            hint = "read with --units mm-deg (mm, deg)" if units == "mm-deg" else \
                "the file is read in SI (m, rad): give --units mm-deg for mm and degrees"
            where = f"joint {name} is locked at {lo[k]:.6g} {unit} in the URDF (lower = upper)" if limit == "locked" \
                else f"is outside the limits [{lo[k]:.6g}, {hi[k]:.6g}] {unit} of joint {name} in the URDF"
            raise InputError(f"{src}: row {rows[i]}, column {name}: {q[i, k]:.6g} {unit} "
                             f"{'but ' if limit == 'locked' else ''}{where} ({len(bad)} such row(s); {hint})")


def target_columns(numbers: list[int], kinds: list[str]) -> list[str]:
    """CSV column names of targets (``x1,y1,z1[,qx1..qw1]``...)."""
    out = []
    for k, kind in zip(numbers, kinds):
        out += [f"{c}{k}" for c in _POS + (_ROT if kind == "frame" else ())]
    return out


def write_serial_csv(path, robot: SerialRobot, q, p: np.ndarray | None = None, R: np.ndarray | None = None, *,
                     numbers: list[int] | None = None, kinds: list[str] | None = None, force: bool = False,
                     inputs=()):
    """Write readings ``q (N, n_joints)`` and targets ``p (N, K, 3)`` [``R (N, K, 3, 3)``] (NaN = unseen), SI.

    ``kinds`` (point | frame per target) default: a frame where ``R`` has finite values."""
    from iwr_calib.measure.csv_table import write_table

    q = robot.check_q(q)
    cols, vals = list(robot.joint_names), [q]
    if p is not None:
        p = np.asarray(p, dtype=float)
        K = p.shape[1]
        numbers = list(range(1, K + 1)) if numbers is None else list(numbers)
        if kinds is None:
            kinds = ["point" if R is None or not np.isfinite(R[:, k]).any() else "frame" for k in range(K)]
        for k in range(K):
            vals.append(p[:, k])
            if kinds[k] == "frame":
                assert R is not None   # a frame target has rotations
                quat = np.full((len(q), 4), np.nan)
                ok = np.all(np.isfinite(R[:, k]), axis=(1, 2)) & np.all(np.isfinite(p[:, k]), axis=1)
                quat[ok] = se3.matrix_to_quat(R[ok, k])
                vals.append(quat)
        cols += target_columns(numbers, kinds)
    return write_table(path, cols, np.concatenate(vals, axis=1), {}, force=force, inputs=inputs)
