"""Compensation: the commands that put the (calibrated) robot at desired tool poses.

The IWR is redundant (ten joints for a six-DoF pose).  For each desired tool pose ``T_M_T``
(in the measurement frame M) the carriage readings ``q1..q4`` are either given or chosen
(:mod:`iwr_calib.deploy.carriage`: legs near mid-stroke, hexapod away from singular poses,
within the joint ranges, warm-started row to row), and the six leg readings follow from the
exact inverse kinematics of the geometry (:func:`iwr_calib.model.kinematics.leg_lengths`, thesis
eq. 32 with the identified errors).  Commands are *readings*: model value = reading + offset,
so the calibrated offsets are already removed.  A pose that needs a joint or a leg outside its
range is reported (per row), never clipped.

* :func:`leg_commands`: the legs for given carriage readings (batched);
* :func:`compensate`: carriage (given, partly given or chosen) and legs, with reachability;
* :func:`compensate_file`: the ``iwr-calib compensate`` job (POSES.csv -> COMMANDS.csv).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from iwr_calib.deploy.carriage import CARRIAGE, LEGS, Criterion, choose_carriage, joint_bounds, leg_bounds
from iwr_calib.errors import DataError, UserError
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.geometry import Geometry

if TYPE_CHECKING:
    from iwr_calib.deploy.serial_compensate import SerialCompensationRun

#: Extra output column: the 1-based row of POSES.csv a command row belongs to.
ROW_COLUMN = "poses_row"
#: Largest distance (m, rad) between the desired pose and the forward kinematics of the commands.
ASSEMBLY_TOL = 1e-9


@dataclass
class Compensation:
    """Leg commands ``legs (N, 6)`` (m) and which poses are reachable within the stroke."""

    legs: np.ndarray
    reachable: np.ndarray
    residual: np.ndarray   # forward-kinematics check: |p(FK(legs)) - p_target| (m)


def leg_commands(geom: Geometry, q: np.ndarray, T_M_T: np.ndarray, leg_range: tuple[float, float] | None = None,
                 *, strict: bool = False) -> Compensation:
    """Leg readings that place the tool at ``T_M_T (N, 4, 4)`` for carriage readings ``q (N, 4)``.

    With ``leg_range`` (m) the commands are checked against the stroke; ``strict`` raises a
    :class:`DataError` naming the unreachable poses (0-based) instead of flagging them.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    T = np.asarray(T_M_T, dtype=float).reshape(-1, 4, 4)
    if len(q) != len(T):
        raise DataError(f"{len(q)} carriage readings for {len(T)} target poses")
    legs = K.leg_lengths(geom, q, T)
    ok = np.all(np.isfinite(legs), axis=1)
    if leg_range is not None:
        ok &= np.all((legs >= leg_range[0]) & (legs <= leg_range[1]), axis=1)
    if strict and not ok.all():
        bad = np.nonzero(~ok)[0].tolist()
        where = f"outside the stroke {list(leg_range)} m" if leg_range is not None else "that do not exist (unreachable)"
        raise DataError(f"target poses {bad[:10]} need leg commands {where}")
    fk = K.tool_poses(geom, q, legs, T, raise_on_failure=False)
    res = np.linalg.norm(fk.T_M_T[:, :3, 3] - T[:, :3, 3], axis=1)
    return Compensation(legs=legs, reachable=ok, residual=res)


@dataclass
class Commands:
    """Result of :func:`compensate`, one row per desired pose.

    ``q (N, 4)`` and ``legs (N, 6)`` are readings (m, m, rad, rad; m); ``reachable (N,)`` marks
    the rows whose readings are all within range; ``reasons`` says why the others are not;
    ``position_check``/``rotation_check`` (m, rad) are the distances between the desired pose
    and the forward kinematics of the commands (from the home pose, as ``predict`` does; nan
    where unreachable); ``free (4,)`` the carriage joints that were chosen.
    """

    q: np.ndarray
    legs: np.ndarray
    reachable: np.ndarray
    reasons: list = field(default_factory=list)
    position_check: np.ndarray | None = None
    rotation_check: np.ndarray | None = None
    free: np.ndarray | None = None

    @property
    def readings(self) -> np.ndarray:
        """``(N, 10)``: ``q1..q4, l1..l6``."""
        return np.hstack([self.q, self.legs])

    @property
    def n_unreachable(self) -> int:
        return int(np.count_nonzero(~self.reachable))


def _fmt(name: str, value: float) -> str:
    return f"{value:.6g} rad" if name in ("q3", "q4") else f"{value:.6g} m"


