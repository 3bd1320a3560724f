"""Calibrating the IWR from data taken under load: geometry and joint stiffnesses together.

A data set whose rows carry wrenches (CSV columns ``fx,fy,fz,mx,my,mz``; ``docs/stiffness.md``)
is fitted with the forward objective of the loaded pose model
(:class:`~iwr_calib.calibrate.loads.LoadedPoseModel` of :class:`~iwr_calib.calibrate.iwr_poses.IWRPoseModel`):
the parameters are the error model's followed by the ten relative compliances ``s`` (q1..q4,
the legs' hose term; :class:`~iwr_calib.calibrate.iwr_poses.IWRCompliance`).  ``stiffness``
chooses which compliances may be fitted (``all``, ``carriage``, ``legs``, ``none``); the
identifiability analysis then says which of them the loads in the file determine and holds the
others at nominal.  Registration, outlier search and covariance are the shared ones.
"""

from __future__ import annotations

import time

import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.engine import fit_problem
from iwr_calib.calibrate.identifiability import analyse
from iwr_calib.calibrate.iwr_poses import IWRCompliance, IWRPoseModel
from iwr_calib.calibrate.loads import LoadedPoseModel
from iwr_calib.calibrate.objectives import LASER_TRACKER, Dataset, Noise, Objective
from iwr_calib.calibrate.target_objective import TargetProblem
from iwr_calib.errors import DataError, UserError

#: ``--stiffness`` values: which joints' compliances may be identified.
STIFFNESS_CHOICES = ("all", "carriage", "legs", "none")


def held_stiffness(stiffness: str, n_geometry: int) -> list[int]:
    """Indices (in the loaded model's parameters) of the compliances ``--stiffness`` holds at nominal."""
    if stiffness not in STIFFNESS_CHOICES:
        raise UserError(f"--stiffness {stiffness!r}: choose one of {', '.join(STIFFNESS_CHOICES)}")
    carriage = list(range(n_geometry, n_geometry + 4))
    legs = list(range(n_geometry + 4, n_geometry + 10))
    return {"all": [], "carriage": legs, "legs": carriage, "none": carriage + legs}[stiffness]


def loaded_problem(robot, em: EM.ErrorModel, data: Dataset, noise: Noise) -> TargetProblem:
    """The forward problem of ``em`` on loaded ``data`` (parameters: em's, then s of q1..q4, l1..l6)."""
    obj = Objective(data, "forward", noise)
    T0 = data.T_M_T if (data.has_pose and not data.has_targets) else None
    poses = IWRPoseModel(em, data.q, data.legs, tool_only=not data.has_targets, T0=T0)
    loaded = LoadedPoseModel(poses, np.asarray(data.wrench, dtype=float), IWRCompliance(robot.stiffness))
    return TargetProblem(loaded, obj._measured, noise)


def stiffness_words(ident, n_geometry: int) -> str:
    """Which stiffnesses these loads determine, in words."""
    from iwr_calib.model.stiffness import STIFFNESS_NAMES

    names = [("lambda_" if i < 4 else "B_h,") + (STIFFNESS_NAMES[i][1:]) for i in range(10)]
    fitted = [names[i] for i in range(10) if n_geometry + i in ident.identifiable]
    held = [names[i] for i in range(10) if n_geometry + i not in ident.identifiable]
    if not fitted:
        return "the loads in these data determine no stiffness; all are held at nominal"
    out = f"the loads in these data determine {', '.join(fitted)}"
    if held:
        out += f"; held at nominal (not separable from the geometry with these loads, or held by --stiffness): " \
               f"{', '.join(held)}"
    return out


