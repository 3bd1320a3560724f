"""Batched kinematics of the IWR from a :class:`~iwr_calib.model.geometry.Geometry` (SI units).

All functions take readings ``q (N, 4)`` (m, m, rad, rad) and ``legs (N, 6)`` (m) and return
poses in the measurement frame M (``T_M_S = geometry.base``).  A geometry whose arrays carry an
extra leading dimension P (a population of P candidate geometries, as differential evolution
uses) broadcasts: results then have shape ``(P, N, ...)``.

* :func:`carriage_poses`: pose of the hexapod base H, ``T_M_H`` (carriage forward kinematics);
* :func:`leg_lengths`: leg readings from carriage readings and tool poses (inverse kinematics
  of the hybrid robot, thesis eq. 11/32);
* :func:`tool_poses`: tool poses from all ten readings (forward kinematics), by Newton's method
  on the six leg equations with a damped (Levenberg-Marquardt) fallback.

These reproduce the Pinocchio model's kinematics exactly (tests compare them with
:mod:`iwr_calib.model.closure`, which closes the loops on the 25-DOF model); they exist because a
vectorized evaluation over thousands of poses is what calibration needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.model import se3
from iwr_calib.errors import ClosureError
from iwr_calib.model.geometry import Geometry


def joint_motions(kind: str, axis: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Motions ``(..., 4, 4)`` of one joint at ``values (...)`` (m or rad) about/along ``axis``."""
    values = np.asarray(values, dtype=float)
    T = np.zeros(values.shape + (4, 4))
    T[..., 3, 3] = 1.0
    if kind == "prismatic":
        T[..., :3, :3] = np.eye(3)
        T[..., :3, 3] = values[..., None] * axis
    else:
        T[..., :3, :3] = se3.axis_rotation(axis, values)
    return T


