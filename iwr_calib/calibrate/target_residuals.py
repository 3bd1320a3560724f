"""Forward residuals of measured targets and their Jacobians (the targets' part of the objective).

Per pose, for each target k in order: ``[x, y, z]`` = (predicted - measured position in M) /
sigma_p, and for a frame target also ``log3(R_meas^T R_pred) / sigma_r``.  The predicted target
pose is ``T_M_T @ placement_k`` with ``T_M_T`` from the closed-loop forward kinematics.  An
unseen target (NaN in the data) gives zero residuals and zero Jacobian rows: it neither pulls
the fit nor counts as a degree of freedom (:func:`observed_mask`).
"""

from __future__ import annotations

import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.model import se3


def observed_mask(targets) -> np.ndarray:
    """``(N * per_pose,)`` True where a residual comes from a measured value."""
    seen = targets.seen
    cols = [np.repeat(seen[:, k:k + 1], t.dim, axis=1) for k, t in enumerate(targets.targets)]
    return np.concatenate(cols, axis=1).ravel()


def residuals(fk, geom, targets, noise) -> np.ndarray:
    """Weighted residuals ``(..., N * per_pose)`` for forward kinematics ``fk`` of a (population) geometry."""
    T = fk.T_M_T                                            # (..., N, 4, 4)
    P = np.asarray(geom.targets)                            # (..., K, 4, 4)
    out = []
    for k, t in enumerate(targets.targets):
        Tk = T @ P[..., None, k, :, :]
        meas = targets.position[:, k]
        seen = np.all(np.isfinite(meas), axis=-1)
        e = (Tk[..., :3, 3] - np.where(seen[:, None], meas, 0.0)) / noise.position
        e = np.where(seen[:, None], e, 0.0)
        out.append(e)
        if t.kind == "frame":
            Rm = np.where(seen[:, None, None], targets.rotation[:, k], np.eye(3))
            r = se3.log3(np.einsum("nji,...njk->...nik", Rm, Tk[..., :3, :3])) / noise.rotation
            out.append(np.where(seen[:, None], r, 0.0))
    res = np.concatenate(out, axis=-1)
    res = np.where(fk.converged[..., None], res, 1e6)
    return res.reshape(res.shape[:-2] + (-1,))


def tangent_jacobian(T: np.ndarray, eps: np.ndarray, geom, targets, noise, jr_inv) -> np.ndarray:
    """d(weighted residuals)/d(full tangent) from the twists ``eps (N, 6, n_tangent)`` of T (in T)."""
    N = T.shape[0]
    ntan = eps.shape[-1]
    slices = EM.target_slices(geom)
    blocks = []
    for k, t in enumerate(targets.targets):
        P = np.asarray(geom.targets[k])
        xi = np.einsum("ij,njk->nik", _adjoint(se3.inv(P)), eps)        # twist of the target, in its frame
        if t.kind == "point":
            xi[:, :3, slices[k]] += np.eye(3)
        else:
            xi[:, :, slices[k]] += np.eye(6)
        Tk = T @ P
        seen = targets.seen[:, k]
        Jp = np.einsum("nij,njk->nik", Tk[:, :3, :3], xi[:, :3]) / noise.position
        Jp[~seen] = 0.0
        blocks.append(Jp)
        if t.kind == "frame":
            Rm = np.where(seen[:, None, None], targets.rotation[:, k], np.eye(3))
            r = se3.log3(np.einsum("nji,njk->nik", Rm, Tk[:, :3, :3]))
            Jr = np.einsum("nij,njk->nik", jr_inv(r), xi[:, 3:]) / noise.rotation
            Jr[~seen] = 0.0
            blocks.append(Jr)
    return np.concatenate(blocks, axis=1).reshape(N * targets.per_pose, ntan)


_adjoint = se3.adjoint
