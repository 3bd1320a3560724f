"""The IWR's part of ``iwr-calib plan``: candidate configurations, its calibration problem, ``--exclude``.

* :func:`region_rules`: ``--exclude`` (``q1=0.1,q3=-0.2:0.2,q4``): a carriage reading q1..q4 may
  be held (bare: at its home reading), any reading q1..q4, l1..l6 limited to a sub-range;
* :func:`candidate_configurations` samples commandable configurations (readings within the
  joint ranges and the leg stroke, the loops close from the home pose, the hexapod away from
  singular poses: :func:`hexapod_condition` at most ``max_condition``) with
  :func:`iwr_calib.model.workspace.sample_configurations`;
* :class:`IWRPlanModel`: the identification Jacobian blocks of the error model at the nominal
  robot (:class:`~iwr_calib.calibrate.problem.ModelProblem` of an
  :class:`~iwr_calib.calibrate.objectives.Objective`, the calibration's own problem; the inverse
  objective is the IWR's), the residual covariances, the held-out positions and the
  identifiability with the IWR's drop order (:func:`iwr_calib.calibrate.errormodels.drop_preference`).

Noise model: the measured tool poses carry the stated noise (position ``sigma_p`` in M, rotation
``sigma_r`` about the tool axes), the leg readings ``leg_noise`` (0 unless stated), as in
:func:`iwr_calib.iwr.simulation.simulate`.  The fit is the weighted least squares of
:func:`iwr_calib.calibrate.identify.calibrate` (weights 1/stated noise); when its residuals are
not white (inverse objective: pose noise seen through the leg Jacobian) the covariance is the
sandwich ``A^-1 (sum F_i^T C_i F_i) A^-1`` and the design uses the whitened blocks
``C_i^-1/2 F_i`` (:mod:`iwr_calib.plan.engine`).
"""

from __future__ import annotations

import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.identifiability import analyse
from iwr_calib.calibrate.objectives import Objective
from iwr_calib.calibrate.problem import ModelProblem
from iwr_calib.errors import DataError, UserError
from iwr_calib.measure.dataset import Dataset, Noise
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.config import CARRIAGE_JOINTS as CARRIAGE
from iwr_calib.model.workspace import Configurations, WorkspaceLimits, sample_configurations
from iwr_calib.plan.problem import Candidates, PlanModel
from iwr_calib.plan.region import RegionRules

#: The default bound on the hexapod leg Jacobian's condition number of a candidate.
MAX_CONDITION = 20.0

REGION_HELP = ("comma-separated NAME=VALUE (hold a carriage reading q1..q4 at VALUE), NAME=LO:HI (limit a "
               "reading q1..q4 or l1..l6 to [LO, HI]) or NAME (hold q1..q4 at its home reading); SI units "
               "(m, rad), e.g. q1=0.1,q3=0 or q2=-0.2:0.2")


def region_rules(robot) -> RegionRules:
    """``--exclude`` of the IWR: a carriage reading may be held (bare: at its home reading), any reading limited."""
    ranges = dict(robot.ranges)
    home = dict(zip(CARRIAGE, robot.home_readings()[:4]))

    def hold(name: str) -> float | None:
        return home.get(name, 0.5 * sum(ranges[name])) if name in CARRIAGE else None

    return RegionRules(ranges=ranges, hold=hold, help_text=REGION_HELP, units="m, rad",
                       unknown=lambda item, name: f"--exclude {item!r}: unknown reading {name!r} ({REGION_HELP})")


def check_options(opts) -> None:
    """Refuse plan options the IWR cannot plan with (one line)."""
    if opts.objective not in ("auto", "inverse", "forward"):
        raise UserError(f"unknown objective {opts.objective!r} (auto, inverse or forward)")
    if opts.targets and opts.leg_noise > 0:
        raise UserError("leg-reading noise with declared targets is not supported yet")


