"""The planning problem of a serial robot: candidate joint readings, per-pose information, predictions.

The serial family's side of :mod:`iwr_calib.plan.engine` (the IWR's is
:mod:`iwr_calib.plan.problem`); the design, the predictions and the curve are the engine's.

* :func:`serial_ranges` / :func:`parse_serial_region`: the joint ranges sampled, and ``--exclude``
  (``shoulder_pan_joint=0``, ``elbow_joint=-1:1``, a bare name holds the joint at 0);
* :func:`serial_candidates`: readings uniform in the ranges.  Ranges: the URDF limits; a revolute
  joint without limits or with limits wider than one turn, and every continuous joint, is
  sampled in [-pi, pi] (:meth:`iwr_calib.serial.robot.SerialRobot.limits`); prismatic joints
  need finite limits.  Self-collisions and the floor are not modelled;
* :func:`build_serial_problem`: the analytic identification Jacobian
  (:class:`iwr_calib.serial.objective.SerialObjective`, forward objective, weighted by the stated
  noise, as :func:`iwr_calib.serial.calibration.calibrate_serial` fits) at the nominal robot,
  one block per pose: 6 rows per frame target (the tip frame itself by default), 3 per point
  target; restricted to the parameters of the error model (``full`` or ``offsets``) that the
  candidates and kept poses identify together (:func:`iwr_calib.serial.objective.analyse_serial`),
  column-scaled.  The base placement (where the tracker stands) is among them, as the
  calibration fits it.  The held-out error is that of the targets' positions in M.

The noise is on the measured targets only (joint readings exact), so the residuals are white.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise
from iwr_calib.errors import UserError
from iwr_calib.plan.engine import DesignProblem, scaled_blocks
from iwr_calib.plan.region import parse_limits
from iwr_calib.serial.robot import SerialRobot

SERIAL_REGION_HELP = ("comma-separated NAME=VALUE (hold joint NAME at VALUE), NAME=LO:HI (limit it to [LO, HI]) "
                      "or NAME (hold it at 0); NAME a moving joint as in the URDF, SI units (rad, m), e.g. "
                      "shoulder_pan_joint=0,elbow_joint=-1.5:1.5")


def serial_ranges(robot: SerialRobot) -> dict[str, tuple[float, float]]:
    """``{joint name: (lo, hi)}`` sampled for planning (rad or m; see the module docstring)."""
    lo, hi = robot.limits()
    return {nm: (float(a), float(b)) for nm, a, b in zip(robot.joint_names, lo, hi)}


def parse_serial_region(text: str | None, robot: SerialRobot) -> dict[str, tuple[float, float]]:
    """``--exclude`` for a serial robot as ``{joint: (lo, hi)}`` inside :func:`serial_ranges` (SI)."""
    return parse_limits(text, serial_ranges(robot), hold=lambda name: 0.0, help_text=SERIAL_REGION_HELP,
                        units="rad, m",
                        unknown=lambda item, name: f"--exclude {item!r}: {name!r} is not a moving joint of "
                                                   f"{robot.name!r} ({', '.join(robot.joint_names)}); "
                                                   f"{SERIAL_REGION_HELP}")


def serial_candidates(robot: SerialRobot, n: int, rng: np.random.Generator, region: dict | None = None) -> np.ndarray:
    """``n`` joint readings ``(n, n_joints)`` uniform in :func:`serial_ranges` limited by ``region``."""
    ranges = dict(serial_ranges(robot), **(region or {}))
    lo = np.array([ranges[nm][0] for nm in robot.joint_names])
    hi = np.array([ranges[nm][1] for nm in robot.joint_names])
    return lo + (hi - lo) * rng.random((n, robot.n_joints))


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


@dataclass
class SerialProblem(DesignProblem):
    """A serial robot's planning problem (see :func:`build_serial_problem`); readings in rad / m."""

    robot: SerialRobot
    model: str                     # "full" or "offsets"
    noise: Noise
    kinds: tuple                   # per target: "point" or "frame"
    active: np.ndarray             # the error model's parameters (indices into robot.parameters)
    candidates: np.ndarray         # (m, n_joints)
    fixed: np.ndarray              # (n_fixed, n_joints)
    heldout: np.ndarray            # (h, n_joints)
    objective: str = "forward"

    @property
    def position_only(self) -> bool:
        return all(k == "point" for k in self.kinds)

    @property
    def parameters(self) -> tuple:
        """The identifiable parameters (:class:`~iwr_calib.calibrate.parameters.Parameter`), in order."""
        return tuple(self.robot.parameters[i] for i in self.active[self.idx])


def build_serial_problem(robot: SerialRobot, candidates: np.ndarray, heldout: np.ndarray, *,
                         fixed: np.ndarray | None = None, model: str = "full", kinds=("frame",),
                         noise: Noise = LASER_TRACKER, held: np.ndarray | None = None,
                         prior_std: np.ndarray | None = None, rtol: float = 1e-8) -> SerialProblem:
    """Blocks and identifiable set of ``robot``'s error model ``model`` on readings ``candidates``,
    ``fixed`` (kept) and ``heldout`` (each ``(N, n_joints)``, rad / m).

    ``kinds``: per target of ``robot`` ``point`` (position measured) or ``frame`` (full pose).
    ``held``: parameter indices held at nominal (known targets); ``prior_std``
    ``(n_parameters,)``: Gaussian prior std (m, rad; inf = none) of the targets' placements.  As
    :func:`~iwr_calib.serial.calibration.calibrate_serial`, a parameter with a prior counts as
    determined.
    """
    from iwr_calib.serial.calibration import model_parameters
    from iwr_calib.serial.objective import analyse_serial

    kinds = tuple(kinds)
    if len(kinds) != robot.n_targets:
        raise UserError(f"{len(kinds)} target kind(s) for the {robot.n_targets} target(s) of {robot.name!r}")
    fixed = np.zeros((0, robot.n_joints)) if fixed is None else robot.check_q(fixed) if len(fixed) else \
        np.zeros((0, robot.n_joints))
    active = model_parameters(robot, model)
    if held is not None and len(held):
        active = np.setdiff1d(active, np.asarray(held, dtype=int))
    Fc = serial_blocks(robot, candidates, kinds, noise)[:, :, active]
    Ff = serial_blocks(robot, fixed, kinds, noise)[:, :, active]
    std = np.full(len(active), np.inf) if prior_std is None else np.asarray(prior_std, dtype=float)[active]
    J = np.concatenate([Fc, Ff]).reshape(-1, len(active))
    w = 1.0 / std
    if np.any(w > 0):
        J = np.vstack([J, np.diag(w)[w > 0]])
    ident = analyse_serial(J, tuple(robot.parameters[i] for i in active), rtol=rtol)
    idx = np.array(ident.identifiable, dtype=int)
    scale = scaled_blocks(Fc[:, :, idx], len(candidates))
    prior = np.diag(1.0 / (std[idx] * scale) ** 2)             # scaled parameters; 0 where no prior
    Gh = serial_blocks(robot, heldout, ("point",) * robot.n_targets, noise)[:, :, active[idx]]
    G = Gh * noise.position / scale
    return SerialProblem(identifiability=ident, idx=idx, scale=scale, F=Fc[:, :, idx] / scale, C=None,
                         Ff=Ff[:, :, idx] / scale, Cf=None, G=G, prior=prior, robot=robot, model=model, noise=noise,
                         kinds=kinds, active=active, candidates=np.asarray(candidates, dtype=float), fixed=fixed,
                         heldout=np.asarray(heldout, dtype=float))
