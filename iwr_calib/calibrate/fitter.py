"""Least squares on the identifiable parameters of a calibration problem (the fitter every method shares).

:class:`Fitter` fits a subset ``idx`` of the parameters of a :class:`~iwr_calib.calibrate.problem.Problem`:
with the linear loss by the chunked Levenberg-Marquardt of :mod:`iwr_calib.calibrate.lm`
(residuals and Jacobian columns streamed over the poses), with a robust loss by scipy's
``least_squares`` (the outlier search's small subsets).  A Gaussian prior ``N(0, prior_std^2)``
enters as extra residuals ``theta / prior_std``; with a robust loss it stays quadratic.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.calibrate.problem import CHUNKED, Problem

#: Above this many poses the analysis, the outlier test and the covariance work on chunks.
LARGE = CHUNKED


def _factor(problem: Problem, theta: np.ndarray, cols) -> np.ndarray:
    """Triangular factor R of the Jacobian columns ``cols`` (``R^T R = J^T J``), poses in chunks."""
    from iwr_calib.calibrate.lm import factor

    cols = np.asarray(cols, dtype=int)
    return factor(lambda: ((J, np.zeros(len(r))) for J, r in problem.pieces(theta, cols)))[: len(cols), : len(cols)]


class Fitter:
    """Least squares on a subset ``idx`` of a problem's parameters (the others held at ``theta0``)."""

    def __init__(self, problem: Problem, idx, prior_std: np.ndarray | None = None):
        self.problem, self.idx = problem, np.asarray(idx, dtype=int)
        self.nfev = 0
        # Gaussian prior N(0, prior_std^2) on the (kept) parameters, as extra residuals
        self.prior = None if prior_std is None else np.asarray(prior_std, dtype=float)[self.idx]
        if self.prior is not None and not np.any(np.isfinite(self.prior)):
            self.prior = None

    def full(self, x: np.ndarray, base: np.ndarray) -> np.ndarray:
        """Full parameter vector(s) with the kept entries set to ``x`` ((k,) or (P, k))."""
        x = np.asarray(x, dtype=float)
        th = np.array(np.broadcast_to(base, x.shape[:-1] + np.shape(base)), dtype=float)
        th[..., self.idx] = x
        return th

    def _prior_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        assert self.prior is not None
        w = 1.0 / self.prior                    # 0 where a parameter has no prior (std = inf)
        return np.diag(w), w * x

    def lm(self, theta0: np.ndarray, loss: str = "linear", f_scale: float = 1.0, max_nfev: int = 100):
        """Fit from ``theta0``: ``(theta, result)`` (``result.cost``: half the sum of squares)."""
        if loss == "linear":
            return self._lm_chunked(theta0, max_nfev)
        problem, prior = self.problem, self.prior
        m = problem.m

        def fun(x):
            self.nfev += 1
            r = problem.residuals(self.full(x, theta0))
            return r if prior is None else np.concatenate([r, self._prior_rows(x)[1]])

        def jac(x):
            J = problem.jacobian(self.full(x, theta0))[:, self.idx]
            return J if prior is None else np.vstack([J, self._prior_rows(x)[0]])

        from scipy.optimize import least_squares   # robust losses only (outlier search): imported on need

        res = least_squares(fun, theta0[self.idx], jac=jac, method="trf", x_scale="jac",
                            loss=loss if prior is None else _data_only_loss(loss, m), f_scale=f_scale,
                            ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=max_nfev)
        return self.full(res.x, theta0), res

    def _lm_chunked(self, theta0: np.ndarray, max_nfev: int):
        """Least squares by :func:`iwr_calib.calibrate.lm.levenberg_marquardt`: poses in chunks,
        only the kept Jacobian columns, a TSQR factor instead of an SVD per iteration."""
        from iwr_calib.calibrate.lm import levenberg_marquardt

        problem, idx, prior = self.problem, self.idx, self.prior

        def residuals(x):
            self.nfev += 1
            r = problem.residuals(self.full(x, theta0))
            return r if prior is None else np.concatenate([r, self._prior_rows(x)[1]])

        def pieces(x):
            yield from problem.pieces(self.full(x, theta0), idx)
            if prior is not None:
                yield self._prior_rows(x)

        res = levenberg_marquardt(residuals, pieces, theta0[idx], max_nfev=max_nfev)
        return self.full(res.x, theta0), res


def _data_only_loss(name: str, m: int):
    """A robust loss on the first ``m`` (data) rows, linear on the prior rows (scipy's callable-loss form)."""

    def loss(z):
        out = np.empty((3, z.size))
        out[0], out[1], out[2] = z, 1.0, 0.0
        zz = z[:m]
        if name == "soft_l1":
            t = 1 + zz
            out[0, :m] = 2 * (np.sqrt(t) - 1)
            out[1, :m] = t ** -0.5
            out[2, :m] = -0.5 * t ** -1.5
        elif name == "huber":
            big = zz > 1
            out[0, :m] = np.where(big, 2 * np.sqrt(np.where(big, zz, 1.0)) - 1, zz)
            out[1, :m] = np.where(big, np.where(big, zz, 1.0) ** -0.5, 1.0)
            out[2, :m] = np.where(big, -0.5 * np.where(big, zz, 1.0) ** -1.5, 0.0)
        elif name == "cauchy":
            out[0, :m] = np.log1p(zz)
            out[1, :m] = 1 / (1 + zz)
            out[2, :m] = -1 / (1 + zz) ** 2
        else:
            raise ValueError(f"unknown loss {name!r}")
        return out

    return loss
