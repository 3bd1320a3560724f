"""Calibration objectives: weighted residuals and their analytic Jacobians.

Two objectives, both exact (the kinematics are solved, not linearised):

* **inverse** (the thesis' way, eq. 30/36): residual = measured leg reading minus the reading
  predicted from the measured tool pose and carriage readings; needs full 6-DOF poses.
* **forward**: residual = measured tool pose (or position only) minus the pose predicted by the
  closed-loop forward kinematics from all ten readings.  Works with position-only data.

Residuals are divided by the stated measurement standard deviations (:class:`Noise`), so a
well-fitted model has residuals of order one.  Layout per pose: inverse ``[l1..l6]``; forward
``[x, y, z, rx, ry, rz]`` (position in M, rotation vector of ``R_meas^T R_pred``), or ``[x, y,
z]`` for position-only data.

Jacobians are taken w.r.t. the ``full`` tangent of the geometry (:mod:`iwr_calib.calibrate.errormodels`):
chain errors act as a right twist of the hexapod base H, joint centres as point shifts, and
the forward kinematics' dependence follows from the implicit-function theorem on the six leg
equations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.calibrate import tangent as EM   # the full tangent's layout (re-exported by errormodels)
from iwr_calib.calibrate import target_residuals
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.errors import DataError
from iwr_calib.measure.dataset import LASER_TRACKER, Dataset, Noise  # noqa: F401  (re-exported)
from iwr_calib.model.geometry import Geometry


adjoint = se3.adjoint  # re-exported: the adjoint lives with the other SE(3) helpers


def chain_jacobian(geom: Geometry, q: np.ndarray) -> np.ndarray:
    """Right twist of H per unit chain-tangent component, ``(N, 6, 40)`` (base, joints, tip)."""
    frames = K.carriage_frames(geom, q)
    T_M_H = frames[-1]
    H_inv = se3.inv(T_M_H)
    N = T_M_H.shape[0]
    G = np.zeros((N, 6, EM.N_CHAIN))
    G[:, :, EM.T_BASE] = adjoint(H_inv @ geom.base)
    prev = np.broadcast_to(geom.base, (N, 4, 4))
    for k in range(4):
        P = prev @ geom.placements[k]
        Ad = adjoint(H_inv @ P)
        G[:, :, EM.T_JOINT[k]] = Ad
        if geom.kinds[k] == "prismatic":
            unit = np.concatenate([geom.axes[k], np.zeros(3)])
        else:
            unit = np.concatenate([np.zeros(3), geom.axes[k]])
        G[:, :, EM.T_OFFSET[k]] = Ad @ unit
        prev = frames[k]
    G[:, :, EM.T_TIP] = np.eye(6)
    return G


_jr_inv = target_residuals.jr_inv   # kept under its old name


def target_twists(eps: np.ndarray, geom: Geometry) -> np.ndarray:
    """Local twists of the targets of ``geom`` per unit full-tangent entry, ``(N, K, 6, n_tangent)``,
    from the twists ``eps (N, 6, n_tangent)`` of T (in T); a target's own entries move it directly."""
    slices = EM.target_slices(geom)
    out = np.empty(eps.shape[:1] + (len(slices),) + eps.shape[1:])
    for k, kind in enumerate(geom.target_kinds):
        xi = np.einsum("ij,njk->nik", adjoint(se3.inv(np.asarray(geom.targets[k]))), eps)
        if kind == "point":
            xi[:, :3, slices[k]] += np.eye(3)
        else:
            xi[:, :, slices[k]] += np.eye(6)
        out[:, k] = xi
    return out


