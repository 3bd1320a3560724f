"""Simulated experiments on serial robots: random true errors, configurations and tracker noise."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise
from iwr_calib.measure.simulate import add_noise
from iwr_calib.model import se3
from iwr_calib.serial.calibration import param_unit
from iwr_calib.serial.robot import SerialRobot

DEFAULT_TRACKER_BASE = se3.exp6(np.array([2.0, 0.5, -0.3, 0.05, -0.1, 2.1]))   # T_M_W: tracker ~2 m away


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
    (position noise in M, rotation noise about the tool axes, :func:`simulate.add_noise`).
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


def observe_targets(T: np.ndarray, kinds, noise: Noise | None, missing: float,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Measured targets of true target poses ``T (N, K, 4, 4)`` in M: ``p (N, K, 3)``, ``R (N, K, 3, 3)``.

    Position noise ``noise.position`` (m, per coordinate in M); frames (``kinds[k] == "frame"``)
    get rotation noise ``noise.rotation`` (rad, about the target's axes), points NaN rotations.
    A seeded fraction ``missing`` of the readings is NaN (not seen); a row that would see none keeps
    one (chosen at random), so slightly fewer than ``missing`` are unseen for few targets.
    """
    N, K = T.shape[:2]
    sp, sr = (0.0, 0.0) if noise is None else (noise.position, noise.rotation)
    p = T[:, :, :3, 3] + sp * rng.standard_normal((N, K, 3))
    R = np.full((N, K, 3, 3), np.nan)
    for k, kind in enumerate(kinds):
        if kind == "frame":
            R[:, k] = T[:, k, :3, :3] @ se3.exp3(sr * rng.standard_normal((N, 3)))
    if missing > 0:
        hide = rng.random((N, K)) < missing
        none_seen = np.flatnonzero(hide.all(axis=1))
        hide[none_seen, rng.integers(0, K, len(none_seen))] = False
        p[hide] = np.nan
        R[hide] = np.nan
    return p, R
