"""Batched rigid-body algebra in numpy (leading batch dimensions allowed everywhere).

Twists are ordered ``[v, omega]`` (linear first), as in Pinocchio's ``Motion``; a local twist
``xi`` perturbs a pose on the right: ``T @ exp(xi)``.  Quaternions are ``[x, y, z, w]``.
These mirror ``pinocchio.exp6/log6/log3`` (tests check that) but work on arrays of poses.
"""

from __future__ import annotations

import numpy as np


def skew(w: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrices ``[w]x`` of vectors ``w (..., 3)`` -> ``(..., 3, 3)``."""
    w = np.asarray(w, dtype=float)
    S = np.zeros(w.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -w[..., 2], w[..., 1]
    S[..., 1, 0], S[..., 1, 2] = w[..., 2], -w[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -w[..., 1], w[..., 0]
    return S


def _exp_coeffs(theta: np.ndarray):
    """a = sin t / t, b = (1 - cos t) / t^2, c = (t - sin t) / t^3, with series near 0.

    b is evaluated as 2 sin^2(t/2) / t^2 (no cancellation); the series are used below 1e-2,
    where their truncation error is below 1e-17.
    """
    t2 = theta * theta
    small = theta < 1e-2
    ts = np.where(small, 1.0, theta)
    half = np.sin(ts / 2) / ts
    a = np.where(small, 1 - t2 / 6 + t2 * t2 / 120 - t2**3 / 5040, np.sin(ts) / ts)
    b = np.where(small, 0.5 - t2 / 24 + t2 * t2 / 720 - t2**3 / 40320, 2 * half * half)
    c = np.where(small, 1 / 6 - t2 / 120 + t2 * t2 / 5040 - t2**3 / 362880, (ts - np.sin(ts)) / ts**3)
    return a, b, c


def exp3(w: np.ndarray) -> np.ndarray:
    """Rotation matrices ``exp([w]x)`` of rotation vectors ``w (..., 3)`` (rad)."""
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w, axis=-1)
    a, b, _ = _exp_coeffs(theta)
    W = skew(w)
    return np.eye(3) + a[..., None, None] * W + b[..., None, None] * (W @ W)


def exp6(xi: np.ndarray) -> np.ndarray:
    """Poses ``exp(xi)`` of twists ``xi = [v, w] (..., 6)`` -> ``(..., 4, 4)``."""
    xi = np.asarray(xi, dtype=float)
    v, w = xi[..., :3], xi[..., 3:]
    theta = np.linalg.norm(w, axis=-1)
    a, b, c = _exp_coeffs(theta)
    W = skew(w)
    W2 = W @ W
    R = np.eye(3) + a[..., None, None] * W + b[..., None, None] * W2
    V = np.eye(3) + b[..., None, None] * W + c[..., None, None] * W2
    T = np.zeros(xi.shape[:-1] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = np.einsum("...ij,...j->...i", V, v)
    T[..., 3, 3] = 1.0
    return T


def log3(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (rad) of rotation matrices ``R (..., 3, 3)``; robust near 0 and pi."""
    R = np.asarray(R, dtype=float)
    shape = R.shape[:-2]
    R = R.reshape((-1, 3, 3))
    vee = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    sin = 0.5 * np.linalg.norm(vee, axis=-1)
    cos = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1)
    theta = np.arctan2(sin, cos)            # accurate everywhere, unlike arccos near 0 and pi
    small = theta < 1e-6
    near_pi = theta > np.pi - 1e-2
    scale = np.where(small, 0.5 + theta**2 / 12, theta / (2 * np.where(small | near_pi, 1.0, sin)))
    w = scale[..., None] * vee
    if np.any(near_pi):
        # axis from the symmetric part: (R + R^T)/2 - cos(theta) I = (1 - cos theta) n n^T
        idx = np.nonzero(near_pi)
        Rp = R[idx]
        B = (Rp + np.swapaxes(Rp, -1, -2)) / 2 - np.eye(3) * cos[idx][..., None, None]
        k = np.argmax(np.diagonal(B, axis1=-2, axis2=-1), axis=-1)
        n = B[np.arange(len(k)), k]
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
        sign = np.sign(np.einsum("...i,...i->...", n, vee[idx]))
        sign = np.where(sign == 0, 1.0, sign)
        w[idx] = n * (sign * theta[idx])[..., None]
    return w.reshape(shape + (3,))


