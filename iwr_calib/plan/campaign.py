"""Plan a measurement campaign of any robot: which N configurations to measure, and how accurate it will be.

:func:`plan_poses` asks the robot's family for candidate readings a user can command
(:meth:`~iwr_calib.family.protocol.RobotFamily.plan_candidates`) and for its calibration problem at
the nominal robot (:meth:`~iwr_calib.family.protocol.RobotFamily.plan_model`), builds the per-pose
information (:func:`iwr_calib.plan.problem.build_problem`), chooses N by greedy start and exchange
(:mod:`iwr_calib.plan.design`), and predicts the RMS position error of held-out poses after a
calibration on them, for the plan and for random sets of the same size drawn from the same
candidates, and along a curve of plan sizes (:func:`iwr_calib.plan.engine.run_campaign`).
:func:`iwr_calib.jobs.plan.plan_file` is the ``iwr-calib plan`` job.  Seeded: the same arguments
give the same plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from iwr_calib.errors import UserError
from iwr_calib.measure.dataset import LASER_TRACKER, Noise
from iwr_calib.plan.engine import PLAN_CRITERIA, PlanOutcome, finite, run_campaign, summary_lines
from iwr_calib.plan import loads as PL
from iwr_calib.plan.loads import LoadsPlan, loads_lines, loads_record, wrench_of
from iwr_calib.plan.problem import Candidates, PlanProblem, build_problem

__all__ = ["PLAN_CRITERIA", "PlanOptions", "PlanResult", "plan_poses"]


@dataclass
class PlanOptions:
    """What a plan measures and how its candidates are sampled (the options a family may refuse).

    ``model``: the error model (None: the family's default); ``objective``: ``auto`` or the
    family's (the IWR: ``inverse``, ``forward``); ``noise``: of the measured poses (m, rad) and
    ``leg_noise`` (m) of the IWR's leg readings; ``targets``: the declared targets
    (:class:`~iwr_calib.measure.targets.Target`; None: the tool / tip frame is measured);
    ``max_condition`` and ``limits``: the IWR's hexapod condition bound and platform excursions
    (None: the family's default); ``loaded``: the poses are measured under loads (``--loads``: the
    calibration under load fits the forward objective).
    """

    model: str | None = None
    objective: str = "auto"
    position_only: bool = False
    noise: Noise = LASER_TRACKER
    leg_noise: float = 0.0
    targets: tuple | None = None
    max_condition: float | None = None
    limits: Any = None
    loaded: bool = False


@dataclass(kw_only=True)
class PlanResult(PlanOutcome):
    """A planned campaign (SI units; accuracies are RMS tool / target position errors in m)."""

    family: Any                          # the robot family (names the readings, draws the robot)
    robot: Any                           # the family's robot
    problem: PlanProblem
    configurations: Candidates           # kept (fixed) poses first, then the planned ones
    reading_names: tuple[str, ...]
    loads: LoadsPlan | None = None       # plans under load (--loads): the list and what it determines

    @property
    def n(self) -> int:
        return self.configurations.n

    def readings(self) -> np.ndarray:
        """``(N, n_readings)``: the readings of every pose of the plan (SI, :attr:`reading_names`)."""
        return self.configurations.readings

    def wrenches(self) -> np.ndarray | None:
        """``(N, 6)``: the load of every pose of the plan (``fx..mz``, N and N m on the tool frame), None
        for a plan without loads."""
        return None if self.loads is None else wrench_of(self.configurations)

    @property
    def robot_kind(self) -> str:
        """The robot in words (the report's summary)."""
        return self.problem.model.robot_kind

    @property
    def tool_word(self) -> str:
        """What the plan's poses are of: ``tool`` (the IWR's T) or ``tip``."""
        return self.problem.model.tool_word

    def draw_robots(self, scene, count: int = 1) -> None:
        """Draw the robot at the first ``count`` planned configurations into a meshcat scene (the family's way)."""
        self.family.draw_plan_robots(scene, self.robot, self.readings()[:count])

    def to_dict(self) -> dict:
        """The ``plan.json`` object."""
        pb = self.problem
        pm = pb.model
        return {"format": "iwr-calib/plan", "version": 1, "family": self.family.name, "robot": self.robot.name,
                "model": pm.name, "objective": pm.objective, "position_only": pm.position_only,
                "noise": pm.noise_record(), "criterion": self.criterion,
                "criterion_value": finite(self.criterion_value), "n_poses": int(self.n), "n_fixed": self.n_fixed,
                "n_identifiable": int(len(pb.idx)), "identifiable": [p.name for p in pb.parameters],
                "unidentifiable": pb.identifiability.descriptions(),
                "predicted_rms_m": finite(self.predicted_rms_m),
                "random_rms_m": {"median": finite(self.random_median_m),
                                 "values": [finite(v) for v in self.random_rms_m]},
                "ratio_plan_to_random": finite(self.predicted_rms_m / self.random_median_m),
                "readings": list(self.reading_names), **pm.record(self.configurations),
                **({} if self.loads is None else {"loads": loads_record(self.loads, self.configurations)}),
                "curve": self.curve, "settings": self.settings}

    def lines(self) -> list[str]:
        """The console summary (micrometres for accuracies)."""
        pb = self.problem
        pm = pb.model
        kept = f" + {self.n_fixed} kept = {self.n}" if self.n_fixed else ""
        head = (f"planned {len(self.chosen)} new poses{kept} for {pm.robot_label}, model {pm.name} "
                f"({len(pb.idx)} identifiable parameters, {pm.objective} objective, {pm.measured}), "
                f"criterion {self.criterion}")
        out = summary_lines(head, self)
        if self.loads is not None:
            out[2:2] = loads_lines(self.loads, self.configurations, self.tool_word)
        return out


def plan_poses(family, robot, n: int, *, criterion: str = "d", model: str | None = None, objective: str = "auto",
               position_only: bool = False, noise: Noise = LASER_TRACKER, leg_noise: float = 0.0,
               candidates: int = 2000, heldout: int = 300, seed: int = 0, fixed: Candidates | None = None,
               region: dict | None = None, targets=None, max_condition: float | None = None, limits=None,
               n_random: int = 20, curve_points: int = 8, extra=(), loads: np.ndarray | None = None,
               stiffness: str | None = None, loads_source: str = "", progress=None) -> PlanResult:
    """Choose ``n`` new configurations of ``robot`` (a robot of ``family``) to measure (module docstring).

    ``criterion``: ``d``, ``a``, ``e``, ``o1`` (of the column-scaled identification Jacobian of the
    identifiable parameters) or ``i`` (the predicted held-out error itself).  ``model``: the error
    model (None: the family's default).  ``objective``: ``auto`` (the IWR: ``inverse`` for full
    poses, ``forward`` for positions or targets; serial robots: ``forward``), as calibrate fits.
    ``fixed``: poses kept in the plan (:meth:`~iwr_calib.family.protocol.RobotFamily.plan_fixed`).
    ``region``: reading ranges ``{name: (lo, hi)}`` (:func:`iwr_calib.plan.region.parse_region`).
    ``targets``: the declared targets (:class:`iwr_calib.measure.targets.Target`; None: the tool
    or tip frame is measured): unknown placements are identified with the robot, known ones held,
    ``std`` ones a prior; the held-out error is then that of the targets' positions.
    ``max_condition``, ``limits``: the IWR's bound on the hexapod's condition number (default 20)
    and platform excursions sampled (:class:`iwr_calib.model.workspace.WorkspaceLimits`).  The
    held-out poses are ``heldout`` further samples of the same region.  ``curve_points`` (0: the
    plan's size only) sizes from the fewest poses that identify the parameters to twice ``n``;
    ``n_random`` random sets per size.  ``extra``: :class:`~iwr_calib.plan.problem.ExtraColumns`.
    ``loads (L, 6)``: the loads the user can apply (``fx..mz``, N and N m on the tool frame; a zero
    row: no load; ``loads_source`` names their file): the candidates are then (configuration, load)
    pairs, the compliances ``--stiffness`` (``stiffness``, default ``all``) lets be fitted are planned
    with the geometry and the held-out poses are loaded (:mod:`iwr_calib.plan.loads`).  Without
    ``loads`` the plan is the same, bit for bit, as before loads existed.
    """
    if criterion not in PLAN_CRITERIA:
        raise UserError(f"unknown criterion {criterion!r}; choose one of {', '.join(PLAN_CRITERIA)}")
    targets = tuple(targets) if targets else None
    if targets and position_only:
        raise UserError("--position-only with --targets: the targets' kinds (point, frame) say what is measured")
    if stiffness is not None and loads is None:
        raise UserError("--stiffness: only with --loads (it chooses the stiffnesses the planned loads identify)")
    opts = PlanOptions(model=model, objective=objective, position_only=position_only, noise=noise,
                       leg_noise=leg_noise, targets=targets, max_condition=max_condition, limits=limits,
                       loaded=loads is not None)
    family.check_plan_options(opts)
    pm = family.plan_model(robot, opts)
    tick = progress or (lambda *_: None)
    if loads is None:
        s_cand, s_held, s_rand = np.random.SeedSequence(seed).spawn(3)
        cand = family.plan_candidates(robot, candidates, np.random.default_rng(s_cand), region, opts)
        held = family.plan_candidates(robot, heldout, np.random.default_rng(s_held), region, opts)
        lp = None
    else:
        s_cand, s_held, s_rand, s_load = np.random.SeedSequence(seed).spawn(4)
        lp, extra, fixed = PL.loaded_problem_parts(family, robot, pm, loads, stiffness, extra, fixed, loads_source)
        conf = family.plan_candidates(robot, PL.configurations_for(candidates, lp.loads),
                                      np.random.default_rng(s_cand), region, opts)
        cand = PL.pair_with_loads(conf, lp.loads)
        held = PL.draw_loads(family.plan_candidates(robot, heldout, np.random.default_rng(s_held), region, opts),
                             lp.loads, np.random.default_rng(s_load))
    tick("candidates")
    pb = build_problem(pm, cand, held, fixed=fixed, extra=extra)
    tick("jacobians")
    camp = run_campaign(pb, n, criterion, np.random.default_rng(s_rand), model=pm.name, n_random=n_random,
                        curve_points=curve_points, progress=progress)
    poses = pb.fixed.then(cand.take(camp.chosen))
    settings = {"seed": seed, "candidates": candidates, "heldout": heldout, "n_random": n_random,
                "region": {k: list(v) for k, v in (region or {}).items()}, **cand.sampling,
                "targets": [t.to_dict() for t in targets] if targets else None}
    if lp is not None:
        PL.stiffness_outcome(pb, camp.chosen, lp, pb.covariance(camp.chosen))
        settings["configurations"] = int(cand.n // len(lp.loads))
    return PlanResult(family=family, robot=robot, problem=pb, configurations=poses, reading_names=tuple(
        family.reading_names(robot)), n_fixed=pb.n_fixed, chosen=camp.chosen, criterion=criterion,
        criterion_value=camp.value, predicted_rms_m=camp.predicted_rms_m, random_rms_m=camp.random_rms_m,
        curve=camp.curve, settings=settings, loads=lp)
