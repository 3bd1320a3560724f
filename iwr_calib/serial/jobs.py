"""The command-line jobs of serial robots: file in, result (and files) out.

Selected by :func:`iwr_calib.serial.load.robot_family` from ``--robot`` / the calibration file,
called from the hybrid jobs (:mod:`iwr_calib.calibrate.pipeline`, :mod:`iwr_calib.deploy.predict`,
:mod:`iwr_calib.deploy.export`) so that the command line stays one call per command:

* :func:`calibrate_file` (CSV -> CAL.json), :func:`validate_file` (before/after),
  :func:`predict_file` (targets and tip pose), :func:`identifiability_file`,
  :func:`export_file` (calibrated URDF, :mod:`iwr_calib.serial.export`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise
from iwr_calib.errors import ConfigError, DataError, UserError
from iwr_calib.serial.csvdata import SerialData, read_serial_csv, target_columns
from iwr_calib.serial.load import load_serial

if TYPE_CHECKING:
    from iwr_calib.serial.calibration import SerialCalibration
    from iwr_calib.serial.robot import SerialRobot

#: A fitted joint error beyond these (m, rad) is a diverged fit, not a manufacturing error.
MAX_ERROR = {"m": 0.1, "rad": 0.5}


def _about(path, err: UserError) -> UserError:
    msg = str(err).strip()
    return err if str(path) in msg else type(err)(f"{path}: {msg}")


def robot_for(robot: str | None, tip: str | None, cal=None, n_targets: int = 1):
    """The serial robot of ``--robot``/``--tip``, or the calibration's (explicit ones must match it)."""
    if cal is not None:
        src = cal.data["urdf"]["source"]
        if robot is not None and robot not in (src, cal.robot.name) and \
                str(Path(robot).resolve()) != src and f"example-robot-data:{robot}" != src:
            raise ConfigError(f"{cal.path}: the calibration was made for robot {src!r}, not {robot!r} (--robot); "
                              "leave out --robot to use the calibration's own")
        if tip is not None and tip != cal.robot.tool_frame:
            raise ConfigError(f"{cal.path}: the calibration's tip frame is {cal.robot.tool_frame!r}, not {tip!r} "
                              "(--tip)")
        return cal.robot
    if robot is None:
        raise ConfigError("--robot: give an example-robot-data name or a URDF path")
    return load_serial(robot, tip, n_targets=n_targets)


def load_calibration(path: str | Path | None):
    """A serial CAL.json (:class:`~iwr_calib.serial.calfile.LoadedSerialCalibration`) or None."""
    if path is None:
        return None
    if not str(path).strip():
        raise ConfigError("--calibration: empty path")
    from iwr_calib.serial.calfile import load_serial_calibration

    return load_serial_calibration(path)


def _inputs(robot, *paths) -> list:
    out = [p for p in paths if p]
    if robot.source and not robot.source.startswith("example-robot-data:"):
        out.append(robot.source)
    return out


def _data(path, robot, units, need_targets=True) -> SerialData:
    data = read_serial_csv(path, robot, units, need_targets=need_targets)
    if need_targets and data.n_targets != robot.n_targets:
        raise ConfigError(f"{path}: {data.n_targets} target(s) in the file, the robot/calibration has "
                          f"{robot.n_targets}")
    return data


def _with_targets(robot_arg, tip, data: SerialData, targets: str | None):
    """The robot for the data's targets: ``(robot, fixed indices, target prior std, known by column)``.

    ``targets``: a target YAML (:mod:`iwr_calib.measure.targets`) giving nominal placements in the
    tip frame, ``known`` (held at nominal) and ``std`` (prior: position m, rotation rad).
    """
    P = np.repeat(np.eye(4)[None], data.n_targets, axis=0)
    spec = {}
    if targets is not None:
        from iwr_calib.measure.targets import load_targets

        for t in load_targets(targets):
            if t.index not in data.target_numbers:
                raise ConfigError(f"{targets}: target {t.name} has no columns x{t.index},y{t.index},z{t.index} in "
                                  f"{data.path}")
            k = data.target_numbers.index(t.index)
            if t.kind != data.kinds[k]:
                raise ConfigError(f"{targets}: target {t.name} is a {t.kind}, but {data.path} measures it as a "
                                  f"{data.kinds[k]}")
            P[k] = t.placement
            spec[k] = t
    rob = load_serial(robot_arg, tip, n_targets=data.n_targets, target_placements=P)
    fixed, std = [], np.full(rob.n_parameters, np.inf)
    for k, t in spec.items():
        sl = np.arange(rob.n_parameters)[rob.s_targets[k]]
        if t.known:
            fixed += list(sl)
        elif t.std is not None:
            std[sl[:3]], std[sl[3:]] = t.std
    known = {data.target_numbers[k]: (t.known, None if t.std is None else list(t.std)) for k, t in spec.items()}
    return rob, np.array(fixed, dtype=int), std, known