def log6(T: np.ndarray) -> np.ndarray:
    """Twists ``[v, w]`` with ``exp6(log6(T)) = T`` for poses ``T (..., 4, 4)``."""
    T = np.asarray(T, dtype=float)
    w = log3(T[..., :3, :3])
    theta = np.linalg.norm(w, axis=-1)
    a, b, _ = _exp_coeffs(theta)
    W = skew(w)
    small = theta < 1e-2
    ts = np.where(small, 1.0, theta)
    coef = np.where(small, 1 / 12 + theta**2 / 720 + theta**4 / 30240,
                    (1 - a / (2 * np.where(small, 1.0, b))) / ts**2)
    Vinv = np.eye(3) - 0.5 * W + coef[..., None, None] * (W @ W)
    v = np.einsum("...ij,...j->...i", Vinv, T[..., :3, 3])
    return np.concatenate([v, w], axis=-1)


def inv(T: np.ndarray) -> np.ndarray:
    """Inverse of poses ``T (..., 4, 4)``."""
    T = np.asarray(T, dtype=float)
    Ti = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    Ti[..., :3, :3] = Rt
    Ti[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    Ti[..., 3, 3] = 1.0
    return Ti


def transform_points(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``T @ p`` for poses ``(..., 4, 4)`` and points ``(..., k, 3)`` -> ``(..., k, 3)``."""
    T = np.asarray(T, dtype=float)
    return np.matmul(p, np.swapaxes(T[..., :3, :3], -1, -2)) + T[..., None, :3, 3]


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions ``[x, y, z, w] (..., 4)``."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``[x, y, z, w]`` (w >= 0) of rotation matrices ``(..., 3, 3)``."""
    w = log3(R)
    theta = np.linalg.norm(w, axis=-1)
    half = theta / 2
    s = np.where(theta < 1e-12, 0.5 - theta**2 / 48, np.sin(half) / np.where(theta < 1e-12, 1.0, theta))
    q = np.concatenate([w * s[..., None], np.cos(half)[..., None]], axis=-1)
    return q * np.where(q[..., 3:] < 0, -1.0, 1.0)


def pose_from_position_quat(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Poses ``(..., 4, 4)`` from positions ``(..., 3)`` (m) and quaternions ``xyzw``."""
    p = np.asarray(p, dtype=float)
    T = np.zeros(p.shape[:-1] + (4, 4))
    T[..., :3, :3] = quat_to_matrix(q)
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def rotation_error(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Angle (rad) of the rotation between ``R_a`` and ``R_b`` (..., 3, 3)."""
    return np.linalg.norm(log3(np.einsum("...ji,...jk->...ik", R_a, R_b)), axis=-1)


def axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations about a fixed unit ``axis (3,)`` by ``angle (...)`` (rad) -> ``(..., 3, 3)``."""
    angle = np.asarray(angle, dtype=float)
    K = skew(np.asarray(axis, dtype=float))
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def rigid_fit(p_src: np.ndarray, p_dst: np.ndarray) -> np.ndarray:
    """Proper rigid transforms ``T (..., 4, 4)`` minimising sum_k |T p_src_k - p_dst_k|^2.

    Horn/Kabsch by SVD; point sets ``(..., K, 3)`` broadcast against each other (e.g. one
    model ``(K, 3)`` against many measured sets ``(N, K, 3)``).
    """
    p_src, p_dst = np.asarray(p_src, dtype=float), np.asarray(p_dst, dtype=float)
    cs, cd = p_src.mean(axis=-2), p_dst.mean(axis=-2)
    H = np.swapaxes(p_src - cs[..., None, :], -1, -2) @ (p_dst - cd[..., None, :])
    U, _, Vt = np.linalg.svd(H)
    V, Ut = np.swapaxes(Vt, -1, -2), np.swapaxes(U, -1, -2)
    d = np.sign(np.linalg.det(V @ Ut))
    d = np.where(d == 0, 1.0, d)
    D = np.ones(d.shape + (3,))
    D[..., 2] = d
    R = (V * D[..., None, :]) @ Ut
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = cd - np.einsum("...ij,...j->...i", R, cs)
    T[..., 3, 3] = 1.0
    return T


def adjoint(T: np.ndarray) -> np.ndarray:
    """Adjoint matrices ``(..., 6, 6)`` of poses, acting on twists ``[v, w]``."""
    R, p = T[..., :3, :3], T[..., :3, 3]
    Ad = np.zeros(T.shape[:-2] + (6, 6))
    Ad[..., :3, :3] = R
    Ad[..., 3:, 3:] = R
    Ad[..., :3, 3:] = skew(p) @ R
    return Ad
