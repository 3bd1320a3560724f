"""Calibration of a serial robot: registration, identifiability, (MAP) least squares, outliers.

Pipeline (:func:`calibrate_serial`): closed-form base registration (:func:`registration.kabsch`
of the nominal target positions onto the measured ones), identifiability at the registered
nominal on the parameters of the error model (``full``: every placement and offset;
``offsets``: base, joint offsets and targets), least squares on the identifiable parameters, the outlier search and the linearised standard
deviations by the engine every family shares (:func:`iwr_calib.calibrate.engine.fit_problem`).

Priors (MAP, :mod:`iwr_calib.serial.priors`): optional Gaussian priors ``theta_i ~ N(0, s_i^2)``
add the rows ``theta_i / s_i`` to the weighted residuals; every parameter with a prior is then
determined and fitted (the identifiability analysis runs on the Jacobian with the prior rows),
only prior-free directions (base, targets) can still be held at nominal.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from iwr_calib.calibrate.engine import fit_problem
from iwr_calib.calibrate.identifiability import Identifiability
from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise
from iwr_calib.calibrate.parameters import Parameter
from iwr_calib.calibrate.registration import kabsch
from iwr_calib.errors import ConfigError, DataError
from iwr_calib.calibrate.identify_forward import stations_record
from iwr_calib.calibrate.target_objective import TargetProblem
from iwr_calib.calibrate.uncertainty import covariance_record
from iwr_calib.serial.objective import SerialObjective, SerialPoseModel, analyse_serial
from iwr_calib.serial.robot import BASE, SerialRobot

#: Error models of serial robots (``--model``).
SERIAL_MODELS = ("full", "offsets")


def model_parameters(robot: SerialRobot, model: str = "full") -> np.ndarray:
    """Indices of ``robot.parameters`` the error model may fit (``full`` or ``offsets``)."""
    if model == "full":
        return np.arange(robot.n_parameters)
    if model == "offsets":
        keep = [i for i, p in enumerate(robot.parameters)
                if p.element == BASE or p.kind == "offset" or p.element not in robot.joint_names]
        return np.array(keep)
    raise ConfigError(f"serial robots have the error models {', '.join(SERIAL_MODELS)}, not {model!r}")


@dataclass(eq=False)
class SerialCalibration:
    """Result of :func:`calibrate_serial`; ``identifiability`` is over ``robot.parameters[active]``."""

    robot: SerialRobot
    parameters: tuple
    theta: np.ndarray
    std: np.ndarray                     # nan for parameters held at nominal
    identifiability: Identifiability
    base_registered: np.ndarray         # T_M_W from the closed-form registration (the nominal base)
    noise: Noise
    position_only: bool
    fit: dict
    outliers: list = field(default_factory=list)
    model_name: str = "full"
    active: np.ndarray | None = None    # indices of the error model's parameters in robot.parameters
    prior_std: np.ndarray | None = None  # (n_parameters,) prior std (inf = none), None without priors
    record: dict = field(default_factory=dict)   # what CAL.json keeps of the data: targets' columns, rows, prior
    stations: dict | None = None        # several tracker stations: reference, frames T_M_s, std
    covariance: dict | None = None      # the fit's covariance of the identified parameters (a covariance_record)

    def __post_init__(self):
        if self.active is None:
            self.active = np.arange(len(self.parameters))

    @property
    def identified(self) -> np.ndarray:
        """Indices (into ``parameters``) of the fitted parameters."""
        return np.asarray(self.active)[np.asarray(self.identifiability.identifiable, dtype=int)]

    @property
    def model(self) -> pin.Model:
        """The calibrated ``pin.Model`` (world frame = measurement frame M, with the target frames)."""
        return self.robot.perturbed_model(self.geometry_theta, self.base_registered)

    @property
    def nominal_model(self) -> pin.Model:
        """The nominal model with its base registered to the data (the "before" model)."""
        return self.robot.perturbed_model(self.robot.zero(), self.base_registered)

    @property
    def base(self) -> np.ndarray:
        """Calibrated ``T_M_W`` (4x4).  Base errors are not separable from the first joint's
        placement (both are held/fitted together); read the two as one transform."""
        return self.robot.base_pose(self.geometry_theta, self.base_registered)

    @property
    def geometry_theta(self) -> np.ndarray:
        """The robot's own parameters (``theta`` without the joint compliances of a loaded calibration)."""
        return self.theta[:self.robot.n_parameters]

    @property
    def stiffness(self) -> np.ndarray | None:
        """The relative compliances ``s`` of the moving joints (None: calibrated without loads)."""
        idx = [i for i, p in enumerate(self.parameters) if p.kind == "compliance"]
        return self.theta[idx] if idx else None

    def predict(self, q) -> np.ndarray:
        """Calibrated poses of the first target ``T_M_target1 (N, 4, 4)``."""
        return self.robot.tool_poses(q, model=self.model)

    def table(self, all_parameters: bool = False) -> list[dict]:
        """Identified parameters (value, std, unit) in SI; ``all_parameters`` adds the held ones."""
        rows = []
        ident = set(int(i) for i in self.identified)
        for i, p in enumerate(self.parameters):
            if i in ident or all_parameters:
                rows.append({"name": p.name, "value": float(self.theta[i]), "std": float(self.std[i]),
                             "unit": param_unit(self.robot, p), "identified": i in ident})
        return rows

    def to_dict(self) -> dict:
        return {"robot": self.robot.name, "tool_frame": self.robot.tool_frame, "joints": self.robot.joint_names,
                "position_only": self.position_only, "noise": self.noise.to_dict(),
                "base_registered": self.base_registered.tolist(), "base": self.base.tolist(),
                "parameters": self.table(all_parameters=True), "identifiability": self.identifiability.to_dict(),
                "fit": self.fit, "outliers": self.outliers}


