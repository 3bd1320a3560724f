"""Planning loads (issue 25): which (configuration, load) pairs to measure so that the joint stiffnesses
become identifiable, and how accurate the loaded poses of the calibrated robot will be.

``iwr-calib plan --loads LOADS.csv`` gives the loads a user can apply
(:func:`iwr_calib.measure.wrench_list.read_wrench_list`: rows ``fx,fy,fz,mx,my,mz`` on the tool
(tip) frame, N and N m, moment about the frame's origin; an all-zero row is "no load").  Then:

* **candidates** (:func:`pair_with_loads`): ``ceil(M / L)`` sampled configurations (``M`` =
  ``--candidates``, ``L`` loads), each paired with every load of the list, so that the plan can
  choose the load of each configuration; the load rides in ``Candidates.extra["wrench"]``.  The
  **held-out** poses are further configurations, each with a load drawn uniformly from the list
  (:func:`draw_loads`); kept poses (``--fixed``) carry their file's loads (no columns: no load);
* **information**: the family's calibration problem at the nominal robot (the forward objective, as
  calibrate fits data under load) and, per candidate, the columns of the relative compliances ``s``
  that ``--stiffness`` lets be fitted (:class:`ComplianceColumns`, an
  :class:`~iwr_calib.plan.problem.ExtraColumns`): d(weighted residual)/ds at ``s = 0`` through the
  calibration's own loaded pose model (:class:`~iwr_calib.calibrate.loads.LoadedPoseModel` of the
  family's pose model and compliance model, then
  :func:`iwr_calib.calibrate.target_residuals.jacobian`), zero for an unloaded pose.  No prior on
  ``s``: calibrate fits it without one, so a stiffness the chosen loads do not reveal is not
  identifiable rather than pulled to nominal;
* **prediction**: the RMS position error of the held-out *loaded* poses (the uncertainty of the
  geometry and of ``s`` seen through the held-out loads), for the plan and for random
  (configuration, load) sets of the same size from the same candidates.

What a family provides: :meth:`~iwr_calib.family.protocol.RobotFamily.plan_compliance` (its
compliance model, which ``--stiffness`` choices it has, the parameters in words) and, on its plan
model, ``pose_model(candidates)`` (its :class:`~iwr_calib.calibrate.loads.ReadingsPoseModel` at the
nominal robot) and ``target_kinds`` (``point`` / ``frame`` per measured target, the residual layout).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from iwr_calib.errors import UserError
from iwr_calib.plan.problem import Candidates

if TYPE_CHECKING:
    from iwr_calib.calibrate.loads import ComplianceModel, ReadingsPoseModel
    from iwr_calib.calibrate.parameters import Parameter
    from iwr_calib.plan.problem import PlanProblem

#: The key of the per-pose wrench ``(n, 6)`` in :attr:`Candidates.extra`.
WRENCH = "wrench"
#: Fewest configurations a loads list may leave (``ceil(M / L)``).
MIN_CONFIGURATIONS = 10


@dataclass(frozen=True)
class PlanCompliance:
    """A family's joint compliances for the planner (:meth:`RobotFamily.plan_compliance`).

    ``model``: the :class:`~iwr_calib.calibrate.loads.ComplianceModel` (one relative compliance
    ``s`` per reading, ``1/k = (1 + s) / k_nominal``); ``free``: indices into its parameters that
    ``--stiffness`` (``choice``) lets be identified, the others held at nominal; ``names``: every
    parameter in words (the IWR: ``lambda_1..4``, ``B_h,1..6``; serial robots: the joints)."""

    model: ComplianceModel
    free: tuple[int, ...]
    names: tuple[str, ...]
    choice: str


class LoadablePlanModel(Protocol):
    """What :class:`ComplianceColumns` needs of a family's plan model besides :class:`PlanModel`."""

    noise: Any
    target_kinds: tuple[str, ...]               # per measured target: "point" or "frame"

    def pose_model(self, c: Candidates) -> ReadingsPoseModel:
        """The family's pose model of the nominal robot at the readings of ``c``."""
        ...


def axis_loads(force: float, moment: float) -> np.ndarray:
    """Seven loads ``(7, 6)`` on the tool frame (N, N m): none, ``force`` along +x, +y and -z, ``moment``
    about +x, +y, +z (a load list that separates every joint stiffness of the IWR and a UR5)."""
    L = np.zeros((7, 6))
    for j in range(3):
        L[1 + j, j] = force if j < 2 else -force
        L[4 + j, 3 + j] = moment
    return L


