"""Reading a file of desired poses (``iwr-calib compensate POSES.csv``), for every robot family.

Format (a contract): a CSV file with a header line and one row per desired pose, parsed like the
other input files (:func:`read_table`: separators, BOM, blank lines; rows numbered from 1 after
the header, blank lines counted; one-line messages naming file, row and column).  One pose group
per file:

=========================  =====================================================================
``x,y,z[,qx,qy,qz,qw]``    the desired pose of the tool frame (the IWR's tool T, a serial robot's
                           tip) in the measurement frame M (m; unit quaternion, scalar last); its
                           position only where the family accepts positions (serial robots; the
                           IWR needs the orientation: ten joints for a six-DoF pose)
``xk,yk,zk[,qxk..qwk]``    instead: target k the robot declares (:class:`DesiredTarget`): a frame
                           target's pose, a point target's position (where positions are accepted)
start columns              optional readings the family takes from the file
                           (:attr:`DesiredColumns.start`): the IWR's carriage ``q1..q4`` (all four:
                           held; none: chosen; ``keep`` names the ones held, any others present are
                           starting points), a serial robot's joints (all or none: the readings its
                           inverse kinematics starts from, i.e. the branch)
ignored columns            :attr:`DesiredColumns.ignored` (the IWR's ``l1..l6``, ``r1..r6``)
=========================  =====================================================================

Any other column is kept and written next to the commands.  With ``units="mm-deg"`` positions
are millimetres and the start columns millimetres or degrees (by their unit).  What the
columns mean for a robot is its family's (``desired_pose_columns``); the reader is this one.
"""

from __future__ import annotations

import os
import re
import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.measure.csv_columns import MAX_LENGTH_M, WRENCH
from iwr_calib.family.protocol import DesiredColumns, DesiredPoses, DesiredTarget
from iwr_calib.measure import csv_rows
from iwr_calib.measure import csvio as C
from iwr_calib.model import se3

_POS, _ROT = ("x", "y", "z"), ("qx", "qy", "qz", "qw")
_GROUP = re.compile(r"(x|y|z|qx|qy|qz|qw)([1-9][0-9]*)?")
#: Largest pose file read (bytes).
MAX_BYTES = csv_rows.MAX_BYTES

__all__ = ["DesiredColumns", "DesiredPoses", "DesiredTarget", "MAX_BYTES", "read_desired_poses", "read_table",
           "tool_pose_of_target"]


def tool_pose_of_target(X_M_target: np.ndarray, placement: np.ndarray) -> np.ndarray:
    """Tool poses ``T_M_T = X_M_target @ inv(placement)`` from target poses ``(..., 4, 4)`` in M.

    ``placement (4, 4)``: the pose of the target in the tool frame T (targets API).
    """
    return np.asarray(X_M_target, dtype=float) @ se3.inv(np.asarray(placement, dtype=float))


def read_table(src: str, expected: str) -> tuple[int, list[str], list[str], dict[str, int], list]:
    """The header and rows of a poses file (:func:`iwr_calib.measure.csv_rows.read_table`, at most
    :data:`MAX_BYTES`)."""
    return csv_rows.read_table(src, expected, limit=MAX_BYTES)


def _pose_group(src: str, names: list[str], spec: DesiredColumns) -> tuple[int, dict[str, str], DesiredTarget | None]:
    """The header's pose group: (0 = the tool or target k, {role: file column}, the target)."""
    groups: dict[int, dict[str, str]] = {}
    for name in names:
        m = _GROUP.fullmatch(name)
        if m:
            groups.setdefault(int(m.group(2) or 0), {})[m.group(1)] = name
    if not groups:
        rest = "[,qxk..qwk]" if spec.positions else ",qxk..qwk"
        raise InputError(f"{src}: header: the desired pose columns {spec.pose_columns} (the {spec.tool}) or "
                         f"xk,yk,zk{rest} (target k) are missing")
    if len(groups) > 1:
        have = ", ".join(f"the {spec.tool} (x,y,z..)" if k == 0 else f"target {k}" for k in sorted(groups))
        raise InputError(f"{src}: header: give the desired pose of one frame per file (found columns of {have}); "
                         f"one pose fixes the {spec.tool}")
    k, cols = next(iter(groups.items()))
    s = "" if k == 0 else str(k)
    missing = [c + s for c in _POS if c not in cols]
    if missing:
        raise InputError(f"{src}: header: position columns {','.join(missing)} are missing")
    target = None
    if k:
        match = [t for t in spec.targets if t.index == k]
        if not match:
            have = ", ".join(t.name for t in spec.targets) or "none"
            raise InputError(f"{src}: header: columns of target {k}, but the robot declares no target {k} (targets: "
                             f"{have}); {spec.pose_columns} is the {spec.tool}")
        target = match[0]
    has_rot = [c in cols for c in _ROT]
    if target is not None and target.kind == "point":
        if not spec.positions:
            raise InputError(f"{src}: header: target {k} ({target.name}) is a point; a desired position alone does not "
                             f"fix the {spec.tool}'s orientation (give a frame target or the {spec.tool} pose "
                             f"{spec.pose_columns})")
        if any(has_rot):
            raise InputError(f"{src}: header: target {k} is a point target, it has no orientation; give "
                             f"x{k},y{k},z{k} only")
    if not all(has_rot) and (any(has_rot) or not spec.positions):
        miss = ",".join(c + s for c in _ROT if c not in cols)
        if spec.positions:
            raise InputError(f"{src}: header: orientation columns {miss} are missing; give all of "
                             f"{','.join(c + s for c in _ROT)} or none (a position only)")
        raise InputError(f"{src}: header: orientation columns {miss} are missing; a desired position alone does not "
                         f"fix the {spec.tool}'s orientation (give the full pose, quaternion scalar last)")
    return k, cols, target


