"""Optimal experimental design over per-pose Jacobian blocks: greedy start, then exchange.

The information of a set of poses is ``M = R + sum_i F_i^T F_i``, with one block
``F_i (k, p)`` per pose (its whitened, column-scaled identification Jacobian) and ``R`` the
information of the poses that must be kept (``fixed``) plus a tiny ridge.  Adding or removing
one pose is a rank-k change, so the change of every criterion follows, for all candidates at
once, from ``S_i = I_k +/- F_i M^-1 F_i^T`` (matrix determinant lemma and Woodbury identity):

* ``d`` (D-optimal): maximise ``log det M``; the change is ``log det S_i``;
* ``a`` (A-optimal): minimise ``trace(W M^-1)`` (``W = I``, or a weight such as the
  prediction-error metric of held-out poses: then it is I-/V-optimal); the change is
  ``+/- trace(S_i^-1 F_i M^-1 W M^-1 F_i^T)``;
* ``e`` (E-optimal): maximise the smallest eigenvalue of ``M``; evaluated exactly for a
  shortlist of the candidates that are best by the D-criterion;
* ``o1`` (Borm & Menq's O1 = geometric mean of the singular values / sqrt(rows)): for a fixed
  number of poses a monotone function of ``det M``, so it is planned as ``d``.

:func:`plan_design` picks ``n`` distinct candidates greedily, then runs a DETMAX-type
exchange (add the best candidate, remove the least useful pose, until the pose removed is the
one just added or nothing improves).  Deterministic: ties go to the lower index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CRITERIA = ("d", "a", "e", "o1")
_SHORTLIST = 48


def information(blocks: np.ndarray) -> np.ndarray:
    """``sum_i F_i^T F_i`` of blocks ``(n, k, p)``."""
    F = blocks.reshape(-1, blocks.shape[-1])
    return F.T @ F


def _inv_spd(M: np.ndarray) -> np.ndarray:
    L = np.linalg.cholesky(M)
    Li = np.linalg.solve(L, np.eye(len(M)))
    return Li.T @ Li


def criterion_value(M: np.ndarray, criterion: str, weight: np.ndarray | None = None) -> float:
    """The criterion to MAXIMISE: ``log det M``, ``-trace(W M^-1)`` or ``lambda_min(M)``."""
    if criterion in ("d", "o1"):
        sign, logdet = np.linalg.slogdet(M)
        return float(logdet) if sign > 0 else -np.inf
    if criterion == "a":
        try:
            Mi = _inv_spd(M)
        except np.linalg.LinAlgError:
            return -np.inf
        return -float(np.trace(Mi if weight is None else weight @ Mi))
    if criterion == "e":
        return float(np.linalg.eigvalsh(M)[0])
    raise ValueError(f"unknown criterion {criterion!r}")


def changes(M: np.ndarray, F: np.ndarray, sign: int, criterion: str, weight: np.ndarray | None = None) -> np.ndarray:
    """Change of the criterion when each block of ``F (n, k, p)`` is added (``sign=+1``) to or
    removed (``sign=-1``) from the information ``M``; ``-inf`` where a removal makes ``M`` singular."""
    Mi = _inv_spd(M)
    W = F @ Mi                                                    # (n, k, p)
    k = F.shape[1]
    S = np.eye(k) + sign * (W @ np.swapaxes(F, 1, 2))             # (n, k, k)
    S = 0.5 * (S + np.swapaxes(S, 1, 2))
    if criterion in ("d", "o1") or criterion == "e":
        s, logdet = np.linalg.slogdet(S)
        out = np.where(s > 0, logdet, -np.inf)
        if criterion == "e":
            out = _exact_e(M, F, sign, out)
        return out
    WP = W if weight is None else W @ weight
    G = WP @ np.swapaxes(W, 1, 2)                                 # (n, k, k)
    try:
        X = np.linalg.solve(S, G)
    except np.linalg.LinAlgError:
        X = np.full_like(G, np.nan)
    out = sign * np.trace(X, axis1=1, axis2=2)
    ok = np.linalg.eigvalsh(S)[:, 0] > 1e-12
    return np.where(ok & np.isfinite(out), out, -np.inf)


def _exact_e(M: np.ndarray, F: np.ndarray, sign: int, d_change: np.ndarray) -> np.ndarray:
    """E-criterion changes, exact for the ``_SHORTLIST`` best blocks by the D change, else -inf."""
    base = np.linalg.eigvalsh(M)[0]
    out = np.full(len(F), -np.inf)
    order = np.argsort(-d_change, kind="stable")[:_SHORTLIST]
    for i in order:
        if np.isfinite(d_change[i]):
            out[i] = np.linalg.eigvalsh(M + sign * F[i].T @ F[i])[0] - base
    return out


@dataclass
class Design:
    """A chosen set: candidate indices (in the order picked), the criterion value and its history."""

    chosen: np.ndarray
    value: float
    greedy_value: float
    exchanges: int


def plan_design(blocks: np.ndarray, n: int, *, criterion: str = "d", fixed_information: np.ndarray | None = None,
                weight: np.ndarray | None = None, ridge: float = 1e-9, max_exchanges: int = 500,
                exchange: bool = True) -> Design:
    """Choose ``n`` distinct blocks of ``blocks (m, k, p)`` maximising ``criterion``.

    ``fixed_information`` (p, p) is the information of poses that are kept anyway; ``ridge``
    (relative to the mean diagonal of the candidates' information) regularises the start so
    the greedy phase works before the set identifies every parameter.  The reported value is
    that of the set without the ridge.
    """
    if criterion not in CRITERIA:
        raise ValueError(f"unknown criterion {criterion!r}; one of {', '.join(CRITERIA)}")
    m, k, p = blocks.shape
    if not 0 <= n <= m:
        raise ValueError(f"cannot choose {n} of {m} candidates")
    R0 = np.zeros((p, p)) if fixed_information is None else np.asarray(fixed_information, dtype=float)
    scale = max(np.trace(information(blocks)) / (m * p), 1e-300)
    greedy_ridge = 1e-6 * scale * np.eye(p)
    R = R0 + ridge * scale * np.eye(p)
    chosen: list[int] = []
    free = np.ones(m, dtype=bool)
    M = R + greedy_ridge
    for _ in range(n):
        # greedy in D (which the ridge makes well defined from the first pose); the others refine below
        g = changes(M, blocks, +1, "d")
        g[~free] = -np.inf
        i = int(np.argmax(g))
        chosen.append(i)
        free[i] = False
        M = M + blocks[i].T @ blocks[i]
    M = M - greedy_ridge
    greedy_value = criterion_value(M - ridge * scale * np.eye(p), criterion, weight)
    swaps = 0
    if exchange and n > 0:
        crit = criterion
        for _ in range(max_exchanges):
            g = changes(M, blocks, +1, crit, weight)
            g[~free] = -np.inf
            i = int(np.argmax(g))
            if not np.isfinite(g[i]):
                break
            M1 = M + blocks[i].T @ blocks[i]
            cand = np.array(chosen + [i])
            r = changes(M1, blocks[cand], -1, crit, weight)
            j = int(np.argmax(r))
            tol = 1e-9 if crit in ("d", "o1") else 1e-9 * abs(criterion_value(M, crit, weight))
            if j == len(chosen) or g[i] + r[j] <= tol:
                break
            out = chosen[j]
            chosen[j] = i
            free[i] = False
            free[out] = True
            M = R + information(blocks[np.array(chosen)])   # afresh: no drift from repeated updates
            swaps += 1
    value = criterion_value(M - ridge * scale * np.eye(p), criterion, weight)
    return Design(chosen=np.array(chosen, dtype=int), value=value, greedy_value=greedy_value, exchanges=swaps)
