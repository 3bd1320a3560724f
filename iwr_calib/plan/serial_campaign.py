"""Plan a measurement campaign of a serial robot: which N joint configurations to measure.

:func:`plan_serial_poses` is the serial family's :func:`iwr_calib.plan.campaign.plan_poses`:
candidate readings uniform in the joint ranges (:mod:`iwr_calib.plan.serial_problem`), the
engine's greedy + exchange design, predictions for the plan, random sets of the same size and
the accuracy-vs-N curve (:func:`iwr_calib.plan.engine.run_campaign`).  Seeded: the same
arguments give the same plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise
from iwr_calib.errors import UserError
from iwr_calib.plan.engine import PLAN_CRITERIA, PlanOutcome, finite, run_campaign, summary_lines
from iwr_calib.plan.serial_problem import SerialProblem, build_serial_problem, serial_candidates, serial_ranges
from iwr_calib.serial.robot import SerialRobot

__all__ = ["SerialPlanResult", "plan_serial_poses"]


@dataclass(kw_only=True)
class SerialPlanResult(PlanOutcome):
    """A planned campaign of a serial robot (SI: rad, m; accuracies are RMS target-position errors in m)."""

    family = "serial"                    # the robot family (class attribute; IWR plans: "hybrid")
    robot: SerialRobot
    problem: SerialProblem
    q: np.ndarray                        # (N, n_joints): kept (fixed) poses first, then the planned ones

    @property
    def n(self) -> int:
        return len(self.q)

    def readings(self) -> np.ndarray:
        """``(N, n_joints)``: the joint readings of every pose of the plan (rad, m)."""
        return self.q

    def tip_poses(self, q: np.ndarray | None = None) -> np.ndarray:
        """Nominal tip poses ``(N, 4, 4)`` in M (the robot's base at M) of the plan (or of ``q``)."""
        return self.robot.target_poses(self.q if q is None else q, tip=True)[:, -1]

    def to_dict(self) -> dict:
        """The ``plan.json`` object (the IWR plan's keys, ``family: serial`` and the robot's joints)."""
        pb, rob = self.problem, self.robot
        ranges = serial_ranges(rob)
        return {"format": "iwr-calib/plan", "version": 1, "family": "serial", "robot": rob.name,
                "urdf": {"source": rob.source}, "tip": rob.tool_frame, "joints": list(rob.joint_names),
                "joint_kinds": list(rob.kinds), "joint_ranges": {k: list(v) for k, v in ranges.items()},
                "model": pb.model, "objective": pb.objective, "position_only": pb.position_only,
                "target_kinds": list(pb.kinds),
                "noise": {"position_m": pb.noise.position, "rotation_rad": pb.noise.rotation}, "criterion": self.criterion,
                "criterion_value": finite(self.criterion_value), "n_poses": self.n, "n_fixed": self.n_fixed,
                "n_identifiable": int(len(pb.idx)), "identifiable": [p.name for p in pb.parameters],
                "unidentifiable": pb.identifiability.descriptions(),
                "predicted_rms_m": finite(self.predicted_rms_m),
                "random_rms_m": {"median": finite(self.random_median_m),
                                 "values": [finite(v) for v in self.random_rms_m]},
                "ratio_plan_to_random": finite(self.predicted_rms_m / self.random_median_m),
                "curve": self.curve, "settings": self.settings}

    def lines(self) -> list[str]:
        """The console summary (micrometres for accuracies)."""
        pb = self.problem
        kept = f" + {self.n_fixed} kept = {self.n}" if self.n_fixed else ""
        what = "positions" if pb.position_only else "full poses" if all(k == "frame" for k in pb.kinds) else \
            "positions and poses"
        head = (f"planned {len(self.chosen)} new poses{kept} for serial robot '{self.robot.name}' (tip "
                f"{self.robot.tool_frame}), model {pb.model} ({len(pb.idx)} identifiable parameters, forward "
                f"objective, {what}), criterion {self.criterion}")
        return summary_lines(head, self)


def plan_serial_poses(robot: SerialRobot, n: int, *, criterion: str = "d", model: str = "full",
                      kinds=None, position_only: bool = False, noise: Noise = LASER_TRACKER, candidates: int = 2000,
                      heldout: int = 300, seed: int = 0, fixed: np.ndarray | None = None, region: dict | None = None,
                      held=None, prior_std: np.ndarray | None = None, n_random: int = 20, curve_points: int = 8,
                      progress=None) -> SerialPlanResult:
    """Choose ``n`` new joint configurations of ``robot`` to measure.

    ``criterion``: ``d``, ``a``, ``e``, ``o1`` or ``i`` (:data:`iwr_calib.plan.engine.PLAN_CRITERIA`).
    ``model``: ``full`` or ``offsets``.  What is measured: ``kinds`` (one ``point`` or ``frame``
    per target of ``robot``, e.g. from a targets YAML), else the tip frame's full pose, or its
    position with ``position_only``.  ``noise``: of the measured targets (m, rad).  ``fixed``:
    readings ``(K, n_joints)`` kept in the plan.  ``region``: joint ranges ``{name: (lo, hi)}``
    (:func:`iwr_calib.plan.serial_problem.parse_serial_region`).  ``held``/``prior_std``: known
    target parameters and target priors (:func:`~iwr_calib.plan.serial_problem.build_serial_problem`).
    The held-out poses are ``heldout`` further samples of the same region.
    """
    if criterion not in PLAN_CRITERIA:
        raise UserError(f"unknown criterion {criterion!r}; choose one of {', '.join(PLAN_CRITERIA)}")
    if kinds is None:
        kinds = ("point" if position_only else "frame",) * robot.n_targets
    elif position_only:
        raise UserError("--position-only with --targets: the targets' kinds (point, frame) say what is measured")
    s_cand, s_held, s_rand = np.random.SeedSequence(seed).spawn(3)
    tick = progress or (lambda *_: None)
    cand = serial_candidates(robot, candidates, np.random.default_rng(s_cand), region)
    held_out = serial_candidates(robot, heldout, np.random.default_rng(s_held), region)
    tick("candidates")
    pb = build_serial_problem(robot, cand, held_out, fixed=fixed, model=model, kinds=kinds, noise=noise, held=held,
                              prior_std=prior_std)
    tick("jacobians")
    camp = run_campaign(pb, n, criterion, np.random.default_rng(s_rand), model=model, n_random=n_random,
                        curve_points=curve_points, progress=progress)
    q = np.concatenate([pb.fixed, cand[camp.chosen]])
    settings = {"seed": seed, "candidates": candidates, "heldout": heldout, "n_random": n_random,
                "region": {k: list(v) for k, v in (region or {}).items()}}
    return SerialPlanResult(robot=robot, problem=pb, q=q, n_fixed=pb.n_fixed, chosen=camp.chosen, criterion=criterion,
                            criterion_value=camp.value, predicted_rms_m=camp.predicted_rms_m,
                            random_rms_m=camp.random_rms_m, curve=camp.curve, settings=settings)
