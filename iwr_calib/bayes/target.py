"""The target density of the samplers: vectorized chi-square and log prior, setup checks, start.

:func:`_setup` validates a sampling problem (residual function, start, names, bounds, priors,
noise) and returns the :class:`_Target` that both samplers call; :func:`laplace_covariance` is the
Gauss-Newton covariance at the optimum that seeds the proposals.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from iwr_calib.bayes.options import OptionError, _check_bounds, _check_sigma, _check_vector, _names
from iwr_calib.errors import ClosureError, DataError
from iwr_calib.parallel import RowMap, Workers

__all__ = ["ProgressFn", "ResidualFn", "laplace_covariance"]

ResidualFn = Callable[[np.ndarray], np.ndarray]
"""``residuals(theta: (K, d)) -> (K, m)``."""

ProgressFn = Callable[[int, int], None]
"""``progress(done, total)``, counted in samples (all chains together)."""


class _RowSafe:
    """``residuals`` with a :class:`ClosureError` of a batch turned into ``nan`` rows for the rows
    that fail (the batch is re-evaluated row by row).  Picklable when ``residuals`` is, so it can
    run on other processes or machines."""

    def __init__(self, residuals: ResidualFn, m: int) -> None:
        self.residuals = residuals
        self.m = m

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        try:
            return np.asarray(self.residuals(theta), dtype=float)
        except ClosureError:
            if theta.shape[0] == 1:
                return np.full((1, self.m), np.nan)
            return np.concatenate([self(theta[k : k + 1]) for k in range(theta.shape[0])])


class _Target:
    """Vectorized ``chi2(theta)`` (sum of squared, sigma-weighted residuals) and log prior."""

    def __init__(
        self,
        residuals: ResidualFn,
        d: int,
        m: int,
        sigma: float | np.ndarray | None,
        bounds: np.ndarray | None,
        prior_mean: np.ndarray | None,
        prior_std: np.ndarray | None,
        workers: Workers = None,
    ) -> None:
        self.residuals = residuals
        # a population of theta rows is evaluated in chunks where ``workers`` says (this process by default)
        self.evaluate = RowMap(_RowSafe(residuals, m), workers)
        self.d = d
        self.m = m
        # per-residual weights 1/sigma^2 (chi2 = (r * r) @ w: one fused BLAS call per batch)
        if sigma is None:
            self.w = np.ones(m)
        else:
            self.w = np.broadcast_to(1.0 / np.asarray(sigma, dtype=float) ** 2, (m,)).copy()
        self.lo = self.hi = None
        if bounds is not None:
            self.lo = np.ascontiguousarray(bounds[:, 0])
            self.hi = np.ascontiguousarray(bounds[:, 1])
        self.mu = self.ip = None
        if prior_std is not None:
            assert prior_mean is not None
            has = np.isfinite(prior_std)
            self.ip = np.where(has, 1.0 / np.where(has, prior_std, 1.0), 0.0)
            self.mu = np.where(has, prior_mean, 0.0)
        self.n_calls = 0
        self.n_evals = 0

    def in_bounds(self, theta: np.ndarray) -> np.ndarray | None:
        if self.lo is None:
            return None
        return np.all((theta >= self.lo) & (theta <= self.hi), axis=1)

    def log_prior(self, theta: np.ndarray) -> np.ndarray:
        """Gaussian part of the log prior (bounds are handled in :meth:`chi2`)."""
        if self.ip is None:
            return np.zeros(theta.shape[0])
        z = (theta - self.mu) * self.ip
        return -0.5 * np.einsum("ij,ij->i", z, z)

    def _call(self, theta: np.ndarray) -> np.ndarray:
        self.n_calls += 1
        self.n_evals += theta.shape[0]
        r = self.evaluate(theta)
        if r.shape != (theta.shape[0], self.m):
            raise ValueError(
                f"residual function returned shape {r.shape} for {theta.shape[0]} parameter "
                f"vectors, expected {(theta.shape[0], self.m)}"
            )
        return r

    def close(self) -> None:
        """Shut down a process pool started for ``workers=n``."""
        self.evaluate.close()

    def _chi2_raw(self, theta: np.ndarray) -> np.ndarray:
        r = self._call(theta)
        c = (r * r) @ self.w
        if np.count_nonzero(np.isfinite(c)) < c.size:
            c[~np.isfinite(c)] = np.inf
        return c

    def chi2(self, theta: np.ndarray) -> np.ndarray:
        """Weighted sum of squares per row; ``inf`` outside the bounds or for failed rows."""
        inb = self.in_bounds(theta)
        if inb is None or inb.all():
            return self._chi2_raw(theta)
        out = np.full(theta.shape[0], np.inf)
        if inb.any():
            out[inb] = self._chi2_raw(theta[inb])
        return out



@dataclass
class _Setup:
    theta0: np.ndarray
    d: int
    m: int
    names: list[str]
    sigma: float | np.ndarray | None
    bounds: np.ndarray | None
    prior_mean: np.ndarray | None
    prior_std: np.ndarray | None
    target: _Target
    chi2_0: float
    s0sq: float
    n0: float

    def run_info(self, calls0: int, elapsed: float) -> dict[str, Any]:
        """The run metadata both samplers report: noise estimation, residual calls, time."""
        estimate = self.sigma is None
        return {"sigma_estimated": bool(estimate), "s0": math.sqrt(self.s0sq) if estimate else None,
                "n0": self.n0 if estimate else None, "residual_calls": self.target.n_calls - calls0,
                "elapsed_s": elapsed, "n_residuals": self.m}


def _setup(
    residuals: ResidualFn,
    theta0: ArrayLike,
    *,
    names: Sequence[str] | None,
    sigma: Any,
    s0: float | None,
    n0: float,
    bounds: Any,
    prior_mean: ArrayLike | None,
    prior_std: ArrayLike | None,
    workers: Workers = None,
) -> _Setup:
    if not callable(residuals):
        raise OptionError("residuals must be a callable residuals(theta (K, d)) -> (K, m)")
    t0 = np.asarray(theta0, dtype=float)
    if t0.ndim != 1 or t0.size == 0:
        raise OptionError(f"theta0 must be a non-empty 1-D vector, got shape {t0.shape}")
    if not np.all(np.isfinite(t0)):
        raise OptionError("theta0 has non-finite entries")
    d = t0.size
    nm = _names(names, d)
    b = _check_bounds(bounds, d)
    if b is not None and not np.all((t0 >= b[:, 0]) & (t0 <= b[:, 1])):
        out = [nm[i] for i in np.flatnonzero((t0 < b[:, 0]) | (t0 > b[:, 1]))]
        raise OptionError(f"theta0 is outside the bounds for {', '.join(out)}")
    pm = ps = None
    if prior_std is not None:
        if prior_mean is None:
            raise OptionError("prior_std given without prior_mean")
        ps = _check_vector("prior_std", prior_std, d, allow_inf=True)
        if np.any(ps <= 0.0):
            raise OptionError("prior_std must be positive (use inf for no Gaussian prior)")
        pm = _check_vector("prior_mean", prior_mean, d)
    elif prior_mean is not None:
        raise OptionError("prior_mean given without prior_std")
    r0 = np.asarray(residuals(t0[None, :].copy()), dtype=float)
    if r0.ndim != 2 or r0.shape[0] != 1 or r0.shape[1] == 0:
        raise ValueError(f"residual function must return shape (1, m) for one vector, got {r0.shape}")
    m = r0.shape[1]
    if not np.all(np.isfinite(r0)):
        raise DataError("the residuals at theta0 are not finite")
    sig = _check_sigma(sigma, m)
    target = _Target(residuals, d, m, sig, b, pm, ps, workers)
    chi2_0 = float(target.chi2(t0[None, :])[0])
    if not math.isfinite(chi2_0):
        raise DataError("the residuals at theta0 are not finite")
    if not (math.isfinite(n0) and n0 >= 0.0):
        raise OptionError(f"n0 must be >= 0, got {n0}")
    if sig is None:
        if s0 is None:
            s0sq = chi2_0 / max(m - d, 1)
        else:
            if not (math.isfinite(s0) and s0 > 0.0):
                raise OptionError(f"s0 must be positive and finite, got {s0}")
            s0sq = float(s0) ** 2
        if n0 == 0.0 and m <= 2:
            raise DataError("too few residuals to estimate the noise variance")
    else:
        s0sq = 1.0
    return _Setup(t0, d, m, nm, sig, b, pm, ps, target, chi2_0, s0sq, float(n0))


def _fd_jacobian(residuals: ResidualFn, theta0: np.ndarray, rel_step: float) -> np.ndarray:
    """Central-difference Jacobian ``(m, d)`` in one vectorized call of ``2 d`` rows."""
    d = theta0.size
    h = rel_step * np.maximum(np.abs(theta0), 1.0)
    pts = np.repeat(theta0[None, :], 2 * d, axis=0)
    idx = np.arange(d)
    pts[idx, idx] += h
    pts[d + idx, idx] -= h
    r = np.asarray(residuals(pts), dtype=float)
    if not np.all(np.isfinite(r)):
        raise DataError("residuals are not finite around theta0 (finite-difference Jacobian)")
    return ((r[:d] - r[d:]) / (2.0 * h[:, None])).T


def laplace_covariance(
    residuals: ResidualFn,
    theta0: ArrayLike,
    *,
    sigma: float | ArrayLike | None = 1.0,
    jacobian: ArrayLike | None = None,
    prior_std: ArrayLike | None = None,
    rel_step: float = 1e-6,
    rcond: float = 1e-10,
) -> np.ndarray:
    """Gauss-Newton (Laplace) covariance ``(J^T W J + P)^-1`` at the least-squares optimum.

    ``W = diag(1 / sigma^2)``; with ``sigma=None`` the variance is estimated as
    ``SS / (m - d)``.  ``P = diag(1 / prior_std^2)``.  ``jacobian`` is ``dr/dtheta`` of shape
    ``(m, d)``; if omitted it is computed by central differences (one call with ``2 d`` rows,
    step ``rel_step * max(|theta|, 1)``).  The inverse is taken on the column-scaled matrix with
    eigenvalues clamped at ``rcond`` times the largest, so that an unidentifiable (rank-deficient)
    model still gives a finite, positive-definite covariance (very wide in the null directions).
    """
    t0 = np.asarray(theta0, dtype=float).ravel()
    d = t0.size
    r0 = np.asarray(residuals(t0[None, :].copy()), dtype=float)[0]
    m = r0.size
    if jacobian is None:
        J = _fd_jacobian(residuals, t0, rel_step)
    else:
        J = np.asarray(jacobian, dtype=float)
        if J.shape != (m, d):
            raise OptionError(f"jacobian must have shape {(m, d)}, got {J.shape}")
    if sigma is None:
        s2 = float(r0 @ r0) / max(m - d, 1)
        H = (J.T @ J) / s2
    else:
        s = _check_sigma(sigma, m)
        w = np.broadcast_to(1.0 / np.asarray(s) ** 2, (m,))
        H = J.T @ (J * w[:, None])
    if prior_std is not None:
        ps = _check_vector("prior_std", prior_std, d, allow_inf=True)
        H = H + np.diag(np.where(np.isfinite(ps), 1.0 / ps**2, 0.0))
    dg = np.sqrt(np.diag(H))
    dg = np.where(dg > 0.0, dg, 1.0)
    A = H / np.outer(dg, dg)
    ev, V = np.linalg.eigh((A + A.T) / 2.0)
    ev = np.maximum(ev, max(float(ev.max()), 1e-300) * rcond)
    cov = (V / ev) @ V.T / np.outer(dg, dg)
    return (cov + cov.T) / 2.0


def _chol_reg(cov: np.ndarray, eps: float) -> np.ndarray | None:
    """Lower Cholesky factor of ``cov + eps * diag(cov)``, increasing ``eps`` if needed."""
    dg = np.diag(cov).copy()
    tiny = max(float(dg.max()), 1e-300) * 1e-14
    dg = np.maximum(dg, tiny)
    e = eps
    for _ in range(8):
        try:
            return np.linalg.cholesky(cov + np.diag(e * dg))
        except np.linalg.LinAlgError:
            e = max(e * 100.0, 1e-12)
    return None


def _initial_states(
    setup: _Setup, chol0: np.ndarray, K: int, init_scale: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Chains dispersed around theta0 with covariance ``init_scale^2 cov0`` (rows with zero
    posterior density are redrawn with a shrinking scale and finally set to theta0)."""
    t0 = setup.theta0
    x = np.repeat(t0[None, :], K, axis=0)
    chi2 = np.full(K, setup.chi2_0)
    if init_scale <= 0.0:
        return x, chi2
    todo = np.arange(K)
    scale = init_scale
    for _ in range(20):
        z = rng.standard_normal((todo.size, setup.d))
        cand = t0 + scale * (z @ chol0.T)
        c = setup.target.chi2(cand)
        ok = np.isfinite(c)
        x[todo[ok]] = cand[ok]
        chi2[todo[ok]] = c[ok]
        todo = todo[~ok]
        if todo.size == 0:
            break
        scale *= 0.5
    return x, chi2


