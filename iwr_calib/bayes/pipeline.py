"""Bayesian identification of IWR error models (thesis Ch. 3.4 and 4.2) on top of :mod:`iwr_calib.bayes.mcmc`.

The posterior of the parameters given the data has the Gaussian likelihood of the weighted
residuals of :mod:`iwr_calib.calibrate.objectives` (noise known, ``sigma = 1`` in weighted units, or
estimated with Laine's conjugate prior).  Sampling starts at the least-squares optimum of a
:class:`~iwr_calib.calibrate.identify.Calibration` with the proposal covariance ``s^2 (J^T J)^-1`` there;
all chains advance in one vectorized residual call per step (the geometry of every chain is
built at once and the kinematics run over chains x poses).

``parameters="identifiable"`` samples the base parameters only (a proper posterior under a flat
prior).  ``parameters="all"`` samples every model parameter, as the thesis did for its 54
DH parameters; a weak Gaussian prior (``prior_scale`` x the manufacturing tolerances) keeps
the posterior proper along the unidentifiable directions, which then show up as parameters
correlated with |rho| ~ 1 -- the thesis' scatter plots, read off the correlation matrix.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from iwr_calib.bayes import mcmc
from iwr_calib.bayes.correlation import analyze_correlation, compare_with_null_space
from iwr_calib.bayes.options import check_chains_and_samples
from iwr_calib.calibrate.fitter import Fitter
from iwr_calib.calibrate.identify import Calibration, error_model_of
from iwr_calib.calibrate.objectives import Dataset, Objective
from iwr_calib.calibrate.problem import ModelProblem, Problem
from iwr_calib.calibrate.presets import tolerances

logger = logging.getLogger(__name__)


class PosteriorResiduals:
    """Weighted residuals ``(K, m)`` of ``K`` vectors of the sampled parameters ``(K, k)``, the other
    parameters held at ``base``.  A plain picklable object, so ``workers`` (processes, Dask) can
    evaluate it elsewhere."""

    def __init__(self, problem: Problem, fitter: Fitter, base: np.ndarray) -> None:
        self.problem, self.fitter, self.base = problem, fitter, np.asarray(base, dtype=float)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return self.problem.residuals(self.fitter.full(np.atleast_2d(X), self.base))


def posterior_problem(cal: Calibration, data: Dataset, parameters: str = "identifiable"):
    """``(residuals_fn, theta0, cov0, index, names, J)`` for sampling a calibration's posterior."""
    em = error_model_of(cal)
    problem = ModelProblem(Objective(data, cal.objective, cal.noise), em)
    idx = cal.identifiability.identifiable if parameters == "identifiable" else list(range(em.n))
    fitter = Fitter(problem, idx)
    theta0 = cal.theta[idx]
    J = problem.jacobian(cal.theta)[:, idx]
    residuals = PosteriorResiduals(problem, fitter, cal.theta)

    # known noise (sigma = 1 in weighted units): the linearised posterior covariance is (J^T J)^-1
    cov0 = np.linalg.inv(J.T @ J) if parameters == "identifiable" else None
    return residuals, theta0, cov0, idx, [em.parameters[i].name for i in idx], J


