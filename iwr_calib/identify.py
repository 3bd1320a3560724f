"""Parameter identification: register, analyse, fit (least squares, differential evolution).

:func:`calibrate` is the whole pipeline:

1. register the base frame in closed form (:mod:`iwr_calib.registration`) when the model has
   base parameters or is ``poe60`` (``register="auto"``), so far-away measurement frames work;
2. analyse identifiability at the nominal geometry and keep the base parameters only;
3. fit: ``lm`` (trust-region least squares with analytic Jacobians), ``de`` (differential
   evolution, scipy, population evaluated in one vectorized call), ``de+lm`` (DE polished by LM);
4. reject outliers (robust soft-L1 fit, then an explicit test on the robust residual scale) and
   refit without them;
5. standard deviations from the linearised covariance at the optimum.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution, least_squares

from . import errormodels as EM
from .errors import DataError, UserError
from .geometry import Geometry
from .identifiability import Identifiability, analyse
from .objectives import LASER_TRACKER, Dataset, Noise, Objective
from .registration import register_base

METHODS = ("lm", "de", "de+lm", "mcmc")


@dataclass
class DEOptions:
    """Differential-evolution settings (scipy ``differential_evolution``).

    ``bound`` is the half-width of the search box per parameter in units of the model's
    scale (1 mm, 1 mrad): the thesis used +/-0.5.  ``population`` is the number of individuals
    (the thesis' NP).  ``workers`` may be an int (processes) or a map-like callable; the
    population is split into chunks evaluated through it.
    """

    strategy: str = "best1bin"
    mutation: float | tuple = (0.5, 1.0)
    recombination: float = 0.9
    population: int | None = None      # default: 10 x number of parameters
    maxiter: int = 3000
    tol: float = 1e-10
    atol: float = 0.0
    bound: float = 2.0
    seed: int = 0
    workers: int | object = 1

    @staticmethod
    def thesis() -> "DEOptions":
        """The thesis' preset (Ch. 4.1): DE/rand-to-best/1, F = 0.75, CR = 0.95, NP = 600, +/-0.5 bounds."""
        return DEOptions(strategy="randtobest1bin", mutation=0.75, recombination=0.95, population=600, maxiter=40000,
                         tol=0.0, atol=0.0, bound=0.5)


@dataclass
class Calibration:
    """The result of :func:`calibrate` (everything CAL.json holds)."""

    robot_name: str
    robot_config: dict
    model: str
    objective: str
    method: str
    noise: Noise
    parameters: tuple
    theta: np.ndarray
    std: np.ndarray
    identifiability: Identifiability
    nominal: Geometry
    geometry: Geometry
    fit: dict
    outliers: list = field(default_factory=list)
    history: list = field(default_factory=list)
    posterior: dict | None = None
    provenance: dict = field(default_factory=dict)

    @property
    def base(self) -> np.ndarray:
        """Pose of the robot base frame S in the measurement frame M (4x4)."""
        return self.geometry.base


def _robust_scale(r: np.ndarray) -> float:
    mad = np.median(np.abs(r - np.median(r)))
    return float(max(1.4826 * mad, 1e-12))


class _Fitter:
    """Least squares on a subset ``idx`` of an error model's parameters."""

    def __init__(self, obj: Objective, em: EM.ErrorModel, idx: list[int], prior_std: np.ndarray | None = None):
        self.obj, self.em, self.idx = obj, em, np.asarray(idx, dtype=int)
        self.nfev = 0
        # Gaussian prior N(0, prior_std^2) on the (kept) parameters, as extra residuals
        self.prior = None if prior_std is None else np.asarray(prior_std, dtype=float)[self.idx]

    def full(self, x: np.ndarray, base: np.ndarray) -> np.ndarray:
        th = np.array(base, dtype=float)
        th[..., self.idx] = x
        return th

    def lm(self, theta0: np.ndarray, loss: str = "linear", f_scale: float = 1.0, max_nfev: int = 100):
        prior = self.prior

        def fun(x):
            self.nfev += 1
            r = self.obj.residuals(self.em.geometry(self.full(x, theta0)))
            return r if prior is None else np.concatenate([r, x / prior])

        def jac(x):
            J = self.obj.jacobian(self.em, self.full(x, theta0))[:, self.idx]
            return J if prior is None else np.vstack([J, np.diag(1.0 / prior)])

        res = least_squares(fun, theta0[self.idx], jac=jac, method="trf", x_scale="jac", loss=loss, f_scale=f_scale,
                            ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=max_nfev)
        return self.full(res.x, theta0), res


def _de(fitter: _Fitter, theta0: np.ndarray, opts: DEOptions, progress=None, history=None):
    em, idx = fitter.em, fitter.idx
    scale = em.scales()[idx]
    lo = theta0[idx] - opts.bound * scale
    hi = theta0[idx] + opts.bound * scale
    D = len(idx)
    npop = opts.population or 10 * D
    rng = np.random.default_rng(opts.seed)
    init = rng.uniform(lo, hi, size=(npop, D))
    mapper = opts.workers
    pool = None
    if isinstance(mapper, int) and mapper > 1:
        import multiprocessing as mp

        pool = mp.get_context("fork").Pool(mapper)
        mapper = pool.map

    def cost_chunk(X):
        r = fitter.obj.residuals(em.geometry(fitter.full(X, theta0)))
        return np.sum(r * r, axis=-1)

    def cost(Xt):  # Xt: (D, S)
        X = np.atleast_2d(Xt.T)
        if callable(mapper):
            chunks = np.array_split(X, max(1, min(len(X), 8)))
            return np.concatenate(list(mapper(cost_chunk, chunks)))
        return cost_chunk(X)

    gen = [0]
    t0 = time.perf_counter()

    def callback(intermediate_result):
        gen[0] += 1
        f = float(intermediate_result.fun)
        if history is not None:
            history.append({"generation": gen[0], "cost": f, "seconds": time.perf_counter() - t0})
        if progress:
            progress(gen[0], opts.maxiter, f)

    try:
        res = differential_evolution(cost, list(zip(lo, hi)), strategy=opts.strategy, mutation=opts.mutation,
                                     recombination=opts.recombination, maxiter=opts.maxiter, tol=opts.tol,
                                     atol=opts.atol, seed=opts.seed, init=init, polish=False, vectorized=True,
                                     updating="deferred", callback=callback)
    finally:
        if pool is not None:
            pool.close()
    return fitter.full(res.x, theta0), res


def _pose_residuals_physical(obj: Objective, r: np.ndarray) -> np.ndarray:
    """Per-pose residuals in physical units (m, rad), ``(N, per_pose)``."""
    rr = r.reshape(obj.data.n, obj.per_pose).copy()
    if obj.kind == "inverse":
        return rr * obj.noise.leg
    rr[:, :3] *= obj.noise.position
    if obj.per_pose == 6:
        rr[:, 3:] *= obj.noise.rotation
    return rr


def calibrate(robot, data: Dataset, *, model: str = "full", objective: str = "auto", method: str = "lm",
              noise: Noise = LASER_TRACKER, register: str | bool = "auto", loss: str = "linear",
              reject_outliers: bool = True, outlier_threshold: float = 6.0, de: DEOptions | None = None,
              progress=None, rtol: float = 1e-8, prior: str | np.ndarray | None = None) -> Calibration:
    """Calibrate ``robot`` on ``data``; see the module docstring for the steps.

    ``objective``: ``inverse`` (legs; needs full poses), ``forward`` (poses or positions) or
    ``auto`` (inverse when full poses are available).  ``loss``: ``linear`` or a robust scipy
    loss (``soft_l1``, ``huber``, ``cauchy``) on residuals normalised by ``noise``.
    """
    if method not in METHODS[:3]:
        raise UserError(f"unknown method {method!r}; choose lm, de or de+lm (mcmc: iwr_calib.bayes)")
    t_start = time.perf_counter()
    kind = objective if objective != "auto" else ("inverse" if data.has_pose else "forward")
    em = EM.make_error_model(model, robot.geometry, robot.config)
    nominal = robot.geometry
    has_base = any(p.element == "base" for p in em.parameters)
    do_register = (has_base or model == "poe60") if register == "auto" else bool(register)
    if do_register:
        nominal = nominal.copy(base=register_base(robot.geometry, data.q, data.legs, data.position))
        em = em.with_nominal(nominal)
    obj = Objective(data, kind, noise)
    theta = em.zero()
    J0 = obj.jacobian(em, theta)
    ident = analyse(J0, em.parameters, rtol=rtol)
    idx = ident.identifiable
    if obj.m <= len(idx):
        need = int(np.floor(len(idx) / obj.per_pose)) + 1
        raise DataError(f"{data.n} poses give {obj.m} residuals for {len(idx)} identifiable parameters of model "
                        f"{model!r} ({kind} objective, {obj.per_pose} per pose): need at least {need} poses, "
                        f"preferably {3 * need} spread over the workspace")
    prior_std = None
    if isinstance(prior, str):
        if prior != "tolerances":
            raise UserError(f"unknown prior {prior!r} (tolerances or none)")
        from .presets import tolerances

        prior_std = tolerances(em)
    elif prior is not None:
        prior_std = np.asarray(prior, dtype=float)
    fitter = _Fitter(obj, em, idx, prior_std)
    history: list = []
    if method in ("de", "de+lm"):
        theta, _ = _de(fitter, theta, de or DEOptions(), progress, history)
    if method in ("lm", "de+lm"):
        theta, res = fitter.lm(theta)
    r = obj.residuals(em.geometry(theta))
    # outliers: robust refit, explicit test, refit without them
    keep = np.ones(data.n, dtype=bool)
    outliers: list = []
    if reject_outliers and data.n > 3:
        for _ in range(3):
            s = _robust_scale(r)
            sub_obj = Objective(data.subset(np.nonzero(keep)[0]), kind, noise)
            sub = _Fitter(sub_obj, em, idx, prior_std)
            theta_r, _ = sub.lm(theta, loss="soft_l1", f_scale=3 * s, max_nfev=30)
            r_all = obj.residuals(em.geometry(theta_r))
            s = _robust_scale(r_all[np.repeat(keep, obj.per_pose)])
            z = np.max(np.abs(r_all.reshape(data.n, obj.per_pose)), axis=1) / s
            new_keep = z <= outlier_threshold
            if np.array_equal(new_keep, keep):
                break
            keep = new_keep
            if keep.sum() * obj.per_pose <= len(idx):
                raise DataError(f"{int((~keep).sum())} of {data.n} poses look like outliers; too few are left "
                                "to calibrate (check the data)")
            sub_obj = Objective(data.subset(np.nonzero(keep)[0]), kind, noise)
            theta, _ = _Fitter(sub_obj, em, idx, prior_std).lm(theta)
            r = obj.residuals(em.geometry(theta))
        if not keep.all():
            phys = _pose_residuals_physical(obj, r)
            zz = np.max(np.abs(r.reshape(data.n, obj.per_pose)), axis=1) / _robust_scale(r[np.repeat(keep, obj.per_pose)])
            for j in np.nonzero(~keep)[0]:
                outliers.append({"row": int(data.rows[j]), "score": float(zz[j]),
                                 "residuals": [float(x) for x in phys[j]],
                                 "units": "m (legs)" if kind == "inverse" else "m (x,y,z), rad (rx,ry,rz)"})
    used = Objective(data.subset(np.nonzero(keep)[0]), kind, noise)
    r_used = used.residuals(em.geometry(theta))
    J = used.jacobian(em, theta)[:, idx]
    if prior_std is not None:
        J = np.vstack([J, np.diag(1.0 / prior_std[idx])])
    dof = max(used.m - len(idx), 1)
    chi2 = float(r_used @ r_used)
    s2 = chi2 / dof
    try:
        cov = np.linalg.inv(J.T @ J) * s2
        std_id = np.sqrt(np.maximum(np.diag(cov), 0))
    except np.linalg.LinAlgError:
        std_id = np.full(len(idx), np.nan)
    std = np.full(em.n, np.nan)
    std[idx] = std_id
    phys = _pose_residuals_physical(used, r_used)
    fit = {"n_poses": int(data.n), "n_used": int(keep.sum()), "n_residuals": int(used.m), "dof": int(dof),
           "chi2": chi2, "reduced_chi2": s2, "rms_weighted": float(np.sqrt(np.mean(r_used**2))),
           "seconds": time.perf_counter() - t_start, "function_evaluations": fitter.nfev,
           "registered_base": bool(do_register), "prior": None if prior is None else
           (prior if isinstance(prior, str) else "custom")}
    if kind == "inverse":
        fit["legs_rms_m"] = float(np.sqrt(np.mean(phys**2)))
        fit["legs_max_m"] = float(np.max(np.abs(phys)))
    else:
        fit["pos_rms_m"] = float(np.sqrt(np.mean(np.sum(phys[:, :3] ** 2, 1))))
        if used.per_pose == 6:
            fit["rot_rms_rad"] = float(np.sqrt(np.mean(np.sum(phys[:, 3:] ** 2, 1))))
    return Calibration(robot_name=robot.name, robot_config=robot.config, model=model, objective=kind, method=method,
                       noise=noise, parameters=em.parameters, theta=theta, std=std, identifiability=ident,
                       nominal=nominal, geometry=em.geometry(theta), fit=fit, outliers=outliers, history=history,
                       provenance={"source": data.source, "sha256": data.sha256})


def error_model_of(cal: Calibration) -> EM.ErrorModel:
    """The error model of a calibration, around its (registered) nominal geometry."""
    return EM.make_error_model(cal.model, cal.nominal, cal.robot_config)
