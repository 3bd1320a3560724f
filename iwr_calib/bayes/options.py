"""Validation of the sampler options (shapes, ranges, finiteness), shared by the samplers."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from iwr_calib.errors import UserError

__all__ = ["CorrelationOptionError", "OptionError", "check_chains_and_samples"]


class OptionError(UserError):
    """A sampler or analysis option is invalid (wrong shape, out of range, inconsistent)."""


class CorrelationOptionError(UserError):
    """An option of the correlation analysis is invalid (threshold, unknown parameter name)."""


def _check_int(name: str, v: Any, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < lo:
        raise OptionError(f"{name} must be an integer >= {lo}, got {v!r}")
    return int(v)


def check_chains_and_samples(n_samples: Any, n_chains: Any, *, chains_name: str = "chains",
                             samples_name: str = "samples") -> tuple[int, int]:
    """``(n_samples, n_chains)`` checked: positive integers with more samples than chains.

    ``n_samples`` counts all draws of all chains, so ``n_samples <= n_chains`` leaves each
    chain a single step (nothing after the start): refused with an :class:`OptionError`.
    """
    c = _check_int(chains_name, n_chains, 1)
    s = _check_int(samples_name, n_samples, 1)
    if s <= c:
        raise OptionError(f"{samples_name} ({s}) must exceed {chains_name} ({c}): the samples are counted over all "
                          "chains, so each chain would make a single step; use far more samples than chains")
    return s, c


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

