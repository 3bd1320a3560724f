"""The affine-invariant ensemble sampler of ``emcee`` on the same posterior as :mod:`iwr_calib.bayes.sampler`."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from iwr_calib.bayes.options import OptionError, _check_cov, _check_int, check_chains_and_samples
from iwr_calib.bayes.posterior import Posterior
from iwr_calib.bayes.target import ProgressFn, ResidualFn, _chol_reg, _initial_states, _setup, laplace_covariance
from iwr_calib.parallel import Workers

__all__ = ["emcee_sample"]


def emcee_sample(
    residuals: ResidualFn,
    theta0: ArrayLike,
    *,
    n_samples: int,
    n_walkers: int | None = None,
    cov0: ArrayLike | None = None,
    sigma: float | ArrayLike | None = 1.0,
    s0: float | None = None,
    n0: float = 0.0,
    bounds: Sequence[tuple[float | None, float | None]] | ArrayLike | None = None,
    prior_mean: ArrayLike | None = None,
    prior_std: ArrayLike | None = None,
    burn_in: int | None = None,
    init_scale: float = 1.0,
    moves: Any = None,
    names: Sequence[str] | None = None,
    seed: int = 0,
    progress: ProgressFn | None = None,
    workers: Workers = None,
) -> Posterior:
    """Sample the same posterior with emcee's affine-invariant ensemble sampler.

    The model arguments are those of :func:`adaptive_metropolis`.  ``n_walkers`` (even, default
    ``max(2 d + 2, 32)`` rounded up to even) walkers start at ``theta0 + init_scale N(0, cov0)``;
    ``n_samples`` counts all draws (walkers x steps, burn-in included) and ``burn_in`` is in
    steps (default a quarter).  Each emcee step calls ``residuals`` twice with ``n_walkers / 2``
    rows (``vectorize=True``).  With ``sigma=None`` the noise variance is integrated out
    analytically (``p(theta | y) ∝ (n0 s0^2 + SS)^(-(n0 + m) / 2)``) and ``sigma^2`` draws are
    generated afterwards from its conditional inverse-gamma distribution.  ``moves`` is passed
    to :class:`emcee.EnsembleSampler`; ``workers`` as in :func:`adaptive_metropolis`.  The stretch
    move mixes slowly in high dimension: prefer :func:`adaptive_metropolis` for ``d`` of tens.
    """
    import emcee  # local: optional at import time of this module

    n_samples = _check_int("n_samples", n_samples, 1)
    if not (math.isfinite(init_scale) and init_scale > 0.0):
        raise OptionError(f"init_scale must be > 0 for emcee, got {init_scale}")
    setup = _setup(
        residuals, theta0, names=names, sigma=sigma, s0=s0, n0=n0, bounds=bounds,
        prior_mean=prior_mean, prior_std=prior_std, workers=workers,
    )
    d, m, target = setup.d, setup.m, setup.target
    if n_walkers is None:
        n_walkers = max(2 * d + 2, 32)
        n_walkers += n_walkers % 2
    W = _check_int("n_walkers", n_walkers, 2)
    if W % 2 or W < 2 * d:
        raise OptionError(f"n_walkers must be even and >= 2 d = {2 * d}, got {W}")
    check_chains_and_samples(n_samples, W, chains_name="n_walkers", samples_name="n_samples")
    steps = -(-n_samples // W)
    burn = steps // 4 if burn_in is None else _check_int("burn_in", burn_in, 0)
    if burn >= steps:
        raise OptionError(f"burn_in ({burn} steps) leaves no draws out of {steps} steps per walker")
    estimate = setup.sigma is None
    a_ig = 0.5 * (setup.n0 + m)
    b0 = 0.5 * setup.n0 * setup.s0sq

    if cov0 is None:
        cov = laplace_covariance(
            residuals, setup.theta0, sigma=None if estimate else setup.sigma, prior_std=setup.prior_std
        )
    else:
        cov = _check_cov(cov0, d)
    chol0 = _chol_reg(cov, 0.0)
    if chol0 is None:
        raise OptionError("cov0 is not positive definite")
    rng = np.random.default_rng(seed)
    try:
        x0, _ = _initial_states(setup, chol0, W, init_scale, rng)

        def log_prob(theta: np.ndarray) -> np.ndarray:
            c = target.chi2(theta)
            lp = target.log_prior(theta)
            if estimate:
                with np.errstate(invalid="ignore"):
                    lp = lp - a_ig * np.log(b0 + 0.5 * c)
            else:
                lp = lp - 0.5 * c
            lp = np.where(np.isfinite(c), lp, -np.inf)
            return np.column_stack([lp, c])  # blob: chi2 per walker

        sampler = emcee.EnsembleSampler(W, d, log_prob, vectorize=True, moves=moves)
        rstate = np.random.RandomState(int(rng.integers(2**31 - 1))).get_state()
        t_start = time.perf_counter()
        calls0 = target.n_calls
        every = max(1, steps // 200)
        start = emcee.State(x0, random_state=rstate)
        for i, _state in enumerate(sampler.sample(start, iterations=steps)):
            if progress is not None and ((i + 1) % every == 0 or i + 1 == steps):
                progress((i + 1) * W, steps * W)
    finally:
        target.close()
    elapsed = time.perf_counter() - t_start
    chain = sampler.get_chain(discard=burn)  # (steps, walkers, d)
    lp = sampler.get_log_prob(discard=burn)  # (steps, walkers)
    chi2 = np.asarray(sampler.get_blobs(discard=burn), dtype=float).reshape(lp.shape)
    samples = np.ascontiguousarray(chain.transpose(1, 0, 2))
    lp = lp.T.copy()
    chi2 = chi2.T
    s2 = None
    if estimate:
        s2 = (b0 + 0.5 * chi2) / rng.standard_gamma(a_ig, size=chi2.shape)
        lp = target.log_prior(samples.reshape(-1, d)).reshape(lp.shape) - 0.5 * chi2 / s2 - (
            a_ig + 1.0
        ) * np.log(s2) - b0 / s2
    info = {
        "sampler": "emcee",
        "seed": int(seed),
        "n_walkers": W,
        "steps_per_chain": steps,
        "burn_in": burn,
        "n_samples_total": steps * W,
        **setup.run_info(calls0, elapsed),
    }
    return Posterior(samples=samples, names=setup.names, log_post=lp,
                     acceptance_rate=np.asarray(sampler.acceptance_fraction, dtype=float), sigma2=s2,
                     proposal_cov=None, info=info)
