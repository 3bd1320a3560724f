"""Measurement CSV files of serial robots (a contract, the targets contract of issue 11).

One row per measured configuration, a header line, SI values (m, rad) unless ``units="mm-deg"``
(mm for prismatic joints and positions, degrees for revolute/continuous joints):

=======================================  ==========================================================
``<joint name>``                          one column per moving joint, named as in the URDF; required
``xk,yk,zk``                              measured position of target ``k`` (1, 2, ...) in M (m)
``qxk,qyk,qzk,qwk``                       its orientation (unit quaternion, scalar last): a *frame*
                                          target; without them the target is a *point*
``x,y,z[,qx,qy,qz,qw]``                   the same for target 1
``fx,fy,fz,mx,my,mz``                     optional: the wrench on the tip frame (N, N m, in any units)
``station``                               optional: the tracker station of the row
=======================================  ==========================================================

Empty target cells mean "not seen in this pose" (a group is all empty or all filled).  Other
columns are kept unconverted (:attr:`SerialData.extra`).  The file is read by the one measurement
reader (:func:`iwr_calib.measure.csvio.read_measurements` with :func:`serial_columns`): the same
size limits, row numbers (row k is the k-th line after the header, blank lines counted), fast
path and messages as the IWR's; every problem raises :class:`~iwr_calib.errors.InputError`
naming file, row and column.  The targets are grouped by :mod:`iwr_calib.measure.target_columns`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from iwr_calib.errors import ConfigError, InputError
from iwr_calib.measure.csv_columns import MEASUREMENT_COLUMNS_TEXT, UNITS, is_measurement_column
from iwr_calib.measure.csv_read import MAX_BYTES, MAX_ROWS, read_measurements
from iwr_calib.measure.reading_columns import READING_SLACK, ReadingColumns, ReadingGroup, ReadingLimit
from iwr_calib.measure.target_columns import is_target_column, is_target_position, read_targets, target_groups
from iwr_calib.model import se3
from iwr_calib.serial.robot import SerialRobot

_POS, _ROT = ("x", "y", "z"), ("qx", "qy", "qz", "qw")


@dataclass
class SerialData:
    """Readings ``q (N, n_joints)``, targets ``p (N, K, 3)`` / ``R (N, K, 3, 3)`` (NaN where unseen).

    ``wrench (N, 6)``: the load on the tip frame per row (N, N m; zero = none) or None;
    ``station (N,)``: the tracker station labels or None; ``sha256``: of the file's bytes."""

    q: np.ndarray
    p: np.ndarray
    R: np.ndarray | None
    kinds: list[str]                       # "point" | "frame" per target
    target_numbers: list[int]              # k of the columns xk.. (1-based)
    rows: np.ndarray
    extra: dict = field(default_factory=dict)
    path: str = ""
    wrench: np.ndarray | None = None
    station: np.ndarray | None = None
    sha256: str | None = None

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
                          self.path, None if self.wrench is None else self.wrench[idx],
                          None if self.station is None else self.station[idx], self.sha256)


#: Readings beyond a URDF limit by more than this fraction of the joint's range are refused.
LIMIT_MARGIN = 0.05


def limit_kinds(robot: SerialRobot) -> list[str]:
    """:meth:`SerialRobot.limit_kinds` (``"range"``, ``"locked"`` or ``"none"`` per moving joint)."""
    return robot.limit_kinds()


def check_joint_names(robot: SerialRobot) -> None:
    """:class:`ConfigError` when a moving joint has the name of a measurement column
    (:func:`~iwr_calib.measure.csv_columns.is_measurement_column`)."""
    for name in robot.joint_names:
        if is_measurement_column(name):
            raise ConfigError(f"joint {name!r} of {robot.name!r} has the name of a measurement column "
                              f"({MEASUREMENT_COLUMNS_TEXT}): its readings could not be told from a target's "
                              "coordinates, a load or a station in a measurement file; rename it in the URDF")


def serial_columns(robot: SerialRobot) -> ReadingColumns:
    """The reading columns of ``robot``'s measurement files: one per moving joint, named as in the
    URDF (prismatic: m or mm, else rad or deg), limits from the URDF: a reading beyond a limit by
    more than :data:`LIMIT_MARGIN` of the joint's range (at least
    :data:`~iwr_calib.measure.reading_columns.READING_SLACK`) is refused, a continuous joint (or one
    without limits) is unlimited, a locked joint (lower = upper) must read its value within
    ``READING_SLACK`` (1e-6 m or rad).  A plain ``x,y,z[,qx..qw]`` is target 1; no wires."""
    check_joint_names(robot)
    lo = np.asarray(robot.model.lowerPositionLimit[robot.idx_q], dtype=float)
    hi = np.asarray(robot.model.upperPositionLimit[robot.idx_q], dtype=float)
    limits = {}
    for k, (name, limit) in enumerate(zip(robot.joint_names, limit_kinds(robot))):
        if limit != "none":
            slack = max(LIMIT_MARGIN * float(hi[k] - lo[k]), READING_SLACK)
            limits[name] = ReadingLimit(float(lo[k]), float(hi[k]), slack, "urdf", locked=limit == "locked")
    names = tuple(robot.joint_names)
    return ReadingColumns(
        groups=(ReadingGroup("q", names),),
        angles=frozenset(n for n, kind in zip(names, robot.kinds) if kind != "prismatic"),
        limits=limits,
        missing_hint=(f"one column per moving joint of {robot.name!r}, named as in the URDF: "
                      f"{', '.join(names)}"),
        example=",".join(names[:4]) + ",...,x1,y1,z1",
        limit_hint=("the file is read in SI (m, rad): give --units mm-deg for mm and degrees",
                    "read with --units mm-deg (mm, deg)"))


def read_serial_csv(path, robot: SerialRobot, units: str = "si", need_targets: bool = True, *,
                    max_bytes: int = MAX_BYTES, max_rows: int = MAX_ROWS) -> SerialData:
    """Read a serial-robot measurement CSV for ``robot`` (see the module docstring), SI."""
    src = str(path)
    if units not in UNITS:
        raise InputError(f"{src}: unknown units {units!r} (si or mm-deg)")
    meas = read_measurements(path, units=units, columns=serial_columns(robot), max_bytes=max_bytes,
                             max_rows=max_rows)
    mm = 1e-3 if units == "mm-deg" else 1.0       # positions in mm; quaternions have no unit
    cols = {name: np.asarray(v, dtype=float) * (mm if is_target_position(name) else 1.0)
            for name, v in meas.extra.items() if is_target_column(name)}
    if need_targets and not cols:
        raise InputError(f"{src}: header: no measured target columns (x1,y1,z1 or x,y,z; see the serial CSV format)")
    rows = np.asarray(meas.rows)
    tc = read_targets(src, target_groups(src, cols), cols, rows)
    if need_targets and not tc.seen.any():
        raise InputError(f"{src}: no target is seen in any row (every target cell is empty)")
    extra = {name: v for name, v in meas.extra.items() if name not in cols}
    return SerialData(q=np.array(meas.q), p=tc.position, R=tc.rotation() if "frame" in tc.kinds else None,
                      kinds=list(tc.kinds), target_numbers=list(tc.numbers), rows=rows.copy(), extra=extra,
                      path=src, wrench=meas.wrench, station=meas.station, sha256=meas.sha256)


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

    check_joint_names(robot)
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