def hexapod_condition(geometry, q: np.ndarray, T_M_T: np.ndarray) -> np.ndarray:
    """Condition numbers ``(N,)`` of the leg Jacobian d(legs)/d(twist of T), rotations scaled by the
    mean platform radius |B_i| (dimensionless; large near a singular hexapod pose)."""
    X = se3.inv(K.carriage_poses(geometry, q)) @ T_M_T
    J = K.platform_jacobian(geometry, X).copy()
    J[..., 3:] /= np.mean(np.linalg.norm(geometry.B, axis=1))
    return np.linalg.cond(J)


def candidate_configurations(robot, n: int, seed, *, region: dict | None = None,
                             limits: WorkspaceLimits = WorkspaceLimits(), max_condition: float = MAX_CONDITION,
                             margin: float = 0.002) -> Configurations:
    """``n`` commandable configurations of the nominal robot (see the module docstring)."""
    ranges = dict(robot.ranges)
    for name, lim in (region or {}).items():
        ranges[name] = lim
    rng = np.random.default_rng(seed)
    g = robot.geometry
    parts, have = [], 0
    for _ in range(50):
        c = sample_configurations(g, ranges, max(n - have, 8) + 8, rng, limits=limits, margin=margin)
        ok = hexapod_condition(g, c.q, c.T_M_T) <= max_condition
        ok &= K.tool_poses(g, c.q, c.legs, raise_on_failure=False).converged   # closes from home
        parts.append(Configurations(q=c.q[ok], legs=c.legs[ok], T_M_T=c.T_M_T[ok]))
        have += int(ok.sum())
        if have >= n:
            break
    if have < n:
        raise DataError(f"only {have} of {n} sampled configurations are away from singular hexapod poses "
                        f"(condition number <= {max_condition:g}); widen the region or raise the bound")
    return Configurations(q=np.concatenate([p.q for p in parts])[:n], legs=np.concatenate([p.legs for p in parts])[:n],
                          T_M_T=np.concatenate([p.T_M_T for p in parts])[:n])


def as_candidates(c: Configurations, sampling: dict | None = None) -> Candidates:
    """Configurations as the planner's poses (readings q1..q4, l1..l6; tool poses T_M_T)."""
    return Candidates(readings=c.readings(), tool=c.T_M_T, sampling=dict(sampling or {}))


def configurations(c: Candidates) -> Configurations:
    """The planner's poses as configurations (the readings split into carriage and legs)."""
    r = c.readings
    return Configurations(q=np.ascontiguousarray(r[:, :4]), legs=np.ascontiguousarray(r[:, 4:]), T_M_T=c.tool)


def plan_candidates(robot, n: int, rng: np.random.Generator, region: dict | None, opts) -> Candidates:
    """:func:`candidate_configurations` with the plan's options (``max_condition``, ``limits``)."""
    limits = WorkspaceLimits() if opts.limits is None else opts.limits
    bound = MAX_CONDITION if opts.max_condition is None else float(opts.max_condition)
    c = candidate_configurations(robot, n, rng, region=region, limits=limits, max_condition=bound)
    return as_candidates(c, {"max_condition": bound, "limits": {"xy_m": limits.xy, "z_m": list(limits.z),
                                                                 "rotation_rad": limits.rotation}})


def fixed_poses(robot, path: str, units: str = "si") -> Candidates:
    """The configurations of a measurement CSV (its ``q1..q4, l1..l6``) with their nominal tool poses,
    and its loads ``fx..mz`` in ``extra["wrench"]`` when it has them.

    Rows whose loops cannot be closed are an error naming the rows.
    """
    from iwr_calib.measure.load import load_dataset

    data = load_dataset(path, robot, units)
    if data.legs is None:
        raise DataError(f"{path}: header: no leg readings l1..l6")
    fk = K.tool_poses(robot.geometry, data.q, data.legs, data.T_M_T if data.has_pose else None,
                      raise_on_failure=False)
    if not np.all(fk.converged):
        rows = [int(r) for r in data.rows[~fk.converged]]
        raise DataError(f"{path}: row(s) {', '.join(map(str, rows[:10]))}: the loops cannot be closed with the "
                        "nominal robot (outside the workspace or at a singularity?)")
    out = as_candidates(Configurations(q=data.q, legs=data.legs, T_M_T=fk.T_M_T))
    if data.wrench is not None:                 # the file's loads (fx..mz; no load: zero)
        out.extra["wrench"] = np.asarray(data.wrench, dtype=float)
    return out