def forward_tangent(geom: Geometry, q: np.ndarray, fk: K.ForwardResult) -> np.ndarray:
    """Local twists of T (in T) per unit full-tangent entry, ``(N, 6, n_tangent)``, at the closed
    poses ``fk`` of readings with carriage ``q`` (the implicit-function theorem on the six leg
    equations: chain errors move H, joint centres and leg offsets move the legs).  The columns of
    the joint and leg offsets are the twists per unit reading."""
    N = len(q)
    ntan = EM.n_tangent(geom)
    G = chain_jacobian(geom, q)                       # (N, 6, 40)
    X = fk.T_H_T
    B_H = se3.transform_points(X, geom.B)
    dv = B_H - geom.A
    u_H = dv / np.linalg.norm(dv, axis=-1, keepdims=True)
    w_T = np.einsum("nji,nkj->nki", X[:, :3, :3], u_H)
    JX = np.concatenate([w_T, np.cross(np.broadcast_to(geom.B, w_T.shape), w_T)], axis=-1)   # (N,6,6)
    JXinv = np.linalg.inv(JX)
    eps = np.zeros((N, 6, ntan))
    eps[:, :, :EM.N_CHAIN] = adjoint(se3.inv(X)) @ G
    for i in range(6):
        col = JXinv[:, :, i]                                                  # (N, 6)
        eps[:, :, EM.T_A.start + 3 * i:EM.T_A.start + 3 * i + 3] = col[:, :, None] * u_H[:, i, None, :]
        eps[:, :, EM.T_B.start + 3 * i:EM.T_B.start + 3 * i + 3] = -col[:, :, None] * w_T[:, i, None, :]
        eps[:, :, EM.T_LEG.start + i] = col
    return eps


#: Full-tangent columns of the ten readings q1..q4, l1..l6 (model value = reading + offset).
READING_COLUMNS = list(EM.T_OFFSET) + list(range(EM.T_LEG.start, EM.T_LEG.stop))


@dataclass
class Objective:
    """Weighted residuals of a dataset for geometries; ``kind`` is inverse or forward."""

    data: Dataset
    kind: str = "inverse"
    noise: Noise = LASER_TRACKER
    position_only: bool = False

    def __post_init__(self):
        if self.kind not in ("inverse", "forward"):
            raise DataError(f"unknown objective {self.kind!r} (inverse or forward)")
        if self.data.has_targets:
            if self.kind == "inverse":
                raise DataError("the inverse (legs) objective needs the tool frame's own pose; with measured "
                                "targets use the forward objective")
            self.position_only = not any(t.kind == "frame" for t in self.data.targets.targets)
            self._measured = self.data.targets
            self._weights = target_residuals.position_weights(self._measured, self.noise)
            return
        if self.kind == "inverse" and not self.data.has_pose:
            raise DataError("inverse calibration needs full tool poses (x,y,z,qx,qy,qz,qw or wires); "
                            "the data have positions only: use the forward objective")
        if not self.data.has_position and not self.data.has_pose:
            raise DataError("the data have no measured tool poses or positions")
        if self.kind == "forward" and not self.data.has_pose:
            self.position_only = True
        self._measured = None if self.kind == "inverse" else tool_as_target(self.data, self.position_only)
        self._weights = None if self._measured is None else target_residuals.position_weights(self._measured, self.noise)

    @property
    def per_pose(self) -> int:
        if self.data.targets is not None:
            return self.data.targets.per_pose
        return 6 if self.kind == "inverse" else (3 if self.position_only else 6)

    @property
    def observed(self) -> np.ndarray:
        """``(m,)`` True where a residual comes from a measured value (unseen targets: False)."""
        if self.data.has_targets:
            return target_residuals.observed_mask(self.data.targets)
        return np.ones(self.m, dtype=bool)

    @property
    def m(self) -> int:
        return self.per_pose * self.data.n

    # ------------------------------------------------------------------ residuals
    def forward_poses(self, geom: Geometry, raise_on_failure: bool = False) -> K.ForwardResult:
        d = self.data
        T0 = d.T_M_T if (d.has_pose and not d.has_targets) else None
        return K.tool_poses(geom, d.q, d.legs, T0, raise_on_failure=raise_on_failure)

    def residuals(self, geom: Geometry) -> np.ndarray:
        """Weighted residuals ``(..., m)``; a population geometry gives one row per member."""
        d = self.data
        if self.kind == "inverse":
            from iwr_calib.model.fastkin import leg_lengths_population

            assert d.T_M_T is not None  # the inverse objective needs full poses
            r = (d.legs - leg_lengths_population(geom, d.q, d.T_M_T)) / self.noise.leg
            return r.reshape(r.shape[:-2] + (-1,))
        fk = self.forward_poses(geom)
        if d.has_targets:
            P = np.asarray(geom.targets)
            T = fk.T_M_T[..., :, None, :, :] @ P[..., None, :, :, :]            # (..., N, K, 4, 4)
        else:
            T = fk.T_M_T[..., :, None, :, :]                                     # the tool itself
        return target_residuals.residuals(T, fk.converged, self._measured, self.noise, self._weights)

    # ------------------------------------------------------------------ Jacobian
    def tangent_jacobian(self, geom: Geometry) -> np.ndarray:
        """d(weighted residuals)/d(full tangent), ``(m, n_tangent)``, at a single geometry."""
        d = self.data
        N = d.n
        ntan = EM.n_tangent(geom)
        G = chain_jacobian(geom, d.q)                       # (N, 6, 40)
        T_M_H = K.carriage_poses(geom, d.q)
        if self.kind == "inverse":
            a = se3.transform_points(T_M_H, geom.A)
            assert d.T_M_T is not None  # the inverse objective needs full poses
            b = se3.transform_points(d.T_M_T, geom.B)
            dv = b - a
            u = dv / np.linalg.norm(dv, axis=-1, keepdims=True)          # (N, 6, 3) in M
            w = np.einsum("nji,nkj->nki", T_M_H[:, :3, :3], u)             # in H
            wt = np.einsum("nji,nkj->nki", d.T_M_T[:, :3, :3], u)          # in T
            dl_eta = -np.concatenate([w, np.cross(np.broadcast_to(geom.A, w.shape), w)], axis=-1)  # (N,6,6)
            J = np.zeros((N, 6, ntan))
            J[:, :, :EM.N_CHAIN] = dl_eta @ G
            for i in range(6):
                J[:, i, EM.T_A.start + 3 * i:EM.T_A.start + 3 * i + 3] = -w[:, i]
                J[:, i, EM.T_B.start + 3 * i:EM.T_B.start + 3 * i + 3] = wt[:, i]
                J[:, i, EM.T_LEG.start + i] = -1.0
            return (-J / self.noise.leg).reshape(N * 6, ntan)
        fk = self.forward_poses(geom, raise_on_failure=True)
        T, eps = fk.T_M_T, forward_tangent(geom, d.q, fk)
        if d.has_targets:
            G = target_twists(eps, geom)
            Tk = T[:, None] @ np.asarray(geom.targets)[None]
        else:
            G, Tk = eps[:, None], T[:, None]
        return target_residuals.jacobian(Tk, G, self._measured, self.noise, self._weights)

    def jacobian(self, model: EM.ErrorModel, theta: np.ndarray) -> np.ndarray:
        """d(weighted residuals)/d(theta) of an error model, ``(m, n)``."""
        geom = model.geometry(theta)
        return self.tangent_jacobian(geom) @ model.tangent_jacobian(theta)

    def pose_residual_norms(self, r: np.ndarray) -> np.ndarray:
        """Per-pose RMS of the weighted residuals ``(N,)``."""
        return np.sqrt(np.mean(r.reshape(self.data.n, self.per_pose) ** 2, axis=1))


