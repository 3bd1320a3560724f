"""Held-out accuracy of serial robots: per-pose errors, rms/max statistics, before/after tables.

Errors of a model on measured (or true) target poses in M: position error norms (m) and, for
targets measured as frames, rotation angles (rad).  "Before" is the nominal model with its base
registered to the data in closed form, so it measures the robot, not where the tracker stood.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from iwr_calib.calibrate.loads import has_loads
from iwr_calib.errors import UserError
from iwr_calib.model import se3
from iwr_calib.serial.calibration import SerialCalibration, register_serial_base
from iwr_calib.serial.robot import SerialRobot

STATS_KEYS = ("pos_rms_m", "pos_max_m", "rot_rms_rad", "rot_max_rad")


def serial_pose_errors(robot: SerialRobot, model: pin.Model, q, T_ref: np.ndarray | None = None,
                       p_ref: np.ndarray | None = None) -> dict:
    """Per-pose errors of ``model``: ``position (N,)`` m, ``rotation (N,)`` rad (nan without poses)."""
    T = robot.tool_poses(q, model=model)
    if T_ref is not None:
        T_ref = np.asarray(T_ref, dtype=float)
        p_ref = T_ref[:, :3, 3]
    dp = T[:, :3, 3] - np.asarray(p_ref, dtype=float)
    rot = se3.rotation_error(T[:, :3, :3], T_ref[:, :3, :3]) if T_ref is not None else np.full(len(T), np.nan)
    return {"position": np.linalg.norm(dp, axis=1), "rotation": rot, "position_vectors": dp, "predicted": T}


def summarize_serial(err: dict) -> dict:
    """rms/max statistics (keys of :data:`STATS_KEYS`, ``None`` when not measured)."""
    from iwr_calib.calibrate.validate import finite_max as mx
    from iwr_calib.calibrate.validate import finite_rms as rms

    return {"pos_rms_m": rms(err["position"]), "pos_max_m": mx(err["position"]), "rot_rms_rad": rms(err["rotation"]),
            "rot_max_rad": mx(err["rotation"]), "n_poses": len(err["position"])}


def validate_serial(robot: SerialRobot, q, T_meas: np.ndarray | None = None, p_meas: np.ndarray | None = None, *,
                    calibration: SerialCalibration | None = None, register: bool = True) -> dict:
    """``{"before": stats, "after": stats}`` on held-out data (after is None without a calibration).

    "Before" is the nominal model with its base registered to these data in closed form (unless
    ``register=False``), so it measures the robot, not where the tracker stood.  ``T_meas`` /
    ``p_meas`` may also be true poses (simulation) to measure the model error itself.  Rotation
    statistics are ``None`` when not measured, and "after" ones also for a position-only
    calibration (its tool orientation is arbitrary).
    """
    q = robot.check_q(q)
    if (T_meas is None) == (p_meas is None):
        raise UserError("give measured tool poses T_meas (N, 4, 4) or positions p_meas (N, 3), not both")
    p = np.asarray(T_meas)[:, :3, 3] if T_meas is not None else np.asarray(p_meas)
    B = register_serial_base(robot, q, p) if register else np.eye(4)
    before = robot.perturbed_model(robot.zero(), B)
    out: dict = {"before": summarize_serial(serial_pose_errors(robot, before, q, T_meas, p_meas)), "after": None}
    if calibration is not None:
        out["after"] = summarize_serial(serial_pose_errors(robot, calibration.model, q, T_meas, p_meas))
        if calibration.position_only:           # the tool orientation was neither measured nor fitted
            out["after"]["rot_rms_rad"] = out["after"]["rot_max_rad"] = None
    return out




def target_errors(robot: SerialRobot, model: pin.Model, q, p_targets: np.ndarray,
                  R_targets: np.ndarray | None = None) -> dict:
    """Errors of every seen target: ``position``/``rotation`` ``(N, K)`` (nan where unseen or unmeasured)."""
    T = robot.target_poses(q, model=model)
    p = np.asarray(p_targets, dtype=float)
    pos = np.linalg.norm(T[..., :3, 3] - p, axis=2)          # nan where unseen
    rot = np.full(pos.shape, np.nan)
    if R_targets is not None:
        R = np.asarray(R_targets, dtype=float)
        ok = np.all(np.isfinite(R), axis=(2, 3))
        if ok.any():
            rot[ok] = se3.rotation_error(T[..., :3, :3][ok], R[ok])
    return {"position": pos, "rotation": rot, "predicted": T}


def summarize_targets(err: dict, names: list[str] | None = None) -> dict:
    """Pooled rms/max over every seen target (keys of :data:`STATS_KEYS`), and per target."""
    from iwr_calib.calibrate.validate import finite_max as mx
    from iwr_calib.calibrate.validate import finite_rms as rms

    pos, rot = err["position"], err["rotation"]
    out: dict = {"pos_rms_m": rms(pos.ravel()), "pos_max_m": mx(pos.ravel()), "rot_rms_rad": rms(rot.ravel()),
           "rot_max_rad": mx(rot.ravel()), "n_poses": len(pos),
           "n_observations": int(np.count_nonzero(np.isfinite(pos)))}
    if pos.shape[1] > 1:        # keyed like calibrate.validate.summarize_targets (present.tables.format_targets)
        names = names or [f"target{k + 1}" for k in range(pos.shape[1])]
        out["targets"] = {nm: {"pos_rms_m": rms(pos[:, k]), "pos_max_m": mx(pos[:, k]), "rot_rms_rad": rms(rot[:, k]),
                               "n_seen": int(np.count_nonzero(np.isfinite(pos[:, k])))} for k, nm in enumerate(names)}
    return out


def target_before_after(robot: SerialRobot, q, p_targets: np.ndarray, R_targets: np.ndarray | None = None, *,
                        calibration=None, register: bool = True, names: list[str] | None = None) -> tuple[dict, dict]:
    """Before/after statistics and the per-pose errors behind them: ``(stats, errors)``.

    ``stats`` is ``{"before", "after"}`` of :func:`summarize_targets` (``after`` None without a
    ``calibration``: a :class:`SerialCalibration` or a loaded CAL.json, anything with ``model``
    and ``position_only``); ``errors`` is ``{"before", "after", "base"}`` of :func:`target_errors`
    dicts (m, rad, in M) and the registered base ``T_M_W`` of the nominal model.
    """
    q = robot.check_q(q)
    B = register_serial_base(robot, q, p_targets) if register else np.eye(4)
    eb = target_errors(robot, robot.perturbed_model(robot.zero(), B), q, p_targets, R_targets)
    stats: dict = {"before": summarize_targets(eb, names), "after": None}
    errors: dict = {"before": eb, "after": None, "base": B}
    if calibration is not None:
        errors["after"] = ea = target_errors(robot, calibration.model, q, p_targets, R_targets)
        stats["after"] = summarize_targets(ea, names)
        if calibration.position_only:           # the tool orientation was neither measured nor fitted
            stats["after"]["rot_rms_rad"] = stats["after"]["rot_max_rad"] = None
    return stats, errors


def validate_targets(robot: SerialRobot, q, p_targets: np.ndarray, R_targets: np.ndarray | None = None, *,
                     calibration: SerialCalibration | None = None, register: bool = True) -> dict:
    """:func:`validate_serial` for several targets (NaN where unseen): ``{"before", "after"}``."""
    return target_before_after(robot, q, p_targets, R_targets, calibration=calibration, register=register)[0]


def before_after(rob: SerialRobot, cal, data, data_path) -> dict:
    """``{"before", "after", "unclosed_rows"}`` of a serial robot on a measurement file's ``data``
    (:func:`target_before_after`; a serial chain always evaluates, so no row is unclosed).  Under load
    (``data.wrench``) the joints yield (nominal stiffness before, the calibrated one after); rows of
    several stations are carried into M (the calibration's frames after, closed-form frames before)."""
    from iwr_calib.calibrate.stations import has_stations
    from iwr_calib.errors import ConfigError

    td = data.targets
    if cal is None and len(td.targets) != rob.n_targets:
        from iwr_calib.serial.workflow import robot_with_targets

        rob = robot_with_targets(rob.source or rob.name, rob.tool_frame, data)
    if len(td.targets) != rob.n_targets:
        raise ConfigError(f"{data_path}: {len(td.targets)} target(s) in the file, the robot/calibration has "
                          f"{rob.n_targets}")
    R = td.rotation if np.isfinite(td.rotation).any() else None
    if not (has_loads(data.wrench) or has_stations(data)):
        stats, _ = target_before_after(rob, data.q, td.position, R, calibration=cal)
        return dict(stats, unclosed_rows={"before": [], "after": [] if cal is not None else None})
    return dict(_loaded_or_stations(rob, cal, data, R), unclosed_rows={"before": [], "after": [] if cal else None})


def _loaded_or_stations(rob: SerialRobot, cal, data, R) -> dict:
    """Before/after statistics of data under load and/or from several stations (see :func:`before_after`)."""
    from iwr_calib.calibrate.stations import closed_form_frames, express_in_m, has_stations, station_names
    from iwr_calib.serial.loads import loaded_joint_readings

    td = data.targets

    def readings(model, s):
        return loaded_joint_readings(rob, model, data.q, data.wrench, s) if has_loads(data.wrench) else data.q

    def in_m(frames):
        d = express_in_m(data, frames) if frames is not None else data
        return d.targets.position, (d.targets.rotation if R is not None else None)

    frames0 = frames1 = None
    ref_rows = np.ones(data.n, dtype=bool)
    if has_stations(data):
        labels = np.array([str(x) for x in data.station], dtype=object)
        ref_rows = labels == station_names(labels)[0]
    B = register_serial_base(rob, data.q[ref_rows], td.position[ref_rows])
    nominal = rob.perturbed_model(rob.zero(), B)
    q0 = readings(nominal, None)
    if has_stations(data):
        frames0 = closed_form_frames(data, rob.target_poses(q0, model=nominal)[..., :3, 3])
    p, Rm = in_m(frames0)
    out: dict = {"before": summarize_targets(target_errors(rob, nominal, q0, p, Rm)), "after": None}
    if cal is not None:
        q1 = readings(cal.model, cal.stiffness)
        if has_stations(data):
            frames1 = closed_form_frames(data, rob.target_poses(q1, model=cal.model)[..., :3, 3],
                                         known=cal.station_frames)
        p, Rm = in_m(frames1)
        out["after"] = summarize_targets(target_errors(rob, cal.model, q1, p, Rm))
        if cal.position_only:
            out["after"]["rot_rms_rad"] = out["after"]["rot_max_rad"] = None
    return out

def analyse(rob: SerialRobot, data, *, model, objective, noise):
    """``(Identifiability, "forward", [], robot)`` of the problem ``calibrate`` solves on ``data``
    (:func:`~iwr_calib.serial.calibration.serial_problem`: under load, ``fx..mz``, with the joints'
    compliances; with several stations, their frames)."""
    from iwr_calib.serial.calibration import serial_problem
    from iwr_calib.serial.objective import analyse_serial
    from iwr_calib.serial.workflow import robot_with_targets

    td = data.targets
    rob = robot_with_targets(rob.source or rob.name, rob.tool_frame, data)
    fixed = [i for k, t in enumerate(td.targets) if t.known for i in np.arange(rob.n_parameters)[rob.s_targets[k]]]
    R = td.rotation if np.isfinite(td.rotation).any() else None
    sp = serial_problem(rob, data.q, noise=noise, model=model or "full", p_targets=td.position, R_targets=R,
                        fixed=fixed, wrench=data.wrench, station=data.station)
    J = sp.problem.jacobian(np.zeros(len(sp.problem.parameters)))[:, sp.active]
    ident = analyse_serial(J, tuple(sp.problem.parameters[i] for i in sp.active))
    return ident, "forward", [], rob
