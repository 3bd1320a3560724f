"""Generic Bayesian sampling of a least-squares model (thesis Ch. 3.4, eq. 41-43).

Nothing here knows about the robot.  The caller supplies a **vectorized residual function**
``residuals(theta) -> r`` mapping ``theta`` of shape ``(K, d)`` (K parameter vectors at once) to
residuals of shape ``(K, m)``, plus a starting point ``theta0`` (the least-squares optimum) and,
optionally, a proposal covariance there (e.g. ``sigma**2 * inv(J.T @ J)``).

Model
-----
Gaussian likelihood (eq. 42) ``p(y | theta) ∝ sigma^-m exp(-SS(theta) / (2 sigma^2))`` with

* ``sigma`` known: a scalar or one value per residual (``SS = sum((r / sigma)**2)``); pass
  ``sigma=1.0`` for residuals that are already weighted;
* ``sigma=None``: one unknown noise variance ``sigma^2`` common to all residuals, with Laine's
  conjugate inverse-gamma prior ``sigma^2 ~ IG(n0 / 2, n0 s0^2 / 2)`` (``s0`` a prior guess of
  sigma, ``n0`` its weight in pseudo-observations; ``n0=0`` is the non-informative
  ``p(sigma^2) ∝ 1 / sigma^2``), updated by a Gibbs step after every Metropolis step.

Optional priors per parameter: uniform ``bounds`` and/or Gaussian ``prior_mean``/``prior_std``
(``inf`` std = no Gaussian prior on that parameter).  Without them the prior is flat.

Samplers
--------
* :func:`adaptive_metropolis`: Haario's adaptive Metropolis with optional delayed rejection
  (DRAM, as in Laine's Matlab toolbox used by the thesis).  All chains advance together: one
  ``residuals`` call with ``K = n_chains`` rows per step, plus one for the delayed-rejection
  stage (only the rejected chains).  The proposal covariance is adapted from the pooled history
  of all chains.
* :func:`emcee_sample`: the affine-invariant ensemble sampler of ``emcee`` (``vectorize=True``).

Both return a :class:`Posterior` holding the draws with summaries and convergence diagnostics
(rank-normalized split R-hat and bulk/tail ESS of Vehtari et al. 2021, computed by ``arviz``).

Residual functions may return ``nan``/``inf`` rows (the point is then rejected); a
:class:`~iwr_calib.errors.ClosureError` raised by a batch call makes the sampler re-evaluate that
batch row by row, rejecting the rows that fail.

This module is the facade of the sampling room; the code lives in :mod:`~iwr_calib.bayes.options`
(option checks), :mod:`~iwr_calib.bayes.target` (target density, setup, Laplace covariance),
:mod:`~iwr_calib.bayes.diagnostics` (R-hat, ESS via arviz), :mod:`~iwr_calib.bayes.posterior`
(:class:`Posterior`), :mod:`~iwr_calib.bayes.sampler` (adaptive Metropolis / DRAM) and
:mod:`~iwr_calib.bayes.emcee_sampler`.  ``workers`` of both samplers evaluates the chains'
residuals on other processes or machines (:mod:`iwr_calib.parallel`).
"""

from __future__ import annotations

from iwr_calib.bayes.diagnostics import ESS_MIN, RHAT_MAX, convergence_problems, ess_bulk, ess_tail, rhat
from iwr_calib.bayes.emcee_sampler import emcee_sample
from iwr_calib.bayes.options import OptionError, check_chains_and_samples
from iwr_calib.bayes.posterior import Posterior
from iwr_calib.bayes.sampler import adaptive_metropolis
from iwr_calib.bayes.target import ProgressFn, ResidualFn, laplace_covariance

__all__ = [
    "ESS_MIN",
    "RHAT_MAX",
    "OptionError",
    "Posterior",
    "ProgressFn",
    "ResidualFn",
    "adaptive_metropolis",
    "check_chains_and_samples",
    "convergence_problems",
    "emcee_sample",
    "ess_bulk",
    "ess_tail",
    "laplace_covariance",
    "rhat",
]
