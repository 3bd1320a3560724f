"""Outlier search: studentized residuals with leverage, a robust proposal and a least-squares decision.

Small data sets (up to :data:`~iwr_calib.calibrate.fitter.LARGE` poses) use leverage blocks and
robust (soft-L1) proposals (:func:`_find_outliers`); many poses use the plain robust scale of
the least-squares residuals, whose leverage is negligible (:func:`_find_outliers_large`).
"""

from __future__ import annotations

import numpy as np

from iwr_calib.calibrate.fitter import Fitter
from iwr_calib.calibrate.problem import Problem
from iwr_calib.errors import DataError


def _robust_scale(r: np.ndarray) -> float:
    mad = np.median(np.abs(r - np.median(r)))
    return float(max(1.4826 * mad, 1e-12))


#: Smallest robust residual scale used by the outlier test, in units of the stated noise: with
#: noise-free data (residuals at rounding level) nothing below 0.6 stated sigmas is flagged.
_OUTLIER_SIGMA_FLOOR = 0.1


def _outlier_scores(problem: Problem, idx, theta: np.ndarray, keep: np.ndarray,
                    prior_std: np.ndarray | None = None):
    """Per-pose outlier scores at ``theta``: the largest standardized residual of each pose.

    A pose's residual block r_i is standardized with the leverage block H_ii of the linearised
    fit on the kept poses: ``(I - H_ii)^(-1/2) r_i`` for a kept pose, ``(I + H_ii)^(-1/2) r_i``
    (prediction error) for one left out.  Both are N(0, sigma^2 I) for a clean pose and, by the
    block-deletion identity, equal for a pose whichever way it is counted, however few redundant
    poses there are.  sigma is the robust (MAD) scale of the kept poses' standardized residuals,
    at least ``_OUTLIER_SIGMA_FLOOR``; a prior (``prior_std``) enters the leverage as extra rows.
    Returns ``(scores (N,), residuals (m,), sigma)``.
    """
    n, k = problem.n, problem.per_pose
    r = problem.residuals(theta)
    J = problem.jacobian(theta)[:, idx]
    rows = np.repeat(keep, k)
    Jk = J[rows] if prior_std is None else np.vstack([J[rows], np.diag(1.0 / np.asarray(prior_std)[idx])])
    _, s, Vt = np.linalg.svd(Jk, full_matrices=False)
    good = s > (s[0] * 1e-10 if s.size else 0.0)
    A = (J @ (Vt[good].T / s[good])).reshape(n, k, -1)
    H = A @ np.swapaxes(A, 1, 2)                                    # (n, k, k) leverage blocks
    M = np.where(keep[:, None, None], np.eye(k) - H, np.eye(k) + H)
    w, U = np.linalg.eigh(M)
    w = np.clip(w, 1e-6, None)
    rr = r.reshape(n, k)
    t = np.einsum("nij,nj,nkj,nk->ni", U, 1.0 / np.sqrt(w), U, rr)   # M^(-1/2) r_i
    sigma = max(_robust_scale(t[keep].ravel()), _OUTLIER_SIGMA_FLOOR)
    return np.max(np.abs(t), axis=1) / sigma, r, sigma