def _range_problem(names, values, lo, hi, what: str) -> str | None:
    """The first value outside ``[lo, hi]`` as a message, or None."""
    for n, v, a, b in zip(names, values, lo, hi):
        if not (a <= v <= b):
            return f"needs {n} = {_fmt(n, v)}, outside {what} [{a:.6g}, {b:.6g}]"
    return None


def compensate(geom: Geometry, ranges: dict, T_M_T: np.ndarray, q: np.ndarray | None = None, *,
               free=None, criterion: Criterion | None = None) -> Commands:
    """Commands ``q1..q4, l1..l6`` that put the tool of ``geom`` at ``T_M_T (N, 4, 4)`` (in M).

    ``q (N, 4)``: carriage readings (nan = not given); ``free (4,)`` bool: the joints to choose
    (default: those not given).  Chosen joints minimise the criterion of
    :mod:`iwr_calib.deploy.carriage` (given values of a chosen joint are its starting point;
    otherwise the previous reachable row's solution, then mid-range); fixed joints keep their
    values exactly.  ``ranges``: ``Robot.ranges`` (readings).  Rows needing a reading outside
    its range are flagged in ``reachable``/``reasons``, never clipped.
    """
    T = np.asarray(T_M_T, dtype=float).reshape(-1, 4, 4)
    n = len(T)
    q_in = np.full((n, 4), np.nan) if q is None else np.array(q, dtype=float).reshape(n, 4)
    free = ~np.all(np.isfinite(q_in), axis=0) if free is None else np.asarray(free, dtype=bool)
    fixed_missing = [CARRIAGE[j] for j in range(4) if not free[j] and not np.all(np.isfinite(q_in[:, j]))]
    if fixed_missing:
        raise DataError(f"carriage readings {', '.join(fixed_missing)} are held fixed but not given for every pose")
    crit = criterion or Criterion(geom, ranges)
    qlo, qhi = joint_bounds(ranges)
    llo, lhi = leg_bounds(ranges)
    q_out = np.full((n, 4), np.nan)
    legs = np.full((n, 6), np.nan)
    ok = np.zeros(n, dtype=bool)
    reasons: list = [None] * n
    previous = (qlo + qhi) / 2
    warm = False
    for i in range(n):
        qi = np.where(free, np.where(np.isfinite(q_in[i]), q_in[i], previous), q_in[i])
        why = _range_problem([c for j, c in enumerate(CARRIAGE) if not free[j]], qi[~free], qlo[~free], qhi[~free],
                             "the joint range")
        if why is None and free.any():
            qi = choose_carriage(crit, T[i], qi, free, search=not warm)
        li = K.leg_lengths(geom, qi[None], T[i][None])[0]
        if why is None:
            why = _range_problem(LEGS, li, llo, lhi, "the stroke")
            if why is not None and free.any():
                why += " (best carriage within the joint ranges)"
        if why is None and not np.all(np.isfinite(li)):
            why = "the inverse kinematics has no finite solution"
        q_out[i], legs[i] = qi, li
        if why is None:
            ok[i] = True
        previous, warm = (qi, True) if why is None else (previous, False)
        reasons[i] = why
    pos = np.full(n, np.nan)
    rot = np.full(n, np.nan)
    if ok.any():
        fk = K.tool_poses(geom, q_out[ok], legs[ok], raise_on_failure=False)
        pos[ok] = np.where(fk.converged, np.linalg.norm(fk.T_M_T[:, :3, 3] - T[ok, :3, 3], axis=1), np.inf)
        rot[ok] = np.where(fk.converged, se3.rotation_error(fk.T_M_T[:, :3, :3], T[ok, :3, :3]), np.inf)
    # the forward kinematics from the home pose (what the robot and `predict` do) must give the
    # desired pose back: otherwise the legs describe another assembly mode of the hexapod
    other = ok & ~((pos <= ASSEMBLY_TOL) & (rot <= ASSEMBLY_TOL))
    for i in np.nonzero(other)[0].tolist():
        ok[i] = False
        reasons[i] = (f"the leg commands close the loops at another pose ({pos[i]:.3g} m away): the desired pose "
                      "is in another assembly mode of the hexapod")
    return Commands(q=q_out, legs=legs, reachable=ok, reasons=reasons, position_check=pos, rotation_check=rot,
                    free=free)


@dataclass
class CompensationRun:
    """What :func:`compensate_file` did: the commands (all rows), the file rows, the output."""

    commands: Commands
    rows: np.ndarray
    path: Path
    target: str = "tool"

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def n_unreachable(self) -> int:
        return self.commands.n_unreachable

    @property
    def chosen(self) -> tuple[str, ...]:
        free = self.commands.free
        assert free is not None   # always set by compensate()
        return tuple(c for j, c in enumerate(CARRIAGE) if free[j])

    def line(self) -> str:
        """The command line's summary."""
        how = f"carriage {','.join(self.chosen)} chosen" if self.chosen else "carriage as given"
        return (f"compensated {self.n - self.n_unreachable} of {self.n} {self.target} poses ({how}; readings SI: "
                f"m, rad) -> {self.path}")