def param_unit(robot: SerialRobot, p: Parameter) -> str:
    """Unit of a parameter of ``robot`` (rad or m)."""
    if p.kind == "offset" and p.element in robot.joint_names:
        return "m" if robot.kinds[robot.joint_names.index(p.element)] == "prismatic" else "rad"
    return p.unit


_unit = param_unit


def register_serial_base(robot: SerialRobot, q, p_meas: np.ndarray) -> np.ndarray:
    """Closed-form ``T_M_W``: Kabsch of the nominal target positions onto the measured ones.

    ``p_meas``: ``(N, 3)`` (first target) or ``(N, K, 3)`` with NaN where unseen.
    """
    p_meas = np.asarray(p_meas, dtype=float)
    p_nom = robot.target_poses(q)[..., :3, 3]
    if p_meas.ndim == 2:
        p_nom = p_nom[:, 0]
    seen = np.all(np.isfinite(p_meas), axis=-1)
    return kabsch(p_nom[seen].reshape(-1, 3), p_meas[seen].reshape(-1, 3))


@dataclass
class SerialProblem:
    """The calibration problem of a serial robot on its data (what :func:`calibrate_serial` fits and the
    identifiability analysis analyses): the weighted target ``problem`` (under load with the joints'
    compliances, with several stations their twists), the ``active`` parameter indices, the start
    ``base`` ``T_M_W``, the station ``layout`` (None for one station) and ``n_before``, the number of
    parameters ahead of the stations' twists."""

    problem: TargetProblem
    active: np.ndarray
    base: np.ndarray
    layout: object | None = None
    n_before: int = 0


