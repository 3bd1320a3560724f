"""Levenberg-Marquardt on the identifiable parameters, with residuals and Jacobians in chunks.

Cost linear in the number of poses and memory bounded by one chunk: each iteration streams the
poses in chunks of :data:`CHUNK_POSES`, builds only the identifiable columns of the Jacobian,
and reduces ``[J_c | r_c]`` to a (k+1)-square triangular factor ``R`` (:func:`factor`: the
Cholesky factor of the column-scaled Gram matrix, or a chunked QR when that is ill-conditioned).
``R`` carries everything the step needs: ``J^T J = R^T R``, ``Q^T r`` and ``|r|``; the damped
step solves ``min |R d + Q^T r|^2 + lambda |D d|^2`` (D: column norms of J) by a small QR, and
no SVD of the whole Jacobian is taken.  scipy's ``least_squares`` (an SVD of the full Jacobian each
iteration) remains for robust losses on the small subsets of the outlier search.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import qr as _qr
from scipy.linalg import solve_triangular

#: Poses per chunk of residuals and Jacobian rows (about 30k rows x k columns in memory).
CHUNK_POSES = 5000


def chunks(n: int, size: int = CHUNK_POSES) -> list[np.ndarray]:
    """Index arrays of consecutive chunks of ``n`` poses."""
    return [np.arange(i, min(i + size, n)) for i in range(0, n, size)] or [np.arange(0)]


def _fold(R: np.ndarray | None, block: np.ndarray) -> np.ndarray:
    stacked = block if R is None else np.vstack([R, block])
    return _qr(stacked, mode="r", check_finite=False)[0][: stacked.shape[1]]


@dataclass
class LMResult:
    """Outcome: ``x``, ``cost`` (half the sum of squares), ``nfev``, ``njev``, ``R`` (triangular
    factor of ``[J | r]`` at ``x``; ``R[:k, :k]^T R[:k, :k] = J^T J``), ``status``."""

    x: np.ndarray
    cost: float
    nfev: int
    njev: int
    R: np.ndarray
    status: str


def factor(pieces) -> np.ndarray:
    """Triangular factor R of ``[J | r]`` (``R^T R = [J | r]^T [J | r]``) from ``pieces()``, a
    callable returning an iterable of ``(J_chunk, r_chunk)``.

    The Gram matrix is accumulated chunk by chunk (BLAS) and Cholesky-factored after scaling
    the columns to unit norm; when that scaled matrix is ill-conditioned (its condition number
    above 1e10, i.e. J's above 1e5) the factor is recomputed by a chunked QR (TSQR), which
    never squares the condition number.
    """
    G: np.ndarray | None = None
    for J, r in pieces():
        A = np.column_stack([J, r])
        G = A.T @ A if G is None else G + A.T @ A
    assert G is not None, "pieces() yielded no chunk"
    k = G.shape[0] - 1
    d = np.sqrt(np.diag(G)[:k])
    d = np.where(d > 0, d, 1.0)
    try:
        L = np.linalg.cholesky(G[:k, :k] / np.outer(d, d))
        diag = np.abs(np.diag(L))
        ok = diag.min() > 1e-5 * diag.max()
    except np.linalg.LinAlgError:
        ok = False
    if not ok:
        R: np.ndarray | None = None
        for J, r in pieces():
            R = _fold(R, np.column_stack([J, r]))
        assert R is not None
        return R
    Rk = L.T * d[None, :]                               # R^T R = J^T J
    qtr = solve_triangular(Rk, G[:k, k], trans="T", check_finite=False)
    rkk = np.sqrt(max(float(G[k, k] - qtr @ qtr), 0.0))
    R = np.zeros((k + 1, k + 1))
    R[:k, :k], R[:k, k], R[k, k] = Rk, qtr, rkk
    return R


def levenberg_marquardt(residuals, jacobian_pieces, x0: np.ndarray, *, max_nfev: int = 100,
                        ftol: float = 1e-15, xtol: float = 1e-15) -> LMResult:
    """Minimise ``|r(x)|^2 / 2``.

    ``residuals(x)`` returns the whole residual vector (it may be computed in chunks);
    ``jacobian_pieces(x)`` yields ``(J_chunk, r_chunk)`` over all residuals.  Stops when the
    relative decrease of the cost and the relative step are below ``ftol``/``xtol``, or after
    ``max_nfev`` residual evaluations.
    """
    x = np.array(x0, dtype=float)
    k = len(x)
    R = factor(lambda x=x: jacobian_pieces(x))
    njev, nfev = 1, 0
    cost = 0.5 * float(R[k, k] ** 2 + R[:k, k] @ R[:k, k]) if R.shape[0] > k else 0.5 * float(R[:k, k] @ R[:k, k])
    D = np.linalg.norm(R[:k, :k], axis=0)
    D = np.where(D > 0, D, 1.0)
    lam = 1e-3
    status = "max_nfev"
    while nfev < max_nfev:
        Rk, qtr = R[:k, :k], R[:k, k]
        A = np.vstack([Rk, np.sqrt(lam) * np.diag(D)])
        b = np.concatenate([-qtr, np.zeros(k)])
        Qa, Ra = np.linalg.qr(A)
        try:
            step = solve_triangular(Ra, Qa.T @ b, check_finite=False)
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(A, b, rcond=None)[0]
        lin = Rk @ step + qtr
        predicted = cost - 0.5 * float(lin @ lin + (2 * cost - qtr @ qtr))   # decrease the linear model promises
        if predicted <= 1e-14 * cost:
            status = "converged"                 # at the minimum to rounding: no step can gain
            break
        x_new = x + step
        r_new = residuals(x_new)
        nfev += 1
        cost_new = 0.5 * float(r_new @ r_new) if np.all(np.isfinite(r_new)) else np.inf
        if cost_new < cost:
            small_step = np.linalg.norm(D * step) <= xtol * (np.linalg.norm(D * x) + xtol)
            small_gain = cost - cost_new <= ftol * cost
            x, cost = x_new, cost_new
            lam = max(lam / 3.0, 1e-12)
            if small_step or small_gain or cost == 0.0:
                status = "converged"
                R = factor(lambda x=x: jacobian_pieces(x))
                njev += 1
                break
            R = factor(lambda x=x: jacobian_pieces(x))
            njev += 1
            D = np.maximum(D, np.linalg.norm(R[:k, :k], axis=0))
        else:
            lam *= 4.0
            if lam > 1e16 or np.linalg.norm(D * step) <= xtol * (np.linalg.norm(D * x) + xtol):
                status = "no further decrease"
                break
    if status != "max_nfev":
        x, cost, R, extra_f, extra_j = _polish(residuals, jacobian_pieces, x, cost, R, k)
        nfev, njev = nfev + extra_f, njev + extra_j
    return LMResult(x=x, cost=cost, nfev=nfev, njev=njev, R=R, status=status)


def _polish(residuals, jacobian_pieces, x, cost, R, k, steps: int = 2):
    """Undamped Gauss-Newton steps from LM's optimum, to where ``J^T r = 0`` (LM's damping leaves
    a remainder along weakly determined directions).  A step is kept unless the cost rises by more
    than its rounding noise (1e-12 relative): at the optimum cost differences are rounding, while
    the step still moves ``x`` to the point every solver's normal equations define."""
    nfev = njev = 0
    for _ in range(steps):
        step = np.linalg.lstsq(R[:k, :k], -R[:k, k], rcond=None)[0]
        if not np.all(np.isfinite(step)) or np.max(np.abs(step), initial=0.0) <= 1e-14 * max(np.max(np.abs(x)), 1e-300):
            break
        r_new = residuals(x + step)
        nfev += 1
        cost_new = 0.5 * float(r_new @ r_new) if np.all(np.isfinite(r_new)) else np.inf
        if not cost_new <= cost * (1 + 1e-12) + 1e-300:
            break
        x, cost = x + step, cost_new
        R = factor(lambda x=x: jacobian_pieces(x))
        njev += 1
    return x, cost, R, nfev, njev
