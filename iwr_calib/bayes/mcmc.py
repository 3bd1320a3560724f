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
(rank-normalized split R-hat and bulk/tail ESS of Vehtari et al. 2021, implemented here).

Residual functions may return ``nan``/``inf`` rows (the point is then rejected); a
:class:`~iwr_calib.errors.ClosureError` raised by a batch call makes the sampler re-evaluate that
batch row by row, rejecting the rows that fail.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy import fft as _fft
from scipy import special

from iwr_calib.errors import ClosureError, DataError, InputError, UserError

__all__ = [
    "OptionError",
    "Posterior",
    "ResidualFn",
    "adaptive_metropolis",
    "emcee_sample",
    "ess_bulk",
    "ess_tail",
    "laplace_covariance",
    "rhat",
]

ResidualFn = Callable[[np.ndarray], np.ndarray]
"""``residuals(theta: (K, d)) -> (K, m)``."""

ProgressFn = Callable[[int, int], None]
"""``progress(done, total)``, counted in samples (all chains together)."""

_FORMAT = "iwr-calib-posterior"
_FORMAT_VERSION = 1


class OptionError(UserError):
    """A sampler or analysis option is invalid (wrong shape, out of range, inconsistent)."""


# ----------------------------------------------------------------------------------------------
# Convergence diagnostics (Vehtari, Gelman, Simpson, Carpenter, Buerkner 2021)
# ----------------------------------------------------------------------------------------------


def _as_chains(x: ArrayLike) -> np.ndarray:
    """``(draws,)``, ``(chains, draws)`` or ``(chains, draws, d)`` -> ``(chains, draws, d)``."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[None, :, None]
    elif a.ndim == 2:
        a = a[:, :, None]
    elif a.ndim != 3:
        raise OptionError(f"draws must have shape (chains, draws[, d]), got {a.shape}")
    return a


def _split_chains(a: np.ndarray) -> np.ndarray:
    """Split each chain in two halves (dropping the middle draw of odd-length chains)."""
    n = a.shape[1]
    half = n // 2
    return np.concatenate([a[:, :half], a[:, n - half :]], axis=0)


def _avg_ranks(v: np.ndarray) -> np.ndarray:
    """Ranks 1..n of a 1-D array, ties sharing their average rank (as ``rankdata``)."""
    order = np.argsort(v)
    sv = v[order]
    obs = np.empty(sv.size, dtype=bool)
    obs[0] = True
    np.not_equal(sv[1:], sv[:-1], out=obs[1:])
    dense = np.cumsum(obs)
    cnt = np.append(np.flatnonzero(obs), sv.size)
    ranks = np.empty(sv.size)
    ranks[order] = 0.5 * (cnt[dense] + cnt[dense - 1] + 1)
    return ranks


def _z_scale(a: np.ndarray) -> np.ndarray:
    """Rank-normalize ``(chains, draws)`` values to standard-normal scores."""
    r = _avg_ranks(a.ravel()).reshape(a.shape)
    return special.ndtri((r - 0.375) / (a.size + 0.25))


def _rhat_basic(a: np.ndarray) -> float:
    """Classic (Gelman-Rubin) potential scale reduction of ``(chains, draws)`` draws."""
    n = a.shape[1]
    within = float(np.mean(np.var(a, axis=1, ddof=1)))
    between = n * float(np.var(np.mean(a, axis=1), ddof=1))
    if not within > 0.0:
        return math.nan
    return math.sqrt((between / within + n - 1.0) / n)


def _autocov(a: np.ndarray) -> np.ndarray:
    """Biased autocovariance of every row of ``(chains, draws)`` (FFT, zero padded)."""
    n = a.shape[1]
    nfft = _fft.next_fast_len(2 * n, real=True)
    c = a - a.mean(axis=1, keepdims=True)
    f = _fft.rfft(c, n=nfft, axis=1)
    return _fft.irfft(f * np.conjugate(f), n=nfft, axis=1)[:, :n] / n


def _ess_basic(a: np.ndarray) -> float:
    """Multi-chain ESS of ``(chains, draws)`` with Geyer's initial monotone sequence."""
    n_chain, n_draw = a.shape
    if n_draw < 4:
        return math.nan
    acov = _autocov(a)
    mean_acov = acov.mean(axis=0)
    chain_mean = a.mean(axis=1)
    mean_var = mean_acov[0] * n_draw / (n_draw - 1.0)
    var_plus = mean_var * (n_draw - 1.0) / n_draw
    if n_chain > 1:
        var_plus += np.var(chain_mean, ddof=1)
    if not var_plus > 0.0:
        return math.nan
    rho = np.zeros(n_draw)
    rho_even = 1.0
    rho[0] = rho_even
    rho_odd = 1.0 - (mean_var - mean_acov[1]) / var_plus
    rho[1] = rho_odd
    t = 1
    while t < n_draw - 3 and rho_even + rho_odd > 0.0:
        rho_even = 1.0 - (mean_var - mean_acov[t + 1]) / var_plus
        rho_odd = 1.0 - (mean_var - mean_acov[t + 2]) / var_plus
        if rho_even + rho_odd >= 0.0:
            rho[t + 1] = rho_even
            rho[t + 2] = rho_odd
        t += 2
    max_t = t - 2
    if rho_even > 0.0:
        rho[max_t + 1] = rho_even
    t = 1
    while t <= max_t - 2:
        if rho[t + 1] + rho[t + 2] > rho[t - 1] + rho[t]:
            rho[t + 1] = (rho[t - 1] + rho[t]) / 2.0
            rho[t + 2] = rho[t + 1]
        t += 2
    total = n_chain * n_draw
    tau = -1.0 + 2.0 * float(np.sum(rho[: max_t + 1])) + float(np.sum(rho[max_t + 1 : max_t + 2]))
    tau = max(tau, 1.0 / math.log10(total))
    return total / tau