def carriage_frames(geom: Geometry, q: np.ndarray) -> list[np.ndarray]:
    """World poses of the four carriage joint frames (after their motion) and of H.

    Returns ``[F_1, F_2, F_3, F_4, T_M_H]`` where ``F_k`` is the pose in M of joint k's frame
    after the joint motion (including its offset); each ``(..., N, 4, 4)``.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    T = geom.base[..., None, :, :]
    frames = []
    for k in range(4):
        values = q[:, k] + geom.joint_offsets[..., k, None]
        T = T @ geom.placements[..., k, None, :, :] @ joint_motions(geom.kinds[k], geom.axes[k], values)
        frames.append(T)
    frames.append(T @ geom.tip[..., None, :, :])
    return frames


def carriage_poses(geom: Geometry, q: np.ndarray) -> np.ndarray:
    """Pose ``T_M_H (..., N, 4, 4)`` of the hexapod base frame H for carriage readings ``q``."""
    return carriage_frames(geom, q)[-1]


def leg_vectors(geom: Geometry, q: np.ndarray, T_M_T: np.ndarray) -> np.ndarray:
    """Vectors A_i -> B_i in M, ``(..., N, 6, 3)``, for carriage readings and tool poses."""
    T_M_H = carriage_poses(geom, q)
    a = se3.transform_points(T_M_H, geom.A[..., None, :, :])
    b = se3.transform_points(np.asarray(T_M_T, dtype=float), geom.B[..., None, :, :])
    return b - a


def leg_lengths(geom: Geometry, q: np.ndarray, T_M_T: np.ndarray) -> np.ndarray:
    """Leg readings ``(..., N, 6)`` (m) that put the tool at ``T_M_T (N, 4, 4)`` (inverse kinematics).

    Reading = |A_i B_i| - leg offset.  A :class:`~iwr_calib.model.first_order.FirstOrderGeometry`
    (model ``dh54-linear``) gives the thesis' first-order legs (Eq. 29) instead.
    """
    if getattr(geom, "dh_errors", None) is not None:
        from iwr_calib.model.first_order import leg_lengths as first_order_legs

        return first_order_legs(geom, q, T_M_T)  # type: ignore[arg-type]  # a FirstOrderGeometry
    return np.linalg.norm(leg_vectors(geom, q, T_M_T), axis=-1) - geom.leg_offsets[..., None, :]


def _legs_in_H(geom: Geometry, X: np.ndarray):
    """Leg lengths for platform poses X (pose of T in H) and their Jacobian w.r.t. a local twist
    of X: rows ``[w_i, B_i x w_i]`` with ``w_i`` the unit leg vector in T.  Matrix products and
    an explicit cross product (faster than broadcasting einsum on these small stacks)."""
    A_pts = np.asarray(geom.A, dtype=float)[..., None, :, :]            # (..., 1, 6, 3) in H
    B_pts = np.asarray(geom.B, dtype=float)[..., None, :, :]            # (..., 1, 6, 3) in T
    R = X[..., :3, :3]
    d = B_pts @ np.swapaxes(R, -1, -2) + X[..., None, :3, 3] - A_pts      # B_i in H minus A_i
    length = np.sqrt(np.sum(d * d, axis=-1))
    w = (d / length[..., None]) @ R                                      # unit leg vectors in T
    b = np.broadcast_to(B_pts, w.shape)
    bxw = np.stack([b[..., 1] * w[..., 2] - b[..., 2] * w[..., 1], b[..., 2] * w[..., 0] - b[..., 0] * w[..., 2],
                    b[..., 0] * w[..., 1] - b[..., 1] * w[..., 0]], axis=-1)
    return length, np.concatenate([w, bxw], axis=-1)


@dataclass
class ForwardResult:
    """Outcome of :func:`tool_poses`: poses in M, pose of T in H, convergence per pose."""

    T_M_T: np.ndarray
    T_H_T: np.ndarray
    converged: np.ndarray
    residual: np.ndarray
    iterations: int


def solve_platform(geom: Geometry, legs: np.ndarray, X0: np.ndarray | None = None, *, tol: float = 1e-12,
                   max_iter: int = 50) -> ForwardResult:
    """Pose of T in H, ``(..., N, 4, 4)``, for leg readings (hexapod forward kinematics).

    Newton's method on the six leg equations |X B_i - A_i| = reading_i + offset_i in the local
    twist of X, starting from ``X0`` (default: the home pose); a step that does not reduce the
    residual is retried with Levenberg-Marquardt damping.  ``converged`` marks the poses whose
    largest leg residual fell below ``tol`` (m).
    """
    legs = np.atleast_2d(np.asarray(legs, dtype=float))
    target = legs + geom.leg_offsets[..., None, :]
    if target.ndim == 2 and len(target) > FK_CHUNK and (X0 is None or np.shape(X0) == (len(target), 4, 4)):
        try:
            return _solve_in_chunks(geom, target, X0, tol, max_iter)
        except np.linalg.LinAlgError:   # an exactly singular step somewhere: the whole batch as before
            pass
    return _newton(geom, target, X0, tol, max_iter, strict=False)


def _newton(geom: Geometry, target: np.ndarray, X0: np.ndarray | None, tol: float, max_iter: int,
            strict: bool) -> ForwardResult:
    """The iterations of :func:`solve_platform` on ``target`` (readings + offsets).  A batch with an
    exactly singular step matrix takes pseudo-inverse steps for all its poses; ``strict`` raises
    ``LinAlgError`` instead (so that blocks can fall back to the whole batch, bit for bit)."""
    shape = target.shape[:-1]
    X = np.broadcast_to(geom.home if X0 is None else X0, shape + (4, 4)).copy()
    eye6 = np.eye(6)
    length, J = _legs_in_H(geom, X)
    r = length - target
    err = np.max(np.abs(r), axis=-1)
    lam = np.zeros(shape)
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is reported after the loop)
        active = err > tol
        if not np.any(active):
            break
        JtJ = np.swapaxes(J, -1, -2) @ J
        g = np.einsum("...ki,...k->...i", J, r)
        A = JtJ + (lam[..., None, None] * (np.einsum("...ii->...i", JtJ)[..., None, :] * eye6 + 1e-12 * eye6))
        try:
            step = -np.linalg.solve(A, g[..., None])[..., 0]
        except np.linalg.LinAlgError:
            if strict:
                raise
            step = -np.einsum("...ij,...j->...i", np.linalg.pinv(A), g)
        step = np.where(active[..., None], step, 0.0)
        Xn = X @ se3.exp6(step)
        ln, Jn = _legs_in_H(geom, Xn)
        rn = ln - target
        errn = np.max(np.abs(rn), axis=-1)
        better = (np.sum(rn * rn, -1) < np.sum(r * r, -1)) | ~active
        better &= np.isfinite(errn)
        X = np.where(better[..., None, None], Xn, X)
        r = np.where(better[..., None], rn, r)
        J = np.where(better[..., None, None], Jn, J)
        err = np.where(better, errn, err)
        lam = np.where(better, lam * 0.1, np.maximum(lam * 10, 1e-6))
        lam = np.where(lam < 1e-9, 0.0, lam)
    converged = err <= tol * 10
    return ForwardResult(T_M_T=np.empty(0), T_H_T=X, converged=converged, residual=err, iterations=it)


#: Poses solved together by :func:`solve_platform` (one geometry): each pose's Newton iterations
#: depend on its own readings only (a converged pose takes zero steps), so blocks give the same
#: bits as one batch, with arrays that stay in cache and no iterations over long-converged blocks.
#: (Only a batch with an exactly singular step matrix couples its poses: then the whole batch.)
FK_CHUNK = 2048


def _solve_in_chunks(geom: Geometry, target: np.ndarray, X0: np.ndarray | None, tol: float,
                     max_iter: int) -> ForwardResult:
    parts = [_newton(geom, target[i:i + FK_CHUNK], None if X0 is None else X0[i:i + FK_CHUNK], tol, max_iter,
                     strict=True) for i in range(0, len(target), FK_CHUNK)]
    return ForwardResult(T_M_T=np.empty(0), T_H_T=np.concatenate([p.T_H_T for p in parts]),
                         converged=np.concatenate([p.converged for p in parts]),
                         residual=np.concatenate([p.residual for p in parts]),
                         iterations=max(p.iterations for p in parts))


def tool_poses(geom: Geometry, q: np.ndarray, legs: np.ndarray, T_M_T0: np.ndarray | None = None, *,
               tol: float = 1e-12, max_iter: int = 50, raise_on_failure: bool = True) -> ForwardResult:
    """Tool poses ``T_M_T (..., N, 4, 4)`` from carriage and leg readings (forward kinematics).

    ``T_M_T0`` warm-starts the solver (e.g. the measured or previous poses).  With
    ``raise_on_failure`` a :class:`ClosureError` names the poses (0-based) whose loops could not
    be closed; otherwise inspect ``result.converged``.
    """
    if getattr(geom, "dh_errors", None) is not None:
        from iwr_calib.errors import DataError

        raise DataError("model dh54-linear (the thesis' first-order DH model, Eqs. 25/29) has no forward "
                        "kinematics: it is fitted by the inverse objective (legs from measured full poses); "
                        "use its calibration file (exact kinematics) or model dh54")
    T_M_H = carriage_poses(geom, q)
    X0 = None if T_M_T0 is None else se3.inv(T_M_H) @ T_M_T0
    res = solve_platform(geom, legs, X0, tol=tol, max_iter=max_iter)
    res.T_M_T = T_M_H @ res.T_H_T
    # non-finite readings (or overflow) never pass as a closed pose
    res.converged = res.converged & np.all(np.isfinite(res.T_M_T), axis=(-2, -1))
    if raise_on_failure and not np.all(res.converged):
        bad = np.argwhere(~res.converged)
        idx = sorted({int(b[-1]) for b in bad})
        raise ClosureError(f"forward kinematics did not converge for {len(idx)} pose(s) (0-based: "
                           f"{idx[:10]}{' ...' if len(idx) > 10 else ''}); readings outside the workspace?")
    return res


def platform_jacobian(geom: Geometry, T_H_T: np.ndarray) -> np.ndarray:
    """d(leg lengths)/d(local twist of T), ``(..., N, 6, 6)`` (rows: legs; cols: [v, w] in T)."""
    return _legs_in_H(geom, T_H_T)[1]