# ----------------------------------------------------------------------------- calibrate
@dataclass
class SerialRun:
    """What :func:`calibrate_file` did."""

    calibration: SerialCalibration
    data: SerialData
    robot: SerialRobot
    path: Path
    prior: dict | None

    def lines(self) -> list[str]:
        cal, fit = self.calibration, self.calibration.fit
        ident = cal.identifiability
        out = [f"calibrated serial robot '{self.robot.name}' (tip {self.robot.tool_frame}) with model "
               f"{cal.model_name} ({'MAP' if cal.prior_std is not None else 'lm'}): {len(cal.identified)} of "
               f"{ident.n_parameters} parameters identifiable, {fit['n_used']}/{fit['n_poses']} poses used"]
        out.append(f"  position residuals: rms {fit['pos_rms_m'] * 1e3:.4f} mm, max {fit['pos_max_m'] * 1e3:.4f} mm")
        if "rot_rms_rad" in fit:
            out.append(f"  rotation residuals: rms {np.rad2deg(fit['rot_rms_rad']):.5f} deg")
        if self.prior is not None:
            cv = self.prior.get("cross_validation")
            sc = self.prior["scales"]
            txt = "  prior: none" if all(v is None for v in sc.values()) else \
                "  prior: " + ", ".join(f"{g} {'none' if v is None else f'{v:g}'}" for g, v in sc.items()) + \
                " x default std"
            if cv:
                txt += f" (chosen by {cv['folds']}-fold cross-validation, held-out rms {cv['rms_m_chosen'] * 1e3:.4f} mm)"
            out.append(txt)
        for o in cal.outliers:
            out.append(f"  outlier: data row {int(self.data.rows[o['index']])} (score {o['score']:.1f} robust "
                       "sigmas) excluded")
        if ident.dropped:
            out.append(f"  {len(ident.dropped)} unidentifiable direction(s) held at nominal (listed under "
                       f"'unidentifiable' in {self.path.name})")
        out.append(f"wrote {self.path}")
        return out


def parse_prior(text: str | None):
    """``--prior``: ``cv`` (the default: per-group scales by cross-validation), ``none`` or a scale (> 0)."""
    if text == "none":
        return None
    if text is None or text == "cv":
        return "cv"
    try:
        s = float(text)
    except ValueError:
        s = float("nan")
    if not (np.isfinite(s) and s > 0):
        raise UserError(f"--prior {text!r}: give none, cv or a positive scale of the default prior std")
    return s


