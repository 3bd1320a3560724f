"""Weighted residuals and analytic Jacobians of measured targets of a serial robot, identifiability.

The residuals are the shared ones of measured targets (:mod:`iwr_calib.calibrate.target_residuals`:
per pose and target ``[x, y, z]`` = (predicted - measured position in M) / sigma_p and, for frame
targets, ``log3(R_meas^T R_pred) / sigma_r``; zero where a target was not seen).  The serial
robot supplies the predicted target poses and their analytic Jacobian
(:meth:`~iwr_calib.serial.robot.SerialRobot.target_jacobian`: a right twist ``xi`` at a frame ``A``
of the chain moves a target by ``Ad(T_M_target^-1 A) xi``; joint offsets are the columns of
Pinocchio's LOCAL frame Jacobian; nonzero parameter values enter through ``pin.Jexp6``).
"""

from __future__ import annotations

import numpy as np

from iwr_calib.calibrate.identifiability import Identifiability, analyse
from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise
from iwr_calib.calibrate.parameters import Parameter
from iwr_calib.calibrate.target_objective import TargetProblem
from iwr_calib.errors import DataError, UserError
from iwr_calib.measure.targets import Target, TargetData
from iwr_calib.serial.robot import SerialRobot

ROUNDOFF = 1e-10


