"""A serial robot's part of ``iwr-calib plan``: candidate joint readings, its calibration problem, ``--exclude``.

* :func:`serial_ranges` / :func:`region_rules`: the joint ranges sampled, and ``--exclude``
  (``shoulder_pan_joint=0``, ``elbow_joint=-1:1``, a bare name holds the joint at 0);
* :func:`serial_candidates`: readings uniform in the ranges.  Ranges: the URDF limits; a revolute
  joint without limits or with limits wider than one turn, and every continuous joint, is
  sampled in [-pi, pi] (:meth:`iwr_calib.serial.robot.SerialRobot.limits`); prismatic joints
  need finite limits.  Self-collisions and the floor are not modelled;
* :class:`SerialPlanModel`: the analytic identification Jacobian of the calibration's problem
  (:class:`iwr_calib.serial.objective.SerialObjective`, the shared
  :class:`~iwr_calib.calibrate.target_objective.TargetProblem` of measured targets, forward
  objective, weighted by the stated noise, as :func:`iwr_calib.serial.calibration.calibrate_serial`
  fits) at the nominal robot, one block per pose: 6 rows per frame target (the tip frame itself by
  default), 3 per point target; restricted to the parameters of the error model (``full`` or
  ``offsets``) less the known targets' (:func:`iwr_calib.serial.calibration.model_parameters`).
  Identifiability (:func:`iwr_calib.serial.objective.analyse_serial`, the model's order): a
  parameter with a prior counts as determined, as in the calibration.  The base placement (where
  the tracker stands) is among the parameters, as the calibration fits it.  The held-out error is
  that of the targets' positions in M.

The noise is on the measured targets only (joint readings exact), so the residuals are white.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from iwr_calib.errors import ConfigError, UserError
from iwr_calib.measure.dataset import LASER_TRACKER, Noise
from iwr_calib.plan.problem import Candidates, PlanModel
from iwr_calib.plan.region import RegionRules
from iwr_calib.serial.robot import SerialRobot

REGION_HELP = ("comma-separated NAME=VALUE (hold joint NAME at VALUE), NAME=LO:HI (limit it to [LO, HI]) "
               "or NAME (hold it at 0); NAME a moving joint as in the URDF, SI units (rad, m), e.g. "
               "shoulder_pan_joint=0,elbow_joint=-1.5:1.5")


def check_options(opts) -> None:
    """Refuse plan options serial robots do not have (one line; the model: the family's ``check_model``)."""
    if opts.max_condition is not None:
        raise ConfigError("--max-condition: only for the IWR (it bounds the hexapod's condition number)")
    if opts.limits is not None:
        raise ConfigError("limits: only for the IWR (the platform's excursions); --exclude limits a serial robot's "
                          "joints")
    if opts.leg_noise > 0:
        raise ConfigError("--noise: serial robots take SIGMA[,SIGMA_ROT] (m, rad); there are no leg readings")
    if opts.objective not in ("auto", "forward"):
        raise ConfigError(f"--objective {opts.objective}: serial robots have the forward objective only")


def serial_ranges(robot: SerialRobot) -> dict[str, tuple[float, float]]:
    """``{joint name: (lo, hi)}`` sampled for planning (rad or m; see the module docstring)."""
    lo, hi = robot.limits()
    return {nm: (float(a), float(b)) for nm, a, b in zip(robot.joint_names, lo, hi)}


def region_rules(robot: SerialRobot) -> RegionRules:
    """``--exclude`` of a serial robot: any moving joint held (bare: at 0) or limited, inside :func:`serial_ranges`."""
    return RegionRules(ranges=serial_ranges(robot), hold=lambda name: 0.0, help_text=REGION_HELP, units="rad, m",
                       unknown=lambda item, name: f"--exclude {item!r}: {name!r} is not a moving joint of "
                                                  f"{robot.name!r} ({', '.join(robot.joint_names)}); {REGION_HELP}")


def serial_candidates(robot: SerialRobot, n: int, rng: np.random.Generator, region: dict | None = None) -> np.ndarray:
    """``n`` joint readings ``(n, n_joints)`` uniform in :func:`serial_ranges` limited by ``region``."""
    ranges = dict(serial_ranges(robot), **(region or {}))
    lo = np.array([ranges[nm][0] for nm in robot.joint_names])
    hi = np.array([ranges[nm][1] for nm in robot.joint_names])
    return lo + (hi - lo) * rng.random((n, robot.n_joints))


def as_candidates(robot: SerialRobot, q: np.ndarray) -> Candidates:
    """Joint readings with their nominal tip poses in M (the nominal base at M)."""
    from iwr_calib.serial.prediction import predict

    return Candidates(readings=q, tool=predict(robot, None, q).tool)


def plan_candidates(robot: SerialRobot, n: int, rng: np.random.Generator, region: dict | None, opts) -> Candidates:
    """:func:`serial_candidates` as the planner's poses."""
    return as_candidates(robot, serial_candidates(robot, n, rng, region))


def fixed_poses(robot: SerialRobot, path: str, units: str = "si") -> Candidates:
    """The joint readings of a serial CSV (``--fixed``; its target columns are not needed), and its
    loads ``fx..mz`` in ``extra["wrench"]`` when it has them."""
    from iwr_calib.serial.csvdata import read_serial_csv

    data = read_serial_csv(path, robot, units, need_targets=False)
    out = as_candidates(robot, data.q)
    if data.wrench is not None:
        out.extra["wrench"] = np.asarray(data.wrench, dtype=float)
    return out


def nominal_measurements(robot: SerialRobot, q: np.ndarray, kinds) -> tuple[np.ndarray, np.ndarray | None]:
    """Noise-free target positions ``(N, K, 3)`` and rotations ``(N, K, 3, 3)`` (NaN for point
    targets; None when every target is a point) of the nominal robot at readings ``q``."""
    T = robot.target_poses(q)
    p = T[..., :3, 3].copy()
    if all(k == "point" for k in kinds):
        return p, None
    R = T[..., :3, :3].copy()
    for k, kind in enumerate(kinds):
        if kind == "point":
            R[:, k] = np.nan
    return p, R


def serial_blocks(robot: SerialRobot, q: np.ndarray, kinds, noise: Noise) -> np.ndarray:
    """Weighted identification Jacobian blocks ``(N, k, n_parameters)`` at the nominal robot."""
    from iwr_calib.serial.objective import SerialObjective

    if len(q) == 0:
        k = sum(3 if kind == "point" else 6 for kind in kinds)
        return np.zeros((0, k, robot.n_parameters))
    p, R = nominal_measurements(robot, q, kinds)
    obj = SerialObjective(robot, q, noise=noise, p_targets=p, R_targets=R)
    return obj.jacobian(robot.zero()).reshape(len(q), -1, robot.n_parameters)


class SerialPlanModel:
    """A serial robot's calibration problem at the nominal robot for the planner
    (:class:`iwr_calib.plan.problem.PlanModel`; module docstring).

    ``robot`` carries the measured targets (placements in the tip frame); ``kinds``: per target
    ``point`` (position measured) or ``frame`` (full pose); ``held``: parameter indices held at
    nominal (known targets); ``prior_std`` ``(n_parameters,)``: Gaussian prior std (m, rad;
    inf = none) of the targets' placements.
    """

    objective = "forward"
    tool_word = "tip"

    def __init__(self, robot: SerialRobot, model: str = "full", kinds=("frame",), noise: Noise = LASER_TRACKER,
                 held: np.ndarray | None = None, prior_std: np.ndarray | None = None, rtol: float = 1e-8):
        from iwr_calib.serial.calibration import model_parameters

        kinds = tuple(kinds)
        if len(kinds) != robot.n_targets:
            raise UserError(f"{len(kinds)} target kind(s) for the {robot.n_targets} target(s) of {robot.name!r}")
        self.robot, self.name, self.kinds, self.noise, self.rtol = robot, model, kinds, noise, rtol
        active = model_parameters(robot, model)
        if held is not None and len(held):
            active = np.setdiff1d(active, np.asarray(held, dtype=int))
        self.active = active
        self.parameters = tuple(robot.parameters[i] for i in active)
        self.prior_std = np.full(len(active), np.inf) if prior_std is None else \
            np.asarray(prior_std, dtype=float)[active]
        self.position_only = all(k == "point" for k in kinds)
        self.measured = "positions" if self.position_only else "full poses" if all(k == "frame" for k in kinds) \
            else "positions and poses"
        self.robot_label = f"serial robot '{robot.name}' (tip {robot.tool_frame})"
        self.robot_kind = f"serial, tip {robot.tool_frame}"
        self.target_kinds = kinds

    def pose_model(self, c: Candidates):
        """The nominal robot's pose model (:class:`~iwr_calib.serial.objective.SerialPoseModel`, base at M)
        at the readings of ``c``."""
        from iwr_calib.serial.objective import SerialPoseModel

        return SerialPoseModel(self.robot, c.readings)

    def noise_record(self) -> dict:
        return {"position_m": self.noise.position, "rotation_rad": self.noise.rotation}

    def record(self, poses: Candidates) -> dict:
        rob = self.robot
        return {"urdf": {"source": rob.source}, "tip": rob.tool_frame, "joints": list(rob.joint_names),
                "joint_kinds": list(rob.kinds), "joint_ranges": {k: list(v) for k, v in serial_ranges(rob).items()},
                "target_kinds": list(self.kinds)}

    def blocks(self, c: Candidates) -> np.ndarray:
        return serial_blocks(self.robot, c.readings, self.kinds, self.noise)[:, :, self.active]

    def position_blocks(self, c: Candidates) -> np.ndarray:
        return serial_blocks(self.robot, c.readings, ("point",) * self.robot.n_targets, self.noise)[:, :, self.active]

    def residual_covariance(self, c: Candidates) -> None:
        return None

    def analyse(self, J: np.ndarray, parameters: tuple, prior_std: np.ndarray):
        """:func:`~iwr_calib.serial.objective.analyse_serial` with the prior's rows (a prior determines)."""
        from iwr_calib.serial.objective import analyse_serial

        w = 1.0 / np.asarray(prior_std, dtype=float)
        if np.any(w > 0):
            J = np.vstack([J, np.diag(w)[w > 0]])
        return analyse_serial(J, parameters, rtol=self.rtol)


def _held_and_prior(robot: SerialRobot, targets) -> tuple[np.ndarray, np.ndarray | None]:
    """Parameter indices of ``known`` targets and the prior std (m, rad; inf = none) of ``std`` ones."""
    held: list[int] = []
    std = np.full(robot.n_parameters, np.inf)
    for k, t in enumerate(targets):
        sl = np.arange(robot.n_parameters)[robot.s_targets[k]]
        if t.known:
            held += [int(i) for i in sl]
        elif t.std is not None:
            std[sl[:3]], std[sl[3:]] = t.std
    return np.array(held, dtype=int), (std if np.isfinite(std).any() else None)


def plan_compliance(robot: SerialRobot, stiffness: str):
    """A serial robot's compliances for a plan under load (:class:`iwr_calib.plan.loads.PlanCompliance`):
    one per moving joint (:class:`~iwr_calib.serial.loads.SerialCompliance`; in words ``k_<joint>``),
    ``stiffness`` ``all`` or ``none`` (as calibrate)."""
    from iwr_calib.plan.loads import PlanCompliance
    from iwr_calib.serial.loads import SerialCompliance

    if stiffness not in ("all", "none"):
        raise ConfigError(f"--stiffness {stiffness}: serial robots take all or none")
    free = tuple(range(robot.n_joints)) if stiffness == "all" else ()
    return PlanCompliance(model=SerialCompliance(robot), free=free, names=tuple(f"k_{j}" for j in robot.joint_names),
                          choice=stiffness)


def plan_model(robot: SerialRobot, opts) -> PlanModel:
    """The :class:`SerialPlanModel` of a plan's options: the robot with the declared targets
    (placements in the tip frame; ``known``, ``std``), else its tip frame's pose (positions with
    ``position_only``)."""
    if not opts.targets:
        kinds = ("point" if opts.position_only else "frame",) * robot.n_targets
        return SerialPlanModel(robot, opts.model or "full", kinds, opts.noise)
    rob = dataclasses.replace(robot, target_placements=np.array([t.placement for t in opts.targets]))
    held, prior_std = _held_and_prior(rob, opts.targets)
    return SerialPlanModel(rob, opts.model or "full", tuple(t.kind for t in opts.targets), opts.noise, held=held,
                           prior_std=prior_std)


def draw_robots(scene, robot: SerialRobot, readings: np.ndarray) -> None:
    """The frame M and the nominal robot's skeleton (orange, ``/meshcat/robot/planned_1``: spheres at the
    base and joint origins, cylinders to the tip) at each of ``readings (k, n_joints)``, in M."""
    from iwr_calib.present import palette
    from iwr_calib.present.drawing import safe_name
    from iwr_calib.serial.view import draw_skeleton, skeleton_points

    scene.add_triad("frames/M", np.eye(4), length=0.25)
    scene.add_legend("frame M (measurement; the nominal robot's base): axes x/y/z red/green/blue, 0.25 m; the tip "
                     "frames: smaller triads", palette.AXIS_COLORS[0])
    pts, tips = skeleton_points(robot, robot.perturbed_model(robot.zero()), readings, np.eye(4))
    for i in range(len(readings)):
        draw_skeleton(scene, f"robot/{safe_name(f'planned {i + 1}')}", pts[i], tips[i], palette.ROBOT, 1.0)
    scene.add_legend(f"robot {robot.name} at planned pose 1 (skeleton: base, joint origins, tip "
                     f"{robot.tool_frame})", palette.ROBOT)
