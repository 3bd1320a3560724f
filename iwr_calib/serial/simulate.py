"""Simulated experiments on serial robots: random true errors, configurations and tracker noise.

:func:`simulate_serial` is the library's experiment (measured tip poses with noise, and the truth);
the functions after it are the serial family's part of the shared ``simulate`` job
(:mod:`iwr_calib.jobs.simulate`): true errors (``random``: uniform within +/-0.5 mm and +/-0.1 deg
for every parameter of ``--model full`` or ``offsets``; ``none``), the true base ~2 m from the
tracker (:data:`DEFAULT_TRACKER_BASE`), configurations uniform within the joint limits, the true
tip and target poses, and the truth's keys.  The measurement noise is the shared one
(:mod:`iwr_calib.measure.observation`).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pinocchio as pin

from iwr_calib.errors import ConfigError
from iwr_calib.family.protocol import Prediction, TrueRobot
from iwr_calib.measure.dataset import LASER_TRACKER, Noise
from iwr_calib.measure.observation import add_noise, observe_targets, pose_dict
from iwr_calib.model import se3
from iwr_calib.serial.calibration import model_parameters, param_unit
from iwr_calib.serial.robot import SerialRobot

__all__ = ["DEFAULT_TRACKER_BASE", "SerialExperiment", "observe_targets", "random_errors", "simulate_serial"]

DEFAULT_TRACKER_BASE = se3.exp6(np.array([2.0, 0.5, -0.3, 0.05, -0.1, 2.1]))   # T_M_W: tracker ~2 m away
#: ``--errors`` values of serial robots.
ERRORS = ("random", "none")


@dataclass(eq=False)
class SerialExperiment:
    """A simulated experiment; measured poses carry noise, ``*_truth`` are the true poses."""

    robot: SerialRobot
    theta_true: np.ndarray
    base_true: np.ndarray
    model_true: pin.Model
    q_id: np.ndarray
    T_id: np.ndarray
    q_va: np.ndarray
    T_va: np.ndarray
    truth_id: np.ndarray
    truth_va: np.ndarray
    noise: Noise | None

    @property
    def p_id(self) -> np.ndarray:
        return self.T_id[:, :3, 3]

    @property
    def p_va(self) -> np.ndarray:
        return self.T_va[:, :3, 3]


def random_errors(robot: SerialRobot, rng: np.random.Generator, translation: float = 0.5e-3,
                  rotation: float = np.deg2rad(0.1)) -> np.ndarray:
    """Uniform errors within +/-``translation`` (m) and +/-``rotation`` (rad) for every parameter."""
    tol = np.empty(robot.n_parameters)
    for i, p in enumerate(robot.parameters):
        tol[i] = rotation if param_unit(robot, p) == "rad" else translation
    return rng.uniform(-1, 1, robot.n_parameters) * tol


def simulate_serial(robot: SerialRobot, *, n_identification: int = 60, n_validation: int = 30,
                    noise: Noise | None = LASER_TRACKER, translation_error: float = 0.5e-3,
                    rotation_error: float = np.deg2rad(0.1), theta_true: np.ndarray | None = None,
                    base_true: np.ndarray | None = None, margin: float = 0.0, seed: int = 0) -> SerialExperiment:
    """Random true errors, random configurations within the joint limits, tracker noise.

    The truth is ``robot.perturbed_model(theta_true, base_true)`` (``base_true`` defaults to a
    tracker about 2 m away, rotated ~120 deg); measured poses = true poses with ``noise``
    (position noise in M, rotation noise about the tool axes, :func:`iwr_calib.measure.observation.add_noise`).
    """
    rng = np.random.default_rng(seed)
    theta = random_errors(robot, rng, translation_error, rotation_error) if theta_true is None else \
        robot._split(theta_true).copy()
    B = DEFAULT_TRACKER_BASE if base_true is None else np.asarray(base_true, dtype=float)
    m_true = robot.perturbed_model(theta, B)
    q = robot.random_configurations(n_identification + n_validation, rng, margin)
    T = robot.tool_poses(q, model=m_true)
    meas = add_noise(T, noise, rng)
    a, b = slice(0, n_identification), slice(n_identification, None)
    return SerialExperiment(robot=robot, theta_true=theta, base_true=B, model_true=m_true, q_id=q[a], T_id=meas[a],
                            q_va=q[b], T_va=meas[b], truth_id=T[a], truth_va=T[b], noise=noise)


# ---------------------------------------------------------------------------- the simulate job's part
def simulation_model(rob, opts) -> str:
    """The error model of the truth (``opts.model``, default ``full``); refuses the IWR's errors and
    leg noise."""
    if opts.errors not in ERRORS:
        raise ConfigError(f"--errors {opts.errors}: serial robots have the simulated errors {', '.join(ERRORS)} (the "
                          "thesis' preset errors are the IWR's)")
    if opts.reading_noise:
        raise ConfigError("--noise: serial robots have no legs; give SIGMA or SIGMA,SIGMA_ROT (m, rad)")
    return opts.model or "full"


def _robot_with_targets(rob: SerialRobot, targets) -> SerialRobot:
    """``rob`` carrying the declared targets (nominal placements in the tip frame)."""
    if not targets:
        return rob
    from iwr_calib.serial.load import load_serial

    P = np.array([t.placement for t in targets])
    return load_serial(rob.source or rob.name, rob.tool_frame, n_targets=len(P), target_placements=P)


def true_robot(rob: SerialRobot, opts, rng: np.random.Generator) -> TrueRobot:
    """Random errors (:func:`random_errors`, on ``opts.model``'s parameters; none for known targets and
    the rotations of point targets) and the true base :data:`DEFAULT_TRACKER_BASE`.  Without
    ``opts.targets`` the tip frame is measured as target 1 (a point with ``opts.position_only``)."""
    from iwr_calib.measure.targets import default_target

    rt = _robot_with_targets(rob, opts.targets)
    theta = np.zeros(rt.n_parameters)
    if opts.errors == "random":
        active = model_parameters(rt, opts.model)
        theta[active] = random_errors(rt, rng)[active]
    for t, sl in zip(opts.targets, rt.s_targets):
        if t.known:
            theta[sl] = 0.0                     # a known placement is exact
        elif t.kind == "point":
            theta[sl.start + 3:sl.stop] = 0.0   # a point has no orientation
    measured = tuple(opts.targets) or (default_target(1, "point" if opts.position_only else "frame"),)
    P = np.array([Pk @ se3.exp6(theta[sl]) for Pk, sl in zip(rt.target_placements, rt.s_targets)])
    return TrueRobot(robot=rt, model=opts.model, theta=theta, parameters=tuple(rt.parameters), targets=measured,
                     true_placements=P, detail=SimpleNamespace(base=DEFAULT_TRACKER_BASE,
                                                               model=rt.perturbed_model(theta, DEFAULT_TRACKER_BASE)))


def sample_readings(rob, truth: TrueRobot, n: int, rng: np.random.Generator) -> tuple[np.ndarray, None]:
    """Joint readings ``(n, n_joints)`` uniform within the limits (:meth:`SerialRobot.random_configurations`);
    the tip poses are left to :func:`true_poses` (forward kinematics)."""
    return truth.robot.random_configurations(n, rng, 0.0), None


def true_poses(rob, truth: TrueRobot, readings: np.ndarray, *, tool: np.ndarray | None = None,
               wrench: np.ndarray | None = None, stiffness: np.ndarray | None = None) -> Prediction:
    """The true tip and target poses in M (forward kinematics of the true model); under ``wrench``
    (N, 6) on the tip frame, at the joints yielded with the true ``stiffness`` (s per joint)."""
    if wrench is not None:
        from iwr_calib.serial.loads import loaded_joint_readings

        readings = loaded_joint_readings(truth.robot, truth.detail.model, readings, wrench, stiffness)
    T = truth.robot.target_poses(readings, model=truth.detail.model, tip=True)
    return Prediction(tool=T[:, -1], targets=T[:, :-1], converged=np.all(np.isfinite(T), axis=(1, 2, 3)),
                      target_names=tuple(t.name for t in truth.targets),
                      target_kinds=tuple(t.kind for t in truth.targets))


def truth_block(rob, truth: TrueRobot) -> dict:
    """Serial robots' keys of ``truth.json``: ``robot`` "serial", ``robot_name``, ``urdf`` {source},
    ``tip``, ``joints``, ``joint_kinds``, ``base`` (the pose ``B`` the base parameters perturb: true
    ``T_M_W = B exp(base)``), ``parameters`` (CAL.json's identities, ``unit``, true ``value``, SI)."""
    rt = truth.robot
    params = [dict(p.to_dict(), unit=param_unit(rt, p), value=float(v)) for p, v in zip(rt.parameters, truth.theta)]
    return {"robot": "serial", "robot_name": rt.name, "urdf": {"source": rt.source}, "tip": rt.tool_frame,
            "joints": rt.joint_names, "joint_kinds": rt.kinds, "base": pose_dict(truth.detail.base),
            "parameters": params}


def true_stiffness(rob, rng: np.random.Generator) -> np.ndarray:
    """Secret relative compliances ``s`` of the joints for a loaded simulation: uniform in [-0.3, 0.5]."""
    return rng.uniform(-0.3, 0.5, rob.n_joints)


def stiffness_truth(rob, s: np.ndarray) -> dict:
    """truth.json's ``stiffness``: ``s`` and per joint the true stiffness (N m/rad or N/m)."""
    from iwr_calib.serial.loads import nominal_stiffness

    k = nominal_stiffness(rob) / (1.0 + np.asarray(s))
    return {"s": [float(x) for x in s],
            "joints": [{"joint": n, "quantity": "stiffness", "value": float(k[j]),
                        "unit": "N/m" if kind == "prismatic" else "N m/rad"}
                       for j, (n, kind) in enumerate(zip(rob.joint_names, rob.kinds))]}