class SerialPoseModel:
    """The :class:`~iwr_calib.calibrate.target_objective.PoseModel` of a serial robot: its targets'
    poses in M for readings ``q (n, n_joints)``, the world frame placed at ``base @ exp(beta)``."""

    def __init__(self, robot: SerialRobot, q, base: np.ndarray | None = None):
        self.robot, self.q = robot, robot.check_q(q)
        self.base = None if base is None else np.asarray(base, dtype=float)

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        return self.robot.parameters

    @property
    def n(self) -> int:
        return len(self.q)

    def target_poses(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        theta = np.asarray(theta, dtype=float)
        if theta.ndim == 2:
            T = np.stack([self.robot.target_poses(self.q, t, self.base) for t in theta])
        else:
            T = self.robot.target_poses(self.q, theta, self.base)
        return T, np.all(np.isfinite(T), axis=(-3, -2, -1))

    def target_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.robot.target_jacobian(self.q, theta, self.base)

    def subset(self, idx) -> SerialPoseModel:
        return SerialPoseModel(self.robot, self.q[np.asarray(idx)], self.base)

    # -- the readings-level interface of the loaded model (iwr_calib.calibrate.loads)
    @property
    def readings(self) -> np.ndarray:
        return self.q

    def with_readings(self, readings: np.ndarray) -> SerialPoseModel:
        return SerialPoseModel(self.robot, readings, self.base)

    def reading_twists(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tip and target LOCAL twists per unit joint reading: ``(n, 6, n_j)``, ``(n, K, 6, n_j)``, converged."""
        from iwr_calib.serial.loads import tip_twists

        rob = self.robot
        Z = tip_twists(rob, rob.perturbed_model(theta, self.base), self.q)
        _, G = rob.target_jacobian(self.q, theta, self.base)
        return Z, G[..., rob.i_offset], np.all(np.isfinite(Z), axis=(1, 2))


def serial_targets(robot: SerialRobot, p: np.ndarray, R: np.ndarray | None = None, kinds=None,
                   numbers=None) -> TargetData:
    """Measured targets ``p (N, K, 3)`` [``R (N, K, 3, 3)``] (NaN where unseen) as
    :class:`~iwr_calib.measure.targets.TargetData`; a target without any finite rotation is a point."""
    p = np.asarray(p, dtype=float)
    K = p.shape[1]
    Rn = np.full(p.shape[:2] + (3, 3), np.nan) if R is None else np.asarray(R, dtype=float)
    if kinds is None:
        kinds = ["frame" if np.isfinite(Rn[:, k]).any() else "point" for k in range(K)]
    numbers = list(range(1, K + 1)) if numbers is None else list(numbers)
    tg = tuple(Target(name=f"target{numbers[k]}", index=numbers[k], kind=kinds[k],
                      placement=robot.target_placements[k] if k < robot.n_targets else np.eye(4)) for k in range(K))
    P = np.where(np.all(np.isfinite(p), axis=2)[..., None], p, np.nan)
    if any(k == "frame" for k in kinds):     # a frame seen without its rotation: a position-only row
        seen_r = np.all(np.isfinite(Rn), axis=(2, 3))
        frame = np.array([k == "frame" for k in kinds])
        P = np.where((frame[None, :] & ~seen_r)[..., None], np.nan, P)
    return TargetData(tg, P, Rn)


class SerialObjective(TargetProblem):
    """Weighted forward residuals of measured target poses (or positions) of a serial robot.

    Give either ``T_meas (N, 4, 4)`` / ``p_meas (N, 3)`` (one target, seen in every pose) or the
    general ``p_targets (N, K, 3)`` with optional ``R_targets (N, K, 3, 3)`` (NaN where unseen;
    a target whose rotations are all NaN is a point target).  The residual layout is the shared
    one (:mod:`iwr_calib.calibrate.target_residuals`): per pose and target x y z [rx ry rz], zero
    where a target was not seen (``observed`` False).
    """

    def __init__(self, robot: SerialRobot, q, T_meas: np.ndarray | None = None, p_meas: np.ndarray | None = None,
                 noise: Noise = LASER_TRACKER, base: np.ndarray | None = None, p_targets: np.ndarray | None = None,
                 R_targets: np.ndarray | None = None):
        q = robot.check_q(q)
        N = len(q)
        given = sum(x is not None for x in (T_meas, p_meas, p_targets))
        if given != 1:
            raise UserError("give measured tool poses T_meas (N, 4, 4) or positions p_meas (N, 3), not both")
        if T_meas is not None:
            T_meas = np.asarray(T_meas, dtype=float)
            if T_meas.shape != (N, 4, 4):
                raise DataError(f"T_meas must be ({N}, 4, 4) for {N} joint readings, got {T_meas.shape}")
            P, R = T_meas[:, None, :3, 3].copy(), T_meas[:, None, :3, :3].copy()
        elif p_meas is not None:
            p_meas = np.asarray(p_meas, dtype=float)
            if p_meas.shape != (N, 3):
                raise DataError(f"p_meas must be ({N}, 3) for {N} joint readings, got {p_meas.shape}")
            P, R = p_meas[:, None], None
        else:
            P = np.asarray(p_targets, dtype=float)
            R = None if R_targets is None else np.asarray(R_targets, dtype=float)
        for arr, what in ((T_meas, "poses"), (p_meas, "positions")):
            if arr is not None and not np.all(np.isfinite(arr)):
                raise DataError(f"measured {what} contain NaN or infinite values")
        K = robot.n_targets
        if P.shape != (N, K, 3) or (R is not None and R.shape != (N, K, 3, 3)):
            raise DataError(f"measured targets must be ({N}, {K}, 3) positions [and ({N}, {K}, 3, 3) rotations] "
                            f"for {N} readings and {K} target(s) of {robot.name!r}, got {P.shape}")
        self.robot, self.q, self.base = robot, q, base
        self.p_targets, self.R_targets = P, R
        super().__init__(SerialPoseModel(robot, q, base), serial_targets(robot, P, R), noise)

    def subset(self, idx) -> SerialObjective:
        idx = np.asarray(idx)
        return SerialObjective(self.robot, self.q[idx], noise=self.noise, base=self.base, p_targets=self.p_targets[idx],
                               R_targets=None if self.R_targets is None else self.R_targets[idx])

    def row_scores(self, r: np.ndarray) -> np.ndarray:
        """Largest absolute weighted residual of each pose ``(N,)`` (0 for a pose without residuals)."""
        return np.max(np.abs(np.asarray(r).reshape(self.n, self.per_pose)), axis=1, initial=0.0)


def analyse_serial(J: np.ndarray, parameters: tuple[Parameter, ...], rtol: float = 1e-8) -> Identifiability:
    """:func:`identifiability.analyse` in the serial preference order (its default, the model
    order: base first, then joints root to tip, then targets).

    Columns at round-off level (norm below ``ROUNDOFF`` times the largest column norm) are set
    to exact zeros first: ``analyse`` scales every nonzero column to unit norm, which would turn
    a column of round-off noise (e.g. the last joint's offset when the measured point lies on
    that joint's axis, position-only data) into a spurious identifiable direction.
    """
    J = np.array(J, dtype=float)
    norms = np.linalg.norm(J, axis=0)
    J[:, norms <= ROUNDOFF * max(norms.max(initial=0.0), 1e-300)] = 0.0
    return analyse(J, tuple(parameters), rtol=rtol)


def base_parameter_values(ident: Identifiability, theta: np.ndarray) -> np.ndarray:
    """Values of the identifiable combinations ``theta[I] - N[I] theta[D]`` (first order).

    Two parameter vectors that predict the same measurements (to first order) give the same
    values; for a fit (``theta[D] = 0``) they are ``theta[I]``.
    """
    theta = np.asarray(theta, dtype=float)
    N = ident.null_space
    out = theta[ident.identifiable].copy()
    if ident.dropped:
        out -= N[ident.identifiable] @ theta[ident.dropped]
    return out
