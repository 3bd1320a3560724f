"""The ``iwr-calib iso9283 --plan`` job, for every robot family: the five test positions, and their figures
predicted before any measurement.

* CMD.csv (a contract): ``position, x, y, z, qx, qy, qz, qw`` (P1..P5, the tool / tip pose in M, m and a
  unit quaternion xyzw) then the family's reading columns (``RobotFamily.reading_names``: the IWR's
  ``q1..q4, l1..l6``, a serial robot's joints; SI), the readings that put the calibrated (or nominal)
  robot at each pose (``RobotFamily.iso_positions``; checked here by the family's forward kinematics,
  ``predict``, to 1e-9 m and rad).
* With ``repeatability`` (and a calibration): the predicted figures, ``<CMD stem>.json`` beside CMD.csv
  (:data:`~iwr_calib.metrology.iso_files.PREDICTION_FORMAT`, ``"predicted": true``, the keys of
  ISO.json and ``<key>_95`` quantiles, and the assumptions), from the joint covariance of the five
  predicted positions (``RobotFamily.prediction_joint_covariance``), the rotation covariances
  (``prediction_covariances``) and the repeatability (:mod:`iwr_calib.metrology.iso_prediction`).

Every output is checked (never over an input; over an existing file only with ``force``) before
anything is computed, and written atomically.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iwr_calib.errors import ConfigError, DataError, UserError
from iwr_calib.metrology.iso_plan import IsoPlan

__all__ = ["iso9283_plan_file", "IsoPlanRun", "POSE_COLUMNS", "PLAN_COLUMNS", "parse_repeatability",
           "plan_prediction", "write_plan"]

#: The pose columns of every plan (a contract); the family's reading columns follow.
POSE_COLUMNS = ("position", "x", "y", "z", "qx", "qy", "qz", "qw")
#: The columns of an IWR plan (a contract).
PLAN_COLUMNS = POSE_COLUMNS + tuple(f"q{k}" for k in range(1, 5)) + tuple(f"l{k}" for k in range(1, 7))
#: Largest distance (m, rad) between a planned pose and the forward kinematics of its readings.
TOL = 1e-9
SIGMA_MEANS = ("the robot's per-axis standard deviation of repeated attained positions (m; SIGMA_ROT: of the "
               "orientation's rotation vector, rad), the measuring instrument's own scatter included")


def parse_repeatability(text) -> tuple[float, float | None] | None:
    """``--repeatability SIGMA[,SIGMA_ROT]`` -> ``(sigma m, sigma_rot rad or None)``; None for None."""
    if text is None:
        return None
    if isinstance(text, (tuple, list)):
        parts = [str(t) for t in text]
    elif isinstance(text, (int, float)):
        parts = [repr(float(text))]
    else:
        parts = [t.strip() for t in str(text).split(",")]
    try:
        vals = [float(t) for t in parts]
    except ValueError:
        vals = []
    if not 1 <= len(vals) <= 2 or not all(math.isfinite(v) and v >= 0 for v in vals) or vals[0] <= 0:
        raise UserError(f"--repeatability {text!r}: give SIGMA[,SIGMA_ROT], the per-axis standard deviation of "
                        "repeated positions in m (> 0) and optionally of orientations in rad (e.g. 1e-5 or 1e-5,2e-5)")
    return vals[0], (vals[1] if len(vals) == 2 else None)


@dataclass
class IsoPlanRun:
    """What :func:`iso9283_plan_file` did: the plan, CMD.csv, and the prediction (and its file) when asked."""

    plan: IsoPlan
    path: Path
    robot: str
    reading_names: tuple[str, ...] = ()
    prediction: dict | None = None
    prediction_path: Path | None = None

    def lines(self) -> list[str]:
        """The command line's summary (mm, as ISO 9283 tables are usually quoted)."""
        plan = self.plan
        how = "the largest that fits" if plan.searched else "as given"
        c = plan.centre
        out = [f"ISO 9283 test positions for {self.robot}: cube of side {plan.side:g} m ({how}) centred at "
               f"({c[0]:.4f}, {c[1]:.4f}, {c[2]:.4f}) m; P1 centre, P2..P5 on its diagonal plane at 10 % of the "
               f"diagonal from the corners; readings SI -> {self.path}"]
        if plan.how:
            out.append(f"centre: {plan.how}" + ("" if plan.orientation else "; positions only (fewer than six "
                                                                              "joints: orientation as attained)"))
        p = self.prediction
        if p is not None:
            a = p["assumptions"]
            out.append(f"predicted before any measurement ({a['n_cycles']} cycles, repeatability "
                       f"{a['repeatability_m'] * 1e3:.4g} mm per axis):")
            out.append(f"{'position':>8} {'AP_p mean (mm)':>15} {'AP_p 95 % (mm)':>15} {'RP_l (mm)':>10}")
            for k, f in p["positions"].items():
                out.append(f"{k:>8} {f['AP_p'] * 1e3:>15.4f} {f['AP_p_95'] * 1e3:>15.4f} {f['RP_l'] * 1e3:>10.4f}")
            d = p["distance"]
            if d is not None:
                out.append(f"distance P{d['pair'][0]}-P{d['pair'][1]}: |AD_p| mean {d['AD_p'] * 1e3:.4f} mm, 95 % "
                           f"{d['AD_p_95'] * 1e3:.4f} mm; RD_p {d['RD_p'] * 1e3:.4f} mm")
            out.append(f"predicted figures (SI: m, rad) -> {self.prediction_path}")
        return out