def calibrate_file(data_path: str, out: str, *, robot: str | None, tip: str | None = None, units: str = "si",
                   model: str = "full", method: str = "lm", noise: Noise = LASER_TRACKER, loss: str = "linear",
                   keep_outliers: bool = False, prior: str | None = None, seed: int = 0, force: bool = False,
                   provenance: dict | None = None, targets: str | None = None) -> SerialRun:
    """Calibrate a serial robot from a measurement CSV and write CAL.json."""
    from iwr_calib.files import check_output_path, file_sha256
    from iwr_calib.serial.calfile import save_serial_calibration, serial_calibration_dict
    from iwr_calib.serial.calibration import SERIAL_MODELS, calibrate_serial
    from iwr_calib.serial.priors import choose_prior

    if model not in SERIAL_MODELS:
        raise ConfigError(f"--model {model}: serial robots have the error models {', '.join(SERIAL_MODELS)}")
    if method != "lm":
        raise ConfigError(f"--method {method}: serial robots are calibrated with lm (least squares / MAP)")
    if loss != "linear":
        raise ConfigError(f"--loss {loss}: serial robots use the linear loss (outliers are rejected explicitly)")
    scale = parse_prior(prior)
    probe = robot_for(robot, tip)
    head = read_serial_csv(data_path, probe, units)
    rob, fixed, target_std, known = _with_targets(robot, tip, head, targets)
    inputs = _inputs(rob, data_path, targets)
    path = check_output_path(out, inputs=inputs, force=force)
    data = head
    kw = dict(noise=noise, model=model, reject_outliers=not keep_outliers, fixed=fixed)
    try:
        prior_std, prior_info = choose_prior(rob, data.q, data.p, data.R, prior=scale, extra_std=target_std,
                                             seed=seed, **kw)
        cal = calibrate_serial(rob, data.q, p_targets=data.p, R_targets=data.R, prior_std=prior_std, **kw)
    except UserError as err:
        raise _about(data_path, err) from None
    roots = {nm for nm, j in zip(rob.joint_names, rob.joint_ids) if rob.model.parents[j] == 0}
    for i in cal.identified:
        p = cal.parameters[i]
        lim = MAX_ERROR.get(p.unit)
        if p.kind == "placement" and p.element in roots:
            continue                  # a root joint's placement carries the base (where the tracker stood)
        if p.element in rob.joint_names and lim is not None and not abs(cal.theta[i]) <= lim:
            raise DataError(f"{data_path}: the fit diverged: {p.name} moved {cal.theta[i]:.4g} {p.unit} from "
                            "nominal; check the data for gross errors, the units (--units), the joint columns and "
                            "the robot (--robot/--tip)")
    d = serial_calibration_dict(cal, kinds=data.kinds, numbers=data.target_numbers, data_rows=data.rows,
                                prior=prior_info, known=known,
                                extra_provenance=dict(provenance or {}, seed=seed, data=str(data_path),
                                                      source=str(data_path), sha256=file_sha256(data_path),
                                                      units=units))
    saved = save_serial_calibration(d, path, force=force, inputs=inputs)
    return SerialRun(calibration=cal, data=data, robot=rob, path=Path(saved), prior=prior_info)


# ----------------------------------------------------------------------------- validate
def validate_file(data_path: str, calibration: str | None = None, *, robot: str | None = None,
                  tip: str | None = None, units: str = "si") -> dict:
    """Before/after accuracy of a serial robot on measured data (SI statistics, pooled over targets)."""
    from iwr_calib.serial.calibration import register_serial_base
    from iwr_calib.serial.validation import summarize_targets, target_errors

    cal = load_calibration(calibration)
    probe = robot_for(robot, tip, cal)
    data = read_serial_csv(data_path, probe, units)
    if cal is not None or data.n_targets == probe.n_targets:
        rob = probe
    else:
        assert robot is not None   # robot_for refuses a missing --robot without a calibration
        rob = load_serial(robot, tip, n_targets=data.n_targets)
    data = _data(data_path, rob, units)
    try:
        B = register_serial_base(rob, data.q, data.p)
    except UserError as err:
        raise _about(data_path, err) from None
    before = summarize_targets(target_errors(rob, rob.perturbed_model(rob.zero(), B), data.q, data.p, data.R))
    after = None
    if cal is not None:
        after = summarize_targets(target_errors(rob, cal.model, data.q, data.p, data.R))
        if cal.position_only:
            after["rot_rms_rad"] = after["rot_max_rad"] = None
    return {"before": before, "after": after, "unclosed_rows": {"before": [], "after": [] if cal else None},
            "n_poses": data.n, "robot": rob.name, "family": "serial"}


# ----------------------------------------------------------------------------- predict
@dataclass
class SerialPrediction:
    """Result of :func:`predict_file`: target poses ``(N, K, 4, 4)`` and tip poses ``(N, 4, 4)``."""

    T_targets: np.ndarray
    T_tip: np.ndarray
    rows: np.ndarray
    path: Path

    @property
    def n(self) -> int:
        return len(self.rows)

    n_failed = 0


