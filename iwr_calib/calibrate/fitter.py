"""Least squares on the identifiable parameters of an error model (the fitter every method shares).

:class:`_Fitter` fits a subset ``idx`` of the parameters: with the linear loss by the chunked
Levenberg-Marquardt of :mod:`iwr_calib.calibrate.lm` (residuals and Jacobian columns streamed
over the poses), with a robust loss by scipy's ``least_squares`` (the outlier search's small
subsets).  A Gaussian prior enters as extra residuals.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.objectives import Objective

#: Above this many poses the analysis, the outlier test and the covariance work on chunks.
LARGE = 5000


def _factor(obj: Objective, em: EM.ErrorModel, theta: np.ndarray, cols) -> np.ndarray:
    """Triangular factor R of the Jacobian columns ``cols`` (``R^T R = J^T J``), poses in chunks."""
    from iwr_calib.calibrate.lm import chunks, factor

    g = em.geometry(theta)
    T = em.tangent_jacobian(theta)[:, cols]

    def pieces():
        for c in chunks(obj.data.n):
            o = Objective(obj.data.subset(c), obj.kind, obj.noise)
            yield o.tangent_jacobian(g) @ T, np.zeros(o.m)
    return factor(pieces)[: len(cols), : len(cols)]


class _Fitter:
    """Least squares on a subset ``idx`` of an error model's parameters."""

    def __init__(self, obj: Objective, em: EM.ErrorModel, idx: list[int], prior_std: np.ndarray | None = None):
        self.obj, self.em, self.idx = obj, em, np.asarray(idx, dtype=int)
        self.nfev = 0
        # Gaussian prior N(0, prior_std^2) on the (kept) parameters, as extra residuals
        self.prior = None if prior_std is None else np.asarray(prior_std, dtype=float)[self.idx]

    def full(self, x: np.ndarray, base: np.ndarray) -> np.ndarray:
        """Full parameter vector(s) with the kept entries set to ``x`` ((k,) or (P, k))."""
        x = np.asarray(x, dtype=float)
        th = np.array(np.broadcast_to(base, x.shape[:-1] + np.shape(base)), dtype=float)
        th[..., self.idx] = x
        return th

    def lm(self, theta0: np.ndarray, loss: str = "linear", f_scale: float = 1.0, max_nfev: int = 100):
        prior = self.prior

        def fun(x):
            self.nfev += 1
            r = self.obj.residuals(self.em.geometry(self.full(x, theta0)))
            return r if prior is None else np.concatenate([r, x / prior])

        def jac(x):
            J = self.obj.jacobian(self.em, self.full(x, theta0))[:, self.idx]
            return J if prior is None else np.vstack([J, np.diag(1.0 / prior)])

        if loss == "linear":
            return self._lm_chunked(theta0, max_nfev)
        from scipy.optimize import least_squares   # robust losses only (outlier search): imported on need

        res = least_squares(fun, theta0[self.idx], jac=jac, method="trf", x_scale="jac", loss=loss, f_scale=f_scale,
                            ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=max_nfev)
        return self.full(res.x, theta0), res

    def _lm_chunked(self, theta0: np.ndarray, max_nfev: int):
        """Least squares by :func:`iwr_calib.calibrate.lm.levenberg_marquardt`: poses in chunks,
        only the kept Jacobian columns, a TSQR factor instead of an SVD per iteration."""
        from iwr_calib.calibrate.lm import chunks, levenberg_marquardt

        obj, em, idx, prior = self.obj, self.em, self.idx, self.prior
        parts = [obj] if obj.data.n <= 5000 else [Objective(obj.data.subset(c), obj.kind, obj.noise)
                                                  for c in chunks(obj.data.n)]

        def residuals(x):
            self.nfev += 1
            g = em.geometry(self.full(x, theta0))
            r = np.concatenate([o.residuals(g) for o in parts])
            return r if prior is None else np.concatenate([r, x / prior])

        def pieces(x):
            th = self.full(x, theta0)
            g = em.geometry(th)
            T = em.tangent_jacobian(th)[:, idx]
            for o in parts:
                yield o.tangent_jacobian(g) @ T, o.residuals(g)
            if prior is not None:
                yield np.diag(1.0 / prior), x / prior

        res = levenberg_marquardt(residuals, pieces, theta0[idx], max_nfev=max_nfev)
        return self.full(res.x, theta0), res
