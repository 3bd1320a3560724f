"""Identifiability of an error model on a dataset: rank, base parameters, lost directions.

From the identification Jacobian ``J`` (weighted residuals w.r.t. the model parameters) with
columns scaled to unit norm:

* the numerical rank (singular values above ``rtol`` times the largest);
* the **unidentifiable directions**: the null space, expressed as combinations of physical
  parameters, each tied to one parameter that is held at its nominal value ("moving X by 1 is
  the same, for every measurement, as moving Y by -1 and Z by 0.5");
* the **base (identifiable) parameters**: the others.  The dropped set is chosen greedily in a
  fixed order of preference (frame-like parameters before joint centres, legs last), so it
  depends on the structure of the null space only, not on the number of poses;
* condition number and the observability indices O1..O5 of the column-scaled Jacobian
  restricted to the base parameters (Borm & Menq O1; O2 = 1/condition; O3 = smallest
  singular value; O4 = sigma_min^2/sigma_max (noise amplification); O5 = 1/sum(1/sigma_i)).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from iwr_calib.calibrate.parameters import Parameter

def model_order(p: Parameter, index: int) -> tuple:
    """The default preference for holding a parameter at nominal (lower = held first): the base
    (where the instrument stood) first, then the model's own order.  A robot family passes its
    own (the IWR's: :func:`iwr_calib.calibrate.errormodels.drop_preference`)."""
    return (0 if p.element == "base" else 1, index)


@dataclass
class Identifiability:
    """Result of :func:`analyse`; lists are in parameter order."""

    parameters: tuple[Parameter, ...]
    rank: int
    singular_values: np.ndarray
    condition_number: float
    identifiable: list[int]
    dropped: list[int]
    null_space: np.ndarray          # (n, n - rank) in physical units, column j has 1 at dropped[j]
    column_norms: np.ndarray
    observability: dict = field(default_factory=dict)
    rtol: float = 1e-8
    notes: dict = field(default_factory=dict)   # parameter name -> why it has no effect
    gauge: np.ndarray | None = None             # (n, 6) directions moving T with all B_i and targets

    def _in_gauge(self, vec: np.ndarray) -> bool:
        if self.gauge is None:
            return False
        c, *_ = np.linalg.lstsq(self.gauge, vec, rcond=None)
        return bool(np.linalg.norm(self.gauge @ c - vec) <= 1e-6 * max(float(np.linalg.norm(vec)), 1e-300))

    @property
    def n_parameters(self) -> int:
        return len(self.parameters)

    @property
    def identifiable_parameters(self) -> list[Parameter]:
        return [self.parameters[i] for i in self.identifiable]

    def descriptions(self, threshold: float = 1e-6) -> list[str]:
        """One sentence per unidentifiable direction."""
        out = []
        for j, d in enumerate(self.dropped):
            vec = self.null_space[:, j]
            p = self.parameters[d]
            if self.column_norms[d] == 0:
                why = self.notes.get(p.name, "a joint that never moves, or a direction the model normalises away")
                out.append(f"{p.name} ({p.describe()}) has no effect on these measurements ({why})")
                continue
            if self._in_gauge(vec):
                out.append(f"{p.name} held at nominal to fix the tool frame T, which no measurement sees: moving T "
                           "together with all B_i and every target by a rigid motion changes no measured value "
                           "(a 6-DOF gauge, not an error of the robot)")
                continue
            terms = [(i, vec[i]) for i in np.argsort(-np.abs(vec)) if i != d and abs(vec[i]) > threshold]
            if not terms:
                why = self.notes.get(p.name)
                out.append(f"{p.name} ({p.describe()}) has no effect on these measurements"
                           + (f" ({why})" if why else ""))
                continue
            words = ", ".join(f"{-c:+.4g} x {self.parameters[i].name}" for i, c in terms[:8])
            more = f" and {len(terms) - 8} more" if len(terms) > 8 else ""
            unit = p.unit if p.unit in ("m", "rad") else "unit"
            out.append(f"{p.name} is not separable from {words}{more} (a change of {p.name} by 1 "
                       f"{unit} is matched exactly by those changes); held at nominal")
        return out

    def to_dict(self) -> dict:
        return {"n_parameters": self.n_parameters, "rank": self.rank,
                "condition_number": self.condition_number,
                "identifiable": [self.parameters[i].name for i in self.identifiable],
                "unidentifiable": self.descriptions(),
                "dropped": [self.parameters[i].name for i in self.dropped],
                "observability": self.observability,
                "singular_values": [float(s) for s in self.singular_values]}


def observability_indices(s: np.ndarray, m: int) -> dict:
    """O1..O5 from the nonzero singular values ``s`` of a column-scaled Jacobian with ``m`` rows."""
    s = np.sort(np.asarray(s, dtype=float))[::-1]
    if len(s) == 0 or s[-1] <= 0:
        return {"O1": 0.0, "O2": 0.0, "O3": 0.0, "O4": 0.0, "O5": 0.0}
    return {"O1": float(np.exp(np.mean(np.log(s))) / np.sqrt(m)), "O2": float(s[-1] / s[0]), "O3": float(s[-1]),
            "O4": float(s[-1] ** 2 / s[0]), "O5": float(1.0 / np.sum(1.0 / s))}


def analyse(J: np.ndarray, parameters: tuple[Parameter, ...], rtol: float = 1e-8,
            fixed: list[int] | tuple[int, ...] = (), n_rows: int | None = None,
            order: Callable[[Parameter, int], tuple] = model_order) -> Identifiability:
    """Identifiability from the Jacobian ``J (m, n)`` of the weighted residuals.

    ``J`` may also be a triangular factor R of the Jacobian (``R^T R = J^T J``, e.g. from a
    chunked QR of many poses) with ``n_rows`` the Jacobian's number of rows: the column norms,
    singular values and right singular vectors are the same.  ``fixed``: parameters known
    beforehand (e.g. a target placement given as known): held at nominal and reported as such,
    they take no part in the analysis.  ``order(parameter, index)``: the preference for which
    parameter of a null-space direction is held at nominal (lower = held first).
    """
    if fixed:
        return _analyse_with_fixed(J, parameters, rtol, sorted(set(fixed)), n_rows, order)
    J = np.array(J, dtype=float)
    m, n = J.shape
    m_rows = m if n_rows is None else int(n_rows)
    norms = np.linalg.norm(J, axis=0)
    # columns that are zero up to round-off (a joint that never moves, a point on an axis) are
    # exactly zero: scaling them to unit norm would turn round-off into rank
    tiny = norms <= 1e-10 * max(norms.max(initial=0.0), 1e-300)
    J[:, tiny] = 0.0
    norms[tiny] = 0.0
    scale = np.where(norms > 0, norms, 1.0)
    Js = J / scale
    Js[:, norms == 0] = 0.0
    _, s, Vt = np.linalg.svd(Js, full_matrices=m < n)   # thin SVD: V is all that is needed
    s_full = np.zeros(n)
    s_full[: len(s)] = s
    rank = int(np.sum(s_full > rtol * max(s_full[0], 1e-300)))
    null_scaled = Vt[rank:].T                                   # (n, n - rank)
    preference = sorted(range(n), key=lambda i: order(parameters[i], i))
    dropped: list[int] = []
    k = n - rank
    for i in preference:
        if len(dropped) == k:
            break
        trial = dropped + [i]
        if np.linalg.matrix_rank(null_scaled[trial, :], tol=1e-6) == len(trial):
            dropped = trial
    dropped_sorted = sorted(dropped)
    if k:
        N = null_scaled @ np.linalg.inv(null_scaled[dropped_sorted, :])      # 1 at its dropped param
        N_phys = N / scale[:, None]
        N_phys = N_phys / np.array([N_phys[d, j] for j, d in enumerate(dropped_sorted)])[None, :]
        N_phys[np.abs(N_phys) < 1e-12 * np.abs(N_phys).max()] = 0.0
    else:
        N_phys = np.zeros((n, 0))
    ident = [i for i in range(n) if i not in dropped]
    s_id = np.linalg.svd(Js[:, ident], compute_uv=False) if ident else np.zeros(0)
    cond = float(s_id[0] / s_id[-1]) if len(s_id) and s_id[-1] > 0 else float("inf")
    return Identifiability(parameters=tuple(parameters), rank=rank, singular_values=s_full, condition_number=cond,
                           identifiable=ident, dropped=dropped_sorted, null_space=N_phys, column_norms=norms,
                           observability=observability_indices(s_id, m_rows), rtol=rtol)


def _analyse_with_fixed(J, parameters, rtol, fixed, n_rows=None, order=model_order) -> Identifiability:
    n = len(parameters)
    free = [i for i in range(n) if i not in fixed]
    sub = analyse(np.asarray(J)[:, free], tuple(parameters[i] for i in free), rtol, n_rows=n_rows,
                  order=lambda p, i: order(p, free[i]))
    dropped = sorted(fixed + [free[i] for i in sub.dropped])
    N = np.zeros((n, len(dropped)))
    for j, d in enumerate(dropped):
        if d in fixed:
            N[d, j] = 1.0
        else:
            col = sub.null_space[:, sub.dropped.index(free.index(d))]
            N[free, j] = col
    norms = np.zeros(n)
    norms[free] = sub.column_norms
    notes = {parameters[i].name: "known: fixed by the targets file" for i in fixed}
    for i in fixed:   # zero column norm: described as "no effect ... (known ...)"
        norms[i] = 0.0
    return Identifiability(parameters=tuple(parameters), rank=sub.rank, singular_values=sub.singular_values,
                           condition_number=sub.condition_number, identifiable=[free[i] for i in sub.identifiable],
                           dropped=dropped, null_space=N, column_norms=norms, observability=sub.observability,
                           rtol=rtol, notes=notes)
