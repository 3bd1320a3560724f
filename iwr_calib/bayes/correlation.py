"""Parameter-correlation analysis that proposes a refined (identifiable) model.

The thesis (Ch. 4.2) read the correlations of the 54 DH parameter errors off the 2-D marginal
plots of the MCMC chain and removed the redundant ones to obtain a 36-parameter model.  This
module makes that step explicit and reproducible, from a correlation matrix ``C`` (normally
:attr:`iwr_calib.bayes.mcmc.Posterior.correlation`):

* **pairs / groups**: parameters with ``|rho_ij| > rho_threshold``, grouped into connected
  components of that graph;
* **multiple correlation** ``R_i^2 = 1 - 1 / (C^-1)_ii``: how well parameter ``i`` is predicted
  linearly by all the others (``R^2 -> 1``: a near-linear dependence, even when no single pair is
  strongly correlated);
* **eigen-analysis** of ``C``: each small eigenvalue is a near-linear combination of parameters
  that the data do not determine; its eigenvector names the parameters involved;
* **proposed drops**: greedily drop the parameter with the highest ``R^2`` (among the ones not
  protected by ``keep``), recompute on the remaining set, until every ``R^2 < r2_threshold``.
  Dropping a parameter means fixing it (the reduced model), so the remaining parameters are
  *conditioned* on the dropped ones (Schur complement of the correlation matrix) rather than
  marginalised: with exactly unidentifiable combinations the marginal correlations of the
  remaining parameters stay near +-1 and would make the greedy drop far too many.

:func:`compare_with_null_space` checks such a proposal against an SVD null-space basis of the
identification Jacobian (from an identifiability analysis): fixing the dropped parameters removes
every null direction iff ``null[dropped, :]`` has full column rank (:mod:`iwr_calib.bayes.nullspace`,
re-exported here).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike

from iwr_calib.bayes.nullspace import NullSpaceComparison, compare_with_null_space
from iwr_calib.bayes.options import CorrelationOptionError
from iwr_calib.errors import DataError

__all__ = [
    "CorrelationAnalysis",
    "CorrelationOptionError",
    "Dependency",
    "NullSpaceComparison",
    "analyze_correlation",
    "compare_with_null_space",
    "correlated_groups",
    "multiple_correlation",
]


@dataclass
class Dependency:
    """A near-linear dependence: a small eigenvalue of the correlation matrix.

    ``sum_i coefficients[i] * z_i ≈ 0`` for the standardised parameters ``z_i`` listed in
    ``names`` (components with ``|v_i| >= min_component`` of the unit eigenvector).
    """

    eigenvalue: float
    names: list[str]
    coefficients: list[float]

    def describe(self) -> str:
        """One-line human-readable form."""
        terms = " ".join(f"{c:+.2f}*{n}" for c, n in zip(self.coefficients, self.names))
        return f"eigenvalue {self.eigenvalue:.2e}: {terms} ~ 0 (standardised)"


@dataclass
class CorrelationAnalysis:
    """Result of :func:`analyze_correlation` (all lists follow the parameter order)."""

    names: list[str]
    rho_threshold: float
    r2_threshold: float
    pairs: list[tuple[str, str, float]]
    groups: list[list[str]]
    r2: dict[str, float]
    eigenvalues: list[float]
    condition_number: float
    dependencies: list[Dependency]
    drops: list[str]
    drop_r2: list[float]
    kept: list[str]
    r2_after: dict[str, float]
    explanations: list[str] = field(default_factory=list)
    mode: str = "conditional"

    def to_json_dict(self) -> dict[str, Any]:
        """Plain JSON types (``inf`` condition number -> ``None``)."""
        cn = self.condition_number
        return {
            "names": list(self.names),
            "mode": self.mode,
            "rho_threshold": self.rho_threshold,
            "r2_threshold": self.r2_threshold,
            "pairs": [{"a": a, "b": b, "rho": r} for a, b, r in self.pairs],
            "groups": [list(g) for g in self.groups],
            "r2": dict(self.r2),
            "eigenvalues": list(self.eigenvalues),
            "condition_number": cn if np.isfinite(cn) else None,
            "dependencies": [
                {"eigenvalue": dp.eigenvalue, "names": dp.names, "coefficients": dp.coefficients}
                for dp in self.dependencies
            ],
            "drops": [{"name": n, "r2": r} for n, r in zip(self.drops, self.drop_r2)],
            "kept": list(self.kept),
            "r2_after": dict(self.r2_after),
            "explanations": list(self.explanations),
        }


# ----------------------------------------------------------------------------------------------


def _check_corr(corr: ArrayLike, names: Sequence[str] | None) -> tuple[np.ndarray, list[str]]:
    c = np.asarray(corr, dtype=float)
    if c.ndim != 2 or c.shape[0] != c.shape[1] or c.shape[0] == 0:
        raise DataError(f"correlation matrix must be square and non-empty, got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise DataError("correlation matrix has non-finite entries")
    if not np.allclose(c, c.T, rtol=0.0, atol=1e-6):
        raise DataError("correlation matrix is not symmetric")
    if not np.allclose(np.diag(c), 1.0, atol=1e-6) or np.any(np.abs(c) > 1.0 + 1e-8):
        raise DataError("not a correlation matrix (diagonal must be 1, entries in [-1, 1])")
    n = c.shape[0]
    nm = [f"theta{i}" for i in range(n)] if names is None else [str(s) for s in names]
    if len(nm) != n:
        raise DataError(f"{len(nm)} names for a {n}x{n} correlation matrix")
    if len(set(nm)) != n:
        raise CorrelationOptionError("parameter names must be unique")
    c = np.clip((c + c.T) / 2.0, -1.0, 1.0)
    np.fill_diagonal(c, 1.0)
    return c, nm


_TINY_VAR = 1e-13  # conditional variance (in units of the marginal one) treated as zero


def _corr_of(S: np.ndarray) -> np.ndarray:
    """Correlation matrix of a covariance; zero-variance rows become uncorrelated."""
    dg = np.clip(np.diag(S), 0.0, None)
    ok = dg > _TINY_VAR
    sd = np.where(ok, np.sqrt(np.where(ok, dg, 1.0)), 1.0)
    cc = S / np.outer(sd, sd)
    cc[~ok, :] = 0.0
    cc[:, ~ok] = 0.0
    cc = np.clip((cc + cc.T) / 2.0, -1.0, 1.0)
    np.fill_diagonal(cc, 1.0)
    return cc


def _check_threshold(name: str, v: float) -> float:
    v = float(v)
    if not 0.0 < v < 1.0:
        raise CorrelationOptionError(f"{name} must be in (0, 1), got {v}")
    return v


def multiple_correlation(corr: ArrayLike, *, rcond: float = 1e-12) -> np.ndarray:
    """Multiple-correlation coefficients ``R_i^2 = 1 - 1 / (C^-1)_ii`` of a correlation matrix.

    Computed from the eigen-decomposition with eigenvalues clamped at ``rcond`` (times the
    largest), so a singular matrix gives ``R^2 = 1`` (to rounding) for the parameters in its
    null space instead of failing.  A 1x1 matrix gives ``[0]``.
    """
    c = np.asarray(corr, dtype=float)
    if c.shape[0] == 1:
        return np.zeros(1)
    ev, V = np.linalg.eigh(c)
    ev = np.maximum(ev, rcond * max(float(ev.max()), 1.0))
    inv_diag = np.einsum("ij,j,ij->i", V, 1.0 / ev, V)
    return np.clip(1.0 - 1.0 / np.maximum(inv_diag, 1.0), 0.0, 1.0)


def correlated_groups(
    corr: ArrayLike, names: Sequence[str] | None = None, *, rho_threshold: float = 0.9
) -> tuple[list[tuple[str, str, float]], list[list[str]]]:
    """Strongly correlated pairs (``|rho| > rho_threshold``) and their connected components.

    Returns ``(pairs, groups)``: pairs ``(a, b, rho)`` sorted by decreasing ``|rho|``; groups of
    two or more names, each in parameter order, sorted by their first parameter.
    """
    c, nm = _check_corr(corr, names)
    t = _check_threshold("rho_threshold", rho_threshold)
    n = len(nm)
    iu, ju = np.triu_indices(n, 1)
    strong = np.abs(c[iu, ju]) > t
    pairs = [(nm[i], nm[j], float(c[i, j])) for i, j in zip(iu[strong], ju[strong])]
    pairs.sort(key=lambda p: -abs(p[2]))
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i, j in zip(iu[strong], ju[strong]):
        ri, rj = find(int(i)), find(int(j))
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    comps: dict[int, list[int]] = {}
    for i in range(n):
        comps.setdefault(find(i), []).append(i)
    groups = [[nm[i] for i in sorted(g)] for g in comps.values() if len(g) > 1]
    groups.sort(key=lambda g: nm.index(g[0]))
    return pairs, groups


def analyze_correlation(
    corr: ArrayLike,
    names: Sequence[str] | None = None,
    *,
    rho_threshold: float = 0.9,
    r2_threshold: float | None = None,
    eig_threshold: float | None = None,
    min_component: float = 0.2,
    keep: Sequence[str] = (),
    mode: str = "conditional",
) -> CorrelationAnalysis:
    """Find correlated groups and near-linear dependencies; propose parameters to drop.

    Parameters
    ----------
    corr
        ``(n, n)`` correlation matrix (e.g. ``Posterior.correlation``).
    names
        Parameter names (default ``theta0``...).
    rho_threshold
        Pairwise threshold on ``|rho|`` for pairs and groups.
    r2_threshold
        Threshold on the multiple correlation ``R^2`` for dropping; default
        ``rho_threshold ** 2`` (so that for two parameters the two criteria agree).
    eig_threshold
        Eigenvalues of ``C`` below it are reported as near-linear dependencies; default
        ``1 - r2_threshold`` (a parameter with ``R^2 = r2`` implies an eigenvalue <= ``1 - r2``).
    min_component
        Eigenvector components below this magnitude are left out of a dependency's description.
    keep
        Names that are never proposed for dropping (e.g. parameters known to be identifiable).
    mode
        ``"conditional"`` (default): after each drop the remaining parameters are conditioned on
        the dropped one, i.e. judged as in the refitted reduced model where it is fixed.
        ``"marginal"``: ``R^2`` is recomputed on the sub-matrix of ``corr`` (the dropped
        parameter is marginalised).  They agree for isolated correlated pairs; with exactly
        unidentifiable combinations (posterior variance dominated by null directions) the
        marginal mode drops all but one parameter of every null direction, the conditional mode
        one parameter per null direction.  With a dependence like ``z2 ~ (z0 + z1) / sqrt 2``
        the conditional mode drops two (fixing ``z2`` makes ``z0``, ``z1`` anti-correlated), the
        marginal mode one.

    The greedy drop removes the parameter with the highest ``R^2`` (ties, within 1e-9, go to the
    parameter listed last, so earlier parameters are preferred), conditions the remaining ones on
    it (the dropped parameter is fixed in the refined model), recomputes their ``R^2`` and stops
    when all are below ``r2_threshold``.  ``r2_after`` holds those conditional ``R^2`` of the
    kept parameters; ``r2`` the unconditional ones of all.  If only ``keep``
    parameters remain above the threshold they stay, and the explanation says so.
    """
    c, nm = _check_corr(corr, names)
    rt = _check_threshold("rho_threshold", rho_threshold)
    r2t = rt**2 if r2_threshold is None else _check_threshold("r2_threshold", r2_threshold)
    et = 1.0 - r2t if eig_threshold is None else float(eig_threshold)
    if not et > 0.0:
        raise CorrelationOptionError(f"eig_threshold must be positive, got {et}")
    unknown = [k for k in keep if k not in nm]
    if unknown:
        raise CorrelationOptionError(f"keep names unknown parameters: {', '.join(unknown)}")
    protected = {nm.index(k) for k in keep}
    if mode not in ("conditional", "marginal"):
        raise CorrelationOptionError(f"mode must be 'conditional' or 'marginal', got {mode!r}")
    n = len(nm)

    pairs, groups = correlated_groups(c, nm, rho_threshold=rt)
    r2_all = multiple_correlation(c)
    ev, V = np.linalg.eigh(c)
    ev_c = np.maximum(ev, 0.0)
    cond = float(ev_c.max() / ev_c.min()) if ev_c.min() > 0.0 else float("inf")
    deps: list[Dependency] = []
    for k in np.flatnonzero(ev < et):
        v = V[:, k]
        v = v if v[np.argmax(np.abs(v))] > 0 else -v
        sel = [i for i in np.argsort(-np.abs(v)) if abs(v[i]) >= min_component]
        sel.sort()
        deps.append(Dependency(float(max(ev[k], 0.0)), [nm[i] for i in sel], [float(v[i]) for i in sel]))

    # Greedy drop on the *conditional* correlation: dropping a parameter fixes it (the reduced
    # model), so the remaining parameters are conditioned on it (Schur complement), not
    # marginalised over it.  S is the covariance of the standardised active parameters.
    active = list(range(n))
    S = c.copy()
    drops: list[str] = []
    drop_r2: list[float] = []
    expl: list[str] = []
    blocked = False
    while len(active) > 1:
        cc = _corr_of(S)
        r2 = multiple_correlation(cc)
        if not np.any(r2 >= r2t):
            break
        cand = [(float(r2[a]), a) for a in range(len(active)) if active[a] not in protected and r2[a] >= r2t]
        reason = ""
        if cand:
            best = max(v for v, _ in cand)
            a = max(a for v, a in cand if v >= best - 1e-9)
        else:
            # Only protected parameters are above the threshold: drop the unprotected parameter
            # with the largest partial correlation with the worst of them.
            free = [a for a in range(len(active)) if active[a] not in protected]
            if not free:
                blocked = True
                break
            p_worst = int(np.argmax(r2))
            P = np.linalg.pinv(cc)
            pc = [abs(P[p_worst, a]) / np.sqrt(max(P[p_worst, p_worst] * P[a, a], 1e-300)) for a in free]
            a = free[int(np.argmax(pc))]
            best = float(r2[a])
            reason = f" (to decorrelate the protected {nm[active[p_worst]]}, R^2={r2[p_worst]:.4f})"
        i = active[a]
        rest = [k for k in range(len(active)) if k != a]
        others = sorted(rest, key=lambda k: -abs(cc[a, k]))[:3]
        partners = ", ".join(f"{nm[active[k]]} (rho={cc[a, k]:+.3f})" for k in others)
        expl.append(
            f"drop {nm[i]}: R^2={best:.4f} with the other remaining parameters{reason}; "
            f"most correlated with {partners}"
        )
        drops.append(nm[i])
        drop_r2.append(best)
        # condition the others on the dropped parameter (or, in marginal mode, just remove it)
        if mode == "conditional" and S[a, a] > _TINY_VAR:
            S = S - np.outer(S[:, a], S[a, :]) / S[a, a]
        S = S[np.ix_(rest, rest)]
        S = (S + S.T) / 2.0
        active.pop(a)
    kept = [nm[i] for i in active]
    r2_after_arr = multiple_correlation(_corr_of(S)) if active else np.zeros(0)
    r2_after = {nm[i]: float(v) for i, v in zip(active, r2_after_arr)}

    head: list[str] = []
    for g in groups:
        head.append(f"correlated group (|rho| > {rt:g}): {', '.join(g)}")
    for dp in deps:
        head.append("near-linear dependence, " + dp.describe())
    if drops:
        expl.append(
            f"proposed model: {len(kept)} of {n} parameters; max R^2 of the kept set "
            f"{max(r2_after.values()) if r2_after else 0.0:.4f} < {r2t:.4f}"
            if not blocked
            else f"proposed model: {len(kept)} of {n} parameters"
        )
    else:
        expl.append(f"no parameter has R^2 >= {r2t:.4f}: the {n} parameters are kept")
    if blocked:
        high = [k for k, v in r2_after.items() if v >= r2t]
        expl.append(f"protected parameters still have R^2 >= {r2t:.4f}: {', '.join(high)}")
    return CorrelationAnalysis(
        names=nm,
        rho_threshold=rt,
        r2_threshold=r2t,
        pairs=pairs,
        groups=groups,
        r2={nm[i]: float(r2_all[i]) for i in range(n)},
        eigenvalues=[float(e) for e in ev],
        condition_number=cond,
        dependencies=deps,
        drops=drops,
        drop_r2=drop_r2,
        kept=kept,
        r2_after=r2_after,
        explanations=head + expl,
        mode=mode,
    )