def _per_param(x: ArrayLike, fn: Callable[[np.ndarray], float]) -> np.ndarray:
    a = _as_chains(x)
    out = np.empty(a.shape[2])
    for i in range(a.shape[2]):
        ai = a[:, :, i]
        out[i] = math.nan if not np.all(np.isfinite(ai)) or np.ptp(ai) == 0.0 else fn(ai)
    return out


def _rhat_one(a: np.ndarray, z_split: np.ndarray | None = None) -> float:
    if z_split is None:
        z_split = _z_scale(_split_chains(a))
    bulk = _rhat_basic(z_split)
    folded = np.abs(a - np.median(a))
    tail = _rhat_basic(_z_scale(_split_chains(folded)))
    return max(bulk, tail)


def rhat(x: ArrayLike) -> np.ndarray:
    """Rank-normalized split R-hat (max of bulk and folded-tail R-hat) per parameter.

    ``x`` has shape ``(chains, draws)`` or ``(chains, draws, d)``; returns shape ``(d,)``
    (``nan`` for a constant parameter).  Values below 1.01 indicate converged chains.
    """
    return _per_param(x, _rhat_one)


def _rhat_and_ess(x: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rhat` and :func:`ess_bulk` together, ranking each parameter's draws once less."""
    a3 = _as_chains(x)
    rh = np.full(a3.shape[2], math.nan)
    es = np.full(a3.shape[2], math.nan)
    for i in range(a3.shape[2]):
        a = a3[:, :, i]
        if not np.all(np.isfinite(a)) or np.ptp(a) == 0.0:
            continue
        z = _z_scale(_split_chains(a))
        rh[i] = _rhat_one(a, z)
        es[i] = _ess_basic(z)
    return rh, es


def ess_bulk(x: ArrayLike) -> np.ndarray:
    """Bulk effective sample size (rank-normalized split chains) per parameter, shape ``(d,)``."""
    return _per_param(x, lambda a: _ess_basic(_z_scale(_split_chains(a))))


def ess_tail(x: ArrayLike) -> np.ndarray:
    """Tail effective sample size (min over the 5 % and 95 % quantile indicators), ``(d,)``."""

    def one(a: np.ndarray) -> float:
        s = _split_chains(a)
        lo, hi = np.quantile(a, [0.05, 0.95])
        vals = []
        for ind in (s <= lo, s <= hi):
            f = ind.astype(float)
            vals.append(math.nan if np.ptp(f) == 0.0 else _ess_basic(f))
        return float(np.nanmin(vals)) if np.any(np.isfinite(vals)) else math.nan

    return _per_param(x, one)


# ----------------------------------------------------------------------------------------------
# Posterior container
# ----------------------------------------------------------------------------------------------


def _json_float(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


@dataclass(eq=False)
class Posterior:
    """Draws from a posterior, with summaries and diagnostics.

    Attributes
    ----------
    samples : ndarray ``(chains, draws, d)``
        Post-burn-in draws of the parameters (SI units, as given by the residual function).
    names : list of str
        Parameter names (``d`` of them).
    log_post : ndarray ``(chains, draws)``
        Log posterior density (up to a constant) at each draw.  With an estimated noise variance
        it is the joint density of ``(theta, sigma^2)``.
    acceptance_rate : ndarray ``(chains,)``
        Fraction of moves accepted per chain (adaptive Metropolis: any stage, over the kept
        draws; emcee: over the whole run).
    sigma2 : ndarray ``(chains, draws)`` or None
        Draws of the noise variance when it was estimated (``sigma=None``).
    proposal_cov : ndarray ``(d, d)`` or None
        Final (adapted) proposal covariance, without the ``2.38^2/d`` scale: a good ``cov0``
        for a follow-up run.
    info : dict
        JSON-serialisable run metadata (sampler, seed, steps, timing, calls ...).

    Derived quantities are cached: treat the arrays as read-only.
    """

    samples: np.ndarray
    names: list[str]
    log_post: np.ndarray
    acceptance_rate: np.ndarray
    sigma2: np.ndarray | None = None
    proposal_cov: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.samples = np.asarray(self.samples, dtype=float)
        if self.samples.ndim != 3:
            raise DataError(f"posterior samples must be (chains, draws, d), got {self.samples.shape}")
        c, n, d = self.samples.shape
        self.names = [str(s) for s in self.names]
        if len(self.names) != d:
            raise DataError(f"posterior has {d} parameters but {len(self.names)} names")
        self.log_post = np.asarray(self.log_post, dtype=float).reshape(c, n)
        self.acceptance_rate = np.asarray(self.acceptance_rate, dtype=float).reshape(c)
        if self.sigma2 is not None:
            self.sigma2 = np.asarray(self.sigma2, dtype=float).reshape(c, n)
        if self.proposal_cov is not None:
            self.proposal_cov = np.asarray(self.proposal_cov, dtype=float).reshape(d, d)

    # -- shape ---------------------------------------------------------------------------------
    @property
    def n_chains(self) -> int:
        """Number of chains (walkers for emcee)."""
        return int(self.samples.shape[0])

    @property
    def n_draws(self) -> int:
        """Kept draws per chain."""
        return int(self.samples.shape[1])

    @property
    def n_params(self) -> int:
        """Number of parameters ``d``."""
        return int(self.samples.shape[2])

    @property
    def flat(self) -> np.ndarray:
        """All draws pooled, shape ``(chains * draws, d)``."""
        return self.samples.reshape(-1, self.n_params)

    def index(self, name_or_index: str | int) -> int:
        """Index of a parameter given by name or index; raises :class:`OptionError`."""
        if isinstance(name_or_index, (int, np.integer)):
            i = int(name_or_index)
            if not -self.n_params <= i < self.n_params:
                raise OptionError(f"parameter index {i} out of range 0..{self.n_params - 1}")
            return i % self.n_params
        try:
            return self.names.index(str(name_or_index))
        except ValueError:
            raise OptionError(f"unknown parameter {name_or_index!r}") from None

    # -- summaries -----------------------------------------------------------------------------
    @cached_property
    def mean(self) -> np.ndarray:
        """Posterior mean per parameter, ``(d,)``."""
        return self.flat.mean(axis=0)

    @cached_property
    def std(self) -> np.ndarray:
        """Posterior standard deviation per parameter, ``(d,)``."""
        return self.flat.std(axis=0, ddof=1)

    @cached_property
    def covariance(self) -> np.ndarray:
        """Posterior covariance, ``(d, d)``."""
        return np.atleast_2d(np.cov(self.flat, rowvar=False))

    @cached_property
    def correlation(self) -> np.ndarray:
        """Posterior correlation matrix, ``(d, d)`` (0 off-diagonal for constant parameters)."""
        cov = self.covariance
        s = np.sqrt(np.diag(cov))
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = cov / np.outer(s, s)
        corr[~np.isfinite(corr)] = 0.0
        np.fill_diagonal(corr, 1.0)
        return np.clip(corr, -1.0, 1.0)

    def interval(self, prob: float = 0.95) -> np.ndarray:
        """Equal-tailed credible interval per parameter, ``(d, 2)`` as ``[lo, hi]``."""
        if not 0.0 < prob < 1.0:
            raise OptionError(f"credible-interval probability must be in (0, 1), got {prob}")
        q = np.quantile(self.flat, [(1.0 - prob) / 2.0, (1.0 + prob) / 2.0], axis=0)
        return q.T.copy()

    @cached_property
    def _rhat_ess(self) -> tuple[np.ndarray, np.ndarray]:
        return _rhat_and_ess(self.samples)

    @property
    def ess(self) -> np.ndarray:
        """Bulk effective sample size per parameter, ``(d,)``."""
        return self._rhat_ess[1]

    @cached_property
    def ess_tail(self) -> np.ndarray:
        """Tail effective sample size per parameter, ``(d,)``."""
        return ess_tail(self.samples)

    @property
    def rhat(self) -> np.ndarray:
        """Rank-normalized split R-hat per parameter, ``(d,)``."""
        return self._rhat_ess[0]

    @property
    def mcse(self) -> np.ndarray:
        """Monte-Carlo standard error of the posterior mean, ``std / sqrt(ess)``."""
        return self.std / np.sqrt(self.ess)

    @property
    def sigma(self) -> np.ndarray | None:
        """Draws of the noise standard deviation ``(chains, draws)``, if it was estimated."""
        return None if self.sigma2 is None else np.sqrt(self.sigma2)

    def summary(self, prob: float = 0.95) -> list[dict[str, Any]]:
        """One dict per parameter: name, mean, std, lo, hi (``prob`` interval), ess, rhat, mcse."""
        iv = self.interval(prob)
        rows = []
        for i, name in enumerate(self.names):
            rows.append(
                {
                    "name": name,
                    "mean": float(self.mean[i]),
                    "std": float(self.std[i]),
                    "lo": float(iv[i, 0]),
                    "hi": float(iv[i, 1]),
                    "ess": float(self.ess[i]),
                    "rhat": float(self.rhat[i]),
                    "mcse": float(self.mcse[i]),
                }
            )
        return rows

    def to_json_dict(self, prob: float = 0.95) -> dict[str, Any]:
        """Summary, correlation and diagnostics as plain JSON types (``nan`` -> ``None``)."""
        rows = [{k: (_json_float(v) if k != "name" else v) for k, v in r.items()} for r in self.summary(prob)]
        rh = self.rhat
        es = self.ess
        max_rhat = float(np.nanmax(rh)) if np.any(np.isfinite(rh)) else math.nan
        min_ess = float(np.nanmin(es)) if np.any(np.isfinite(es)) else math.nan
        noise = None
        if self.sigma2 is not None:
            s = np.sqrt(self.sigma2)
            lo, hi = np.quantile(s, [(1.0 - prob) / 2.0, (1.0 + prob) / 2.0])
            noise = {
                "sigma_mean": _json_float(s.mean()),
                "sigma_std": _json_float(s.std(ddof=1)),
                "sigma_lo": _json_float(lo),
                "sigma_hi": _json_float(hi),
                "ess": _json_float(ess_bulk(self.sigma2)[0]),
                "rhat": _json_float(rhat(self.sigma2)[0]),
            }
        return {
            "format": _FORMAT,
            "names": list(self.names),
            "n_chains": self.n_chains,
            "n_draws": self.n_draws,
            "prob": float(prob),
            "summary": rows,
            "correlation": [[_json_float(v) for v in row] for row in self.correlation],
            "noise": noise,
            "diagnostics": {
                "acceptance_rate": [_json_float(a) for a in self.acceptance_rate],
                "acceptance_rate_mean": _json_float(np.mean(self.acceptance_rate)),
                "max_rhat": _json_float(max_rhat),
                "min_ess": _json_float(min_ess),
                "converged": bool(max_rhat < 1.01 and min_ess >= 400.0),
            },
            "info": json.loads(json.dumps(self.info, default=_json_default)),
        }

    # -- persistence ---------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write a compressed ``.npz`` atomically (temp file in the same directory + rename)."""
        path = Path(path)
        directory = path.parent if str(path.parent) else Path(".")
        if not directory.is_dir():
            raise InputError(f"{path}: directory {directory} does not exist")
        arrays: dict[str, np.ndarray] = {
            "format": np.array(_FORMAT),
            "format_version": np.array(_FORMAT_VERSION),
            "samples": self.samples,
            "names": np.array(self.names, dtype=str),
            "log_post": self.log_post,
            "acceptance_rate": self.acceptance_rate,
            "info_json": np.array(json.dumps(self.info, default=_json_default)),
        }
        if self.sigma2 is not None:
            arrays["sigma2"] = self.sigma2
        if self.proposal_cov is not None:
            arrays["proposal_cov"] = self.proposal_cov
        import io as _bytes_io

        from iwr_calib.files import atomic_write_bytes

        buf = _bytes_io.BytesIO()
        np.savez_compressed(buf, **arrays)
        return atomic_write_bytes(path, buf.getvalue(), force=True)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Posterior:
        """Read a file written by :meth:`save`; a bad file raises :class:`InputError`."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                if "format" not in z.files or str(z["format"]) != _FORMAT:
                    raise InputError(f"{path}: not an iwr-calib posterior file")
                version = int(z["format_version"])
                if version != _FORMAT_VERSION:
                    raise InputError(f"{path}: posterior file version {version}, expected {_FORMAT_VERSION}")
                return cls(
                    samples=z["samples"],
                    names=[str(s) for s in z["names"]],
                    log_post=z["log_post"],
                    acceptance_rate=z["acceptance_rate"],
                    sigma2=z["sigma2"] if "sigma2" in z.files else None,
                    proposal_cov=z["proposal_cov"] if "proposal_cov" in z.files else None,
                    info=json.loads(str(z["info_json"])),
                )
        except InputError:
            raise
        except FileNotFoundError:
            raise InputError(f"{path}: no such file") from None
        except (OSError, ValueError, KeyError, DataError) as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise InputError(f"{path}: cannot read posterior file ({msg})") from None


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


# ----------------------------------------------------------------------------------------------
# Target density
# ----------------------------------------------------------------------------------------------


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
    ) -> None:
        self.residuals = residuals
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
        try:
            r = np.asarray(self.residuals(theta), dtype=float)
        except ClosureError:
            if theta.shape[0] == 1:
                return np.full((1, self.m), np.nan)
            return np.concatenate([self._call(theta[k : k + 1]) for k in range(theta.shape[0])])
        if r.shape != (theta.shape[0], self.m):
            raise ValueError(
                f"residual function returned shape {r.shape} for {theta.shape[0]} parameter "
                f"vectors, expected {(theta.shape[0], self.m)}"
            )
        return r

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


def _check_vector(name: str, v: ArrayLike, d: int, *, allow_inf: bool = False) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise OptionError(f"{name} must be numeric") from None
    if a.ndim == 0:
        a = np.full(d, float(a))
    if a.shape != (d,):
        raise OptionError(f"{name} must have {d} entries, got shape {a.shape}")
    bad = np.isnan(a) if allow_inf else ~np.isfinite(a)
    if bad.any():
        raise OptionError(f"{name} has non-finite entries at {np.flatnonzero(bad).tolist()}")
    return a


def _check_bounds(bounds: Any, d: int) -> np.ndarray | None:
    if bounds is None:
        return None
    try:
        rows = [
            (-np.inf if lo is None else float(lo), np.inf if hi is None else float(hi)) for lo, hi in bounds
        ]
    except (TypeError, ValueError):
        raise OptionError("bounds must be a sequence of (lo, hi) pairs, one per parameter") from None
    b = np.array(rows, dtype=float).reshape(-1, 2)
    if b.shape != (d, 2):
        raise OptionError(f"bounds must have {d} (lo, hi) pairs, got {b.shape[0]}")
    if np.isnan(b).any() or np.any(b[:, 0] >= b[:, 1]):
        raise OptionError("bounds must satisfy lo < hi for every parameter")
    return b


def _names(names: Sequence[str] | None, d: int) -> list[str]:
    if names is None:
        return [f"theta{i}" for i in range(d)]
    out = [str(n) for n in names]
    if len(out) != d:
        raise OptionError(f"{len(out)} names given for {d} parameters")
    if len(set(out)) != d:
        raise OptionError("parameter names must be unique")
    return out


def _check_sigma(sigma: Any, m: int) -> float | np.ndarray | None:
    if sigma is None:
        return None
    s = np.asarray(sigma, dtype=float)
    if s.ndim == 0:
        if not (math.isfinite(float(s)) and float(s) > 0.0):
            raise OptionError(f"sigma must be positive and finite, got {float(s)}")
        return float(s)
    if s.shape != (m,):
        raise OptionError(f"sigma must be a scalar or have one entry per residual ({m}), got {s.shape}")
    if not np.all(np.isfinite(s) & (s > 0.0)):
        raise OptionError("sigma must be positive and finite for every residual")
    return s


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
    target = _Target(residuals, d, m, sig, b, pm, ps)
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


def _check_cov(cov0: ArrayLike, d: int) -> np.ndarray:
    c = np.asarray(cov0, dtype=float)
    if c.ndim == 1:
        if c.shape != (d,) or not np.all(np.isfinite(c) & (c > 0.0)):
            raise OptionError(f"cov0 as a vector must hold {d} positive variances")
        return np.diag(c)
    if c.shape != (d, d) or not np.all(np.isfinite(c)):
        raise OptionError(f"cov0 must be a finite ({d}, {d}) matrix, got shape {c.shape}")
    c = (c + c.T) / 2.0
    try:
        np.linalg.cholesky(c)
    except np.linalg.LinAlgError:
        raise OptionError("cov0 is not positive definite") from None
    return c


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


def _log1mexp(a: np.ndarray) -> np.ndarray:
    """``log(1 - exp(a))`` for ``a <= 0`` (``-inf`` at ``a = 0``)."""
    a = np.minimum(a, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(a > -0.6931471805599453, np.log(-np.expm1(a)), np.log1p(-np.exp(a)))


def _check_int(name: str, v: Any, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < lo:
        raise OptionError(f"{name} must be an integer >= {lo}, got {v!r}")
    return int(v)


# ----------------------------------------------------------------------------------------------
# Adaptive Metropolis / DRAM
# ----------------------------------------------------------------------------------------------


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

    Returns
    -------
    Posterior
    """
    K = _check_int("n_chains", n_chains, 1)
    n_samples = _check_int("n_samples", n_samples, 1)
    adapt_interval = _check_int("adapt_interval", adapt_interval, 1)
    if not (math.isfinite(dr_scale) and dr_scale > 0.0):
        raise OptionError(f"dr_scale must be positive, got {dr_scale}")
    if not (math.isfinite(init_scale) and init_scale >= 0.0):
        raise OptionError(f"init_scale must be >= 0, got {init_scale}")
    if not (math.isfinite(adapt_eps) and adapt_eps >= 0.0):
        raise OptionError(f"adapt_eps must be >= 0, got {adapt_eps}")
    setup = _setup(
        residuals, theta0, names=names, sigma=sigma, s0=s0, n0=n0, bounds=bounds,
        prior_mean=prior_mean, prior_std=prior_std,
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
    s2_out = np.empty((K, kept)) if estimate else None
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
                        s2_out[:, k] = sigma2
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
        "sigma_estimated": bool(estimate),
        "s0": math.sqrt(setup.s0sq) if estimate else None,
        "n0": setup.n0 if estimate else None,
        "stage1_acceptance": n_acc1 / total,
        "dr_acceptance": (n_dr_acc / n_dr_try) if n_dr_try else None,
        "residual_calls": target.n_calls - calls0,
        "elapsed_s": elapsed,
        "n_residuals": m,
    }
    return Posterior(
        samples=samples,
        names=setup.names,
        log_post=lp_out,
        acceptance_rate=n_acc / kept,
        sigma2=s2_out,
        proposal_cov=prop_cov,
        info=info,
    )


# ----------------------------------------------------------------------------------------------
# emcee
# ----------------------------------------------------------------------------------------------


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
) -> Posterior:
    """Sample the same posterior with emcee's affine-invariant ensemble sampler.

    The model arguments are those of :func:`adaptive_metropolis`.  ``n_walkers`` (even, default
    ``max(2 d + 2, 32)`` rounded up to even) walkers start at ``theta0 + init_scale N(0, cov0)``;
    ``n_samples`` counts all draws (walkers x steps, burn-in included) and ``burn_in`` is in
    steps (default a quarter).  Each emcee step calls ``residuals`` twice with ``n_walkers / 2``
    rows (``vectorize=True``).  With ``sigma=None`` the noise variance is integrated out
    analytically (``p(theta | y) ∝ (n0 s0^2 + SS)^(-(n0 + m) / 2)``) and ``sigma^2`` draws are
    generated afterwards from its conditional inverse-gamma distribution.  ``moves`` is passed
    to :class:`emcee.EnsembleSampler`.  The stretch move mixes slowly in high dimension: prefer
    :func:`adaptive_metropolis` for ``d`` of tens.
    """
    import emcee  # local: optional at import time of this module

    n_samples = _check_int("n_samples", n_samples, 1)
    if not (math.isfinite(init_scale) and init_scale > 0.0):
        raise OptionError(f"init_scale must be > 0 for emcee, got {init_scale}")
    setup = _setup(
        residuals, theta0, names=names, sigma=sigma, s0=s0, n0=n0, bounds=bounds,
        prior_mean=prior_mean, prior_std=prior_std,
    )
    d, m, target = setup.d, setup.m, setup.target
    if n_walkers is None:
        n_walkers = max(2 * d + 2, 32)
        n_walkers += n_walkers % 2
    W = _check_int("n_walkers", n_walkers, 2)
    if W % 2 or W < 2 * d:
        raise OptionError(f"n_walkers must be even and >= 2 d = {2 * d}, got {W}")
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
        "sigma_estimated": bool(estimate),
        "s0": math.sqrt(setup.s0sq) if estimate else None,
        "n0": setup.n0 if estimate else None,
        "residual_calls": target.n_calls - calls0,
        "elapsed_s": elapsed,
        "n_residuals": m,
    }
    return Posterior(
        samples=samples,
        names=setup.names,
        log_post=lp,
        acceptance_rate=np.asarray(sampler.acceptance_fraction, dtype=float),
        sigma2=s2,
        proposal_cov=None,
        info=info,
    )