def write_plan(path, plan: IsoPlan, reading_columns: tuple[str, ...], *, force: bool, inputs) -> Path:
    """CMD.csv: ``position, x, y, z, qx, qy, qz, qw`` and the readings (exact float text)."""
    from iwr_calib.files import atomic_write_text
    from iwr_calib.measure.csv_table import column_cells, write_rows
    from iwr_calib.model import se3

    T = plan.poses
    values = np.column_stack([T[:, :3, 3], se3.matrix_to_quat(T[:, :3, :3]), plan.readings])
    cells = [column_cells(np.arange(1, len(T) + 1))] + [column_cells(values[:, j]) for j in range(values.shape[1])]
    columns = list(POSE_COLUMNS) + list(reading_columns)
    return atomic_write_text(path, write_rows(columns, cells, plain=True), force=force, inputs=inputs)


def _check_reached(fam, rob, cal, plan: IsoPlan) -> None:
    """The family's forward kinematics of the readings gives the planned poses back (else DataError)."""
    from iwr_calib.family.protocol import Commands, DesiredPoses
    from iwr_calib.jobs.compensate import round_trip_check

    T = plan.poses
    desired = DesiredPoses(T=T if plan.orientation else None, p=T[:, :3, 3], source="iso9283 --plan")
    got = round_trip_check(fam, rob, cal, desired, Commands(readings=plan.readings, reachable=np.ones(len(T), bool),
                                                            reasons=[None] * len(T)), tol=TOL)
    bad = np.flatnonzero(~got.reachable)
    if bad.size:
        i = int(bad[0])
        raise DataError(f"iso9283 --plan: the readings of P{i + 1} do not reach it: {got.reasons[i]}")


def plan_prediction(fam, rob, cal, plan: IsoPlan, sigma: float, sigma_rot: float | None = None,
                    n_cycles: int | None = None) -> dict:
    """The predicted figures of ``plan`` (module docstring): ``{"positions", "distance", "assumptions", "notes",
    "orientation"}`` (SI)."""
    from iwr_calib.metrology import iso9283 as ISO
    from iwr_calib.metrology.iso_prediction import MODEL, QUANTILE_SAMPLES, predict_figures

    n = ISO.ISO_CYCLES if n_cycles is None else int(n_cycles)
    S = np.asarray(fam.prediction_joint_covariance(rob, cal, plan.readings), dtype=float)
    notes: list[str] = []
    W = None
    if sigma_rot is not None:
        rot = fam.prediction_covariances(rob, cal, plan.readings).get("tool_rotation")
        if rot is None:
            notes.append("the calibration measured positions only: the orientation accuracy (AP_a, AP_b, AP_c) is not "
                         "predicted; RP_a, RP_b, RP_c come from SIGMA_ROT alone")
        else:
            W = {k + 1: np.asarray(rot[k], dtype=float) for k in range(len(plan.poses))}
    commanded = {k + 1: plan.poses[k, :3, 3] for k in range(len(plan.poses))}
    fig = predict_figures(commanded, S, sigma, repeatability_rot=sigma_rot, rotation_covariances=W, n_cycles=n)
    assumptions = {"model": MODEL, "repeatability_m": sigma, "repeatability_rad": sigma_rot, "n_cycles": n,
                   "sigma_means": SIGMA_MEANS,
                   "AP_p": f"mean of |N(0, C_k)|, C_k = S_kk + sigma^2/n I, by a 1-D quadrature (exact); AP_p_95 its "
                           f"95 % quantile by a seeded Monte Carlo of {QUANTILE_SAMPLES} draws",
                   "signed_figures": "AP_x.., AD_p, AD_x.., AP_a..: the expected magnitude (their expected signed "
                                     "value is 0); <key>_95 the 95 % quantile of the magnitude",
                   "RP_l": "sigma sqrt(1 - 1/n) (2 sqrt(2/pi) + 3 sqrt(3 - 8/pi)): the population value of "
                           "mean(l) + 3 std(l) (the sample figure over n cycles is slightly smaller on average)",
                   "distance": "first order along the pair's direction, with the cross-covariance of the two "
                               "positions from the same parameter covariance; RD_p = 3 sqrt(2) sigma",
                   "covariance": "the calibration's parameter covariance carried to the predicted positions "
                                 "(linear in the parameters' errors: exact to first order, as the covariance itself)"}
    if not plan.orientation:
        notes.append("the robot cannot hold one orientation (fewer than six joints): the plan commands positions")
    return {"positions": fig["positions"], "distance": fig["distance"], "assumptions": assumptions,
            "orientation": sigma_rot is not None, "notes": notes}


