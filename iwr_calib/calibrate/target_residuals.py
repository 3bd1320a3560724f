"""Forward residuals of measured targets and their Jacobians, for any robot family.

The predicted target poses ``T (..., N, K, 4, 4)`` in M come from the family's kinematics (the
IWR's closed loops, a serial chain); here they meet the measurements
(:class:`~iwr_calib.measure.targets.TargetData`, NaN where a target was not seen).  Per pose, for
each target k in order: ``[x, y, z]`` = (predicted - measured position) / sigma_p, and for a
frame target also ``log3(R_meas^T R_pred) / sigma_r``.  An unseen target gives zero residuals
and zero Jacobian rows (:func:`observed_mask`).  A pose whose kinematics did not converge gets
a large finite penalty (1e6) in every row.

Weights: a position residual is divided by the stated ``noise.position``, or, for an anisotropic
instrument (a laser tracker, :class:`~iwr_calib.measure.tracker.TrackerNoise`), multiplied by the
whitening ``W (N, K, 3, 3)`` of its covariance at the measured point (:func:`position_weights`,
``W^T W = Sigma^-1``), so that every residual is of unit variance.

Jacobians take the targets' local twists per unit parameter ``G (N, K, 6, n)``
(``T_k(theta + d) = T_k(theta) exp(G_k d)`` to first order): a position row is ``R_k G_k[:3]``,
a rotation row the inverse right Jacobian of SO(3) at the residual times ``G_k[3:]``.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.model import se3

#: The residual of a pose whose loops (or chain) could not be evaluated.
UNCLOSED_PENALTY = 1e6


def observed_mask(targets) -> np.ndarray:
    """``(N * per_pose,)`` True where a residual comes from a measured value."""
    seen = targets.seen
    cols = [np.repeat(seen[:, k:k + 1], t.dim, axis=1) for k, t in enumerate(targets.targets)]
    return np.concatenate(cols, axis=1).ravel()


def rotation_rows(targets) -> np.ndarray:
    """``(per_pose,)`` True for the rows of one pose that are rotation residuals."""
    out = []
    for t in targets.targets:
        out += [False] * 3 + ([True] * 3 if t.kind == "frame" else [])
    return np.array(out, dtype=bool)


def jr_inv(r: np.ndarray) -> np.ndarray:
    """Inverse right Jacobian of SO(3) at rotation vectors ``r (..., 3)``."""
    theta = np.linalg.norm(r, axis=-1)
    W = se3.skew(r)
    small = theta < 1e-6
    ts = np.where(small, 1.0, theta)
    c = np.where(small, 1 / 12 + theta**2 / 720, 1 / ts**2 - (1 + np.cos(ts)) / (2 * ts * np.sin(np.where(small, 1.0, ts))))
    return np.eye(3) + 0.5 * W + c[..., None, None] * (W @ W)


def position_weights(targets, noise) -> np.ndarray | None:
    """Per-point whitening ``(N, K, 3, 3)`` of an anisotropic noise at the measured points (in their
    station's frame: the instrument at its origin), or None for an isotropic ``noise.position``."""
    whitening = getattr(noise, "whitening", None)
    if not callable(whitening):
        return None
    p = np.where(np.isfinite(targets.position), targets.position, 1.0)      # unseen: any point, zeroed later
    return whitening(p.reshape(-1, 3)).reshape(p.shape[:2] + (3, 3))


def residuals(T: np.ndarray, converged: np.ndarray, targets, noise, weights: np.ndarray | None = None) -> np.ndarray:
    """Weighted residuals ``(..., N * per_pose)`` of predicted target poses ``T (..., N, K, 4, 4)``
    (``weights``: :func:`position_weights`, else ``1 / noise.position``)."""
    out = []
    for k, t in enumerate(targets.targets):
        Tk = T[..., k, :, :]
        meas = targets.position[:, k]
        seen = np.all(np.isfinite(meas), axis=-1)
        d = Tk[..., :3, 3] - np.where(seen[:, None], meas, 0.0)
        e = d / noise.position if weights is None else np.einsum("nij,...nj->...ni", weights[:, k], d)
        out.append(np.where(seen[:, None], e, 0.0))
        if t.kind == "frame":
            Rm = np.where(seen[:, None, None], targets.rotation[:, k], np.eye(3))
            r = se3.log3(np.einsum("nji,...njk->...nik", Rm, Tk[..., :3, :3])) / noise.rotation
            out.append(np.where(seen[:, None], r, 0.0))
    res = np.concatenate(out, axis=-1)
    res = np.where(np.asarray(converged)[..., None], res, UNCLOSED_PENALTY)
    return res.reshape(res.shape[:-2] + (-1,))


def jacobian(T: np.ndarray, G: np.ndarray, targets, noise, weights: np.ndarray | None = None) -> np.ndarray:
    """d(weighted residuals)/d(parameters) ``(N * per_pose, n)`` from the target twists ``G (N, K, 6, n)``."""
    N, n = T.shape[0], G.shape[-1]
    blocks = []
    for k, t in enumerate(targets.targets):
        Tk = T[:, k]
        seen = targets.seen[:, k]
        Jp = np.einsum("nij,njk->nik", Tk[:, :3, :3], G[:, k, :3])
        Jp = Jp / noise.position if weights is None else np.einsum("nij,njk->nik", weights[:, k], Jp)
        Jp[~seen] = 0.0
        blocks.append(Jp)
        if t.kind == "frame":
            Rm = np.where(seen[:, None, None], targets.rotation[:, k], np.eye(3))
            r = se3.log3(np.einsum("nji,njk->nik", Rm, Tk[:, :3, :3]))
            Jr = np.einsum("nij,njk->nik", jr_inv(r), G[:, k, 3:]) / noise.rotation
            Jr[~seen] = 0.0
            blocks.append(Jr)
    return np.concatenate(blocks, axis=1).reshape(N * targets.per_pose, n)


def physical(r: np.ndarray, targets, noise, weights: np.ndarray | None = None) -> np.ndarray:
    """Weighted residuals ``(N * per_pose,)`` in m and rad, ``(N, per_pose)``."""
    rot = rotation_rows(targets)
    rr = np.asarray(r, dtype=float).reshape(-1, len(rot))
    if weights is None:
        return rr * np.where(rot, noise.rotation, noise.position)
    out = rr * np.where(rot, noise.rotation, 1.0)
    j = 0
    for k, t in enumerate(targets.targets):       # undo the whitening of each point (W^-1 e)
        Winv = np.linalg.inv(weights[:len(rr), k])
        out[:, j:j + 3] = np.einsum("nij,nj->ni", Winv, rr[:, j:j + 3])
        j += t.dim
    return out