TIP_COLUMNS = ["tip_x", "tip_y", "tip_z", "tip_qx", "tip_qy", "tip_qz", "tip_qw"]


def predict_file(input_path: str, out: str, *, calibration: str | None = None, robot: str | None = None,
                 tip: str | None = None, units: str = "si", force: bool = False) -> SerialPrediction:
    """Predict target and tip poses (in M) of the readings in ``input_path``.

    Output columns (SI, a contract): the joint readings, the targets (``xk,yk,zk`` and for frame
    targets ``qxk..qwk``; the nominal robot has one frame target, the tip), then the tip pose
    ``tip_x..tip_qw``, then the input's extra columns.
    """
    from iwr_calib.measure.csv_table import write_table
    from iwr_calib.files import check_output_path
    from iwr_calib.model import se3

    cal = load_calibration(calibration)
    rob = robot_for(robot, tip, cal)
    inputs = _inputs(rob, input_path, calibration)
    check_output_path(out, inputs=inputs, force=force)
    data = read_serial_csv(input_path, rob, units, need_targets=False)
    model = cal.model if cal is not None else rob.perturbed_model(rob.zero())
    kinds = cal.target_kinds if cal is not None else ["frame"]
    numbers = cal.target_numbers if cal is not None else [1]
    T = rob.target_poses(data.q, model=model, tip=True)
    cols, vals = list(rob.joint_names), [data.q]
    for t, kind in enumerate(kinds):
        vals.append(T[:, t, :3, 3])
        if kind == "frame":
            vals.append(se3.matrix_to_quat(T[:, t, :3, :3]))
    cols += target_columns(numbers, kinds) + TIP_COLUMNS
    vals += [T[:, -1, :3, 3], se3.matrix_to_quat(T[:, -1, :3, :3])]
    extra = {k: v for k, v in data.extra.items() if k not in cols}
    path = write_table(out, cols, np.concatenate(vals, axis=1), extra, force=force, inputs=inputs)
    return SerialPrediction(T_targets=T[:, :-1], T_tip=T[:, -1], rows=data.rows, path=Path(path))


# ----------------------------------------------------------------------------- identifiability
def identifiability_file(data_path: str, *, robot: str | None, tip: str | None = None, units: str = "si",
                         model: str = "full", noise: Noise = LASER_TRACKER, targets: str | None = None):
    """Identifiability of a serial robot's error model on measured data: ``(Identifiability, dict)``."""
    from iwr_calib.serial.calibration import SERIAL_MODELS, model_parameters, register_serial_base
    from iwr_calib.serial.objective import SerialObjective, analyse_serial

    if model not in SERIAL_MODELS:
        raise ConfigError(f"--model {model}: serial robots have the error models {', '.join(SERIAL_MODELS)}")
    probe = robot_for(robot, tip)
    data = read_serial_csv(data_path, probe, units)
    rob, fixed, _, _ = _with_targets(robot, tip, data, targets)
    try:
        B = register_serial_base(rob, data.q, data.p)
        obj = SerialObjective(rob, data.q, noise=noise, base=B, p_targets=data.p, R_targets=data.R)
    except UserError as err:
        raise _about(data_path, err) from None
    active = np.setdiff1d(model_parameters(rob, model), fixed)
    ident = analyse_serial(obj.jacobian(rob.zero())[:, active], tuple(rob.parameters[i] for i in active))
    d = ident.to_dict()
    d.update({"model": model, "objective": "forward", "n_poses": data.n, "robot": rob.name,
              "tip": rob.tool_frame, "joints_never_moved": [j for k, j in enumerate(rob.joint_names)
                                                            if np.ptp(data.q[:, k]) == 0],
              "unclosed_rows": []})
    return ident, d


# ----------------------------------------------------------------------------- export
def export_file(calibration: str | Path, out_dir: str | Path, *, name: str | None = None, force: bool = False) -> list[Path]:
    """Write ``<out_dir>/<name>.urdf``: the calibrated serial robot for plain Pinocchio."""
    from iwr_calib.serial.export import export_serial

    cal = load_calibration(calibration)
    return export_serial(cal, out_dir, name=name, force=force)