def read_desired_poses(path, spec: DesiredColumns, *, units: str = "si", keep: tuple[str, ...] = ()) -> DesiredPoses:
    """Read a desired-pose file (format in the module docstring) into SI units.

    ``spec``: the family's columns (``desired_pose_columns``); ``keep``: start columns that must be
    present (held at the file's values by the family).  Raises
    :class:`~iwr_calib.errors.InputError` naming the file, row and column for any problem.
    """
    src = os.fsdecode(os.fspath(path))
    if units not in C.UNITS:
        raise InputError(f"{src}: unknown units {units!r} (si or mm-deg)")
    start_hint = f"[,{spec.start[0]}..{spec.start[-1]}]" if spec.start else ""
    header_line, header, names, seen, body = read_table(src, spec.pose_columns + start_hint)
    k, cols, target = _pose_group(src, names, spec)
    for c in keep:
        if c not in seen:
            raise InputError(f"{src}: header: column {c} is missing (--keep {','.join(keep)} holds it at the "
                             "file's values)")
    present = [c for c in spec.start if c in seen]
    if present and len(present) < len(spec.start) and not keep:
        raise InputError(f"{src}: header: {spec.start_what} columns {','.join(c for c in spec.start if c not in seen)} "
                         f"are missing; {spec.start_rule}")
    roles = [c for c in _POS + _ROT if c in cols]
    wrench_cols = [c for c in WRENCH if c in seen]
    if wrench_cols and len(wrench_cols) < len(WRENCH):
        raise InputError(f"{src}: header: wrench columns {','.join(c for c in WRENCH if c not in seen)} are missing "
                         f"(give all of {','.join(WRENCH)} or none)")
    numeric = [cols[c] for c in roles] + present
    ignored = tuple(n for n in names if n in spec.ignored)
    extra_names = [n for n in names if n and n not in numeric and n not in ignored and n not in WRENCH]
    ncols = len(header)
    vals: dict[str, list[float]] = {n: [] for n in numeric}
    cells_of: dict[str, list[str]] = {n: [] for n in extra_names}
    row_list: list[int] = []
    wrench_rows: list[list[float]] = []
    for line, cells in body:
        row = line - header_line
        if len(cells) < ncols or (len(cells) > ncols and any(c.strip() for c in cells[ncols:])):
            raise InputError(f"{src}: row {row}: {len(cells)} cells, but the header has {ncols} columns")
        for n in numeric:
            vals[n].append(C._number(src, row, n, cells[seen[n]]))
        if wrench_cols:
            texts = [cells[seen[c]].strip() for c in WRENCH]
            if all(t == "" for t in texts):                      # no load in this row
                wrench_rows.append([0.0] * 6)
            elif any(t == "" for t in texts):
                empty = WRENCH[[t == "" for t in texts].index(True)]
                raise InputError(f"{src}: row {row}, column {empty}: empty cell (a row's wrench is all six "
                                 "fx,fy,fz,mx,my,mz or none)")
            else:
                wrench_rows.append([C._number(src, row, c, cells[seen[c]]) for c in WRENCH])
        for n in extra_names:
            cells_of[n].append(cells[seen[n]].strip())
        row_list.append(row)
    rows = np.array(row_list, dtype=np.int64)
    p = np.column_stack([vals[cols[c]] for c in _POS])
    start = np.full((len(rows), len(spec.start)), np.nan)
    for j, c in enumerate(spec.start):
        if c in vals:
            start[:, j] = vals[c]
    if units == "mm-deg":
        p = p / 1000.0
        angular = np.array([u == "rad" for u in spec.start_units], dtype=bool)
        start[:, angular] = np.deg2rad(start[:, angular])
        start[:, ~angular] /= 1000.0
    elif np.any(np.abs(p) > MAX_LENGTH_M):
        i = int(np.argwhere(np.abs(p) > MAX_LENGTH_M)[0, 0])
        raise InputError(f"{src}: row {rows[i]}: position {p[i].tolist()} m is not plausible (above "
                         f"{MAX_LENGTH_M:g} m); the file looks like millimetres; use --units mm-deg")
    T = None
    if "qx" in cols:
        quat = C._normalize_quaternions(src, np.column_stack([vals[cols[c]] for c in _ROT]), rows)
        T = se3.pose_from_position_quat(p, quat)
    return DesiredPoses(T=T, p=p, frame=k, slot=None if target is None else target.slot, start=start,
                        start_names=tuple(spec.start), kept=tuple(keep), rows=rows,
                        extra={n: C._extra_column(v) for n, v in cells_of.items()}, source=src,
                        label=spec.tool if k == 0 else f"target {k}", ignored=ignored,
                        wrench=np.array(wrench_rows, dtype=float).reshape(-1, 6) if wrench_cols else None)