def _find_outliers(problem: Problem, idx, theta: np.ndarray, threshold: float,
                   prior_std: np.ndarray | None = None):
    """``(kept mask, least-squares fit of the kept poses)``: the outlier search of :func:`calibrate`.

    Each round proposes outliers with a robust (soft-L1) fit of the kept poses and then decides
    with the least-squares fit without them: a pose is an outlier when its studentized score
    (see :func:`_outlier_scores`) at that fit exceeds ``threshold``.  The proposal may be wrong
    either way (a robust fit underestimates the scale, a gross outlier masks small ones); the
    decision re-admits clean poses and catches what was missed, until the set settles.
    """
    n = problem.n
    zero = np.zeros(len(problem.parameters))
    fits: dict = {}

    def lsq(mask, starts):
        """Least squares on the poses of ``mask``, the best of several starts (cached)."""
        key = mask.tobytes()
        if key not in fits:
            sub = problem.subset(np.nonzero(mask)[0])
            runs = [Fitter(sub, idx, prior_std).lm(t0) for t0 in starts]
            fits[key] = min(runs, key=lambda f: f[1].cost)[0]
        return fits[key]

    def enough(mask):
        if mask.sum() * problem.per_pose <= len(idx):
            raise DataError(f"{int((~mask).sum())} of {n} poses look like outliers; too few are left to "
                            "calibrate (check the data and the stated noise)")

    ok = np.ones(n, dtype=bool)
    fits[ok.tobytes()] = theta
    theta_t = theta
    r_fit = np.median(np.abs(problem.residuals(theta)))
    r_nom = problem.residuals(zero)
    if r_fit > 0.1 * np.median(np.abs(r_nom)):
        # the fit has not explained the data: a gross outlier may have pulled it away; a robust fit
        # from the nominal robot is the better start for the search when its residuals are smaller
        theta_n, _ = Fitter(problem, idx, prior_std).lm(zero, loss="soft_l1",
                                                         f_scale=3 * min(_robust_scale(r_nom), 1.0))
        if np.median(np.abs(problem.residuals(theta_n))) < r_fit:
            theta_t = theta_n
    for _ in range(6):
        # proposal: robust fit of the kept poses, again on its own (smaller) scale until that
        # settles; its scale is at most 3 stated sigmas, since a least-squares fit that absorbed
        # small outliers inflates every residual and would hide them again
        _, _, sigma = _outlier_scores(problem, idx, theta_t, ok, prior_std)
        sub = problem.subset(np.nonzero(ok)[0])
        theta_r = theta_t
        for _ in range(4):
            theta_r, _ = Fitter(sub, idx, prior_std).lm(theta_r, loss="soft_l1", f_scale=3 * min(sigma, 1.0),
                                                         max_nfev=30)
            z, _, s_r = _outlier_scores(problem, idx, theta_r, ok, prior_std)
            settled = s_r > 0.8 * sigma
            sigma = s_r
            if settled:
                break
        cand = z <= threshold
        need = min(len(idx) // problem.per_pose + 2, n)
        if cand.sum() < need:  # too many proposed: decide on the poses that fit best
            cand = np.zeros(n, dtype=bool)
            cand[np.argsort(z)[:need]] = True
        # decision: least squares without the proposed outliers (from the robust fit and from the
        # nominal robot, the start of a clean calibration)
        theta_c = lsq(cand, (theta_r, zero))
        z, _, _ = _outlier_scores(problem, idx, theta_c, cand, prior_std)
        new_ok = z <= threshold
        enough(new_ok)
        if np.array_equal(new_ok, cand):
            return cand, theta_c
        ok, theta_t = new_ok, theta_c
    return ok, lsq(ok, (theta_t, zero))


def _scores_large(problem: Problem, theta: np.ndarray, keep: np.ndarray):
    """Outlier scores of many poses: the largest residual of a pose over the robust (MAD) scale
    of the kept poses' residuals (leverage is ~k/m and neglected).  ``(scores, residuals, sigma)``."""
    r = problem.residuals(theta)
    rr = r.reshape(problem.n, problem.per_pose)
    sigma = max(_robust_scale(rr[keep].ravel()), _OUTLIER_SIGMA_FLOOR)
    return np.max(np.abs(rr), axis=1) / sigma, r, sigma


def _find_outliers_large(problem: Problem, idx, theta: np.ndarray, threshold: float,
                         prior_std: np.ndarray | None = None):
    """Outlier search of many poses: reject by :func:`_scores_large`, refit, until the set settles."""
    ok = np.ones(problem.n, dtype=bool)
    for _ in range(4):
        z, _, _ = _scores_large(problem, theta, ok)
        new_ok = z <= threshold
        if np.array_equal(new_ok, ok):
            break
        ok = new_ok
        theta, _ = Fitter(problem.subset(np.nonzero(ok)[0]), idx, prior_std).lm(theta)
    return ok, theta