def wrench_of(c: Candidates) -> np.ndarray:
    """The per-pose wrench ``(n, 6)`` of ``c`` (N, N m on the tool frame; zeros when none is carried)."""
    W = c.extra.get(WRENCH)
    return np.zeros((c.n, 6)) if W is None else np.asarray(W, dtype=float)


def with_wrench(c: Candidates, wrench: np.ndarray | None) -> Candidates:
    """``c`` carrying ``wrench (n, 6)`` (None: no load)."""
    W = np.zeros((c.n, 6)) if wrench is None else np.asarray(wrench, dtype=float).reshape(c.n, 6)
    return Candidates(c.readings, c.tool, dict(c.sampling), {**c.extra, WRENCH: W})


def configurations_for(candidates: int, loads: np.ndarray) -> int:
    """Configurations to sample for ``candidates`` (configuration, load) pairs: ``ceil(M / L)``."""
    n = math.ceil(candidates / len(loads))
    if n < MIN_CONFIGURATIONS:
        raise UserError(f"--loads: {len(loads)} loads leave {n} configuration(s) of --candidates {candidates} "
                        f"(ceil(M / loads)); raise --candidates to at least {MIN_CONFIGURATIONS * len(loads)}")
    return n


def pair_with_loads(configurations: Candidates, loads: np.ndarray) -> Candidates:
    """Every configuration with every load: ``n * L`` candidates, configuration-major (pose ``i * L + j``
    is configuration ``i`` under load ``j``), with ``extra["load_index"]`` the load's row (0-based)."""
    L = len(loads)
    idx = np.repeat(np.arange(configurations.n), L)
    out = configurations.take(idx)
    out.extra[WRENCH] = np.tile(np.asarray(loads, dtype=float), (configurations.n, 1))
    out.extra["load_index"] = np.tile(np.arange(L), configurations.n)
    return out


def draw_loads(c: Candidates, loads: np.ndarray, rng: np.random.Generator) -> Candidates:
    """``c`` with a load of ``loads`` drawn uniformly per pose (the held-out poses)."""
    j = rng.integers(len(loads), size=c.n)
    out = with_wrench(c, np.asarray(loads, dtype=float)[j])
    out.extra["load_index"] = j
    return out


def _nominal_targets(T: np.ndarray, kinds):
    """Noise-free measurements of target poses ``T (n, K, 4, 4)`` of ``kinds`` (the residuals' layout)."""
    from iwr_calib.measure.targets import TargetData, default_target

    R = T[..., :3, :3].copy()
    for k, kind in enumerate(kinds):
        if kind == "point":
            R[:, k] = np.nan
    return TargetData(tuple(default_target(k + 1, kind) for k, kind in enumerate(kinds)), T[..., :3, 3].copy(), R)


class ComplianceColumns:
    """The :class:`~iwr_calib.plan.problem.ExtraColumns` of the free compliances (module docstring).

    ``pm``: the family's plan model (:class:`LoadablePlanModel`), ``compliance``: its
    :class:`PlanCompliance`.  Columns are per unit ``s`` (dimensionless), weighted as the
    calibration's residuals (residual / stated sigma)."""

    def __init__(self, pm: LoadablePlanModel, compliance: PlanCompliance):
        self.pm, self.compliance = pm, compliance
        params = tuple(compliance.model.parameters)
        self.parameters: tuple[Parameter, ...] = tuple(params[i] for i in compliance.free)
        self.prior_std = np.full(len(self.parameters), np.inf)

    def twists(self, c: Candidates) -> tuple[np.ndarray, np.ndarray]:
        """``(T (n, K, 4, 4), G (n, K, 6, e))``: the loaded nominal target poses in M and their local
        twists per unit free ``s`` (:meth:`LoadedPoseModel.target_jacobian` at the nominal robot)."""
        from iwr_calib.calibrate.loads import LoadedPoseModel

        model = LoadedPoseModel(self.pm.pose_model(c), wrench_of(c), self.compliance.model)
        T, G = model.target_jacobian(np.zeros(len(model.parameters)))
        return T, G[..., model.n_geometry + np.asarray(self.compliance.free, dtype=int)]

    def _rows(self, c: Candidates, kinds) -> np.ndarray:
        from iwr_calib.calibrate import target_residuals as TR

        e = len(self.parameters)
        k = sum(3 if kind == "point" else 6 for kind in kinds)
        if c.n == 0 or e == 0:
            return np.zeros((c.n, k, e))
        T, G = self.twists(c)
        J = TR.jacobian(T, G, _nominal_targets(T, kinds), self.pm.noise)
        return J.reshape(c.n, k, e)

    def blocks(self, c: Candidates) -> np.ndarray:
        """``(c.n, k, e)``: the weighted residuals' derivative per unit free ``s`` (the plan model's layout)."""
        return self._rows(c, self.pm.target_kinds)

    def position_blocks(self, c: Candidates) -> np.ndarray:
        """``(c.n, 3 K, e)``: the measured points' positions in M per unit ``s``, divided by the position sigma."""
        return self._rows(c, ("point",) * len(self.pm.target_kinds))


