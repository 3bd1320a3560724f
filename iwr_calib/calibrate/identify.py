"""Parameter identification: register, analyse, fit (least squares, differential evolution).

:func:`calibrate` is the whole pipeline:

0. for the forward objective, leave out (and list in ``fit["unclosed_rows"]``) the poses whose
   loops cannot be closed; refuse data with too few poses for the parameters that the joints
   they move could identify (the message says how many poses of which kind are needed);
1. register the base frame in closed form (:mod:`iwr_calib.calibrate.registration`) when the model has
   base parameters or is ``poe60`` (``register="auto"``), so far-away measurement frames work;
2. analyse identifiability at the nominal geometry and keep the base parameters only;
3. fit: ``lm`` (trust-region least squares with analytic Jacobians), ``de`` (differential
   evolution, scipy, population evaluated in one vectorized call), ``de+lm`` (DE polished by LM);
4. reject outliers (robust soft-L1 fit, then an explicit test: a pose whose largest studentized
   residual exceeds ``outlier_threshold`` robust sigmas) and refit without them; the rejected
   poses (or, with ``reject_outliers=False``, the flagged ones) are listed with their residuals;
5. standard deviations from the linearised covariance at the optimum.
"""

from __future__ import annotations

import time

import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.calibration_result import (  # noqa: F401 (re-exported)
    Calibration, target_fit_statistics, tangent_covariance,
)
from iwr_calib.calibrate.de import DEOptions, PopulationCost, _de, thesis_bounds  # noqa: F401 (re-exported)
from iwr_calib.calibrate.fit_start import (  # noqa: F401 (re-exported)
    closable_subset, idle_joint_notes, registered_error_model, target_prior_and_fixed,
)
from iwr_calib.calibrate.identify_forward import analyse_forward, calibrate_forward
from iwr_calib.errors import DataError, UserError
from iwr_calib.calibrate.identifiability import analyse
from iwr_calib.calibrate.objectives import LASER_TRACKER, Dataset, Noise, Objective

from iwr_calib.calibrate.engine import fit_problem
from iwr_calib.calibrate.fitter import LARGE, Fitter, _factor  # noqa: E402,F401  (re-exported)
from iwr_calib.calibrate.objectives import pose_residuals_physical
from iwr_calib.calibrate.outliers import (  # noqa: E402,F401  (re-exported)
    _OUTLIER_SIGMA_FLOOR, _find_outliers, _find_outliers_large, _outlier_scores, _robust_scale, _scores_large,
)
from iwr_calib.calibrate.problem import ModelProblem

METHODS = ("lm", "de", "de+lm", "mcmc")

#: Generations of the DE stage of ``de+lm`` unless stated: DE explores, LM polishes.
DE_LM_GENERATIONS = 100


