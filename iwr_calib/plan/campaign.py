"""Plan a measurement campaign: which N configurations to measure, and how accurate it will be.

:func:`plan_poses` samples candidate configurations a user can command, builds their per-pose
information (:mod:`iwr_calib.plan.problem`), chooses N by greedy start and exchange
(:mod:`iwr_calib.plan.design`), and predicts the RMS position error of held-out poses after a
calibration on them, for the plan and for random sets of the same size drawn from the same
candidates, and along a curve of plan sizes.  :func:`plan_file` is the ``iwr-calib plan`` job.
Seeded: the same arguments give the same plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from iwr_calib.errors import DataError, UserError
from iwr_calib.measure.dataset import LASER_TRACKER, Noise
from iwr_calib.model.workspace import Configurations, WorkspaceLimits
from iwr_calib.plan.design import CRITERIA, plan_design
from iwr_calib.plan.problem import Problem, build_problem, candidate_configurations, hexapod_condition

if TYPE_CHECKING:
    from iwr_calib.model.robot import Robot

PLAN_CRITERIA = CRITERIA + ("i",)


@dataclass
class PlanResult:
    """A planned campaign (SI units; accuracies are RMS tool-position errors in m)."""

    robot: Robot
    problem: Problem
    configurations: Configurations       # kept (fixed) poses first, then the planned ones
    n_fixed: int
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

    def readings(self) -> np.ndarray:
        """``(N, 10)``: q1..q4, l1..l6 of every pose of the plan."""
        return self.configurations.readings()

    def to_dict(self) -> dict:
        """The ``plan.json`` object."""
        pb = self.problem
        params = pb.model.parameters
        cond = hexapod_condition(self.robot.geometry, self.configurations.q, self.configurations.T_M_T)
        return {"format": "iwr-calib/plan", "version": 1, "robot": self.robot.name, "model": pb.model.name,
                "objective": pb.objective, "position_only": pb.position_only, "noise": pb.noise.to_dict(),
                "leg_noise_m": pb.leg_noise, "criterion": self.criterion,
                "criterion_value": _finite(self.criterion_value), "n_poses": int(self.configurations.n),
                "n_fixed": self.n_fixed, "n_identifiable": int(len(pb.idx)),
                "identifiable": [params[i].name for i in pb.idx],
                "unidentifiable": pb.identifiability.descriptions(),
                "predicted_rms_m": _finite(self.predicted_rms_m),
                "random_rms_m": {"median": _finite(self.random_median_m),
                                 "values": [_finite(v) for v in self.random_rms_m]},
                "ratio_plan_to_random": _finite(self.predicted_rms_m / self.random_median_m),
                "hexapod_condition": [float(c) for c in cond],
                "curve": self.curve, "settings": self.settings}

    def lines(self) -> list[str]:
        """The console summary (micrometres for accuracies)."""
        pb = self.problem
        um = 1e6
        kept = f" + {self.n_fixed} kept = {self.configurations.n}" if self.n_fixed else ""
        out = [f"planned {len(self.chosen)} new poses{kept} for '{self.robot.name}', model "
               f"{pb.model.name} ({len(pb.idx)} identifiable parameters, {pb.objective} objective, "
               f"{'positions' if pb.position_only else 'full poses'}), criterion {self.criterion}",
               f"  predicted held-out position error (rms): plan {self.predicted_rms_m * um:.3g} um, random sets of "
               f"the same size {self.random_median_m * um:.3g} um (median of {len(self.random_rms_m)}; ratio "
               f"{self.predicted_rms_m / self.random_median_m:.2f})"]
        if self.curve:
            out.append("  poses  plan (um)  random (um)")
            out += [f"  {c['n_poses']:5d}  {_um(c['plan_rms_m']):>9}  {_um(c['random_median_rms_m']):>11}"
                    for c in self.curve]
        return out


def _finite(x) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


def _um(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x * 1e6:.3g}"


def minimum_poses(problem: Problem) -> int:
    """Fewest new poses that can identify the identifiable parameters (rows >= parameters)."""
    p, k = len(problem.idx), problem.per_pose
    return max(1, math.ceil((p - problem.fixed.n * k) / k))


def _choose(problem: Problem, n: int, criterion: str) -> tuple[np.ndarray, float]:
    fixed_info = problem.fixed_information()
    crit, weight = ("a", problem.prediction_weight()) if criterion == "i" else (criterion, None)
    d = plan_design(problem.white, n, criterion=crit, fixed_information=fixed_info, weight=weight)
    return d.chosen, d.value


def _random_sets(problem: Problem, n: int, count: int, rng: np.random.Generator) -> list[float]:
    m = problem.candidates.n
    return [problem.predicted_rms(rng.choice(m, n, replace=False)) for _ in range(count)]


def _curve_sizes(n_min: int, n: int, points: int) -> list[int]:
    top = max(2 * n, n_min + 2)
    sizes = np.unique(np.round(np.geomspace(n_min, top, points)).astype(int)) if points > 1 else np.array([n])
    if points == 0:
        return [n]
    return sorted(set(int(s) for s in sizes) | {n})


def plan_poses(robot, n: int, *, criterion: str = "d", model: str = "full", objective: str = "auto",
               position_only: bool = False, noise: Noise = LASER_TRACKER, leg_noise: float = 0.0,
               candidates: int = 2000, heldout: int = 300, seed: int = 0, fixed: Configurations | None = None,
               region: dict | None = None, limits: WorkspaceLimits = WorkspaceLimits(), max_condition: float = 20.0,
               targets=None, n_random: int = 20, curve_points: int = 8, progress=None) -> PlanResult:
    """Choose ``n`` new configurations of ``robot`` to measure (see the module docstring).

    ``criterion``: ``d``, ``a``, ``e``, ``o1`` (of the column-scaled identification Jacobian of the
    identifiable parameters) or ``i`` (the predicted held-out error itself).  ``objective``:
    ``auto`` (``inverse`` for full poses, ``forward`` for ``position_only``), as calibrate fits.
    ``fixed``: configurations kept in the plan.  ``region``: reading ranges ``{name: (lo, hi)}``
    (see :func:`iwr_calib.plan.problem.parse_region`); ``limits``: platform excursions sampled;
    ``max_condition``: bound on the hexapod Jacobian's condition number.  The held-out poses are
    ``heldout`` further samples of the same region.  ``targets``: the declared targets
    (:class:`iwr_calib.measure.targets.Target`; None: the tool frame T is measured).
    ``curve_points`` (0: the plan's size only) sizes from the fewest poses that identify the
    parameters to twice ``n``; ``n_random`` random sets per size.
    """
    if criterion not in PLAN_CRITERIA:
        raise UserError(f"unknown criterion {criterion!r}; choose one of {', '.join(PLAN_CRITERIA)}")
    if objective == "auto":
        objective = "forward" if position_only or targets else "inverse"
    if objective not in ("inverse", "forward"):
        raise UserError(f"unknown objective {objective!r} (auto, inverse or forward)")
    if targets:
        if position_only:
            raise UserError("--position-only with --targets: the targets' kinds (point, frame) say what is measured")
        if leg_noise > 0:
            raise UserError("leg-reading noise with declared targets is not supported yet")
    s_cand, s_held, s_rand = np.random.SeedSequence(seed).spawn(3)
    tick = progress or (lambda *_: None)
    cand = candidate_configurations(robot, candidates, np.random.default_rng(s_cand), region=region, limits=limits,
                                    max_condition=max_condition)
    held = candidate_configurations(robot, heldout, np.random.default_rng(s_held), region=region, limits=limits,
                                    max_condition=max_condition)
    tick("candidates")
    pb = build_problem(robot, cand, held, fixed=fixed, model=model, objective=objective, position_only=position_only,
                       noise=noise, leg_noise=leg_noise, targets=targets)
    tick("jacobians")
    n_min = minimum_poses(pb)
    if n < n_min:
        raise DataError(f"{n} new pose(s) are too few: model {model!r} has {len(pb.idx)} identifiable parameters "
                        f"here and each pose gives {pb.per_pose} residuals; plan at least {n_min} "
                        f"(preferably {3 * n_min} or more)")
    if n > cand.n:
        raise UserError(f"cannot plan {n} poses from {cand.n} candidates; raise --candidates")
    chosen, value = _choose(pb, n, criterion)
    rng = np.random.default_rng(s_rand)
    random_rms = _random_sets(pb, n, n_random, rng)
    tick("plan")
    curve = []
    for size in _curve_sizes(n_min, n, curve_points):
        if size > cand.n:
            continue
        c_idx = chosen if size == n else _choose(pb, size, criterion)[0]
        rnd = random_rms if size == n else _random_sets(pb, size, n_random, rng)
        curve.append({"n_poses": size + pb.fixed.n, "n_new": size, "plan_rms_m": _finite(pb.predicted_rms(c_idx)),
                      "random_median_rms_m": _finite(float(np.median(rnd)) if rnd else None)})
        tick("curve")
    fx = pb.fixed
    configs = Configurations(q=np.concatenate([fx.q, cand.q[chosen]]), legs=np.concatenate([fx.legs, cand.legs[chosen]]),
                             T_M_T=np.concatenate([fx.T_M_T, cand.T_M_T[chosen]]))
    settings = {"seed": seed, "candidates": candidates, "heldout": heldout, "max_condition": max_condition,
                "region": {k: list(v) for k, v in (region or {}).items()}, "n_random": n_random,
                "limits": {"xy_m": limits.xy, "z_m": list(limits.z), "rotation_rad": limits.rotation},
                "targets": [t.to_dict() for t in targets] if targets else None}
    return PlanResult(robot=robot, problem=pb, configurations=configs, n_fixed=fx.n, chosen=chosen,
                      criterion=criterion, criterion_value=value, predicted_rms_m=pb.predicted_rms(chosen),
                      random_rms_m=random_rms, curve=curve, settings=settings)
