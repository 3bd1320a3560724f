"""Calibration of a serial robot: registration, identifiability, (MAP) least squares, outliers.

Pipeline (:func:`calibrate_serial`): closed-form base registration (:func:`registration.kabsch`
of the nominal target positions onto the measured ones), identifiability at the registered
nominal on the parameters of the error model (``full``: every placement and offset;
``offsets``: base, joint offsets and targets), least squares on the identifiable parameters by
the solvers the hybrid family uses (:func:`iwr_calib.calibrate.lm.levenberg_marquardt` for the
plain loss, scipy's ``trf`` for the robust refit), outlier rejection (robust refit, explicit
test), linearised standard deviations.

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

from iwr_calib.calibrate.identifiability import Identifiability
from iwr_calib.calibrate.identify import _robust_scale
from iwr_calib.calibrate.lm import levenberg_marquardt
from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise
from iwr_calib.calibrate.parameters import Parameter
from iwr_calib.calibrate.registration import kabsch
from iwr_calib.errors import ConfigError, DataError
from iwr_calib.serial.objective import SerialObjective, analyse_serial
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
        return self.robot.perturbed_model(self.theta, self.base_registered)

    @property
    def nominal_model(self) -> pin.Model:
        """The nominal model with its base registered to the data (the "before" model)."""
        return self.robot.perturbed_model(self.robot.zero(), self.base_registered)

    @property
    def base(self) -> np.ndarray:
        """Calibrated ``T_M_W`` (4x4).  Base errors are not separable from the first joint's
        placement (both are held/fitted together); read the two as one transform."""
        return self.robot.base_pose(self.theta, self.base_registered)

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


class _Fit:
    """Least squares on the parameters ``idx`` of ``obj`` (plus prior rows), from ``theta0``."""

    def __init__(self, obj: SerialObjective, idx: np.ndarray, prior_std: np.ndarray | None, counter):
        self.obj, self.idx, self.counter = obj, idx, counter
        w = None if prior_std is None else 1.0 / np.asarray(prior_std, dtype=float)[idx]
        self.w = None if w is None or not np.any(w > 0) else w

    def run(self, theta0: np.ndarray, loss="linear", f_scale=1.0, max_nfev=100, obj=None):
        obj = self.obj if obj is None else obj
        idx, w = self.idx, self.w

        def full(x):
            th = theta0.copy()
            th[idx] = x
            return th

        def fun(x):
            self.counter[0] += 1
            r = obj.residuals(full(x))
            return r if w is None else np.concatenate([r, w * x])

        def jac(x):
            J = obj.jacobian(full(x))[:, idx]
            return J if w is None else np.vstack([J, np.diag(w)])

        if loss == "linear":                     # the hybrid family's solver (calibrate/lm.py)
            res = levenberg_marquardt(fun, lambda x: [(jac(x), fun(x))], theta0[idx], max_nfev=max_nfev)
        else:                                    # a robust refit; with a prior the loss applies to the data rows only
            from scipy.optimize import least_squares          # on need: scipy.optimize costs start-up

            res = least_squares(fun, theta0[idx], jac=jac, method="trf", x_scale="jac",
                                loss=loss if w is None else _data_only_loss(loss, obj.m), f_scale=f_scale,
                                ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=max_nfev)
        x = res.x
        if loss == "linear":                      # polish: a few Gauss-Newton steps to where J^T r = 0
            x = _gauss_newton_polish(fun, jac, x)
        return full(x), res


def _gauss_newton_polish(fun, jac, x: np.ndarray, steps: int = 3) -> np.ndarray:
    """A few Gauss-Newton steps from a least-squares optimum (to ``J^T r = 0``, beyond trf's ftol stop).

    A step is kept unless the cost rises by more than its rounding noise (``1e-12`` relative): at
    the optimum, cost differences are rounding, while the step still moves ``x`` to where the
    gradient vanishes (the point every solver's normal equations define).
    """
    r = fun(x)
    cost = float(r @ r)
    for _ in range(steps):
        dx = np.linalg.lstsq(jac(x), -r, rcond=None)[0]
        x_new = x + dx
        r_new = fun(x_new)
        c_new = float(r_new @ r_new)
        if not c_new <= cost * (1 + 1e-12) + 1e-300:
            break
        x, r, cost = x_new, r_new, c_new
        if np.max(np.abs(dx)) <= 1e-14 * max(np.max(np.abs(x)), 1e-300):
            break
    return x


def _data_only_loss(name: str, m: int):
    """soft_l1 on the first ``m`` (data) rows, linear on the prior rows (scipy callable-loss form)."""

    def loss(z):
        out = np.empty((3, z.size))
        out[0], out[1], out[2] = z, 1.0, 0.0
        zz = z[:m]
        t = 1 + zz
        out[0, :m] = 2 * (np.sqrt(t) - 1)
        out[1, :m] = t ** -0.5
        out[2, :m] = -0.5 * t ** -1.5
        return out

    return loss


def calibrate_serial(robot: SerialRobot, q, T_meas: np.ndarray | None = None, p_meas: np.ndarray | None = None, *,
                     noise: Noise = LASER_TRACKER, base: np.ndarray | None = None, register: bool = True,
                     reject_outliers: bool = True, outlier_threshold: float = 6.0, rtol: float = 1e-8,
                     max_nfev: int = 100, model: str = "full", p_targets: np.ndarray | None = None,
                     R_targets: np.ndarray | None = None, prior_std: np.ndarray | None = None,
                     fixed=None) -> SerialCalibration:
    """Calibrate ``robot`` from readings ``q (N, n_joints)`` and measured targets in M.

    Measurements: ``T_meas (N, 4, 4)`` or ``p_meas (N, 3)`` (one target seen in every pose), or
    ``p_targets (N, K, 3)`` [+ ``R_targets (N, K, 3, 3)``] with NaN where a target is unseen.
    ``base``: a known ``T_M_W`` to start from; by default (``register=True``) it is estimated in
    closed form.  ``model``: ``full`` or ``offsets`` (:func:`model_parameters`); ``fixed``: indices
    of parameters held at nominal (known targets).  ``prior_std``
    ``(n_parameters,)``: Gaussian prior std per parameter (SI; ``inf`` = no prior) for a MAP fit.
    Outliers: a pose is rejected when its largest weighted residual exceeds
    ``outlier_threshold`` times the robust residual scale (never below the stated noise).
    """
    t0 = time.perf_counter()
    q = robot.check_q(q)
    obj = SerialObjective(robot, q, T_meas, p_meas, noise, None, p_targets, R_targets)
    active = model_parameters(robot, model)
    if fixed is not None and len(fixed):
        active = np.setdiff1d(active, np.asarray(fixed, dtype=int))
    if base is not None:
        B0 = np.asarray(base, dtype=float)
    else:
        assert obj.p_targets is not None   # set by SerialObjective.__post_init__
        B0 = register_serial_base(robot, q, obj.p_targets) if register else np.eye(4)
    obj.base = B0
    theta = robot.zero()
    J0 = obj.jacobian(theta)[:, active]
    if prior_std is not None:        # MAP: a parameter with a prior is determined; only prior-free ones can drop
        w = 1.0 / np.asarray(prior_std, dtype=float)[active]
        J0 = np.vstack([J0, np.diag(w)[w > 0]])
    ident = analyse_serial(J0, tuple(robot.parameters[i] for i in active), rtol=rtol)
    idx = active[np.asarray(ident.identifiable, dtype=int)]
    if prior_std is None and obj.m <= len(idx):
        per = max(obj.per_pose, 1)
        need = len(idx) // per + 1
        raise DataError(f"{obj.n} poses give {obj.m} residuals for {len(idx)} identifiable parameters of "
                        f"{robot.name!r} ({per} per pose): need at least {need} poses, preferably "
                        f"{3 * need} spread over the joint ranges")
    nfev = [0]
    fitter = _Fit(obj, idx, prior_std, nfev)
    theta, _ = fitter.run(theta, max_nfev=max_nfev)
    r = obj.residuals(theta)
    keep = np.ones(obj.n, dtype=bool)
    outliers: list = []
    if reject_outliers and obj.n > 3:
        for _ in range(3):
            sub = obj.subset(np.nonzero(keep)[0])
            s = max(_robust_scale(r[keep[obj.row_of]]), 1.0)
            theta_r, _ = fitter.run(theta, loss="soft_l1", f_scale=3 * s, max_nfev=max_nfev, obj=sub)
            r_all = obj.residuals(theta_r)
            s = max(_robust_scale(r_all[keep[obj.row_of]]), 1.0)
            new_keep = obj.row_scores(r_all) / s <= outlier_threshold
            if np.array_equal(new_keep, keep):
                break
            keep = new_keep
            if obj.subset(np.nonzero(keep)[0]).m <= (0 if prior_std is not None else len(idx)):
                raise DataError(f"{int((~keep).sum())} of {obj.n} poses look like outliers; too few are left to "
                                "calibrate (check the data)")
            theta, _ = fitter.run(theta, max_nfev=max_nfev, obj=obj.subset(np.nonzero(keep)[0]))
            r = obj.residuals(theta)
        if not keep.all():
            s = max(_robust_scale(r[keep[obj.row_of]]), 1.0)
            zz = obj.row_scores(r) / s
            scale = np.where(obj.is_rotation, noise.rotation, noise.position)
            for j in np.nonzero(~keep)[0]:
                outliers.append({"index": int(j), "score": float(zz[j]),
                                 "residuals": [float(x) for x in (r * scale)[obj.row_of == j]],
                                 "units": "m (x,y,z), rad (rx,ry,rz) per seen target"})
    used = obj.subset(np.nonzero(keep)[0])
    return _finish(robot, used, obj, keep, theta, idx, ident, B0, noise, model, active, prior_std, fitter, nfev,
                   t0, register and base is None, outliers)


def _finish(robot, used, obj, keep, theta, idx, ident, B0, noise, model, active, prior_std, fitter, nfev, t0,
            registered, outliers) -> SerialCalibration:
    r_used = used.residuals(theta)
    J = used.jacobian(theta)[:, idx]
    dof = max(used.m - len(idx), 1)
    chi2 = float(r_used @ r_used)
    s2 = chi2 / dof
    std = np.full(robot.n_parameters, np.nan)
    H = J.T @ J + (np.diag(fitter.w ** 2) if fitter.w is not None else 0.0)
    try:
        std[idx] = np.sqrt(np.maximum(np.diag(np.linalg.inv(H)) * s2, 0))
    except np.linalg.LinAlgError:
        pass
    scale = np.where(used.is_rotation, noise.rotation, noise.position)
    phys = r_used * scale
    pos = phys[~used.is_rotation].reshape(-1, 3)
    pn = np.linalg.norm(pos, axis=1)
    fit = {"n_poses": int(obj.n), "n_used": int(keep.sum()), "n_residuals": int(used.m), "n_parameters":
           len(active), "n_identified": len(idx), "rank": int(ident.rank), "dof": int(dof),
           "chi2": chi2, "reduced_chi2": s2, "rms_weighted": float(np.sqrt(np.mean(r_used**2))),
           "pos_rms_m": float(np.sqrt(np.mean(pn**2))), "pos_max_m": float(pn.max()),
           "seconds": time.perf_counter() - t0, "function_evaluations": int(nfev[0]),
           "registered_base": bool(registered), "map": fitter.w is not None}
    if used.is_rotation.any():
        rn = np.linalg.norm(phys[used.is_rotation].reshape(-1, 3), axis=1)
        fit["rot_rms_rad"] = float(np.sqrt(np.mean(rn**2)))
        fit["rot_max_rad"] = float(rn.max())
    return SerialCalibration(robot=robot, parameters=robot.parameters, theta=theta, std=std, identifiability=ident,
                             base_registered=B0, noise=noise, position_only=obj.position_only, fit=fit,
                             outliers=outliers, model_name=model, active=active,
                             prior_std=None if prior_std is None else np.asarray(prior_std, dtype=float))
