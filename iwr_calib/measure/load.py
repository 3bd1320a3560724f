"""From a measurement file to a :class:`~iwr_calib.measure.dataset.Dataset` (the first step of every job).

A CSV row is read by :mod:`iwr_calib.measure.csvio` (columns, units, ranges), then turned into
SI arrays with measured poses; wire lengths (``r1..r6``) become poses through the 3-2-1 system.
"""

from __future__ import annotations

import re

import numpy as np

from iwr_calib.errors import DataError, InputError
from iwr_calib.measure.csv_columns import TARGET_COLUMN
from iwr_calib.measure.csvio import read_measurements
from iwr_calib.measure.dataset import Dataset
from iwr_calib.measure.target_columns import read_targets, target_groups

_ROWS_IN_MESSAGE = re.compile(r"(;\s*row\(s\) [0-9, .]+ are not| at row\(s\) [0-9, .]+)")


def _wire_row_error(path, meas) -> None:
    """Raise an InputError naming the first data row whose wire lengths give no pose."""
    from iwr_calib.measure.wires import load_wire_system, pose_from_wires

    ws = load_wire_system()
    for j in range(meas.n):
        try:
            pose_from_wires(ws, meas.wires[j])
        except DataError as err:
            reason = _ROWS_IN_MESSAGE.sub("", str(err)).strip()
            raise InputError(f"{path}: row {int(meas.rows[j])}, columns r1..r6: no tool pose from these wire "
                             f"lengths: {reason}") from None


def load_dataset(path: str, robot, units: str = "si", need_pose: bool = False, targets=None) -> Dataset:
    """Read a measurement CSV into a :class:`Dataset` (SI: m, rad; poses in the measurement frame M).

    Readings are checked against the robot's joint ranges and leg stroke; wire lengths are turned
    into poses (a row that gives none is an error naming that row).  ``need_pose``: the file must
    hold measured poses, positions or wire lengths.  ``targets`` (declared targets, e.g. from
    :func:`iwr_calib.measure.targets.load_targets`) or indexed target columns make a dataset of
    measured targets (:func:`target_data`).  Without them, plain ``x,y,z[,qx..qw]`` columns (or
    wire lengths) measure the tool frame T: the instrument's frame or point *is* the tool, and the
    calibration estimates its offset from the nominal T in closed form
    (:func:`iwr_calib.calibrate.target_registration.tool_offset`).
    """
    meas = read_measurements(path, units=units, ranges=robot.ranges)
    td = target_data(path, meas, targets, units)
    if td is not None:
        assert meas.legs is not None   # read with require_legs=True
        return Dataset(q=meas.q, legs=meas.legs, rows=np.asarray(meas.rows), source=meas.source, sha256=meas.sha256,
                       targets=td, wrench=meas.wrench, station=meas.station)
    try:
        data = Dataset.from_measurements(meas)
    except DataError:
        if meas.has_wires:
            _wire_row_error(path, meas)
        raise
    if need_pose and not (data.has_pose or data.has_position):
        raise InputError(f"{path}: header: no measured tool pose (x,y,z[,qx,qy,qz,qw]) or wire lengths (r1..r6)")
    return data


def _cells_to_floats(path, meas, name: str, values) -> np.ndarray:
    """Float array of a target column (the reader gives float64 with NaN for an empty cell; text
    cells, from a :class:`Measurements` built by hand, are converted: empty is NaN, not seen)."""
    arr = np.asarray(values)
    if arr.dtype.kind in "fi":
        return arr.astype(float)
    out = np.full(len(arr), np.nan)
    for j, c in enumerate(arr):
        c = str(c).strip()
        if not c:
            continue
        try:
            out[j] = float(c)
        except ValueError:
            raise InputError(f"{path}: row {int(meas.rows[j])}, column {name}: {c[:40]!r} is not a number "
                             "(an empty cell means the target was not seen)") from None
        if not np.isfinite(out[j]):
            raise InputError(f"{path}: row {int(meas.rows[j])}, column {name}: {c!r} is not a finite number")
    return out


def target_data(path, meas, targets=None, units: str = "si"):
    """Measured targets of a CSV (``xk,yk,zk[,qxk..qwk]``; plain ``x,y,z[,qx..qw]`` = target 1).

    ``targets``: the declared :class:`~iwr_calib.measure.targets.Target` tuple (a ``--targets``
    file), or None: then indexed columns declare unknown targets (frames when they have
    quaternion columns).  Returns a :class:`~iwr_calib.measure.targets.TargetData`, or None when
    the file holds no indexed target columns and no targets are declared (the tool frame T itself
    is measured).  The columns are grouped and checked by :mod:`iwr_calib.measure.target_columns`
    (the same code as for serial robots).
    """
    from iwr_calib.measure.targets import TargetData, default_target

    scale = 1e-3 if units == "mm-deg" else 1.0        # plain x,y,z are converted by the reader already
    cols = {name: _cells_to_floats(path, meas, name, v) * scale for name, v in meas.extra.items()
            if TARGET_COLUMN.fullmatch(name)}
    if not cols and not targets:
        return None
    if meas.position is not None:
        cols.update(zip(("x", "y", "z"), meas.position.T))
        if meas.quat is not None:
            cols.update(zip(("qx", "qy", "qz", "qw"), meas.quat.T))
    groups = target_groups(path, cols)
    if targets:
        declared = {t.index for t in targets}
        for t in targets:
            if t.index not in groups:
                raise InputError(f"{path}: header: the targets file names {t.name}, but there are no columns "
                                 f"x{t.index},y{t.index},z{t.index} (nor x,y,z for target1)")
            if t.kind == "frame" and "qx" not in groups[t.index]:
                raise InputError(f"{path}: header: {t.name} is a frame target; columns qx{t.index}..qw{t.index} "
                                 "are missing")
        extra = sorted(set(groups) - declared)
        if extra:
            raise InputError(f"{path}: header: columns x{extra[0]},y{extra[0]},z{extra[0]}: target{extra[0]} is not "
                             "declared in the targets file")
    else:
        targets = tuple(default_target(k, "frame" if "qx" in groups[k] else "point") for k in groups)
    tc = read_targets(path, groups, cols, np.asarray(meas.rows))
    order = [tc.numbers.index(t.index) for t in targets]
    pos = tc.position[:, order]
    rot = tc.rotation()[:, order]
    for i, t in enumerate(targets):
        if t.kind != "frame":
            rot[:, i] = np.nan
    td = TargetData(tuple(targets), pos, rot)
    never = [t.name for k, t in enumerate(targets) if not td.seen[:, k].any()]
    if never:
        raise InputError(f"{path}: target {never[0]} is never seen (its cells are empty in every row)")
    return td
