"""From a measurement file to a :class:`~iwr_calib.measure.dataset.Dataset` (the first step of every job).

A CSV row is read by :mod:`iwr_calib.measure.csvio` (columns, units, ranges), then turned into
SI arrays with measured poses; wire lengths (``r1..r6``) become poses through the 3-2-1 system.
"""

from __future__ import annotations

import re

import numpy as np

from iwr_calib.errors import DataError, InputError
from iwr_calib.measure.csvio import read_measurements
from iwr_calib.measure.dataset import Dataset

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
                       targets=td)
    try:
        data = Dataset.from_measurements(meas)
    except DataError:
        if meas.has_wires:
            _wire_row_error(path, meas)
        raise
    if need_pose and not (data.has_pose or data.has_position):
        raise InputError(f"{path}: header: no measured tool pose (x,y,z[,qx,qy,qz,qw]) or wire lengths (r1..r6)")
    return data


_TARGET_COLUMN = re.compile(r"(qx|qy|qz|qw|x|y|z)([1-9][0-9]*)")


def _cells_to_floats(path, meas, name: str, values) -> np.ndarray:
    """Float array of a target column; empty cells are NaN (not seen)."""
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
    is measured).
    """
    from iwr_calib.measure.targets import TargetData, default_target
    from iwr_calib.model import se3

    cols: dict[int, dict[str, np.ndarray]] = {}
    for name, values in meas.extra.items():
        m = _TARGET_COLUMN.fullmatch(name)
        if m:
            cols.setdefault(int(m.group(2)), {})[m.group(1)] = _cells_to_floats(path, meas, name, values)
    if not cols and not targets:
        return None
    if meas.position is not None:
        if 1 in cols:
            raise InputError(f"{path}: header: both x,y,z and x1,y1,z1 given for target 1; keep one")
        cols[1] = {"x": meas.position[:, 0], "y": meas.position[:, 1], "z": meas.position[:, 2]}
        if meas.quat is not None:
            cols[1].update(qx=meas.quat[:, 0], qy=meas.quat[:, 1], qz=meas.quat[:, 2], qw=meas.quat[:, 3])
    for k, c in cols.items():
        have = set(c)
        if not {"x", "y", "z"} <= have or (have & {"qx", "qy", "qz", "qw"} and not
                                           {"qx", "qy", "qz", "qw"} <= have):
            missing = sorted({"x", "y", "z"} - have) or sorted({"qx", "qy", "qz", "qw"} - have)
            raise InputError(f"{path}: header: target {k} lacks column(s) {', '.join(f'{m}{k}' for m in missing)}")
    if targets:
        declared = {t.index for t in targets}
        for t in targets:
            if t.index not in cols:
                raise InputError(f"{path}: header: the targets file names {t.name}, but there are no columns "
                                 f"x{t.index},y{t.index},z{t.index} (nor x,y,z for target1)")
            if t.kind == "frame" and "qx" not in cols[t.index]:
                raise InputError(f"{path}: header: {t.name} is a frame target; columns qx{t.index}..qw{t.index} "
                                 "are missing")
        extra = sorted(set(cols) - declared)
        if extra:
            raise InputError(f"{path}: header: columns x{extra[0]},y{extra[0]},z{extra[0]}: target{extra[0]} is not "
                             "declared in the targets file")
    else:
        targets = tuple(default_target(k, "frame" if "qx" in cols[k] else "point") for k in sorted(cols))
    N = meas.n
    pos = np.full((N, len(targets), 3), np.nan)
    rot = np.full((N, len(targets), 3, 3), np.nan)
    for i, t in enumerate(targets):
        c = cols[t.index]
        p = np.column_stack([c["x"], c["y"], c["z"]])
        if units == "mm-deg" and not (t.index == 1 and meas.position is not None):
            p = p * 1e-3   # plain x,y,z are converted by the reader already
        seen = np.all(np.isfinite(p), axis=1)
        partial = np.any(np.isfinite(p), axis=1) & ~seen
        if partial.any():
            r = int(meas.rows[np.argmax(partial)])
            raise InputError(f"{path}: row {r}, columns x{t.index},y{t.index},z{t.index}: some cells empty, some "
                             "not; leave all of a target's cells empty when it was not seen")
        if np.any(np.abs(p[seen]) > 50.0):
            r = int(meas.rows[np.argmax(np.any(np.abs(np.nan_to_num(p)) > 50.0, axis=1))])
            raise InputError(f"{path}: row {r}, columns x{t.index},y{t.index},z{t.index}: more than 50 m from the "
                             "tracker; millimetres read as metres? (use --units mm-deg)")
        pos[seen, i] = p[seen]
        if t.kind == "frame":
            q = np.column_stack([c["qx"], c["qy"], c["qz"], c["qw"]])
            ok = seen & np.all(np.isfinite(q), axis=1)
            if np.any(seen & ~ok):
                r = int(meas.rows[np.argmax(seen & ~ok)])
                raise InputError(f"{path}: row {r}, columns qx{t.index}..qw{t.index}: empty for a seen frame target")
            nq = np.linalg.norm(q[ok], axis=1)
            if np.any(np.abs(nq - 1) > 1e-3):
                r = int(meas.rows[np.nonzero(ok)[0][np.argmax(np.abs(nq - 1))]])
                raise InputError(f"{path}: row {r}, columns qx{t.index}..qw{t.index}: not a unit quaternion")
            rot[ok, i] = se3.quat_to_matrix(q[ok] / nq[:, None])
    td = TargetData(tuple(targets), pos, rot)
    never = [t.name for k, t in enumerate(targets) if not td.seen[:, k].any()]
    if never:
        raise InputError(f"{path}: target {never[0]} is never seen (its cells are empty in every row)")
    return td