def parse_keep(keep) -> tuple[str, ...]:
    """``"q1,q3"`` (or a sequence) -> ``("q1", "q3")``; :class:`UserError` for other names."""
    if keep is None:
        return ()
    items = [k.strip() for k in keep.split(",")] if isinstance(keep, str) else [str(k).strip() for k in keep]
    items = [k for k in items if k]
    bad = [k for k in items if k not in CARRIAGE]
    if bad or not items:
        raise UserError(f"--keep: {', '.join(map(repr, bad)) or 'nothing'} is not a list of carriage joints "
                        "(names among q1,q2,q3,q4, e.g. --keep q1,q3)")
    return tuple(dict.fromkeys(items))


def compensate_file(poses_path: str, out: str, *, calibration: str | None = None, robot: str | None = None,
                    units: str = "si", keep=None, force: bool = False,
                    tip: str | None = None) -> CompensationRun | SerialCompensationRun:
    """Write COMMANDS.csv for the desired poses of POSES.csv (format: :mod:`iwr_calib.deploy.poses`).

    Serial robots (``robot`` a URDF or example-robot-data name, or a serial calibration) go to
    :func:`iwr_calib.deploy.serial_compensate.compensate_file` (joint commands by inverse kinematics;
    ``tip`` is theirs, ``keep`` is refused).

    Geometry: the calibration's (``calibration``: CAL.json), else the nominal robot (M = S).
    Carriage: all four given in the file -> used; none -> chosen; ``keep`` (``"q1,q3"``) -> those
    held at the file's values, the others chosen.  Output columns (a contract): ``q1..q4,l1..l6``
    (readings, SI), then the file's other columns and ``poses_row`` (its 1-based row).  Rows
    that cannot be reached are logged (one warning per row) and left out of the output.
    """
    from iwr_calib.calibrate.pipeline import input_files, load_calibration_file, robot_for
    from iwr_calib.deploy.poses import declared_targets, read_poses
    from iwr_calib.iwr.prediction import READINGS
    from iwr_calib.measure.csv_table import write_table
    from iwr_calib.files import check_output_path
    from iwr_calib.messages import MAX_ROW_WARNINGS, logger, warn, warn_rows
    from iwr_calib.serial.family import refuse_serial_options, robot_family

    if robot_family(robot, calibration) == "serial":
        if keep is not None:
            raise UserError("--keep: only for the IWR's carriage joints q1..q4; a serial robot's joints all come "
                            "from the inverse kinematics")
        from iwr_calib.deploy.serial_compensate import compensate_file as serial_compensate

        return serial_compensate(poses_path, out, calibration=calibration, robot=robot, tip=tip, units=units,
                                 force=force)
    refuse_serial_options(tip=tip)
    keep = parse_keep(keep)
    cal = load_calibration_file(calibration)
    rob = robot_for(robot, cal)
    inputs = input_files(rob, poses_path, calibration)
    check_output_path(out, inputs=inputs, force=force)
    geom = cal.geometry if cal is not None else rob.geometry
    poses = read_poses(poses_path, units=units, keep=keep, targets=declared_targets(geom))
    if poses.ignored:
        logger.info(f"{poses_path}: columns {','.join(poses.ignored)} are ignored (the legs are computed)")
    free = np.array([c not in keep for c in CARRIAGE]) if keep else \
        np.array([c not in poses.given for c in CARRIAGE])
    cmd = compensate(geom, rob.ranges, poses.T_M_T, poses.q, free=free)
    bad = [(int(r), w) for r, w, k in zip(poses.rows, cmd.reasons, cmd.reachable) if not k]
    for r, why in bad[:MAX_ROW_WARNINGS]:
        warn_rows(poses_path, [r], f"cannot be reached: {why}; no command written")
    if len(bad) > MAX_ROW_WARNINGS:
        warn(f"{poses_path}: ... and {len(bad) - MAX_ROW_WARNINGS} more unreachable rows ({len(bad)} in all)")
    ok = cmd.reachable
    extra = {k: v[ok] for k, v in poses.extra.items()}
    if ROW_COLUMN not in extra:
        extra[ROW_COLUMN] = poses.rows[ok]
    path = write_table(out, READINGS, cmd.readings[ok], extra, force=force, inputs=inputs)
    return CompensationRun(commands=cmd, rows=poses.rows, path=Path(path), target=poses.target)