def compliance_columns(pm: Any, compliance: PlanCompliance) -> ComplianceColumns:
    """:class:`ComplianceColumns` of a plan model, refused (one line) by a family's model without loads."""
    if not (callable(getattr(pm, "pose_model", None)) and hasattr(pm, "target_kinds")):
        raise UserError("--loads: this robot family's plan model has no loaded pose model")
    return ComplianceColumns(pm, compliance)


# ----------------------------------------------------------------------------- what the plan says
@dataclass
class LoadsPlan:
    """The loads of a plan: the list (``loads (L, 6)``, N and N m), the compliance model, and what
    the chosen (configuration, load) pairs determine (:func:`stiffness_outcome`)."""

    loads: np.ndarray
    compliance: PlanCompliance
    source: str = ""
    identified: tuple[int, ...] = ()            # compliance indices the plan's poses determine
    predicted_std: dict | None = None           # name -> predicted std of s (dimensionless)

    def words(self) -> str:
        """Which stiffnesses the plan's loads determine and which not, in words (as calibrate says it)."""
        pc = self.compliance
        fitted = [pc.names[i] for i in self.identified]
        lost = [pc.names[i] for i in pc.free if i not in self.identified]
        held = [pc.names[i] for i in range(len(pc.names)) if i not in pc.free]
        out = ("the planned loads determine " + ", ".join(fitted)) if fitted else \
            "the planned loads determine no stiffness"
        if lost:
            out += f"; not determined by the planned loads (held at nominal, as calibrate would): {', '.join(lost)}"
        if held:
            out += f"; held at nominal by --stiffness {pc.choice}: {', '.join(held)}"
        return out


def stiffness_outcome(pb: PlanProblem, chosen: np.ndarray, lp: LoadsPlan, cov: np.ndarray | None) -> None:
    """Fill ``lp.identified`` and ``lp.predicted_std`` for the plan's poses (kept + ``chosen``).

    ``identified``: the free compliances that the family's identifiability analysis (as calibrate
    runs it) finds determined by the kept and chosen poses alone; ``predicted_std``: their predicted
    standard deviations (dimensionless ``s``) from the plan's covariance ``cov`` of the scaled
    parameters (:meth:`~iwr_calib.plan.engine.DesignProblem.covariance`; None: not identified)."""
    pm = pb.model
    n_model = len(pm.parameters)
    poses = pb.fixed.then(pb.candidates.take(chosen))
    J = np.concatenate([pm.blocks(poses)] + [x.blocks(poses) for x in pb.extra], axis=-1)
    std = np.concatenate([np.asarray(pm.prior_std, dtype=float)] + [np.asarray(x.prior_std, dtype=float)
                                                                    for x in pb.extra])
    ident = pm.analyse(J.reshape(-1, len(pb.all_parameters)), pb.all_parameters, std)
    cols = [n_model + sum(len(x.parameters) for x in pb.extra[:i]) for i, x in enumerate(pb.extra)
            if isinstance(x, ComplianceColumns)]
    first = cols[0] if cols else n_model
    free = lp.compliance.free
    lp.identified = tuple(i for k, i in enumerate(free) if first + k in ident.identifiable)
    lp.predicted_std = {}
    for k, i in enumerate(free):
        j = np.flatnonzero(pb.idx == first + k)
        ok = cov is not None and len(j) > 0 and i in lp.identified
        lp.predicted_std[lp.compliance.names[i]] = float(np.sqrt(cov[j[0], j[0]]) / pb.scale[j[0]]) \
            if ok and cov is not None else None


