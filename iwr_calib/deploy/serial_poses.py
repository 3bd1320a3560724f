"""Reading a file of desired poses for a serial robot (``iwr-calib compensate POSES.csv --robot ur10``).

Format (a contract): a CSV file with a header line and one row per desired pose, parsed like the
other input files (separators, BOM, blank lines; rows numbered from 1 after the header).  One
pose group per file:

=========================  ====================================================================
``x,y,z[,qx,qy,qz,qw]``    the desired pose of the tip frame (``--tip``) in the measurement frame
                           M (m; unit quaternion, scalar last), or its position only
``xk,yk,zk[,qxk..qwk]``    instead: the desired pose (or position) of target ``k`` of the
                           calibration (the nominal robot has one frame target, 1 = the tip);
                           a point target takes a position only
``<joint name>``           optional, all moving joints or none: the readings the inverse
                           kinematics starts from in that row (choose the solution branch)
=========================  ====================================================================

Plain ``x,y,z`` is the *tip* here (the frame ``predict`` writes as ``tip_x..tip_qw``); with one
target at the tip (the usual calibration) the tip and target 1 are the same frame.  Any other
column is kept and written next to the commands.  With ``units="mm-deg"`` positions and
prismatic joints are millimetres, revolute and continuous joints degrees.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field

import numpy as np

from iwr_calib.deploy.poses import read_table
from iwr_calib.errors import InputError
from iwr_calib.measure import csvio as C
from iwr_calib.model import se3

_POS, _ROT = ("x", "y", "z"), ("qx", "qy", "qz", "qw")
_GROUP = re.compile(r"(x|y|z|qx|qy|qz|qw)([1-9][0-9]*)?")


@dataclass
class SerialDesiredPoses:
    """Desired poses ``T (N, 4, 4)`` (None for positions only) and positions ``p (N, 3)`` in M (m) of
    one frame (``target`` 0 = the tip, else target k), starting readings ``q0 (N, n_joints)`` or
    None, the file's rows (1-based after the header) and its other columns."""

    T: np.ndarray | None
    p: np.ndarray
    target: int
    rows: np.ndarray
    q0: np.ndarray | None = None
    extra: dict = field(default_factory=dict)
    source: str = ""

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def position_only(self) -> bool:
        return self.T is None

    @property
    def name(self) -> str:
        return "tip" if self.target == 0 else f"target {self.target}"


def _group(src: str, names: list[str], numbers: list[int], kinds: list[str]) -> tuple[int, dict[str, str]]:
    """The pose group of the header: (0 = tip or target k, {role: file column})."""
    groups: dict[int, dict[str, str]] = {}
    for name in names:
        m = _GROUP.fullmatch(name)
        if m:
            groups.setdefault(int(m.group(2) or 0), {})[m.group(1)] = name
    if not groups:
        raise InputError(f"{src}: header: the desired pose columns x,y,z[,qx,qy,qz,qw] (the tip) or xk,yk,zk"
                         "[,qxk..qwk] (target k) are missing")
    if len(groups) > 1:
        have = ", ".join("the tip (x,y,z..)" if k == 0 else f"target {k}" for k in sorted(groups))
        raise InputError(f"{src}: header: give the desired pose of one frame per file (found columns of {have})")
    k, cols = next(iter(groups.items()))
    s = "" if k == 0 else str(k)
    missing = [c + s for c in _POS if c not in cols]
    if missing:
        raise InputError(f"{src}: header: position columns {','.join(missing)} are missing")
    has_rot = [c in cols for c in _ROT]
    if any(has_rot) and not all(has_rot):
        raise InputError(f"{src}: header: give all of {','.join(c + s for c in _ROT)} or none (position only)")
    if k:
        if k not in numbers:
            raise InputError(f"{src}: header: columns of target {k}, but the calibration has target(s) "
                             f"{', '.join(map(str, numbers))}; x,y,z[,qx..qw] is the tip")
        if all(has_rot) and kinds[numbers.index(k)] == "point":
            raise InputError(f"{src}: header: target {k} is a point target, it has no orientation; give "
                             f"x{k},y{k},z{k} only")
    return k, cols


def read_serial_poses(path, robot, *, units: str = "si", numbers=(1,), kinds=("frame",)) -> SerialDesiredPoses:
    """Read a desired-pose file for ``robot`` (a :class:`~iwr_calib.serial.robot.SerialRobot`) into SI.

    ``numbers``/``kinds``: the targets the model has (column numbers k and "point"/"frame").
    Raises :class:`~iwr_calib.errors.InputError` naming the file, row and column for any problem.
    """
    if units not in C.UNITS:
        raise InputError(f"{path}: unknown units {units!r} (si or mm-deg)")
    src = os.fsdecode(os.fspath(path))
    header_line, header, names, seen, body = read_table(src, "x,y,z[,qx,qy,qz,qw]")
    k, cols = _group(src, names, list(numbers), list(kinds))
    joints = [j for j in robot.joint_names if j in seen]
    if joints and len(joints) < robot.n_joints:
        raise InputError(f"{src}: header: joint columns {', '.join(j for j in robot.joint_names if j not in seen)} "
                         "are missing; give the starting readings of all moving joints or of none")
    roles = [c for c in _POS + _ROT if c in cols]
    numeric = [cols[c] for c in roles] + joints
    extra_names = [n for n in names if n and n not in numeric]
    vals: dict[str, list[float]] = {n: [] for n in numeric}
    cells_of: dict[str, list[str]] = {n: [] for n in extra_names}
    row_list = []
    for line, cells in body:
        row = line - header_line
        if len(cells) < len(header) or (len(cells) > len(header) and any(c.strip() for c in cells[len(header):])):
            raise InputError(f"{src}: row {row}: {len(cells)} cells, but the header has {len(header)} columns")
        for n in numeric:
            vals[n].append(C._number(src, row, n, cells[seen[n]]))
        for n in extra_names:
            cells_of[n].append(cells[seen[n]].strip())
        row_list.append(row)
    rows = np.array(row_list, dtype=np.int64)
    p = np.column_stack([vals[cols[c]] for c in _POS])
    q0 = np.column_stack([vals[j] for j in joints]) if joints else None
    if units == "mm-deg":
        p = p / 1000.0
        if q0 is not None:
            ang = np.array([kind != "prismatic" for kind in robot.kinds])
            q0[:, ang] = np.deg2rad(q0[:, ang])
            q0[:, ~ang] /= 1000.0
    elif np.any(np.abs(p) > C._MAX_LENGTH_M):
        i = int(np.argwhere(np.abs(p) > C._MAX_LENGTH_M)[0, 0])
        raise InputError(f"{src}: row {rows[i]}: position {p[i].tolist()} m is not plausible (above "
                         f"{C._MAX_LENGTH_M:g} m); the file looks like millimetres; use --units mm-deg")
    T = None
    if "qx" in cols:
        quat = C._normalize_quaternions(src, np.column_stack([vals[cols[c]] for c in _ROT]), rows)
        T = se3.pose_from_position_quat(p, quat)
    return SerialDesiredPoses(T=T, p=p, target=k, rows=rows, q0=q0, source=src,
                              extra={n: C._extra_column(v) for n, v in cells_of.items()})
