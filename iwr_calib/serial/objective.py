"""Weighted residuals and analytic Jacobians of measured targets of a serial robot, identifiability.

Residuals follow :mod:`iwr_calib.calibrate.objectives` (forward objective): per pose and seen
target ``[x, y, z]`` = (predicted position - measured position in M) / sigma_p and, for targets
measured as frames, ``[rx, ry, rz]`` = ``log3(R_meas^T R_pred)`` / sigma_r.  Rows are ordered by
pose, then target; unseen targets (empty CSV cells, NaN here) contribute nothing.  The Jacobian
is analytic: a right twist ``xi`` at a frame ``A`` of the chain moves a target by the local twist
``Ad(T_M_target^-1 A) xi``; joint offsets are the columns of Pinocchio's LOCAL frame Jacobian;
nonzero parameter values enter through the right Jacobian of ``exp6`` (``pin.Jexp6``), the
rotation residual through ``pin.Jlog3``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from iwr_calib.calibrate.identifiability import Identifiability, analyse
from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise
from iwr_calib.calibrate.parameters import Parameter
from iwr_calib.errors import DataError, UserError
from iwr_calib.model import se3
from iwr_calib.serial.robot import BASE, SerialRobot

ROUNDOFF = 1e-10


@dataclass(eq=False)
class SerialObjective:
    """Weighted forward residuals of measured target poses (or positions) for parameter vectors.

    Give either ``T_meas (N, 4, 4)`` / ``p_meas (N, 3)`` (one target, seen in every pose) or the
    general ``p_targets (N, K, 3)`` with optional ``R_targets (N, K, 3, 3)`` (NaN where unseen;
    a target whose rotations are all NaN is a point target).
    """

    robot: SerialRobot
    q: np.ndarray
    T_meas: np.ndarray | None = None
    p_meas: np.ndarray | None = None
    noise: Noise = LASER_TRACKER
    base: np.ndarray | None = None
    p_targets: np.ndarray | None = None
    R_targets: np.ndarray | None = None

    def __post_init__(self):
        self.q = self.robot.check_q(self.q)
        N = len(self.q)
        given = sum(x is not None for x in (self.T_meas, self.p_meas, self.p_targets))
        if given != 1:
            raise UserError("give measured tool poses T_meas (N, 4, 4) or positions p_meas (N, 3), not both")
        if self.T_meas is not None:
            self.T_meas = np.asarray(self.T_meas, dtype=float)
            if self.T_meas.shape != (N, 4, 4):
                raise DataError(f"T_meas must be ({N}, 4, 4) for {N} joint readings, got {self.T_meas.shape}")
            self.p_meas = self.T_meas[:, :3, 3].copy()
            P, R = self.p_meas[:, None], self.T_meas[:, None, :3, :3]
        elif self.p_meas is not None:
            self.p_meas = np.asarray(self.p_meas, dtype=float)
            if self.p_meas.shape != (N, 3):
                raise DataError(f"p_meas must be ({N}, 3) for {N} joint readings, got {self.p_meas.shape}")
            P, R = self.p_meas[:, None], None
        else:
            P = np.asarray(self.p_targets, dtype=float)
            R = None if self.R_targets is None else np.asarray(self.R_targets, dtype=float)
        for arr, what in ((self.T_meas, "poses"), (self.p_meas, "positions")):
            if arr is not None and not np.all(np.isfinite(arr)):
                raise DataError(f"measured {what} contain NaN or infinite values")
        K = self.robot.n_targets
        if P.shape != (N, K, 3) or (R is not None and R.shape != (N, K, 3, 3)):
            raise DataError(f"measured targets must be ({N}, {K}, 3) positions [and ({N}, {K}, 3, 3) rotations] "
                            f"for {N} readings and {K} target(s) of {self.robot.name!r}, got {P.shape}")
        self.seen_p = np.all(np.isfinite(P), axis=2)
        self.seen_r = np.zeros_like(self.seen_p) if R is None else np.all(np.isfinite(R), axis=(2, 3)) & self.seen_p
        self._P = np.where(self.seen_p[..., None], P, 0.0)
        self._R = None if not self.seen_r.any() else np.where(self.seen_r[..., None, None], R, np.eye(3))
        self.p_targets, self.R_targets = P, R
        self.mask = np.concatenate([np.repeat(self.seen_p[..., None], 3, axis=2),
                                    np.repeat(self.seen_r[..., None], 3, axis=2)], axis=2)   # (N, K, 6)
        self.row_of = np.nonzero(self.mask)[0]            # pose index of each residual
        self.is_rotation = np.nonzero(self.mask)[2] >= 3

    @property
    def position_only(self) -> bool:
        return self._R is None

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def per_pose(self) -> int:
        """Residuals per pose when every pose sees the same targets (the mean otherwise)."""
        return int(round(self.m / max(self.n, 1)))

    @property
    def m(self) -> int:
        return int(self.mask.sum())

    def subset(self, idx) -> SerialObjective:
        idx = np.asarray(idx)
        R = None if self.R_targets is None else self.R_targets[idx]
        assert self.p_targets is not None   # set by __post_init__
        return SerialObjective(self.robot, self.q[idx], noise=self.noise, base=self.base,
                               p_targets=self.p_targets[idx], R_targets=R)

    def _full_residuals(self, T: np.ndarray) -> np.ndarray:
        """``(N, K, 6)`` weighted residuals of target poses ``T (N, K, 4, 4)`` (unseen: garbage)."""
        e = np.zeros(T.shape[:2] + (6,))
        e[..., :3] = (T[..., :3, 3] - self._P) / self.noise.position
        if self._R is not None:
            Rerr = np.einsum("nkji,nkjl->nkil", self._R, T[..., :3, :3])
            e[..., 3:] = se3.log3(Rerr.reshape(-1, 3, 3)).reshape(Rerr.shape[:2] + (3,)) / self.noise.rotation
        return e

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """Weighted residuals ``(m,)`` (per pose and seen target: x y z [rx ry rz])."""
        return self._full_residuals(self.robot.target_poses(self.q, theta, self.base))[self.mask]

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        """d(weighted residuals)/d(theta), ``(m, n)``, analytic."""
        T, G = self.robot.target_jacobian(self.q, theta, self.base)
        J = np.zeros(G.shape)
        J[..., :3, :] = np.einsum("nkij,nkjl->nkil", T[..., :3, :3], G[..., :3, :]) / self.noise.position
        if self._R is not None:
            Rerr = np.einsum("nkji,nkjl->nkil", self._R, T[..., :3, :3])
            Jl = np.stack([np.asarray(pin.Jlog3(R)) for R in Rerr.reshape(-1, 3, 3)]).reshape(Rerr.shape)
            J[..., 3:, :] = np.einsum("nkij,nkjl->nkil", Jl, G[..., 3:, :]) / self.noise.rotation
        return J[self.mask]

    def physical(self, r: np.ndarray) -> np.ndarray:
        """Per-pose residuals in m / rad, ``(N, per_pose)`` (every pose sees the same targets)."""
        rr = np.asarray(r, dtype=float) * np.where(self.is_rotation, self.noise.rotation, self.noise.position)
        return rr.reshape(self.n, -1)

    def row_scores(self, r: np.ndarray) -> np.ndarray:
        """Largest absolute weighted residual of each pose ``(N,)`` (0 for a pose without residuals)."""
        out = np.zeros(self.n)
        np.maximum.at(out, self.row_of, np.abs(r))
        return out


def analyse_serial(J: np.ndarray, parameters: tuple[Parameter, ...], rtol: float = 1e-8) -> Identifiability:
    """:func:`identifiability.analyse` with a naming-independent preference order.

    ``analyse`` prefers dropping parameters by IWR element names (``q1``.. offsets, ``tip``, ...);
    joint names of a URDF could accidentally match those.  The analysis is run on proxy names so
    that every serial joint/target parameter has the same preference (model order: base first,
    then joints root to tip, then targets); the result carries the real parameters.

    Columns at round-off level (norm below ``ROUNDOFF`` times the largest column norm) are set
    to exact zeros first: ``analyse`` scales every nonzero column to unit norm, which would turn
    a column of round-off noise (e.g. the last joint's offset when the measured point lies on
    that joint's axis, position-only data) into a spurious identifiable direction.
    """
    J = np.array(J, dtype=float)
    norms = np.linalg.norm(J, axis=0)
    J[:, norms <= ROUNDOFF * max(norms.max(initial=0.0), 1e-300)] = 0.0
    proxies = tuple(p if p.element == BASE else dataclasses.replace(p, element=f"serial:{k}")
                    for k, p in enumerate(parameters))
    ident = analyse(J, proxies, rtol=rtol)
    return dataclasses.replace(ident, parameters=tuple(parameters))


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