# ----------------------------------------------------------------------------- plan_poses' part
def loaded_problem_parts(family: Any, robot: Any, pm: Any, loads: np.ndarray, stiffness: str | None, extra,
                         fixed: Candidates | None, source: str = "") -> tuple[LoadsPlan, tuple, Candidates]:
    """``(LoadsPlan, extra columns, kept poses)`` of a plan under ``loads (L, 6)`` (module docstring):
    the family's compliances (``stiffness``, default ``all``), their columns before ``extra``, the kept
    poses carrying their loads (none: no load)."""
    if not callable(getattr(family, "plan_compliance", None)):
        raise UserError(f"--loads: the {family.name} family does not model loads")
    W = np.asarray(loads, dtype=float)
    if W.ndim != 2 or W.shape[1] != 6 or len(W) == 0 or not np.all(np.isfinite(W)):
        raise UserError("loads: give rows of six finite numbers fx, fy, fz, mx, my, mz (N, N m)")
    pc = family.plan_compliance(robot, stiffness or "all")
    kept = fixed if fixed is not None else Candidates.empty(len(family.reading_names(robot)))
    kept = with_wrench(kept, kept.extra.get(WRENCH))
    cols = (compliance_columns(pm, pc),) if pc.free else ()
    return LoadsPlan(loads=W, compliance=pc, source=source), cols + tuple(extra), kept


def load_rows(wrench: np.ndarray, loads: np.ndarray) -> list[int | None]:
    """Per pose the row (1-based, as in the loads file) of the load it is measured under (None: not in the list)."""
    eq = np.all(np.asarray(wrench)[:, None, :] == np.asarray(loads)[None, :, :], axis=2)
    return [int(np.argmax(e)) + 1 if e.any() else None for e in eq]


def loads_record(lp: LoadsPlan, poses: Candidates) -> dict:
    """plan.json's ``loads``: the list, ``--stiffness``, every plan pose's wrench (``fx..mz``, kept poses
    first) and its row in the list, and per compliance whether the plan determines it, with its
    predicted standard deviation (dimensionless ``s``, ``1/k = (1 + s) / k_nominal``)."""
    from iwr_calib.measure.csv_columns import WRENCH as COLUMNS

    pc = lp.compliance
    W = wrench_of(poses)
    params = tuple(pc.model.parameters)
    std = lp.predicted_std or {}
    return {"source": lp.source, "columns": list(COLUMNS), "units": "N, N m on the tool (tip) frame",
            "list": np.asarray(lp.loads, dtype=float).tolist(), "stiffness": pc.choice,
            "wrench": W.tolist(), "load_row": load_rows(W, lp.loads),
            "stiffness_words": lp.words(),
            "compliances": [{"name": pc.names[i], "parameter": params[i].name, "free": i in pc.free,
                             "identified": i in lp.identified, "predicted_std_s": std.get(pc.names[i])}
                            for i in range(len(params))]}


def loads_lines(lp: LoadsPlan, poses: Candidates, tool: str = "tool") -> list[str]:
    """The console lines of a plan under load (after the prediction line)."""
    rows = load_rows(wrench_of(poses), lp.loads)
    zero = [k + 1 for k, w in enumerate(lp.loads) if not np.any(w)]
    count = {k: rows.count(k) for k in range(1, len(lp.loads) + 1)}
    where = f" from {lp.source}" if lp.source else ""
    per = ", ".join(f"row {k}{' (no load)' if k in zero else ''} {c}" for k, c in count.items() if c)
    other = rows.count(None)
    out = [f"  loads: {len(lp.loads)}{where} ({len(zero)} without load); poses under each: {per}"
           + (f", kept poses under other loads {other}" if other else ""),
           f"  the position errors are of loaded {tool} poses (held-out poses each under a load drawn from the list)",
           f"  stiffness: {lp.words()}"]
    std = {k: v for k, v in (lp.predicted_std or {}).items() if v is not None}
    if std:
        out.append("  predicted std of the relative compliances s (1/k = (1 + s)/k_nominal): "
                   + ", ".join(f"{k} {v:.2g}" for k, v in std.items()))
    return out