def serial_problem(robot: SerialRobot, q, T_meas: np.ndarray | None = None, p_meas: np.ndarray | None = None, *,
                   noise: Noise = LASER_TRACKER, base: np.ndarray | None = None, register: bool = True,
                   model: str = "full", p_targets: np.ndarray | None = None, R_targets: np.ndarray | None = None,
                   fixed=None, wrench: np.ndarray | None = None, stiffness: str = "all", station=None,
                   reference_station: str | None = None) -> SerialProblem:
    """The :class:`SerialProblem` of readings ``q`` and measured targets (arguments as :func:`calibrate_serial`)."""
    from iwr_calib.calibrate.loads import has_loads
    from iwr_calib.calibrate.stations import several_stations

    q = robot.check_q(q)
    given = SerialObjective(robot, q, T_meas, p_meas, noise, None, p_targets, R_targets)
    active = model_parameters(robot, model)
    if fixed is not None and len(fixed):
        active = np.setdiff1d(active, np.asarray(fixed, dtype=int))
    layout, n_before = None, 0
    if base is not None:
        B0 = np.asarray(base, dtype=float)
    elif several_stations(station):
        B0, layout = _station_start(robot, q, given.p_targets, station, reference_station)
    else:
        B0 = register_serial_base(robot, q, given.p_targets) if register else np.eye(4)
    plain = SerialObjective(robot, q, noise=noise, base=B0, p_targets=given.p_targets, R_targets=given.R_targets)
    problem: TargetProblem = plain
    if has_loads(wrench):
        from iwr_calib.calibrate.loads import LoadedPoseModel
        from iwr_calib.serial.loads import SerialCompliance

        if stiffness not in ("all", "none"):
            raise ConfigError(f"--stiffness {stiffness}: serial robots take all or none")
        loaded = LoadedPoseModel(SerialPoseModel(robot, q, B0), np.asarray(wrench, dtype=float), SerialCompliance(robot))
        problem = TargetProblem(loaded, plain.targets, noise)
        if stiffness == "all":
            active = np.concatenate([active, robot.n_parameters + np.arange(robot.n_joints)])
    if layout is not None:
        from iwr_calib.calibrate.station_model import StationPoseModel

        n_before = len(problem.parameters)       # the stations' twists follow the robot's (and s)
        problem = TargetProblem(StationPoseModel(problem.model, layout), plain.targets, noise)
        active = np.concatenate([active, n_before + np.arange(6 * (layout.n_stations - 1))])
    return SerialProblem(problem, np.asarray(active, dtype=int), B0, layout, n_before)


def calibrate_serial(robot: SerialRobot, q, T_meas: np.ndarray | None = None, p_meas: np.ndarray | None = None, *,
                     noise: Noise = LASER_TRACKER, base: np.ndarray | None = None, register: bool = True,
                     reject_outliers: bool = True, outlier_threshold: float = 6.0, rtol: float = 1e-8,
                     max_nfev: int = 100, model: str = "full", p_targets: np.ndarray | None = None,
                     R_targets: np.ndarray | None = None, prior_std: np.ndarray | None = None,
                     fixed=None, wrench: np.ndarray | None = None, stiffness: str = "all", station=None,
                     reference_station: str | None = None) -> SerialCalibration:
    """Calibrate ``robot`` from readings ``q (N, n_joints)`` and measured targets in M.

    Measurements: ``T_meas (N, 4, 4)`` or ``p_meas (N, 3)`` (one target seen in every pose), or
    ``p_targets (N, K, 3)`` [+ ``R_targets (N, K, 3, 3)``] with NaN where a target is unseen.
    ``base``: a known ``T_M_W`` to start from; by default (``register=True``) it is estimated in
    closed form.  ``model``: ``full`` or ``offsets`` (:func:`model_parameters`); ``fixed``: indices
    of parameters held at nominal (known targets).  ``prior_std`` ``(n_parameters,)``: Gaussian
    prior std per parameter (SI; ``inf`` = no prior) for a MAP fit.  ``wrench (N, 6)``: loads on the
    tip frame; then the joints' relative compliances (:mod:`iwr_calib.serial.loads`) are fitted too
    (``stiffness``: ``all`` or ``none``) and follow the robot's parameters in ``theta``.  ``station (N,)``:
    each row's tracker station (several: each non-reference station's frame is fitted too, six
    parameters after the others; :mod:`iwr_calib.calibrate.station_model`).  The fit, the outlier search
    and the covariance are the shared engine's (:func:`iwr_calib.calibrate.engine.fit_problem`).
    """
    t0 = time.perf_counter()
    q = robot.check_q(q)
    sp = serial_problem(robot, q, T_meas, p_meas, noise=noise, base=base, register=register, model=model,
                        p_targets=p_targets, R_targets=R_targets, fixed=fixed, wrench=wrench, stiffness=stiffness,
                        station=station, reference_station=reference_station)
    obj, active, B0, layout, n_before = sp.problem, sp.active, sp.base, sp.layout, sp.n_before
    if prior_std is not None:        # no prior on the compliances and the stations' twists
        extra = len(obj.parameters) - len(prior_std)
        prior_std = np.concatenate([np.asarray(prior_std, dtype=float), np.full(extra, np.inf)])
    J0 = obj.jacobian(np.zeros(len(obj.parameters)))[:, active]
    if prior_std is not None:        # MAP: a parameter with a prior is determined; only prior-free ones can drop
        w = 1.0 / np.asarray(prior_std, dtype=float)[active]
        J0 = np.vstack([J0, np.diag(w)[w > 0]])
    ident = analyse_serial(J0, tuple(obj.parameters[i] for i in active), rtol=rtol)
    idx = active[np.asarray(ident.identifiable, dtype=int)]
    n_obs = int(obj.observed.sum())
    if prior_std is None and n_obs <= len(idx):
        per = max(int(round(n_obs / max(obj.n, 1))), 1)
        need = len(idx) // per + 1
        raise DataError(f"{obj.n} poses give {n_obs} residuals for {len(idx)} identifiable parameters of "
                        f"{robot.name!r} ({per} per pose): need at least {need} poses, preferably "
                        f"{3 * need} spread over the joint ranges")
    out = fit_problem(obj, idx, prior_std=prior_std, reject_outliers=reject_outliers,
                      outlier_threshold=outlier_threshold, max_nfev=max_nfev)
    observed = obj.observed.reshape(obj.n, obj.per_pose)
    outliers = [{"index": o["pose"], "score": o["score"],
                 "residuals": [x for x, seen in zip(o["residuals"], observed[o["pose"]]) if seen],
                 "units": "m (x,y,z), rad (rx,ry,rz) per seen target"} for o in out.outliers if o["rejected"]]
    used = out.used
    phys = used.physical(out.residuals)
    fit = dict(out.stats, n_parameters=len(active), n_identified=len(idx), rank=int(ident.rank),
               seconds=time.perf_counter() - t0, registered_base=bool(register and base is None),
               map=prior_std is not None and bool(np.any(np.isfinite(prior_std))))
    fit.update(_residual_statistics(used, phys))
    return SerialCalibration(robot=robot, parameters=tuple(obj.parameters), theta=out.theta, std=out.std,
                             identifiability=ident, base_registered=B0, noise=noise,
                             position_only=obj.position_only, fit=fit, outliers=outliers, model_name=model,
                             active=active, prior_std=None if prior_std is None else np.asarray(prior_std, dtype=float),
                             stations=None if layout is None else stations_record(obj.model, out.theta, out.std,
                                                                                  n_before),
                             covariance=covariance_record([obj.parameters[i].name for i in out.idx], out.covariance,
                                                          out.stats["reduced_chi2"], "the robot's parameters"))


