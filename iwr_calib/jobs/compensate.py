"""The ``iwr-calib compensate`` job, for every robot family: desired poses in, commands out (CSV).

POSES.csv (format: :mod:`iwr_calib.deploy.poses`, the columns the family's) gives per row the
desired pose (or position) of the tool / tip or of a target, in M.  The family's inverse
kinematics (``solve_commands``: the IWR's carriage given, held or chosen and its legs; a serial
robot's joints by damped least squares) gives the readings that put the calibrated (or, without
``--calibration``, the nominal) robot there, every reading within its range.  A row is written
only when the family's forward kinematics of its readings (``predict``, what ``iwr-calib predict``
computes) gives the desired pose back to :data:`TOL` (m and rad); the others are reported, one
warning per row (at most :data:`~iwr_calib.messages.MAX_ROW_WARNINGS`), and left out: the
command line then exits with status 3.  Nothing is clipped.

COMMANDS.csv (a contract): the readings (the family's reading columns, SI), then the file's
other columns and ``poses_row`` (the 1-based row of POSES.csv).

Under load (POSES.csv's ``fx,fy,fz,mx,my,mz``: the wrench on the tool frame while it is at the
desired pose) the commands are the set-points whose yielded joints reach the pose
(:func:`setpoints_under_load`, with the calibration's stiffness, else the nominal one); the check
above is then of the loaded forward kinematics, and COMMANDS.csv ends with the row's load
``fx..mz`` (N, N m), so that ``iwr-calib predict COMMANDS.csv`` gives the desired poses back.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iwr_calib.family.protocol import Commands, DesiredPoses
from iwr_calib.jobs.common import family_of, input_files, load_calibration

#: Largest distance (m, rad) between the desired pose and the forward kinematics of a written command.
TOL = 1e-9
#: Extra output column: the 1-based row of POSES.csv a command row belongs to.
ROW_COLUMN = "poses_row"


@dataclass
class CompensationRun:
    """What :func:`compensate_file` did: the commands of every row (``commands.reachable``: the rows
    written), the file's rows, the output, and the words of the summary line."""

    commands: Commands
    rows: np.ndarray
    path: Path
    target: str = "tool"
    what: str = "pose"
    reading_names: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def n_unreachable(self) -> int:
        return self.commands.n_unreachable

    @property
    def written(self) -> np.ndarray:
        return np.asarray(self.commands.reachable, dtype=bool)

    @property
    def reasons(self) -> list:
        return self.commands.reasons

    def line(self) -> str:
        """The command line's summary."""
        return (f"compensated {self.n - self.n_unreachable} of {self.n} {self.target} {self.what}s "
                f"({self.commands.how}) -> {self.path}")


def setpoints_under_load(fam, rob, cal, cmd: Commands, wrench: np.ndarray, tol: float = 1e-13,
                         max_iter: int = 30) -> Commands:
    """Set-points that put the loaded robot where ``cmd``'s readings put the unloaded one.

    The joints must END at ``r*`` (``cmd.readings``: the inverse kinematics of the desired pose); a
    set-point ``r`` yields to ``r + d(r)`` under the row's wrench (``fam.joint_yield``: the contract of
    :mod:`iwr_calib.calibrate.loads`), so ``r = r* - d(r)``, solved by fixed-point iteration (the yield
    changes with ``r`` by about deflection / lever arm, so each step gains that factor, ~1e-3).
    Set-points outside the readings' ranges (``fam.reading_limits``) are marked unreachable."""
    ok = np.flatnonzero(cmd.reachable)
    readings = np.array(cmd.readings, dtype=float)
    reachable, reasons = np.array(cmd.reachable, dtype=bool), list(cmd.reasons)
    if ok.size:
        target = readings[ok]
        W = np.asarray(wrench, dtype=float)[ok]
        r = target.copy()
        for _ in range(max_iter):
            r_new = target - fam.joint_yield(rob, cal, r, W)
            step = np.max(np.abs(r_new - r), initial=0.0)
            r = r_new
            if step <= tol:
                break
        readings[ok] = r
        lo, hi = fam.reading_limits(rob)
        names = fam.reading_names(rob)
        for j, i in enumerate(ok):
            out = np.flatnonzero((r[j] < lo) | (r[j] > hi))
            if out.size:
                k = int(out[0])
                reachable[i] = False
                reasons[i] = (f"under its load the set-point {names[k]} = {r[j, k]:.6g} is outside its range "
                              f"[{lo[k]:.6g}, {hi[k]:.6g}]")
    return Commands(readings=readings, reachable=reachable, reasons=reasons, how=cmd.how + "; set-points under load")