def run_mcmc(robot, data: Dataset, cal: Calibration, *, n_samples: int = 200_000, n_chains: int = 8,
             seed: int = 0, parameters: str = "identifiable", prior_scale: float = 10.0,
             estimate_sigma: bool = False, progress=None, chain_path=None, force: bool = False,
             delayed_rejection: bool = True, sampler: str = "am", workers=None, **sampler_options) -> Calibration:
    """Sample the posterior around ``cal``; return ``cal`` with ``posterior`` (and its chain saved).

    The summary holds per-parameter mean, std, 95 % credible interval, ESS and R-hat, the
    acceptance rate, the ratio of posterior to linearised standard deviations, and the
    correlation analysis (groups of strongly correlated parameters, proposed drops, and their
    check against the SVD null space of the identifiability analysis).  ``sampler``: ``"am"``
    (adaptive Metropolis with delayed rejection, Laine's DRAM as in the thesis) or ``"emcee"``
    (affine-invariant ensemble; ``n_chains`` walkers).  ``workers`` evaluates the chains'
    residuals elsewhere (an int for processes, an ``Executor``, a Dask ``Client`` or a map; see
    :mod:`iwr_calib.parallel`); the draws do not depend on it.

    The options and ``chain_path`` are checked before anything is computed (``n_samples`` must
    exceed ``n_chains``: :class:`~iwr_calib.bayes.options.OptionError`).  When the chains have not
    converged (R-hat above :data:`~iwr_calib.bayes.diagnostics.RHAT_MAX` = 1.01 or bulk ESS
    below :data:`~iwr_calib.bayes.diagnostics.ESS_MIN` = 400 for some parameter) a warning is
    logged on the ``iwr_calib.bayes.pipeline`` logger (the command line prints it as
    ``iwr-calib: warning: ...``) and listed in ``posterior["diagnostics"]["warnings"]``.
    """
    if sampler not in ("am", "emcee"):
        from iwr_calib.errors import UserError

        raise UserError(f"unknown sampler {sampler!r} (am or emcee)")
    if parameters not in ("identifiable", "all"):
        from iwr_calib.errors import UserError

        raise UserError(f"unknown parameters {parameters!r} (identifiable or all)")
    check_chains_and_samples(n_samples, n_chains)
    if chain_path is not None:
        from iwr_calib.files import check_output_path

        check_output_path(chain_path, force=force)
    residuals, theta0, cov0, idx, names, J = posterior_problem(cal, data, parameters)
    prior_std = None
    if parameters == "all":
        em = error_model_of(cal)
        prior_std = prior_scale * tolerances(em)
        Jp = np.vstack([J, np.diag(1.0 / prior_std)])
        cov0 = np.linalg.inv(Jp.T @ Jp)
    t0 = time.perf_counter()
    common = dict(n_samples=n_samples, cov0=cov0, sigma=None if estimate_sigma else 1.0,
                  prior_mean=None if prior_std is None else np.zeros(len(idx)), prior_std=prior_std, names=names,
                  seed=seed, progress=progress, workers=workers, **sampler_options)
    if sampler == "emcee":
        post = mcmc.emcee_sample(residuals, theta0, n_walkers=max(n_chains, 2 * len(idx) + 2), **common)
    else:
        post = mcmc.adaptive_metropolis(residuals, theta0, n_chains=n_chains, delayed_rejection=delayed_rejection,
                                        **common)
    seconds = time.perf_counter() - t0
    lin_std = np.sqrt(np.diag(cov0))
    if estimate_sigma and post.sigma2 is not None:
        lin_std = lin_std * float(np.sqrt(np.mean(post.sigma2)))
    ratio = post.std / lin_std
    corr = analyze_correlation(post.correlation, names, rho_threshold=0.9)
    ident = cal.identifiability
    null_check = None
    if ident.dropped and parameters == "all":
        cmp = compare_with_null_space(corr, ident.null_space, names)
        null_check = {"spans_null_space": bool(cmp.spans), "explanations": list(cmp.explanations)}
    summary = post.to_json_dict()
    summary.update({"sampler": sampler, "parameters_sampled": parameters, "seconds": seconds,
                    "n_samples": int(n_samples), "n_chains": int(n_chains),
                    "std_over_linearised": [float(x) for x in ratio], "correlation_analysis": corr.to_json_dict(),
                    "null_space_check": null_check})
    for message in summary["diagnostics"]["warnings"]:
        logger.warning(message)
    if chain_path is not None:
        post.save(chain_path)
        summary["chain_file"] = str(chain_path)
    cal.posterior = summary
    cal.posterior_samples = post
    if parameters == "identifiable":
        cal.std = cal.std.copy()
        cal.std[idx] = post.std
    return cal
