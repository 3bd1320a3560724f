"""The :class:`Posterior`: MCMC draws with summaries, diagnostics, JSON summary and ``.npz`` file."""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from iwr_calib.bayes.diagnostics import ESS_MIN, RHAT_MAX, convergence_problems, ess_bulk, ess_tail, rhat
from iwr_calib.bayes.options import OptionError
from iwr_calib.errors import DataError, InputError

__all__ = ["Posterior"]

_FORMAT = "iwr-calib-posterior"
_FORMAT_VERSION = 1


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
    def ess(self) -> np.ndarray:
        """Bulk effective sample size per parameter, ``(d,)`` (:func:`~iwr_calib.bayes.diagnostics.ess_bulk`)."""
        return ess_bulk(self.samples)

    @cached_property
    def ess_tail(self) -> np.ndarray:
        """Tail effective sample size per parameter, ``(d,)``."""
        return ess_tail(self.samples)

    @cached_property
    def rhat(self) -> np.ndarray:
        """Rank-normalised split R-hat per parameter, ``(d,)`` (:func:`~iwr_calib.bayes.diagnostics.rhat`)."""
        return rhat(self.samples)

    def convergence_problems(self, rhat_max: float = RHAT_MAX, ess_min: float = ESS_MIN) -> list[str]:
        """Sentences naming the parameters whose R-hat exceeds ``rhat_max`` or whose bulk ESS is
        below ``ess_min`` (empty when the chains look converged)."""
        return convergence_problems(self.rhat, self.ess, self.names, rhat_max=rhat_max, ess_min=ess_min)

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
                "converged": bool(max_rhat < RHAT_MAX and min_ess >= ESS_MIN),
                "thresholds": {"rhat_max": RHAT_MAX, "ess_min": ESS_MIN},
                "warnings": self.convergence_problems(),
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
        np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]  # numpy stubs type **kwds as allow_pickle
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

