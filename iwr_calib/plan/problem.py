"""The planning problem of any robot: candidate readings, per-pose information, held-out predictions.

A robot family gives the planner two things (:mod:`iwr_calib.family.protocol`, block ``plan``):

* :class:`Candidates`: readings a user can command (``(n, n_readings)``, SI, the family's reading
  columns) with the nominal tool (tip) pose in M of each, sampled by
  :meth:`~iwr_calib.family.protocol.RobotFamily.plan_candidates` (the IWR: its workspace with the
  hexapod's condition filter; serial robots: their joint ranges) or read from ``--fixed``;
* a :class:`PlanModel` (:meth:`~iwr_calib.family.protocol.RobotFamily.plan_model`): its calibration
  problem at the nominal robot, as the calibration would fit it.  Per pose the weighted
  identification Jacobian block (residuals / stated noise per unit parameter: the family's
  :class:`~iwr_calib.calibrate.problem.Problem`, e.g. the shared
  :class:`~iwr_calib.calibrate.target_objective.TargetProblem` of measured targets), the residual
  covariance where the residuals are not white, the Jacobian of the measured points' positions
  (the held-out error), the prior and the identifiability analysis with the family's drop order.

:func:`build_problem` turns them into a :class:`PlanProblem` (an
:class:`~iwr_calib.plan.engine.DesignProblem`): the blocks of candidates and kept poses on the
parameters the candidates and kept poses identify together, column-scaled, the held-out position
Jacobians ``G`` (m per scaled parameter) and the prior.  Parameters a family's model does not have
(e.g. joint stiffnesses seen through the loads a candidate is measured under, :mod:`iwr_calib.plan.loads`)
can be added per candidate as :class:`ExtraColumns`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from iwr_calib.plan.engine import DesignProblem, scaled_blocks

if TYPE_CHECKING:
    from iwr_calib.calibrate.identifiability import Identifiability
    from iwr_calib.calibrate.parameters import Parameter


@dataclass
class Candidates:
    """Poses of a plan: ``readings (n, n_readings)`` (SI, the family's reading columns), the nominal
    tool (tip) poses ``tool (n, 4, 4)`` in M, further per-pose values ``extra`` (``{name: (n, ...)}``,
    e.g. the load a pose would be measured under) and how they were sampled (``sampling``, for the
    plan's settings)."""

    readings: np.ndarray
    tool: np.ndarray
    sampling: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.readings)

    def take(self, idx) -> Candidates:
        """The poses ``idx`` (in that order)."""
        idx = np.asarray(idx, dtype=int)
        return Candidates(self.readings[idx], self.tool[idx], dict(self.sampling),
                          {k: v[idx] for k, v in self.extra.items()})

    def then(self, other: Candidates) -> Candidates:
        """These poses followed by ``other``'s (per-pose values both have)."""
        extra = {k: np.concatenate([v, other.extra[k]]) for k, v in self.extra.items() if k in other.extra}
        return Candidates(np.concatenate([self.readings, other.readings]), np.concatenate([self.tool, other.tool]),
                          dict(self.sampling or other.sampling), extra)

    @classmethod
    def empty(cls, n_readings: int) -> Candidates:
        return cls(np.zeros((0, n_readings)), np.zeros((0, 4, 4)))


class PlanModel(Protocol):
    """A family's calibration problem at the nominal robot, as the planner uses it (module docstring).

    Blocks are per pose ``(n, k, p)`` over :attr:`parameters` (``p`` of them), weighted as the
    calibration's residuals (residual / stated sigma, per unit parameter: m, rad).
    """

    name: str                                   # the error model (plan.json "model")
    objective: str                              # "inverse" or "forward"
    position_only: bool
    noise: Any                                  # the stated noise (measure.dataset.Noise)
    measured: str                               # what is measured, in words ("full poses", "positions")
    robot_label: str                            # the robot in the console summary ("'iwr'", "serial robot ...")
    robot_kind: str                             # the robot in the report ("IWR hybrid robot", "serial, tip X")
    tool_word: str                              # what the plan's poses are of ("tool", "tip")
    parameters: tuple[Parameter, ...]
    prior_std: np.ndarray                       # (p,) Gaussian prior std (m, rad; inf: none)

    def blocks(self, c: Candidates) -> np.ndarray:
        """Weighted identification Jacobian blocks ``(c.n, k, p)`` of noise-free measurements at ``c``."""
        ...

    def position_blocks(self, c: Candidates) -> np.ndarray:
        """Weighted Jacobian ``(c.n, 3 K, p)`` of the measured points' positions in M (x, y, z per
        target or the tool, divided by ``noise.position``): the held-out error's."""
        ...

    def residual_covariance(self, c: Candidates) -> np.ndarray | None:
        """Covariance ``(c.n, k, k)`` of the weighted residuals (None: the identity, white residuals)."""
        ...

    def analyse(self, J: np.ndarray, parameters: tuple[Parameter, ...], prior_std: np.ndarray) -> Identifiability:
        """Identifiability of stacked blocks ``J (rows, len(parameters))`` (the first ``p`` columns
        the model's, then any extra ones) with the family's drop order and held parameters."""
        ...

    def noise_record(self) -> dict:
        """The ``noise`` object of plan.json (SI)."""
        ...

    def record(self, poses: Candidates) -> dict:
        """The family's own keys of plan.json for the plan's poses (e.g. the IWR's hexapod condition)."""
        ...


class ExtraColumns(Protocol):
    """Per-candidate Jacobian columns of parameters beyond a family's model (e.g. the joint compliances,
    whose columns depend on the load a candidate is measured under: :class:`iwr_calib.plan.loads.ComplianceColumns`)."""

    parameters: tuple[Parameter, ...]
    prior_std: np.ndarray                       # (e,) m, rad, N/m...; inf: none

    def blocks(self, c: Candidates) -> np.ndarray:
        """``(c.n, k, e)``, weighted and laid out as :meth:`PlanModel.blocks`."""
        ...

    def position_blocks(self, c: Candidates) -> np.ndarray:
        """``(c.n, 3 K, e)``, as :meth:`PlanModel.position_blocks`."""
        ...


@dataclass
class PlanProblem(DesignProblem):
    """A robot's planning problem (see :func:`build_problem`); ``idx`` indexes :attr:`all_parameters`."""

    model: PlanModel
    all_parameters: tuple                       # the model's parameters, then the extra ones
    candidates: Candidates
    fixed: Candidates
    heldout: Candidates
    extra: tuple = ()                           # the ExtraColumns of the parameters after the model's

    @property
    def objective(self) -> str:
        return self.model.objective

    @property
    def position_only(self) -> bool:
        return self.model.position_only

    @property
    def noise(self):
        return self.model.noise

    @property
    def parameters(self) -> tuple:
        """The identifiable parameters (:class:`~iwr_calib.calibrate.parameters.Parameter`), in order."""
        return tuple(self.all_parameters[i] for i in self.idx)


def _with_extra(F: np.ndarray, extra: Sequence[ExtraColumns], c: Candidates, kind: str) -> np.ndarray:
    parts = [F] + [getattr(x, kind)(c) for x in extra]
    return F if len(parts) == 1 else np.concatenate(parts, axis=-1)


def build_problem(model: PlanModel, candidates: Candidates, heldout: Candidates, *, fixed: Candidates | None = None,
                  extra: Sequence[ExtraColumns] = ()) -> PlanProblem:
    """Blocks and identifiable set of ``model`` on ``candidates``, ``fixed`` (kept) and ``heldout`` poses.

    The identifiable set is that of all candidates and kept poses together (``model.analyse``);
    ``extra``: further parameters with per-candidate columns (:class:`ExtraColumns`).
    """
    fixed = fixed if fixed is not None else Candidates.empty(candidates.readings.shape[1])
    parameters = tuple(model.parameters) + tuple(p for x in extra for p in x.parameters)
    std = np.concatenate([np.asarray(model.prior_std, dtype=float)] + [np.asarray(x.prior_std, dtype=float)
                                                                       for x in extra])
    Fc = _with_extra(model.blocks(candidates), extra, candidates, "blocks")
    Ff = _with_extra(model.blocks(fixed), extra, fixed, "blocks") if fixed.n else np.zeros((0,) + Fc.shape[1:])
    ident = model.analyse(np.concatenate([Fc, Ff]).reshape(-1, len(parameters)), parameters, std)
    idx = np.array(ident.identifiable, dtype=int)
    scale = scaled_blocks(Fc[:, :, idx], candidates.n)
    prior = np.diag(1.0 / (std[idx] * scale) ** 2)            # scaled parameters; 0 where no prior
    Gh = _with_extra(model.position_blocks(heldout), extra, heldout, "position_blocks")
    G = Gh[:, :, idx] * model.noise.position / scale
    Cc = model.residual_covariance(candidates)
    Cf = model.residual_covariance(fixed) if fixed.n else None
    if Cc is not None and Cf is None:
        Cf = np.zeros((0,) + Cc.shape[1:])
    return PlanProblem(identifiability=ident, idx=idx, scale=scale, F=Fc[:, :, idx] / scale, C=Cc,
                       Ff=Ff[:, :, idx] / scale, Cf=Cf, G=G, prior=prior, model=model, all_parameters=parameters,
                       candidates=candidates, fixed=fixed, heldout=heldout, extra=tuple(extra))
