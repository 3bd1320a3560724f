"""The fitting engine every robot family shares: least squares, outlier search, covariance.

:func:`fit_problem` takes a :class:`~iwr_calib.calibrate.problem.Problem` and the indices of the
parameters to fit (the identifiable ones, :mod:`iwr_calib.calibrate.identifiability`):

1. an optional global start (``start``: the IWR's differential evolution), then
   Levenberg-Marquardt (:mod:`iwr_calib.calibrate.lm`, poses streamed in chunks);
2. the outlier search (:mod:`iwr_calib.calibrate.outliers`): a robust (soft-L1) proposal, a
   least-squares decision on studentized residuals (leverage blocks), a refit without the
   outliers; with ``reject_outliers=False`` they are only flagged;
3. the linearised covariance of the fitted parameters at the optimum, scaled by the reduced
   chi-square ``s2 = chi2 / dof`` (the residuals are in units of the stated noise, so ``s2``
   near 1 means the stated noise was right; ``covariance_unscaled`` keeps ``(J^T J)^-1``).

A Gaussian prior ``N(0, prior_std^2)`` enters the fit, the leverage and the covariance as extra
rows ``theta / prior_std`` (``inf`` = no prior).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from iwr_calib.calibrate.fitter import LARGE, _factor, Fitter
from iwr_calib.calibrate.outliers import _find_outliers, _find_outliers_large, _outlier_scores, _scores_large
from iwr_calib.calibrate.problem import Problem


@dataclass
class FitOutcome:
    """What :func:`fit_problem` found.  Indices ``pose`` are 0-based positions in the problem."""

    theta: np.ndarray
    std: np.ndarray                       # (n_par,), nan for parameters not fitted
    covariance: np.ndarray | None         # (k, k) over ``idx``, scaled by s2; None if singular
    covariance_unscaled: np.ndarray | None
    idx: np.ndarray
    keep: np.ndarray                      # (n,) poses used by the final fit
    used: Problem                         # the problem on the kept poses
    residuals: np.ndarray                 # weighted residuals of ``used`` at ``theta``
    outliers: list = field(default_factory=list)   # {"pose", "score", "rejected", "residuals", "units"}
    history: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)      # n_residuals, dof, chi2, reduced_chi2, rms_weighted, ...


def fit_problem(problem: Problem, idx, *, theta0: np.ndarray | None = None, prior_std: np.ndarray | None = None,
                lm: bool = True, start: Callable[[Fitter, np.ndarray, list], np.ndarray] | None = None,
                reject_outliers: bool = True, outlier_threshold: float = 6.0, max_nfev: int = 100) -> FitOutcome:
    """Fit the parameters ``idx`` of ``problem`` (the others held at ``theta0``, default zero).

    ``start(fitter, theta, history)``: a global search run before LM (the IWR's DE); ``lm=False``
    keeps its result (DE alone); ``max_nfev``: LM's evaluation budget.  See the module docstring for the
    steps.
    """
    t0 = time.perf_counter()
    idx = np.asarray(idx, dtype=int)
    theta = np.zeros(len(problem.parameters)) if theta0 is None else np.array(theta0, dtype=float)
    prior = None if prior_std is None else np.asarray(prior_std, dtype=float)
    fitter = Fitter(problem, idx, prior)
    history: list = []
    if start is not None:
        theta = start(fitter, theta, history)
    if lm:
        theta, _ = fitter.lm(theta, max_nfev=max_nfev)
    n = problem.n
    keep = np.ones(n, dtype=bool)
    outliers: list = []
    # the test needs redundancy: at least two poses' worth of residuals beyond the parameters
    testable = n > 3 and problem.m - len(idx) >= 2 * problem.per_pose
    sigma = None
    if testable:
        # scores and residuals of the fit without the outliers (many poses: the robust scale of
        # the residuals, whose leverage is negligible)
        if n > LARGE:
            ok, theta_t = _find_outliers_large(problem, idx, theta, outlier_threshold, prior)
            z, r, sigma = _scores_large(problem, theta_t, ok)
        else:
            ok, theta_t = _find_outliers(problem, idx, theta, outlier_threshold, prior)
            z, r, sigma = _outlier_scores(problem, idx, theta_t, ok, prior)
        if reject_outliers:
            keep, theta = ok, theta_t
        phys = problem.physical(r)
        for j in np.nonzero(~ok)[0]:
            outliers.append({"pose": int(j), "score": float(z[j]), "rejected": bool(reject_outliers),
                             "residuals": [float(x) for x in phys[j]], "units": problem.units})
    used = problem if keep.all() else problem.subset(np.nonzero(keep)[0])
    r_used = used.residuals(theta)
    J = used.jacobian(theta)[:, idx] if used.n <= LARGE else _factor(used, theta, idx)
    if prior is not None:
        w = 1.0 / prior[idx]
        J = np.vstack([J, np.diag(w)[w > 0]])
    dof = max(int(used.observed.sum()) - len(idx), 1)
    chi2 = float(r_used @ r_used)
    s2 = chi2 / dof
    std = np.full(len(problem.parameters), np.nan)
    cov_u = cov = None
    try:
        cov_u = np.linalg.inv(J.T @ J)
        cov = cov_u * s2
        std[idx] = np.sqrt(np.maximum(np.diag(cov), 0))
    except np.linalg.LinAlgError:
        pass
    stats = {"n_poses": int(n), "n_used": int(keep.sum()), "n_residuals": int(used.observed.sum()), "dof": int(dof),
             "chi2": chi2, "reduced_chi2": s2, "rms_weighted": float(np.sqrt(np.mean(r_used**2))) if r_used.size else 0.0,
             "seconds": time.perf_counter() - t0, "function_evaluations": fitter.nfev,
             "outlier_test": None if not testable else {   # scale: robust sigma, in units of the stated noise
                 "threshold": float(outlier_threshold), "scale": float(sigma),  # type: ignore[arg-type]  # set whenever testable
                 "rejecting": bool(reject_outliers)}}
    return FitOutcome(theta=theta, std=std, covariance=cov, covariance_unscaled=cov_u, idx=idx, keep=keep, used=used,
                      residuals=r_used, outliers=outliers, history=history, stats=stats)