def _residual_statistics(used, phys: np.ndarray) -> dict:
    """Pooled position (and rotation) residual statistics of the seen targets (m, rad)."""
    pos, rot = [], []
    j = 0
    for k, t in enumerate(used.targets.targets):
        seen = used.targets.seen[:, k]
        pos.append(np.linalg.norm(phys[seen, j:j + 3], axis=1))
        if t.kind == "frame":
            rot.append(np.linalg.norm(phys[seen, j + 3:j + 6], axis=1))
        j += t.dim
    pn = np.concatenate(pos)
    out = {"pos_rms_m": float(np.sqrt(np.mean(pn**2))), "pos_max_m": float(pn.max())}
    if rot:
        rn = np.concatenate(rot)
        out.update(rot_rms_rad=float(np.sqrt(np.mean(rn**2))), rot_max_rad=float(rn.max()))
    return out


def _station_start(robot: SerialRobot, q, p_targets: np.ndarray, station, reference: str | None):
    """``(T_M_W, station layout)``: the base registered on the reference station's rows, every other
    station's frame by Kabsch of its measured points onto the registered nominal's predictions."""
    from iwr_calib.calibrate.station_model import station_layout
    from iwr_calib.calibrate.stations import register_station, station_names

    labels = np.array([str(s) for s in station], dtype=object)
    names = station_names(labels)
    ref = names[0] if reference is None else str(reference)
    if ref not in names:
        raise DataError(f"--reference-station {ref!r}: no row is measured from it (stations: {', '.join(names)})")
    sel = labels == ref
    if sel.sum() < 3:
        raise DataError(f"station {ref!r} (the reference): {int(sel.sum())} row(s), at least 3 are needed to register "
                        "the robot in its frame")
    B0 = register_serial_base(robot, q[sel], p_targets[sel])
    pred = robot.target_poses(q, robot.zero(), B0)[..., :3, 3]
    frames = {ref: np.eye(4)}
    for name in names:
        if name != ref:
            s = labels == name
            frames[name] = register_station(pred[s].reshape(-1, 3), p_targets[s].reshape(-1, 3), name)
    return B0, station_layout(labels, ref, frames)
