"""Does a proposed set of dropped parameters remove every unidentifiable direction?

:func:`compare_with_null_space` checks the drops proposed by
:func:`iwr_calib.bayes.correlation.analyze_correlation` (or any list of names) against an SVD
null-space basis of the identification Jacobian: fixing the dropped parameters removes every
null direction iff ``null[dropped, :]`` has full column rank.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike

from iwr_calib.bayes.options import CorrelationOptionError
from iwr_calib.errors import DataError

__all__ = ["NullSpaceComparison", "compare_with_null_space"]


@dataclass
class NullSpaceComparison:
    """Result of :func:`compare_with_null_space`."""

    spans: bool
    null_dim: int
    rank: int
    dropped: list[str]
    uncovered: np.ndarray
    extra_drops: int
    explanations: list[str] = field(default_factory=list)

    def to_json_dict(self) -> dict[str, Any]:
        """Plain JSON types."""
        return {
            "spans": self.spans,
            "null_dim": self.null_dim,
            "rank": self.rank,
            "dropped": list(self.dropped),
            "uncovered": self.uncovered.tolist(),
            "extra_drops": self.extra_drops,
            "explanations": list(self.explanations),
        }


def compare_with_null_space(
    dropped: Sequence[str] | Any,
    null_basis: ArrayLike,
    names: Sequence[str],
    *,
    tol: float = 1e-8,
) -> NullSpaceComparison:
    """Check that fixing the dropped parameters removes every null direction.

    ``null_basis`` is ``(n, k)``: its columns span the (numerical) null space of the
    identification Jacobian, rows in the order of ``names`` (e.g. the last right-singular
    vectors of an SVD, in any units: rows are normalised first).  The dropped set covers the
    null space iff ``null[dropped, :]`` has rank ``k`` (singular values of the row-normalised,
    column-orthonormalised sub-matrix above ``tol``): then no null direction lies entirely in
    the kept parameters, and fixing the dropped parameters makes the model identifiable.  ``uncovered`` is an
    ``(n, r)`` orthonormal basis of the null directions that the drop does not remove
    (``r = k - rank``).  ``extra_drops`` counts dropped parameters beyond ``k`` (correlated
    but not strictly unidentifiable ones).
    """
    nm = [str(s) for s in names]
    drops = getattr(dropped, "drops", None)   # a CorrelationAnalysis: its proposed drops
    drop_names = list(drops) if drops is not None else [str(s) for s in dropped]
    N = np.asarray(null_basis, dtype=float)
    if N.ndim == 1:
        N = N[:, None]
    if N.ndim != 2 or N.shape[0] != len(nm):
        raise DataError(f"null-space basis must have {len(nm)} rows (one per parameter), got shape {N.shape}")
    if not np.all(np.isfinite(N)):
        raise DataError("null-space basis has non-finite entries")
    unknown = [d for d in drop_names if d not in nm]
    if unknown:
        raise CorrelationOptionError(f"dropped names unknown parameters: {', '.join(unknown)}")
    k = N.shape[1]
    expl: list[str] = []
    if k == 0:
        return NullSpaceComparison(
            True, 0, 0, drop_names, np.zeros((len(nm), 0)), len(drop_names),
            ["the null space is empty: every parameter is identifiable"],
        )
    # Row-normalise (parameters may be in different units: m, rad) and orthonormalise the
    # columns, so that the rank test is independent of units and of the basis chosen.
    rn = np.linalg.norm(N, axis=1)
    Dr = np.where(rn > 0.0, 1.0 / np.where(rn > 0.0, rn, 1.0), 0.0)
    U, sv_n, Vn = np.linalg.svd(N * Dr[:, None], full_matrices=False)
    keep_cols = sv_n > tol * max(float(sv_n.max()), 1e-300)
    Q = U[:, keep_cols]
    to_n = Vn[keep_cols].T / sv_n[keep_cols]  # Q = (Dr N) @ to_n
    k = Q.shape[1]
    idx = [nm.index(d) for d in drop_names]
    sub = Q[idx, :]
    if sub.size:
        _, sv, Vt = np.linalg.svd(sub, full_matrices=True)
        rank = int(np.count_nonzero(sv > tol))
    else:
        sv = np.zeros(0)
        Vt = np.eye(k)
        rank = 0
    # null directions not removed by the drop, back in the caller's units, orthonormalised
    unc = N @ (to_n @ Vt[rank:].T)
    uncovered = np.linalg.qr(unc)[0] if unc.shape[1] else unc
    spans = rank == k
    extra = max(len(idx) - k, 0)
    if spans:
        expl.append(
            f"the {len(idx)} dropped parameters cover the {k}-dimensional null space "
            f"(smallest singular value of null[dropped] {sv[:k].min():.3g})"
        )
    else:
        expl.append(
            f"the dropped parameters cover only {rank} of {k} null directions: "
            f"{k - rank} unidentifiable combination(s) remain among the kept parameters"
        )
        kept = [i for i in range(len(nm)) if i not in set(idx)]
        for col in uncovered.T:
            sel = [i for i in kept if abs(col[i]) >= 0.2]
            terms = " ".join(f"{col[i]:+.2f}*{nm[i]}" for i in sel)
            expl.append(f"uncovered null direction: {terms}")
    if extra:
        expl.append(f"{extra} dropped parameter(s) beyond the null-space dimension (strongly correlated, not null)")
    return NullSpaceComparison(spans, k, rank, drop_names, uncovered, extra, expl)
