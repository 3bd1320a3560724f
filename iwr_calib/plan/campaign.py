"""Plan a measurement campaign: which N configurations to measure, and how accurate it will be.

:func:`plan_poses` samples candidate configurations a user can command, builds their per-pose
information (:mod:`iwr_calib.plan.problem`), chooses N by greedy start and exchange
(:mod:`iwr_calib.plan.design`), and predicts the RMS position error of held-out poses after a
calibration on them, for the plan and for random sets of the same size drawn from the same
candidates, and along a curve of plan sizes.  :func:`plan_file` is the ``iwr-calib plan`` job.
Seeded: the same arguments give the same plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from iwr_calib.errors import UserError
from iwr_calib.measure.dataset import LASER_TRACKER, Noise
from iwr_calib.model.workspace import Configurations, WorkspaceLimits
from iwr_calib.plan.engine import PLAN_CRITERIA, PlanOutcome, finite as _finite, run_campaign, summary_lines
from iwr_calib.plan.problem import Problem, build_problem, candidate_configurations, hexapod_condition

if TYPE_CHECKING:
    from iwr_calib.model.robot import Robot

__all__ = ["PLAN_CRITERIA", "PlanResult", "plan_poses"]


@dataclass(kw_only=True)
class PlanResult(PlanOutcome):
    """A planned campaign of the IWR (SI units; accuracies are RMS tool-position errors in m)."""

    family = "hybrid"                    # the robot family (class attribute; serial plans: "serial")

    robot: Robot
    problem: Problem
    configurations: Configurations       # kept (fixed) poses first, then the planned ones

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
        kept = f" + {self.n_fixed} kept = {self.configurations.n}" if self.n_fixed else ""
        head = (f"planned {len(self.chosen)} new poses{kept} for '{self.robot.name}', model "
                f"{pb.model.name} ({len(pb.idx)} identifiable parameters, {pb.objective} objective, "
                f"{'positions' if pb.position_only else 'full poses'}), criterion {self.criterion}")
        return summary_lines(head, self)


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
    camp = run_campaign(pb, n, criterion, np.random.default_rng(s_rand), model=model, n_random=n_random,
                        curve_points=curve_points, progress=progress)
    fx = pb.fixed
    ch = camp.chosen
    configs = Configurations(q=np.concatenate([fx.q, cand.q[ch]]), legs=np.concatenate([fx.legs, cand.legs[ch]]),
                             T_M_T=np.concatenate([fx.T_M_T, cand.T_M_T[ch]]))
    settings = {"seed": seed, "candidates": candidates, "heldout": heldout, "max_condition": max_condition,
                "region": {k: list(v) for k, v in (region or {}).items()}, "n_random": n_random,
                "limits": {"xy_m": limits.xy, "z_m": list(limits.z), "rotation_rad": limits.rotation},
                "targets": [t.to_dict() for t in targets] if targets else None}
    return PlanResult(robot=robot, problem=pb, configurations=configs, n_fixed=fx.n, chosen=camp.chosen,
                      criterion=criterion, criterion_value=camp.value, predicted_rms_m=camp.predicted_rms_m,
                      random_rms_m=camp.random_rms_m, curve=camp.curve, settings=settings)