def _dataset(c: Configurations, targets=None) -> Dataset:
    """Noise-free measurements of configurations ``c``: their tool poses, or the declared targets."""
    if targets:
        from iwr_calib.measure.targets import observe

        return Dataset(q=c.q, legs=c.legs, targets=observe(c.T_M_T, tuple(targets)))
    return Dataset(q=c.q, legs=c.legs, T_M_T=c.T_M_T)


def _position_rows(targets) -> np.ndarray:
    """Rows of the position residuals in a pose's block: the tool's ``[0, 1, 2]`` or each target's."""
    if not targets:
        return np.arange(3)
    rows, j = [], 0
    for t in targets:
        rows += [j, j + 1, j + 2]
        j += t.dim
    return np.array(rows)


class IWRPlanModel:
    """The IWR's calibration problem at the nominal robot for the planner
    (:class:`iwr_calib.plan.problem.PlanModel`; module docstring).

    ``objective``: ``inverse`` (legs from measured full poses) or ``forward`` (measured poses, or
    positions with ``position_only``), as :func:`iwr_calib.calibrate.identify.calibrate` fits.
    ``targets``: the declared targets (forward objective; None: the tool frame T itself is
    measured): their unknown placements are identified with the robot, known ones held, ``std``
    ones a prior.
    """

    robot_kind = "IWR hybrid robot"
    tool_word = "tool"

    def __init__(self, robot, model: str = "full", objective: str = "inverse", position_only: bool = False,
                 noise: Noise = Noise(), leg_noise: float = 0.0, targets=None, rtol: float = 1e-8):
        if objective == "inverse" and (position_only or targets):
            raise UserError("position-only measurements and declared targets need the forward objective")
        self.robot, self.objective, self.noise, self.leg_noise, self.rtol = robot, objective, noise, leg_noise, rtol
        self.targets = tuple(targets) if targets else None
        self.measured_positions = position_only
        geometry = robot.geometry
        if self.targets:
            from iwr_calib.measure.targets import with_targets

            geometry = with_targets(geometry, self.targets)
        self.em = EM.make_error_model(model, geometry, robot.config)
        self.name, self.parameters = self.em.name, self.em.parameters
        self.position_only = position_only or bool(self.targets)
        self.measured = "positions" if self.position_only else "full poses"
        self.robot_label = f"'{robot.name}'"
        self.known, std = [], np.full(self.em.n, np.inf)
        for t in self.targets or ():
            for j, p in enumerate(self.em.parameters):
                if p.element == t.name:
                    if t.known:
                        self.known.append(j)
                    elif t.std is not None:
                        std[j] = t.std[1] if p.unit == "rad" else t.std[0]
        self.prior_std = std
        self.target_kinds = tuple(t.kind for t in self.targets) if self.targets else \
            ("point" if position_only else "frame",)

    def pose_model(self, c: Candidates):
        """The error model's pose model at the nominal robot (:class:`~iwr_calib.calibrate.iwr_poses.IWRPoseModel`,
        the forward objective's kinematics) at the readings of ``c``, warm-started from ``c``'s tool poses."""
        from iwr_calib.calibrate.iwr_poses import IWRPoseModel

        cf = configurations(c)
        return IWRPoseModel(self.em, cf.q, cf.legs, tool_only=not self.targets, T0=cf.T_M_T)

    def noise_record(self) -> dict:
        return self.noise.to_dict()

    def record(self, poses: Candidates) -> dict:
        c = configurations(poses)
        return {"leg_noise_m": self.leg_noise,
                "hexapod_condition": [float(x) for x in hexapod_condition(self.robot.geometry, c.q, c.T_M_T)]}

    # the blocks
    def _blocks(self, objective: str, position_only: bool, c: Configurations) -> np.ndarray:
        """Weighted identification Jacobian blocks ``(N, k, n_model)`` at the nominal robot (the
        calibration's problem: the error model's objective)."""
        obj = Objective(_dataset(c, self.targets), objective, self.noise,
                        position_only=position_only and objective == "forward" and not self.targets)
        return ModelProblem(obj, self.em).jacobian(self.em.zero()).reshape(c.n, obj.per_pose, -1)

    def blocks(self, c: Candidates) -> np.ndarray:
        return self._blocks(self.objective, self.measured_positions, configurations(c))

    def position_blocks(self, c: Candidates) -> np.ndarray:
        return self._blocks("forward", True, configurations(c))[:, _position_rows(self.targets)]

    def residual_covariance(self, c: Candidates) -> np.ndarray | None:
        """Covariance ``(N, k, k)`` of the weighted residuals of poses ``c`` (None when it is the identity)."""
        cf = configurations(c)
        noise, leg_noise = self.noise, self.leg_noise
        X = se3.inv(K.carriage_poses(self.robot.geometry, cf.q)) @ cf.T_M_T
        JX = K.platform_jacobian(self.robot.geometry, X)                  # d legs / d twist of T (local)
        if self.objective == "inverse":
            pose_var = np.r_[np.full(3, noise.position ** 2), np.full(3, noise.rotation ** 2)]
            C = np.einsum("nij,j,nkj->nik", JX, pose_var, JX) + leg_noise ** 2 * np.eye(6)
            return C / noise.leg ** 2
        if leg_noise == 0:
            return None
        D = np.linalg.inv(JX)                                               # twist of T per leg reading
        R = cf.T_M_T[:, :3, :3]
        P = np.concatenate([R @ D[:, :3] / noise.position, D[:, 3:] / noise.rotation], axis=1)
        if self.measured_positions:
            P = P[:, :3]
        return np.eye(P.shape[1]) + leg_noise ** 2 * P @ np.swapaxes(P, 1, 2)

    def analyse(self, J: np.ndarray, parameters: tuple, prior_std: np.ndarray):
        """The IWR's identifiability analysis (known targets held; its drop order; a prior does not count)."""
        return analyse(J, parameters, rtol=self.rtol, fixed=self.known, order=EM.drop_preference)


