"""Haario's adaptive Metropolis with optional delayed rejection (DRAM), all chains in step.

As in Laine's Matlab toolbox used by the thesis (Ch. 3.4): all chains advance together, one
``residuals`` call with ``K = n_chains`` rows per step plus one for the delayed-rejection stage
(only the rejected chains); the proposal covariance is adapted from the pooled history of all
chains.  The model (likelihood, noise prior, parameter priors) is described in
:mod:`iwr_calib.bayes.mcmc`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from iwr_calib.bayes.options import OptionError, _check_cov, _check_int, check_chains_and_samples
from iwr_calib.bayes.posterior import Posterior
from iwr_calib.bayes.target import ProgressFn, ResidualFn, _chol_reg, _initial_states, _setup, laplace_covariance
from iwr_calib.parallel import Workers

__all__ = ["adaptive_metropolis"]


def adaptive_metropolis(
    residuals: ResidualFn,
    theta0: ArrayLike,
    *,
    n_samples: int,
    n_chains: int = 4,
    cov0: ArrayLike | None = None,
    sigma: float | ArrayLike | None = 1.0,
    s0: float | None = None,
    n0: float = 0.0,
    bounds: Sequence[tuple[float | None, float | None]] | ArrayLike | None = None,
    prior_mean: ArrayLike | None = None,
    prior_std: ArrayLike | None = None,
    delayed_rejection: bool = True,
    dr_scale: float = 5.0,
    adapt_start: int | None = None,
    adapt_interval: int = 25,
    adapt_eps: float = 1e-8,
    freeze_after_burn_in: bool = False,
    burn_in: int | None = None,
    init_scale: float = 1.0,
    names: Sequence[str] | None = None,
    seed: int = 0,
    progress: ProgressFn | None = None,
    workers: Workers = None,
) -> Posterior:
    """Sample the posterior with Haario's adaptive Metropolis (optionally DRAM), chains in step.

    Parameters
    ----------
    residuals
        Vectorized residuals ``(K, d) -> (K, m)``.  Called once per step with the ``n_chains``
        proposals, and once more with the rejected chains' second-stage proposals (DRAM).
    theta0
        Starting point ``(d,)``, normally the least-squares (DE) optimum.
    n_samples
        Total number of draws, all chains and burn-in included: each chain makes
        ``ceil(n_samples / n_chains)`` steps.
    n_chains
        Chains advanced together (``K`` of the residual calls).
    cov0
        Initial proposal/dispersion covariance ``(d, d)`` (or ``(d,)`` variances), e.g.
        ``sigma^2 (J^T J)^-1``.  Default: :func:`laplace_covariance` from a finite-difference
        Jacobian (including the Gaussian prior).  The proposal is ``2.38^2 / d * cov``.
    sigma
        Known noise std (scalar or ``(m,)``), or ``None`` to estimate one common ``sigma^2`` with
        the inverse-gamma prior ``(s0, n0)``: ``s0`` is the prior guess of sigma (default: the
        RMS residual at ``theta0``), ``n0`` its weight (default 0 = non-informative).
    bounds
        ``(d, 2)`` uniform-prior bounds (``None``/``inf`` for an open side).
    prior_mean, prior_std
        Independent Gaussian priors (``inf`` std = none for that parameter).
    delayed_rejection
        Try a second, ``dr_scale`` times narrower proposal after a rejection (DRAM; Laine's
        default shrink factor is 5).
    adapt_start, adapt_interval, adapt_eps
        Adaptation starts after ``adapt_start`` steps (default ``max(100, ceil(20 d / K))``) and
        updates the covariance of the pooled chain history every ``adapt_interval`` steps; the
        proposal covariance is ``2.38^2 / d (C + adapt_eps diag(C))``.
    freeze_after_burn_in
        Stop adapting once the burn-in is over (the kept draws are then a homogeneous Markov
        chain); by default adaptation runs to the end, as in Laine's toolbox.
    burn_in
        Steps per chain discarded from the returned draws (default a quarter of the steps).
    init_scale
        Chains start at ``theta0 + init_scale * N(0, cov0)`` (0: all at ``theta0``).
    names
        Parameter names (default ``theta0``, ``theta1``, ...).
    seed
        Seed of :func:`numpy.random.default_rng`; the same seed gives identical draws.
    progress
        Optional ``progress(done, total)`` callback (in samples), called about 200 times.
    workers
        Where the chains' residuals are evaluated each step (:mod:`iwr_calib.parallel`): ``None``
        (this process), an int (forked processes), an ``Executor``/Dask ``Client`` or a map-like;
        the draws are the same whatever the engine.

    Returns
    -------
    Posterior
    """
    n_samples, K = check_chains_and_samples(n_samples, n_chains, chains_name="n_chains", samples_name="n_samples")
    adapt_interval = _check_int("adapt_interval", adapt_interval, 1)
    if not (math.isfinite(dr_scale) and dr_scale > 0.0):
        raise OptionError(f"dr_scale must be positive, got {dr_scale}")
    if not (math.isfinite(init_scale) and init_scale >= 0.0):
        raise OptionError(f"init_scale must be >= 0, got {init_scale}")
    if not (math.isfinite(adapt_eps) and adapt_eps >= 0.0):
        raise OptionError(f"adapt_eps must be >= 0, got {adapt_eps}")
    setup = _setup(
        residuals, theta0, names=names, sigma=sigma, s0=s0, n0=n0, bounds=bounds,
        prior_mean=prior_mean, prior_std=prior_std, workers=workers,
    )
    d, m, target = setup.d, setup.m, setup.target
    steps = -(-n_samples // K)
    burn = steps // 4 if burn_in is None else _check_int("burn_in", burn_in, 0)
    if burn >= steps:
        raise OptionError(f"burn_in ({burn} steps) leaves no draws out of {steps} steps per chain")
    a_start = max(100, -(-20 * d // K)) if adapt_start is None else _check_int("adapt_start", adapt_start, 1)
    kept = steps - burn
    estimate = setup.sigma is None

    if cov0 is None:
        cov = laplace_covariance(
            residuals, setup.theta0, sigma=setup.sigma if not estimate else None,
            prior_std=setup.prior_std,
        )
    else:
        cov = _check_cov(cov0, d)
    chol0 = _chol_reg(cov, 0.0)
    if chol0 is None:
        raise OptionError("cov0 is not positive definite")
    sd = 2.38**2 / d
    LT = (math.sqrt(sd) * chol0).T.copy()  # proposals: z @ LT  ~  N(0, sd * cov)

    rng = np.random.default_rng(seed)
    t_start = time.perf_counter()
    calls0 = target.n_calls
    try:
        x, chi2_x = _initial_states(setup, chol0, K, init_scale, rng)
        has_prior = target.ip is not None
        lpr_x = target.log_prior(x)
        a_ig = 0.5 * (setup.n0 + m)
        b0 = 0.5 * setup.n0 * setup.s0sq
        if estimate:
            sigma2 = np.full(K, max(setup.chi2_0 / max(m - d, 1), 1e-300))
        else:
            sigma2 = np.ones(K)
        inv2s2 = 0.5 / sigma2
        lp_x = lpr_x - chi2_x * inv2s2

        samples = np.empty((K, kept, d))
        lp_out = np.empty((K, kept))
        s2_buf = np.empty((K, kept if estimate else 0))   # the sigma^2 draws (estimated noise only)
        s2_out = s2_buf if estimate else None
        n_acc = np.zeros(K, dtype=np.int64)
        n_acc1 = 0
        n_dr_try = 0
        n_dr_acc = 0
        dr_inv = 1.0 / dr_scale

        # Pooled running mean / scatter matrix of the whole history (Chan et al. batch update).
        n_tot = 0
        mean_tot = np.zeros(d)
        m2_tot = np.zeros((d, d))
        n_updates = 0

        # The run is cut in segments of ``adapt_interval`` steps.  The proposal is fixed within a
        # segment, so all its random numbers, proposal increments and the proposal-density part of
        # the DR acceptance ratio are computed once per segment with a few large array operations.
        seg = adapt_interval
        hist = np.empty((seg, K, d))
        every = max(1, steps // 200)
        total = steps * K
        y2 = np.empty((K, d))
        chi2_2 = np.empty(K)
        lpr_2 = np.zeros(K)
        lpr_y = lpr_2

        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            for s_begin in range(0, steps, seg):
                ns = min(seg, steps - s_begin)
                z1 = rng.standard_normal((ns, K, d))
                dy1 = z1 @ LT
                lu1 = np.log(rng.random((ns, K)))
                if delayed_rejection:
                    z2 = rng.standard_normal((ns, K, d))
                    dy2 = (z2 @ LT) * dr_inv
                    w = z1 - z2 * dr_inv
                    log_q = -0.5 * (np.einsum("skd,skd->sk", w, w) - np.einsum("skd,skd->sk", z1, z1))
                    lu2 = np.log(rng.random((ns, K)))
                if estimate:
                    g = rng.standard_gamma(a_ig, size=(ns, K))
                for j in range(ns):
                    t = s_begin + j
                    y = x + dy1[j]
                    chi2_y = target.chi2(y)
                    lp_y = chi2_y * -inv2s2
                    if has_prior:
                        lpr_y = target.log_prior(y)
                        lp_y += lpr_y
                    log_a1 = lp_y - lp_x
                    acc = lu1[j] < log_a1
                    n1 = int(np.count_nonzero(acc))
                    n_acc1 += n1
                    if n1:
                        np.copyto(x, y, where=acc[:, None])
                        np.copyto(chi2_x, chi2_y, where=acc)
                        np.copyto(lp_x, lp_y, where=acc)
                        if has_prior:
                            np.copyto(lpr_x, lpr_y, where=acc)
                    if delayed_rejection and n1 < K:
                        # second stage for the rejected chains only (x still holds their state)
                        rej = ~acc
                        np.add(x, dy2[j], out=y2)
                        if n1:
                            chi2_2.fill(np.inf)
                            chi2_2[rej] = target.chi2(y2[rej])
                        else:
                            chi2_2[:] = target.chi2(y2)
                        lp_2 = chi2_2 * -inv2s2
                        if has_prior:
                            lpr_2 = target.log_prior(y2)
                            lp_2 += lpr_2
                        # alpha2 = min(1, pi(y2) q1(y2, y1) (1 - a1(y2, y1)) / (pi(x) q1(x, y1) (1 - a1(x, y1))))
                        log_a2 = (
                            lp_2 - lp_x + log_q[j]
                            + np.log1p(-np.exp(np.minimum(lp_y - lp_2, 0.0)))
                            - np.log1p(-np.exp(log_a1))
                        )
                        acc2 = (lu2[j] < log_a2) & rej
                        n2 = int(np.count_nonzero(acc2))
                        n_dr_try += K - n1
                        n_dr_acc += n2
                        if n2:
                            np.copyto(x, y2, where=acc2[:, None])
                            np.copyto(chi2_x, chi2_2, where=acc2)
                            np.copyto(lp_x, lp_2, where=acc2)
                            if has_prior:
                                np.copyto(lpr_x, lpr_2, where=acc2)
                            acc |= acc2
                    if estimate:
                        # Gibbs step: sigma^2 | theta ~ IG((n0 + m) / 2, (n0 s0^2 + SS) / 2)
                        sigma2 = (b0 + 0.5 * chi2_x) / g[j]
                        inv2s2 = 0.5 / sigma2
                        lp_x = lpr_x - chi2_x * inv2s2
                    if t >= burn:
                        k = t - burn
                        samples[:, k] = x
                        n_acc += acc
                        if estimate:
                            s2_buf[:, k] = sigma2
                            lp_out[:, k] = lp_x - (0.5 * m + 0.5 * setup.n0 + 1.0) * np.log(sigma2) - b0 / sigma2
                        else:
                            lp_out[:, k] = lp_x
                    hist[j] = x
                    if progress is not None and ((t + 1) % every == 0 or t + 1 == steps):
                        progress((t + 1) * K, total)
                # ---- covariance adaptation from the segment just finished
                t_end = s_begin + ns
                if freeze_after_burn_in and s_begin >= burn:
                    continue
                chunk = hist[:ns].reshape(-1, d)
                nc = chunk.shape[0]
                mc = chunk.mean(axis=0)
                dc = chunk - mc
                delta = mc - mean_tot
                n_new = n_tot + nc
                m2_tot += dc.T @ dc + np.outer(delta, delta) * (n_tot * nc / n_new)
                mean_tot += delta * (nc / n_new)
                n_tot = n_new
                if t_end >= a_start and n_tot > d and t_end < steps:
                    L = _chol_reg(m2_tot / (n_tot - 1), adapt_eps)
                    if L is not None:
                        LT = (math.sqrt(sd) * L).T.copy()
                        n_updates += 1

    finally:
        target.close()
    elapsed = time.perf_counter() - t_start
    prop_cov = (LT.T @ LT) / sd
    info = {
        "sampler": "dram" if delayed_rejection else "am",
        "seed": int(seed),
        "n_chains": K,
        "steps_per_chain": steps,
        "burn_in": burn,
        "n_samples_total": total,
        "adapt_start": a_start,
        "adapt_interval": adapt_interval,
        "covariance_updates": n_updates,
        "freeze_after_burn_in": bool(freeze_after_burn_in),
        "dr_scale": float(dr_scale) if delayed_rejection else None,
        "stage1_acceptance": n_acc1 / total,
        "dr_acceptance": (n_dr_acc / n_dr_try) if n_dr_try else None,
        **setup.run_info(calls0, elapsed),
    }
    return Posterior(samples=samples, names=setup.names, log_post=lp_out, acceptance_rate=n_acc / kept,
                     sigma2=s2_out, proposal_cov=prop_cov, info=info)

