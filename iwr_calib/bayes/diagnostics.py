"""Convergence diagnostics of MCMC draws, computed by ``arviz`` (Vehtari et al. 2021).

* :func:`rhat`: rank-normalised split R-hat, the larger of the bulk and the folded (tail)
  R-hat; below :data:`RHAT_MAX` the chains agree.
* :func:`ess_bulk`: bulk effective sample size (rank-normalised split chains).
* :func:`ess_tail`: tail ESS, the smaller ESS of the 5 % and 95 % quantile indicators.

The arrays are ``(chains, draws)`` or ``(chains, draws, d)``; results have shape ``(d,)``.  A
parameter that is constant or has non-finite draws gets ``nan``, and so do chains too short for
the estimators (fewer than 4 draws per chain; R-hat also needs at least 2 chains, as in arviz).
:func:`convergence_problems` turns the numbers into the warnings that :func:`iwr_calib.bayes.
pipeline.run_mcmc` logs (thresholds :data:`RHAT_MAX` and :data:`ESS_MIN`).
"""

from __future__ import annotations

import logging
import math
import warnings
from typing import Any
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from iwr_calib.bayes.options import OptionError

__all__ = ["ESS_MIN", "RHAT_MAX", "convergence_problems", "ess_bulk", "ess_tail", "rhat"]

#: R-hat above this means the chains have not mixed (Vehtari et al. 2021 recommend 1.01).
RHAT_MAX = 1.01
#: Bulk ESS below this (all chains together) is too few for reliable means, stds and intervals.
ESS_MIN = 400.0

_MIN_DRAWS = 4   # arviz's minimum draws per chain for R-hat and ESS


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


def _arviz() -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # arviz announces its 1.0 API on import
        import arviz

    return arviz


def _per_param(x: ArrayLike, fn: Callable[[np.ndarray], float], min_chains: int = 1) -> np.ndarray:
    """``fn`` (an arviz call on one ``(chains, draws)`` array) for every parameter; ``nan`` where
    the draws are constant, not finite, or too few for the estimator."""
    a = _as_chains(x)
    out = np.full(a.shape[2], math.nan)
    if a.shape[0] < min_chains or a.shape[1] < _MIN_DRAWS:
        return out
    log = logging.getLogger("arviz")
    level = log.level
    log.setLevel(logging.ERROR)  # we check the shapes ourselves
    try:
        for i in range(a.shape[2]):
            ai = np.ascontiguousarray(a[:, :, i])
            if np.all(np.isfinite(ai)) and np.ptp(ai) > 0.0:
                out[i] = float(np.asarray(fn(ai)))
    finally:
        log.setLevel(level)
    return out


def rhat(x: ArrayLike) -> np.ndarray:
    """Rank-normalised split R-hat (max of bulk and folded-tail R-hat) per parameter, ``(d,)``.

    ``arviz.rhat(method="rank")``.  Values below :data:`RHAT_MAX` (1.01) indicate converged
    chains; ``nan`` for a constant parameter, one chain or fewer than 4 draws per chain.
    """
    az = _arviz()
    return _per_param(x, lambda a: az.rhat(a, method="rank"), min_chains=2)


def ess_bulk(x: ArrayLike) -> np.ndarray:
    """Bulk effective sample size (rank-normalised split chains) per parameter, ``(d,)``."""
    az = _arviz()
    return _per_param(x, lambda a: az.ess(a, method="bulk"))


def ess_tail(x: ArrayLike) -> np.ndarray:
    """Tail effective sample size (min over the 5 % and 95 % quantile indicators), ``(d,)``."""
    az = _arviz()
    return _per_param(x, lambda a: az.ess(a, method="tail"))


def convergence_problems(rhat_values: ArrayLike, ess_values: ArrayLike, names: Sequence[str], *,
                         rhat_max: float = RHAT_MAX, ess_min: float = ESS_MIN) -> list[str]:
    """One sentence per failed check: R-hat above ``rhat_max``, bulk ESS below ``ess_min``, or
    diagnostics that could not be computed (too few draws).  Empty when the chains look converged."""
    rh = np.asarray(rhat_values, dtype=float)
    es = np.asarray(ess_values, dtype=float)
    out: list[str] = []

    def worst(vals: np.ndarray, bad: np.ndarray, largest: bool) -> str:
        order = np.argsort(-vals if largest else vals)
        picks = [i for i in order if bad[i]][:3]
        more = int(bad.sum()) - len(picks)
        return ", ".join(f"{names[i]} {vals[i]:.3g}" for i in picks) + (f" and {more} more" if more > 0 else "")

    bad_r = np.isfinite(rh) & (rh > rhat_max)
    if bad_r.any():
        out.append(f"MCMC has not converged: R-hat > {rhat_max:g} for {int(bad_r.sum())} of {rh.size} parameters "
                   f"({worst(rh, bad_r, True)}); run more samples")
    bad_e = np.isfinite(es) & (es < ess_min)
    if bad_e.any():
        out.append(f"MCMC effective sample size below {ess_min:g} for {int(bad_e.sum())} of {es.size} parameters "
                   f"({worst(es, bad_e, False)}); the posterior summaries are unreliable, run more samples")
    if rh.size and not np.isfinite(rh).any():
        out.append("MCMC convergence cannot be checked: R-hat needs at least 2 chains of 4 draws each; "
                   "run more chains or samples")
    return out