def plan_compliance(robot, stiffness: str):
    """The IWR's compliances for a plan under load (:class:`iwr_calib.plan.loads.PlanCompliance`):
    q1..q4 (``lambda_1..4``) and the legs' hose term (``B_h,1..6``, Eq. 26), ``stiffness`` of
    ``--stiffness`` (``all``, ``carriage``, ``legs``, ``none``) choosing the free ones, as calibrate."""
    from iwr_calib.calibrate.identify_forward import held_stiffness
    from iwr_calib.calibrate.iwr_poses import IWRCompliance
    from iwr_calib.model.stiffness import STIFFNESS_NAMES
    from iwr_calib.plan.loads import PlanCompliance

    held = held_stiffness(stiffness, 0)
    names = tuple(("lambda_" if i < 4 else "B_h,") + name[1:] for i, name in enumerate(STIFFNESS_NAMES))
    return PlanCompliance(model=IWRCompliance(robot.stiffness), free=tuple(i for i in range(10) if i not in held),
                          names=names, choice=stiffness)


def plan_model(robot, opts) -> PlanModel:
    """The IWR's :class:`IWRPlanModel` of a plan's options (``objective`` ``auto``: ``inverse`` for
    full poses, ``forward`` for positions, declared targets or poses under load)."""
    objective = opts.objective
    if objective == "auto":
        objective = "forward" if opts.position_only or opts.targets or opts.loaded else "inverse"
    if opts.loaded and objective != "forward":
        raise UserError("--loads: data under load are calibrated with the forward objective, not the inverse one")
    return IWRPlanModel(robot, opts.model or "full", objective, opts.position_only, opts.noise, opts.leg_noise,
                        opts.targets)


def draw_robots(scene, robot, readings: np.ndarray) -> None:
    """The frames M and S and the robot (meshes) at each of ``readings (k, 10)``, labelled ``planned i``."""
    scene.add_frames(robot.geometry)
    for i, r in enumerate(readings):
        scene.add_robot(robot, r, name="robot", label=f"planned {i + 1}")
