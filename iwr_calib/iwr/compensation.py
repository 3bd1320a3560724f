"""The IWR's compensation: the commands that put the (calibrated) robot at desired tool poses.

The IWR is redundant (ten joints for a six-DoF pose).  For each desired tool pose ``T_M_T``
(in the measurement frame M) the carriage readings ``q1..q4`` are either given or chosen
(:mod:`iwr_calib.iwr.carriage`: legs near mid-stroke, hexapod away from singular poses,
within the joint ranges, warm-started row to row), and the six leg readings follow from the
exact inverse kinematics of the geometry (:func:`iwr_calib.model.kinematics.leg_lengths`, thesis
eq. 32 with the identified errors).  Commands are *readings*: model value = reading + offset,
so the calibrated offsets are already removed.  A pose that needs a joint or a leg outside its
range is reported (per row), never clipped.

* :func:`leg_commands`: the legs for given carriage readings (batched);
* :func:`compensate`: carriage (given, partly given or chosen) and legs, with reachability;
* :func:`solve_commands`, :func:`desired_pose_columns`, :func:`parse_keep`, :func:`registered_nominal`:
  the IWR family's part of the shared ``compensate`` job (:mod:`iwr_calib.jobs.compensate`) and of
  the report's compensation page (:mod:`iwr_calib.deploy.compensation_report`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from iwr_calib.errors import ConfigError, DataError, UserError
from iwr_calib.family.protocol import Commands, DesiredColumns, DesiredPoses, DesiredTarget
from iwr_calib.iwr.carriage import CARRIAGE, LEGS, Criterion, choose_carriage, joint_bounds, leg_bounds
from iwr_calib.iwr.prediction import geometry_of
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.geometry import Geometry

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
class IWRCommands:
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
               free=None, criterion: Criterion | None = None) -> IWRCommands:
    """Commands ``q1..q4, l1..l6`` that put the tool of ``geom`` at ``T_M_T (N, 4, 4)`` (in M).

    ``q (N, 4)``: carriage readings (nan = not given); ``free (4,)`` bool: the joints to choose
    (default: those not given).  Chosen joints minimise the criterion of
    :mod:`iwr_calib.iwr.carriage` (given values of a chosen joint are its starting point;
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
    return IWRCommands(q=q_out, legs=legs, reachable=ok, reasons=reasons, position_check=pos, rotation_check=rot,
                       free=free)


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


# ----------------------------------------------------------------------------- the family's part
#: Units of the readings ``q1..q4, l1..l6``.
READING_UNITS = ("m", "m", "rad", "rad") + ("m",) * 6
#: Columns of a desired-pose file that are read as nothing: the legs and wires are computed.
IGNORED = LEGS + tuple(f"r{i}" for i in range(1, 7))


def declared_targets(geometry) -> tuple[DesiredTarget, ...]:
    """The targets of a geometry (``Geometry.targets``, ``target_kinds``, ``target_names``): the
    column number from the name ``target<k>`` (else the position, 1-based), the slot its position."""
    kinds = tuple(getattr(geometry, "target_kinds", ()))
    names = tuple(getattr(geometry, "target_names", ())) or tuple(f"target{j + 1}" for j in range(len(kinds)))
    out = []
    for j, (kind, name) in enumerate(zip(kinds, names)):
        m = re.fullmatch(r"target([1-9][0-9]*)", name)
        out.append(DesiredTarget(index=int(m.group(1)) if m else j + 1, name=name, kind=kind, slot=j))
    return tuple(out)


def desired_pose_columns(rob, cal) -> DesiredColumns:
    """The IWR's desired-pose columns: the tool pose (or a frame target's), carriage ``q1..q4``."""
    return DesiredColumns(tool="tool", start=CARRIAGE, start_units=READING_UNITS[:4], start_what="carriage",
                          start_rule="give all of q1..q4, or name the ones to hold with --keep",
                          targets=declared_targets(geometry_of(rob, cal)), positions=False, ignored=IGNORED,
                          ignored_note="the legs are computed")


def solve_commands(rob, cal, desired: DesiredPoses, *, wrench=None, max_reasons=None) -> Commands:
    """Readings ``q1..q4, l1..l6`` for ``desired`` (tool or frame-target poses in M): :func:`compensate`
    with the carriage held (``desired.kept``; else all four given in every row), chosen otherwise
    (given values of a chosen joint are its starting point).  ``max_reasons``: reasons are free here."""
    if wrench is not None:
        raise ConfigError("compensate: loads (a wrench per row) are not modelled yet for the IWR")
    if desired.T is None:
        raise DataError("the IWR needs desired poses (a position alone does not fix the tool's orientation)")
    geom = geometry_of(rob, cal)
    T = desired.T if desired.slot is None else desired.T @ se3.inv(np.asarray(geom.targets[desired.slot]))
    q = desired.start_of(CARRIAGE)
    held = desired.kept or tuple(c for c in CARRIAGE if np.all(np.isfinite(q[:, CARRIAGE.index(c)])))
    if len(held) < 4 and not desired.kept:
        held = ()                     # part of the carriage without --keep: all chosen (the reader refuses files so)
    free = np.array([c not in held for c in CARRIAGE])
    cmd = compensate(geom, rob.ranges, T, q, free=free)
    chosen = [c for c, f in zip(CARRIAGE, free) if f]
    how = f"carriage {','.join(chosen)} chosen" if chosen else "carriage as given"
    return Commands(readings=cmd.readings, reachable=cmd.reachable, reasons=list(cmd.reasons),
                    how=f"{how}; readings SI: m, rad")


@dataclass
class NominalGeometry:
    """The nominal robot in the shape of a calibration (what the IWR family reads of one)."""

    geometry: Geometry


def registered_nominal(rob, cal, readings: np.ndarray, positions: np.ndarray) -> NominalGeometry:
    """The nominal geometry with the measurement frame registered to measured tool positions ``(N, 3)``
    (m, in M) at readings ``(N, 10)`` (:func:`iwr_calib.calibrate.registration.register_base`)."""
    from iwr_calib.calibrate.registration import register_base

    r = np.asarray(readings, dtype=float)
    p = np.asarray(positions, dtype=float)
    p = p[:, 0] if p.ndim == 3 else p
    return NominalGeometry(rob.geometry.copy(base=register_base(rob.geometry, r[:, :4], r[:, 4:], p)))


def setpoints_under_load(rob, cal, desired: DesiredPoses, cmd: Commands, wrench: np.ndarray, *, tol: float = 1e-13,
                         max_iter: int = 40) -> Commands:
    """The IWR's set-points under load: the joints must END where the tool is at the desired pose.

    A set-point ``r`` yields to ``r + d(r)`` (:func:`iwr_calib.iwr.prediction.joint_yield`).  The
    chosen carriage set-points are ``q* - d_q`` clipped to their ranges (the carriage is redundant:
    where a chosen joint would leave its range it stays at the bound and the legs take the rest);
    held (or given) carriage joints keep the file's set-points; the legs
    then reach the desired pose from the yielded carriage ``q_set + d_q`` (exact inverse kinematics)
    and their set-points are those lengths minus their own yield.  Fixed-point iteration (the yield
    changes with the set-points by about deflection / lever arm, ~1e-3 a step)."""
    from iwr_calib.iwr.prediction import joint_yield

    geom = geometry_of(rob, cal)
    ok = np.flatnonzero(cmd.reachable)
    readings = np.array(cmd.readings, dtype=float)
    reachable, reasons = np.array(cmd.reachable, dtype=bool), list(cmd.reasons)
    if not ok.size:
        return cmd
    assert desired.T is not None   # solve_commands refuses positions alone
    T = desired.T[ok] if desired.slot is None else desired.T[ok] @ se3.inv(np.asarray(geom.targets[desired.slot]))
    W = np.asarray(wrench, dtype=float)[ok]
    q_star = readings[ok, :4]
    lo = np.array([rob.ranges[c][0] for c in CARRIAGE])
    hi = np.array([rob.ranges[c][1] for c in CARRIAGE])
    q_given = desired.start_of(CARRIAGE)
    held = desired.kept or tuple(c for c in CARRIAGE if np.all(np.isfinite(q_given[:, CARRIAGE.index(c)])))
    if len(held) < 4 and not desired.kept:
        held = ()
    free = np.array([c not in held for c in CARRIAGE])          # held joints keep the file's set-points
    r = readings[ok].copy()
    for _ in range(max_iter):
        d = joint_yield(rob, cal, r, W)
        q_set = np.where(free, np.clip(q_star - d[:, :4], lo, hi), q_star)
        legs_end = K.leg_lengths(geom, q_set + d[:, :4], T)
        r_new = np.hstack([q_set, legs_end - d[:, 4:]])
        step = np.max(np.abs(r_new - r), initial=0.0)
        r = r_new
        if step <= tol:
            break
    readings[ok] = r
    leg_lo, leg_hi = rob.ranges["l1"]
    for j, i in enumerate(ok):
        bad = np.flatnonzero((r[j, 4:] < leg_lo) | (r[j, 4:] > leg_hi) | ~np.isfinite(r[j, 4:]))
        if bad.size:
            reachable[i] = False
            reasons[i] = (f"under its load leg l{int(bad[0]) + 1} would need the set-point {r[j, 4 + bad[0]]:.6g} m, "
                          f"outside its stroke [{leg_lo:g}, {leg_hi:g}] m")
    return Commands(readings=readings, reachable=reachable, reasons=reasons, how=cmd.how + "; set-points under load")
