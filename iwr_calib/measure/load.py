"""From a measurement file to a :class:`~iwr_calib.measure.dataset.Dataset` (the first step of every job).

A CSV row is read by :mod:`iwr_calib.measure.csvio` (columns, units, ranges), then turned into
SI arrays with measured poses; wire lengths (``r1..r6``) become poses through the 3-2-1 system.
"""

from __future__ import annotations

import re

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


def load_dataset(path: str, robot, units: str = "si", need_pose: bool = False) -> Dataset:
    """Read a measurement CSV into a :class:`Dataset` (SI: m, rad; poses in the measurement frame M).

    Readings are checked against the robot's joint ranges and leg stroke; wire lengths are turned
    into poses (a row that gives none is an error naming that row).  ``need_pose``: the file must
    hold measured poses, positions or wire lengths.
    """
    meas = read_measurements(path, units=units, ranges=robot.ranges)
    try:
        data = Dataset.from_measurements(meas)
    except DataError:
        if meas.has_wires:
            _wire_row_error(path, meas)
        raise
    if need_pose and not (data.has_pose or data.has_position):
        raise InputError(f"{path}: header: no measured tool pose (x,y,z[,qx,qy,qz,qw]) or wire lengths (r1..r6)")
    return data