def _poses_needed(robot, data: Dataset, em: EM.ErrorModel, kind: str, noise: Noise, rtol: float):
    """``(rank, per_pose, need)``: the number of parameters plenty of poses would identify with the
    joints these data move (each over its span in the data), the residuals per pose and the
    fewest poses that give more residuals than that; ``None`` when it cannot be worked out."""
    from iwr_calib.model.workspace import sample_configurations

    per_pose = 6 if (kind == "inverse" or data.has_pose) else 3
    ranges = dict(robot.ranges)
    for k in range(4):
        ranges[f"q{k + 1}"] = (float(np.min(data.q[:, k])), float(np.max(data.q[:, k])))
    try:
        cfg = sample_configurations(em.nominal, ranges, max(40, 3 * (em.n // per_pose + 1)), 0)
        syn = Dataset(q=cfg.q, legs=cfg.legs, T_M_T=cfg.T_M_T) if per_pose == 6 else \
            Dataset(q=cfg.q, legs=cfg.legs, position=cfg.T_M_T[:, :3, 3])
        syn_obj = Objective(syn, kind, noise)
        rank = analyse(syn_obj.jacobian(em, em.zero()), em.parameters, rtol=rtol, order=EM.drop_preference).rank
    except (UserError, np.linalg.LinAlgError):
        return None
    return rank, per_pose, rank // per_pose + 1


def forward_only(data: Dataset, noise, objective: str = "auto") -> str | None:
    """What makes ``data`` a forward problem only (the one :func:`calibrate` solves and
    :func:`analyse_data` analyses, :mod:`~iwr_calib.calibrate.identify_forward`), in words, or None:
    loads (``fx..mz``), several tracker stations, or the tracker noise model (unless ``objective``
    is ``inverse``)."""
    from iwr_calib.calibrate.loads import has_loads

    if has_loads(data.wrench):
        return "data under load (columns fx..mz)"
    if data.station is not None and len(set(map(str, data.station))) > 1:
        return "data of several stations"
    if callable(getattr(noise, "whitening", None)) and objective != "inverse":
        return "the tracker noise model"
    return None


def analyse_data(robot, data: Dataset, *, model: str = "full", objective: str = "auto",
                 noise: Noise = LASER_TRACKER, register: str | bool = "auto", rtol: float = 1e-8):
    """Identifiability of ``model`` on ``data`` at the (registered) nominal geometry.

    Returns ``(Identifiability, objective_kind, unclosed_rows)``; the descriptions say which
    joints never move in the data.  Data under load: the problem :func:`calibrate` solves on them
    (the forward objective, the ten compliances with the geometry;
    :func:`~iwr_calib.calibrate.identify_forward.analyse_forward`).
    """
    what = forward_only(data, noise, objective)
    if what is not None:                 # the problem calibrate solves: forward, compliances, station frames
        if objective == "inverse":
            raise UserError(f"{what}: analysed with the forward objective (--objective auto or forward)")
        return analyse_forward(robot, data, model=model, noise=noise, register=register, rtol=rtol)
    kind = objective if objective != "auto" else ("inverse" if data.has_pose and not data.has_targets else "forward")
    data, unclosed = closable_subset(robot.geometry, data, kind)
    em, _, _ = registered_error_model(robot, data, model, register, noise)
    _, fixed = target_prior_and_fixed(em, data)
    ident = analyse(Objective(data, kind, noise).jacobian(em, em.zero()), em.parameters, rtol=rtol, fixed=fixed,
                    order=EM.drop_preference)
    ident.gauge = EM.platform_gauge(em)
    ident.notes.update(idle_joint_notes(em, data))
    return ident, kind, unclosed


def calibrate(robot, data: Dataset, *, model: str = "full", objective: str = "auto", method: str = "lm",
              noise: Noise = LASER_TRACKER, register: str | bool = "auto", loss: str = "linear",
              reject_outliers: bool = True, outlier_threshold: float = 6.0, de: DEOptions | None = None,
              progress=None, rtol: float = 1e-8, prior: str | np.ndarray | None = None,
              stiffness: str = "all", reference_station: str | None = None) -> Calibration:
    """Calibrate ``robot`` on ``data``; see the module docstring for the steps.

    ``objective``: ``inverse`` (legs; needs full poses), ``forward`` (poses or positions) or
    ``auto`` (inverse when full poses are available).  ``loss``: ``linear`` or a robust scipy
    loss (``soft_l1``, ``huber``, ``cauchy``) on residuals normalised by ``noise``.  Data under load
    (``data.wrench``) are fitted with the joint stiffnesses (``stiffness``: which;
    :mod:`iwr_calib.calibrate.identify_forward`; several tracker stations and a tracker noise model there too).
    """
    if method not in METHODS[:3]:
        raise UserError(f"unknown method {method!r}; choose lm, de or de+lm (mcmc: iwr_calib.bayes.pipeline)")
    what = forward_only(data, noise, objective)
    if what is not None:
        if method != "lm" or objective == "inverse" or loss != "linear":
            raise UserError(f"{what}: calibrated with --method lm, the forward objective and the linear loss")
        return calibrate_forward(robot, data, model=model, noise=noise, register=register,
                                 reject_outliers=reject_outliers, outlier_threshold=outlier_threshold, rtol=rtol,
                                 stiffness=stiffness, reference_station=reference_station)
    t_start = time.perf_counter()
    kind = objective if objective != "auto" else ("inverse" if data.has_pose and not data.has_targets else "forward")
    em = EM.make_error_model(model, robot.geometry, robot.config)
    n_given = data.n
    data, unclosed = closable_subset(robot.geometry, data, kind)
    if prior is None and not data.has_targets:
        needed = _poses_needed(robot, data, em, kind, noise, rtol)
        if needed is not None and data.n * needed[1] <= needed[0]:
            rank_s, per, need = needed
            what = "full 6-DOF pose (x,y,z,qx,qy,qz,qw or wires r1..r6)" if per == 6 else "position (x,y,z)"
            raise DataError(f"{data.n} pose(s) are too few for model {model!r} ({kind} objective): with the joints "
                            f"these data move it has {rank_s} identifiable parameters and each measured {what} "
                            f"gives {per} residuals; need at least {need} poses, preferably {3 * need} or more "
                            "spread over the workspace")
    em, nominal, do_register = registered_error_model(robot, data, model, register, noise)
    obj = Objective(data, kind, noise)
    theta = em.zero()
    target_std, fixed = target_prior_and_fixed(em, data)
    if data.n > LARGE:
        # the n x n triangular factor of J carries its singular values and right vectors: no
        # (m x n) Jacobian in memory, cost linear in the poses
        ident = analyse(_factor(ModelProblem(obj, em), theta, np.arange(em.n)), em.parameters, rtol=rtol, fixed=fixed,
                        n_rows=obj.m, order=EM.drop_preference)
    else:
        ident = analyse(obj.jacobian(em, theta), em.parameters, rtol=rtol, fixed=fixed,
                    order=EM.drop_preference)
    ident.gauge = EM.platform_gauge(em)
    ident.notes.update(idle_joint_notes(em, data))
    idx = ident.identifiable
    if int(obj.observed.sum()) <= len(idx):
        need = int(np.floor(len(idx) / obj.per_pose)) + 1
        raise DataError(f"{data.n} poses give {obj.m} residuals for {len(idx)} identifiable parameters of model "
                        f"{model!r} ({kind} objective, {obj.per_pose} per pose): need at least {need} poses, "
                        f"preferably {3 * need} spread over the workspace")
    prior_std = None
    if isinstance(prior, str):
        if prior != "tolerances":
            raise UserError(f"unknown prior {prior!r} (tolerances or none)")
        from iwr_calib.calibrate.presets import tolerances

        prior_std = tolerances(em)
    elif prior is not None:
        prior_std = np.asarray(prior, dtype=float)
    if target_std is not None:
        prior_std = target_std if prior_std is None else np.where(np.isfinite(target_std), target_std, prior_std)
    problem = problem_of(obj, em)
    start = None
    if method in ("de", "de+lm"):
        opts = de or DEOptions(maxiter=DE_LM_GENERATIONS if method == "de+lm" else 3000)

        def start(fitter, theta0, history):
            return _de(fitter, theta0, opts, progress, history, em=em, kind=kind, noise=noise)[0]

    out = fit_problem(problem, idx, theta0=theta, prior_std=prior_std, lm=method in ("lm", "de+lm"), start=start,
                      reject_outliers=reject_outliers, outlier_threshold=outlier_threshold)
    theta, history = out.theta, out.history
    outliers = [{"row": int(data.rows[o["pose"]]), **{k: v for k, v in o.items() if k != "pose"}}
                for o in out.outliers]
    used = out.used.objective        # type: ignore[attr-defined]  # a ModelProblem's
    phys = pose_residuals_physical(used, out.residuals)
    fit: dict = dict(out.stats, n_poses=int(n_given), seconds=time.perf_counter() - t_start,
                     registered_base=bool(do_register),
                     prior=None if prior is None else (prior if isinstance(prior, str) else "custom"))
    fit["unclosed_rows"] = unclosed
    fit["outlier_test"] = out.stats["outlier_test"]
    if data.has_targets:
        fit.update(target_fit_statistics(used, phys))
    elif kind == "inverse":
        fit["legs_rms_m"] = float(np.sqrt(np.mean(phys**2)))
        fit["legs_max_m"] = float(np.max(np.abs(phys)))
    else:
        fit["pos_rms_m"] = float(np.sqrt(np.mean(np.sum(phys[:, :3] ** 2, 1))))
        if used.per_pose == 6:
            fit["rot_rms_rad"] = float(np.sqrt(np.mean(np.sum(phys[:, 3:] ** 2, 1))))
    return Calibration(robot_name=robot.name, robot_config=robot.config, model=model, objective=kind, method=method,
                       noise=noise, parameters=em.parameters, theta=theta, std=out.std, identifiability=ident,
                       nominal=nominal, geometry=em.geometry(theta), fit=fit, outliers=outliers, history=history,
                       provenance={"source": data.source, "sha256": data.sha256},
                       targets=data.targets.targets if data.targets is not None else (),
                       covariance=tangent_covariance(em, theta, out, covariance=_prediction_covariance(
                           out, kind, theta, noise, prior_std)))


def _prediction_covariance(out, kind: str, theta: np.ndarray, noise, prior_std) -> np.ndarray | None:
    """The covariance that predictions use: the engine's, except for the inverse objective, whose
    residuals carry the measured poses' noise (:mod:`iwr_calib.calibrate.inverse_covariance`)."""
    if kind != "inverse" or out.covariance is None:
        return out.covariance
    from iwr_calib.calibrate.inverse_covariance import inverse_covariance

    return inverse_covariance(out.used, theta, out.idx, noise, out.stats["reduced_chi2"], prior_std)


def error_model_of(cal: Calibration) -> EM.ErrorModel:
    """The error model of a calibration, around its (registered) nominal geometry."""
    return EM.make_error_model(cal.model, cal.nominal, cal.robot_config)


def problem_of(objective: Objective, em: EM.ErrorModel):
    """The calibration problem of an objective and an error model: the model's own when it has one
    (``dh54-linear``: Eq. 29's legs), else :class:`~iwr_calib.calibrate.problem.ModelProblem`."""
    own = getattr(em, "problem", None)
    return own(objective) if callable(own) else ModelProblem(objective, em)