def pose_residuals_physical(obj: Objective, r: np.ndarray) -> np.ndarray:
    """Per-pose residuals in physical units (m, rad), ``(N, per_pose)``."""
    if getattr(obj, "_weights", None) is not None:
        return target_residuals.physical(r, obj._measured, obj.noise, obj._weights)
    rr = np.asarray(r, dtype=float).reshape(obj.data.n, obj.per_pose).copy()
    if obj.data.targets is not None:
        j = 0
        for tg in obj.data.targets.targets:
            rr[:, j:j + 3] *= obj.noise.position
            if tg.kind == "frame":
                rr[:, j + 3:j + 6] *= obj.noise.rotation
            j += tg.dim
        return rr
    if obj.kind == "inverse":
        return rr * obj.noise.leg
    rr[:, :3] *= obj.noise.position
    if obj.per_pose == 6:
        rr[:, 3:] *= obj.noise.rotation
    return rr


def tool_as_target(data: Dataset, position_only: bool):
    """Measurements of the tool frame T itself as one target at T (a frame, or a point for positions)."""
    from iwr_calib.measure.targets import TargetData, default_target

    if position_only:
        return TargetData((default_target(1, "point"),), np.asarray(data.position)[:, None, :],
                          np.full((data.n, 1, 3, 3), np.nan))
    assert data.T_M_T is not None  # full poses unless position_only
    return TargetData((default_target(1, "frame"),), data.T_M_T[:, None, :3, 3], data.T_M_T[:, None, :3, :3])