def round_trip_check(fam, rob, cal, desired: DesiredPoses, cmd: Commands, tol: float = TOL,
                     wrench: np.ndarray | None = None) -> Commands:
    """``cmd`` with the rows whose forward kinematics (``fam.predict``, under ``wrench`` when given) misses
    the desired pose by more than ``tol`` (m; rad for poses) marked unreachable, with the reason."""
    ok = np.flatnonzero(cmd.reachable)
    reachable, reasons = np.array(cmd.reachable, dtype=bool), list(cmd.reasons)
    if not ok.size:
        return Commands(readings=cmd.readings, reachable=reachable, reasons=reasons, how=cmd.how)
    from iwr_calib.model import se3

    pred = fam.predict(rob, cal, np.asarray(cmd.readings, dtype=float)[ok],
                       None if wrench is None else np.asarray(wrench)[ok])
    X = pred.tool if desired.slot is None else pred.targets[:, desired.slot]
    dp = np.linalg.norm(X[:, :3, 3] - desired.p[ok], axis=1)
    dr = np.zeros(len(ok)) if desired.T is None else se3.rotation_error(X[:, :3, :3], desired.T[ok, :3, :3])
    conv = np.asarray(pred.converged, dtype=bool)
    for j in np.flatnonzero(~conv | ~(dp <= tol) | ~(dr <= tol)):
        i = int(ok[j])
        reachable[i] = False
        reasons[i] = (fam.unevaluated if not conv[j] else
                      f"the forward kinematics of the commands is {dp[j]:.3g} m"
                      + ("" if desired.T is None else f", {dr[j]:.3g} rad") + " away from the desired "
                      + ("position" if desired.T is None else "pose"))
    return Commands(readings=cmd.readings, reachable=reachable, reasons=reasons, how=cmd.how)


def compensate_file(poses_path: str, out: str, *, calibration: str | None = None, robot: str | None = None,
                    units: str = "si", keep=None, force: bool = False, tip: str | None = None,
                    family=None) -> CompensationRun:
    """Write COMMANDS.csv for the desired poses of POSES.csv (module docstring).

    Robot: the calibration's (an explicit ``robot``/``tip`` must match it), else ``robot``/``tip``
    with its nominal model (M = the robot's base / world frame).  ``keep``: the IWR's carriage
    joints held at the file's values (``"q1,q3"``); a family without such readings refuses it.
    ``units``: ``si`` or ``mm-deg`` (the input; outputs are SI).
    """
    from iwr_calib.deploy.poses import read_desired_poses
    from iwr_calib.files import check_output_path
    from iwr_calib.measure.csv_table import write_table
    from iwr_calib.messages import MAX_ROW_WARNINGS, logger, warn, warn_rows

    fam = family_of(family, robot, calibration)
    held = fam.held_readings(keep)
    cal = load_calibration(fam, calibration)
    rob = fam.robot_for(robot, tip, cal)
    inputs = input_files(fam, rob, poses_path, calibration)
    check_output_path(out, inputs=inputs, force=force)
    spec = fam.desired_pose_columns(rob, cal)
    poses = read_desired_poses(poses_path, spec, units=units, keep=held)
    if poses.ignored:
        logger.info(f"{poses_path}: columns {','.join(poses.ignored)} are ignored ({spec.ignored_note})")
    from iwr_calib.calibrate.loads import has_loads

    loaded = has_loads(poses.wrench)
    cmd = fam.solve_commands(rob, cal, poses, max_reasons=MAX_ROW_WARNINGS)
    if loaded:
        assert poses.wrench is not None
        from iwr_calib.family.protocol import supports

        if supports(fam, "setpoints_under_load"):       # a redundant robot chooses where to absorb the yield
            cmd = fam.setpoints_under_load(rob, cal, poses, cmd, poses.wrench)
        else:
            cmd = setpoints_under_load(fam, rob, cal, cmd, poses.wrench)
    cmd = round_trip_check(fam, rob, cal, poses, cmd, wrench=poses.wrench if loaded else None)
    assert poses.rows is not None
    bad = np.flatnonzero(~cmd.reachable).tolist()
    for i in bad[:MAX_ROW_WARNINGS]:
        why = cmd.reasons[i] or "no solution within the ranges"
        warn_rows(poses_path, [int(poses.rows[i])], f"cannot be reached: {why}; no command written")
    if len(bad) > MAX_ROW_WARNINGS:
        warn(f"{poses_path}: ... and {len(bad) - MAX_ROW_WARNINGS} more unreachable rows ({len(bad)} in all)")
    ok = np.asarray(cmd.reachable, dtype=bool)
    extra = {k: v[ok] for k, v in poses.extra.items()}
    if ROW_COLUMN not in extra:
        extra[ROW_COLUMN] = poses.rows[ok]
    if loaded:      # each set-point with the load it is for: predict on COMMANDS.csv gives the desired poses
        assert poses.wrench is not None
        from iwr_calib.measure.csv_columns import WRENCH

        extra.update({c: np.asarray(poses.wrench, dtype=float)[ok, j] for j, c in enumerate(WRENCH)})
    names = tuple(fam.reading_names(rob))
    path = write_table(out, list(names), np.asarray(cmd.readings, dtype=float)[ok], extra, force=force,
                       inputs=inputs)
    return CompensationRun(commands=cmd, rows=poses.rows, path=Path(path), target=poses.label,
                           what="position" if poses.position_only else "pose", reading_names=names)