def iso9283_plan_file(out: str, *, calibration: str | None = None, robot: str | None = None, tip: str | None = None,
                      side: float | None = None, repeatability=None, force: bool = False, family=None) -> IsoPlanRun:
    """CMD.csv with the five ISO 9283 test positions (in M) of the calibrated (or nominal) robot and their
    readings, and with ``repeatability`` (``"SIGMA[,SIGMA_ROT]"``, m and rad, or a tuple) the predicted
    figures in ``<CMD stem>.json``; ``side`` (m) default the largest cube that fits."""
    from iwr_calib.family.protocol import supports
    from iwr_calib.files import atomic_write_text, check_output_path, file_sha256
    from iwr_calib.jobs.common import family_of, input_files, load_calibration
    from iwr_calib.messages import warn
    from iwr_calib.metrology import iso9283 as ISO
    from iwr_calib.metrology.iso_files import PREDICTION_FORMAT, prediction_path

    fam = family_of(family, robot, calibration)
    if not supports(fam, "iso_positions"):
        raise ConfigError(f"iso9283 --plan: the {fam.name} family has no ISO 9283 test plan (no iso_positions)")
    rep = parse_repeatability(repeatability)
    if rep is not None and calibration is None:
        raise UserError("--repeatability: needs --calibration CAL.json (the predicted accuracy comes from its "
                        "parameter covariance; the nominal robot has none)")
    if side is not None and not (np.isfinite(side) and side > 0):
        raise UserError(f"--side {side!r}: the cube's side must be a positive length in m")
    cal = load_calibration(fam, calibration)
    rob = fam.robot_for(robot, tip, cal)
    inputs = input_files(fam, rob, calibration)
    check_output_path(out, inputs=inputs, force=force)
    pred_path = None
    if rep is not None:
        pred_path = prediction_path(out)
        if pred_path.resolve() == Path(out).resolve():
            raise UserError(f"--out {out}: the predicted figures go to <stem>.json beside it; give CMD.csv a .csv name")
        check_output_path(pred_path, inputs=inputs, force=force)
    names = tuple(fam.reading_names(rob))
    clash = sorted(set(names) & set(POSE_COLUMNS))
    if clash:
        raise ConfigError(f"iso9283 --plan: reading columns {clash} of {rob.name} clash with the plan's pose columns")
    plan = fam.iso_positions(rob, cal, side)
    _check_reached(fam, rob, cal, plan)
    if not np.all(plan.corners_reachable):
        warn(f"iso9283 --plan: {int(np.count_nonzero(~plan.corners_reachable))} of the cube's 8 corners (side "
             f"{plan.side:g} m) cannot be reached with the test orientation; ISO 9283 places the whole cube in the "
             "workspace")
    path = Path(write_plan(out, plan, names, force=force, inputs=inputs))
    run = IsoPlanRun(plan=plan, path=path, robot=str(getattr(rob, "name", fam.name)), reading_names=names)
    if rep is not None:
        assert pred_path is not None and calibration is not None   # set together with rep
        pred = plan_prediction(fam, rob, cal, plan, rep[0], rep[1])
        doc = {"format": PREDICTION_FORMAT, "predicted": True,
               "standard": "ISO 9283 pose and distance characteristics, predicted before any measurement",
               "units": {"length": "m", "angle": "rad"}, "family": fam.name, "robot": run.robot,
               "plan": {"path": str(path), "sha256": file_sha256(path)},
               "calibration": {"path": str(calibration), "sha256": file_sha256(calibration)},
               "orientation": pred["orientation"],
               "orientation_convention": ISO.ORIENTATION_CONVENTION if pred["orientation"] else None,
               "assumptions": pred["assumptions"], "positions": pred["positions"], "distance": pred["distance"],
               "notes": pred["notes"]}
        run.prediction_path = Path(atomic_write_text(pred_path, json.dumps(doc, indent=2) + "\n", force=force,
                                                     inputs=inputs + [path]))
        run.prediction = doc
    return run
