"""The planning engine shared by every robot family: per-pose information, predictions, the campaign.

:func:`iwr_calib.plan.problem.build_problem` builds a :class:`DesignProblem` from a robot family's
calibration problem: the column-scaled identification Jacobian blocks of the candidate and kept
poses on the identifiable parameters (with their residual covariances where the residuals are not
white), the held-out position Jacobians and a prior.  Everything after that is here and the same
for every family:

* :meth:`DesignProblem.covariance` / :meth:`DesignProblem.predicted_rms`: the linearised
  covariance of the weighted least-squares fit on a set of poses (the sandwich
  ``A^-1 (sum F_i^T C_i F_i) A^-1`` when the residuals are not white) and the RMS position error
  (m) it predicts at the held-out poses;
* :func:`run_campaign`: the plan (greedy + exchange, :func:`iwr_calib.plan.design.plan_design`),
  random sets of the same size from the same candidates, and the accuracy-vs-N curve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from iwr_calib.calibrate.identifiability import Identifiability
from iwr_calib.errors import DataError, UserError
from iwr_calib.plan.design import CRITERIA, plan_design

#: ``--criterion`` values: the design criteria and ``i`` (the predicted held-out error itself).
PLAN_CRITERIA = CRITERIA + ("i",)


@dataclass
class DesignProblem:
    """Per-pose blocks of candidates, kept and held-out poses on the identifiable parameters."""

    identifiability: Identifiability
    idx: np.ndarray                # identifiable parameters (indices into the family's parameter list)
    scale: np.ndarray              # column scales of the identifiable parameters
    F: np.ndarray                  # (m, k, p) weighted identification blocks of the candidates
    C: np.ndarray | None           # (m, k, k) residual covariances (None: identity)
    Ff: np.ndarray                 # kept poses' blocks (n_fixed, k, p)
    Cf: np.ndarray | None
    G: np.ndarray                  # (h, r, p) held-out tool (or target) positions (m) per scaled parameter
    prior: np.ndarray              # (p, p) prior information of the scaled parameters

    @property
    def white(self) -> np.ndarray:
        """Whitened candidate blocks ``C_i^-1/2 F_i`` (the design's blocks)."""
        return whiten(self.F, self.C)

    @property
    def white_fixed(self) -> np.ndarray:
        return whiten(self.Ff, self.Cf)

    @property
    def per_pose(self) -> int:
        return self.F.shape[1]

    @property
    def n_candidates(self) -> int:
        return self.F.shape[0]

    @property
    def n_fixed(self) -> int:
        return self.Ff.shape[0]

    def fixed_information(self) -> np.ndarray:
        """Information of the kept poses and the prior (what every plan has anyway)."""
        Ff = self.white_fixed.reshape(-1, len(self.idx))
        return Ff.T @ Ff + self.prior

    def covariance(self, chosen: np.ndarray) -> np.ndarray | None:
        """Covariance of the scaled identifiable parameters fitted on the fixed poses and the
        candidates ``chosen``; None when they do not identify them all."""
        F = np.concatenate([self.Ff, self.F[np.asarray(chosen, dtype=int)]])
        A = F.reshape(-1, F.shape[-1])
        A = A.T @ A + self.prior
        if np.linalg.matrix_rank(A, tol=1e-10 * max(np.abs(A).max(), 1e-300)) < len(A):
            return None
        Ai = np.linalg.inv(A)
        C = None if self.C is None else np.concatenate([self.Cf, self.C[np.asarray(chosen, dtype=int)]])
        if C is None:
            return Ai
        B = np.einsum("nki,nkl,nlj->ij", F, C, F) + self.prior
        return Ai @ B @ Ai

    def predicted_rms(self, chosen: np.ndarray) -> float:
        """Predicted RMS position error (m) of the held-out tool (or target) positions (inf if not identified)."""
        cov = self.covariance(chosen)
        if cov is None:
            return float("inf")
        n_points = self.G.shape[0] * self.G.shape[1] // 3
        return float(np.sqrt(np.einsum("hki,ij,hkj->", self.G, cov, self.G) / n_points))

    def prediction_weight(self) -> np.ndarray:
        """``sum_h G_h^T G_h / h``: the A-criterion weight that makes it the predicted mean squared error."""
        Gf = self.G.reshape(-1, self.G.shape[-1])
        return Gf.T @ Gf / (len(Gf) // 3)


def whiten(F: np.ndarray, C: np.ndarray | None) -> np.ndarray:
    """``C_i^-1/2 F_i`` for every block (``F`` itself when ``C`` is None)."""
    if C is None:
        return F
    w, U = np.linalg.eigh(C)
    Cm = np.einsum("nij,nj,nkj->nik", U, 1.0 / np.sqrt(np.clip(w, 1e-300, None)), U)
    return Cm @ F


def scaled_blocks(F: np.ndarray, n: int) -> np.ndarray:
    """Column scales of blocks ``F (n, k, p)``: RMS column norm per pose (1 where a column is zero)."""
    s = np.linalg.norm(F.reshape(-1, F.shape[-1]), axis=0) / np.sqrt(max(n, 1))
    return np.where(s > 0, s, 1.0)


# ----------------------------------------------------------------------------- the campaign
@dataclass(kw_only=True)
class PlanOutcome:
    """The family-independent part of a planned campaign (accuracies: RMS position errors in m);
    :class:`~iwr_calib.plan.campaign.PlanResult` adds the family, the robot, the problem and the poses."""

    n_fixed: int                         # kept (fixed) poses, first in the plan
    chosen: np.ndarray                   # candidate indices of the planned poses
    criterion: str
    criterion_value: float
    predicted_rms_m: float
    random_rms_m: list[float]            # predicted accuracy of random sets of the same size
    curve: list[dict] = field(default_factory=list)
    settings: dict = field(default_factory=dict)

    @property
    def random_median_m(self) -> float:
        return float(np.median(self.random_rms_m)) if self.random_rms_m else float("nan")


@dataclass
class Campaign:
    """What :func:`run_campaign` chose and predicted (accuracies: RMS position errors in m)."""

    chosen: np.ndarray                   # candidate indices of the planned poses, in the order picked
    value: float                         # the criterion's value
    predicted_rms_m: float
    random_rms_m: list[float]            # random sets of the same size from the same candidates
    curve: list[dict] = field(default_factory=list)


def finite(x) -> float | None:
    """``float(x)``, or None when missing or not finite (JSON-friendly)."""
    return float(x) if x is not None and np.isfinite(x) else None


def minimum_poses(problem: DesignProblem) -> int:
    """Fewest new poses that can identify the identifiable parameters (rows >= parameters)."""
    p, k = len(problem.idx), problem.per_pose
    return max(1, math.ceil((p - problem.n_fixed * k) / k))


def choose(problem: DesignProblem, n: int, criterion: str) -> tuple[np.ndarray, float]:
    """Candidate indices of an ``n``-pose plan maximising ``criterion`` and the criterion's value."""
    fixed_info = problem.fixed_information()
    crit, weight = ("a", problem.prediction_weight()) if criterion == "i" else (criterion, None)
    d = plan_design(problem.white, n, criterion=crit, fixed_information=fixed_info, weight=weight)
    return d.chosen, d.value


def random_sets(problem: DesignProblem, n: int, count: int, rng: np.random.Generator) -> list[float]:
    """Predicted RMS error (m) of ``count`` random ``n``-pose sets from the candidates."""
    m = problem.n_candidates
    return [problem.predicted_rms(rng.choice(m, n, replace=False)) for _ in range(count)]


def curve_sizes(n_min: int, n: int, points: int) -> list[int]:
    """Plan sizes of the curve: ``points`` sizes from ``n_min`` to ``2 n`` (geometric), and ``n``."""
    if points == 0:
        return [n]
    top = max(2 * n, n_min + 2)
    sizes = np.unique(np.round(np.geomspace(n_min, top, points)).astype(int)) if points > 1 else np.array([n])
    return sorted(set(int(s) for s in sizes) | {n})


def run_campaign(problem: DesignProblem, n: int, criterion: str, rng: np.random.Generator, *, model: str,
                 n_random: int = 20, curve_points: int = 8, progress=None) -> Campaign:
    """Plan ``n`` new poses of ``problem``, predict the plan and random sets, and the curve.

    ``model`` names the error model in the error for too few poses.  ``rng`` draws the random
    sets (the plan itself is deterministic).
    """
    if criterion not in PLAN_CRITERIA:
        raise UserError(f"unknown criterion {criterion!r}; choose one of {', '.join(PLAN_CRITERIA)}")
    tick = progress or (lambda *_: None)
    n_min = minimum_poses(problem)
    if n < n_min:
        raise DataError(f"{n} new pose(s) are too few: model {model!r} has {len(problem.idx)} identifiable "
                        f"parameters here and each pose gives {problem.per_pose} residuals; plan at least {n_min} "
                        f"(preferably {3 * n_min} or more)")
    m = problem.n_candidates
    if n > m:
        raise UserError(f"cannot plan {n} poses from {m} candidates; raise --candidates")
    chosen, value = choose(problem, n, criterion)
    random_rms = random_sets(problem, n, n_random, rng)
    tick("plan")
    curve = []
    for size in curve_sizes(n_min, n, curve_points):
        if size > m:
            continue
        c_idx = chosen if size == n else choose(problem, size, criterion)[0]
        rnd = random_rms if size == n else random_sets(problem, size, n_random, rng)
        curve.append({"n_poses": size + problem.n_fixed, "n_new": size,
                      "plan_rms_m": finite(problem.predicted_rms(c_idx)),
                      "random_median_rms_m": finite(float(np.median(rnd)) if rnd else None)})
        tick("curve")
    return Campaign(chosen=chosen, value=value, predicted_rms_m=problem.predicted_rms(chosen),
                    random_rms_m=random_rms, curve=curve)


def summary_lines(head: str, campaign_like) -> list[str]:
    """The console summary of a plan (micrometres): ``head``, the prediction, the curve table.

    ``campaign_like`` has ``chosen``, ``predicted_rms_m``, ``random_rms_m`` and ``curve``.
    """
    um = 1e6
    pred = campaign_like.predicted_rms_m
    rnd = campaign_like.random_rms_m
    med = float(np.median(rnd)) if rnd else float("nan")
    out = [head,
           f"  predicted held-out position error (rms): plan {pred * um:.3g} um, random sets of "
           f"the same size {med * um:.3g} um (median of {len(rnd)}; ratio {pred / med:.2f})"]
    if campaign_like.curve:
        out.append("  poses  plan (um)  random (um)")
        out += [f"  {c['n_poses']:5d}  {_um(c['plan_rms_m']):>9}  {_um(c['random_median_rms_m']):>11}"
                for c in campaign_like.curve]
    return out


def _um(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x * 1e6:.3g}"