def calibrate_loaded(robot, data: Dataset, *, model: str = "full", noise: Noise = LASER_TRACKER,
                     register: str | bool = "auto", reject_outliers: bool = True, outlier_threshold: float = 6.0,
                     rtol: float = 1e-8, stiffness: str = "all", prior_std: np.ndarray | None = None):
    """Calibrate ``robot`` (an IWR) on loaded ``data``: a :class:`~iwr_calib.calibrate.identify.Calibration`
    whose parameters end with the ten compliances ``s`` and whose ``stiffness`` holds ``s``."""
    from iwr_calib.calibrate.identify import (Calibration, closable_subset, idle_joint_notes, registered_error_model,
                                              target_fit_statistics, target_prior_and_fixed)

    t_start = time.perf_counter()
    n_given = data.n
    data, unclosed = closable_subset(robot.geometry, data, "forward")
    em, nominal, do_register = registered_error_model(robot, data, model, register, noise)
    problem = loaded_problem(robot, em, data, noise)
    params = problem.parameters
    n_g = em.n
    target_std, fixed = target_prior_and_fixed(em, data)
    held = held_stiffness(stiffness, n_g)
    theta0 = np.zeros(len(params))
    ident = analyse(problem.jacobian(theta0), params, rtol=rtol, fixed=sorted(set(fixed) | set(held)),
                    order=EM.drop_preference)
    gauge = EM.platform_gauge(em)
    ident.gauge = None if gauge is None else np.vstack([gauge, np.zeros((len(params) - n_g, gauge.shape[1]))])
    ident.notes.update(idle_joint_notes(em, data))
    for i in held:
        ident.notes[params[i].name] = f"held at nominal by --stiffness {stiffness}"
    idx = ident.identifiable
    if int(problem.observed.sum()) <= len(idx):
        need = int(np.floor(len(idx) / problem.per_pose)) + 1
        raise DataError(f"{data.n} poses give {int(problem.observed.sum())} residuals for {len(idx)} identifiable "
                        f"parameters of model {model!r} with stiffnesses: need at least {need} poses, preferably "
                        f"{3 * need} spread over the workspace and the loads")
    prior = None
    if target_std is not None or prior_std is not None:
        prior = np.full(len(params), np.inf)
        if target_std is not None:
            prior[:n_g] = target_std
        if prior_std is not None:
            prior = np.where(np.isfinite(prior), prior, np.asarray(prior_std, dtype=float))
    out = fit_problem(problem, idx, theta0=theta0, prior_std=prior, reject_outliers=reject_outliers,
                      outlier_threshold=outlier_threshold)
    theta = out.theta
    from iwr_calib.model.stiffness import stiffness_from_s

    stiffness_from_s(theta[n_g:], robot.stiffness)    # a compliance that is not positive: DataError naming it
    outliers = [{"row": int(data.rows[o["pose"]]), **{k: v for k, v in o.items() if k != "pose"}}
                for o in out.outliers]
    used = Dataset(q=data.q[out.keep], legs=data.legs[out.keep], targets=None if data.targets is None else
                   data.targets.subset(np.nonzero(out.keep)[0]))
    phys = out.used.physical(out.residuals)
    fit: dict = dict(out.stats, n_poses=int(n_given), seconds=time.perf_counter() - t_start,
                     registered_base=bool(do_register), prior=None, unclosed_rows=unclosed,
                     stiffness={"choice": stiffness, "words": stiffness_words(ident, n_g)})
    if used.targets is not None:
        fit.update(target_fit_statistics(Objective(used, "forward", noise), phys))
    else:
        fit["pos_rms_m"] = float(np.sqrt(np.mean(np.sum(phys[:, :3] ** 2, 1))))
        if phys.shape[1] == 6:
            fit["rot_rms_rad"] = float(np.sqrt(np.mean(np.sum(phys[:, 3:] ** 2, 1))))
    return Calibration(robot_name=robot.name, robot_config=robot.config, model=model, objective="forward",
                       method="lm", noise=noise, parameters=params, theta=theta, std=out.std, identifiability=ident,
                       nominal=nominal, geometry=em.geometry(theta[:n_g]), fit=fit, outliers=outliers,
                       provenance={"source": data.source, "sha256": data.sha256},
                       targets=data.targets.targets if data.targets is not None else (),
                       stiffness=theta[n_g:].copy())
