"""Poses from wire lengths and back (thesis eq. 44-66): wire lengths of a pose, the 3-2-1 pose solution
with Gauss-Newton polishing, and the pose covariance from the wire-length noise.  SI units; wire frame {w}, tool
frame T."""

from __future__ import annotations

from typing import Any

import numpy as np

from iwr_calib.errors import DataError, InputError
from iwr_calib.measure.trilateration import _MAX_LENGTH, _rows, _trilaterate
from iwr_calib.measure.wire_system import WireSystem
from iwr_calib.model import se3

__all__ = ["pose_covariance", "pose_from_wires", "pose_std", "wire_lengths"]


def _as_poses(T: Any, name: str = "T_w_T") -> tuple[np.ndarray, bool]:
    T = np.asarray(T, dtype=float)
    single = T.ndim == 2
    if single:
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise InputError(f"{name} must have shape (N, 4, 4) or (4, 4), got {np.shape(T)}")
    if not np.all(np.isfinite(T)):
        raise DataError(f"{name} contains non-finite values at row(s) {_rows(~np.isfinite(T).all(axis=(1, 2)))}")
    return T, single


def _wire_vectors(ws: WireSystem, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World wire vectors (N, 6, 3) from base to effector point, and effector points in T (6, 3)."""
    e = ws.effector_points[list(ws.wire_effector)]
    b = ws.base_points[list(ws.wire_base)]
    p = np.einsum("nij,kj->nki", T[:, :3, :3], e) + T[:, None, :3, 3]
    return p - b, e


def wire_lengths(ws: WireSystem, T_w_T: Any) -> np.ndarray:
    """Wire lengths (m) for tool poses ``T_w_T`` (N, 4, 4) in the wire frame {w}: (N, 6).

    A single pose (4, 4) gives (6,).  Wire k is ``|T_w_T @ P_e(k) - P_w(k)|``.
    """
    T, single = _as_poses(T_w_T)
    d, _ = _wire_vectors(ws, T)
    L = np.linalg.norm(d, axis=-1)
    return L[0] if single else L


def _wire_jacobian(ws: WireSystem, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lengths (N, 6) and d lengths / d xi (N, 6, 6), ``xi = [v, omega]`` a tool-frame twist
    (right perturbation ``T @ exp(xi)``)."""
    d, e = _wire_vectors(ws, T)
    L = np.linalg.norm(d, axis=-1)
    u = d / np.where(L > 0.0, L, 1.0)[..., None]
    a = np.einsum("nji,nkj->nki", T[:, :3, :3], u)  # R^T u, in T
    J = np.concatenate([a, np.cross(e[None], a)], axis=-1)
    return L, J


# --------------------------------------------------------------------------------------------
# Trilateration
# --------------------------------------------------------------------------------------------


def pose_from_wires(ws: WireSystem, r: Any, refine: bool = True) -> np.ndarray:
    """Tool poses ``T_w_T`` (N, 4, 4) in the wire frame {w} from wire lengths ``r`` (N, 6), m.

    A single (6,) vector gives (4, 4).  The closed form of the thesis (Ch. 5.2): three
    consecutive trilaterations along ``ws.steps`` (for the thesis setup P_e1 from r1..r3, P_e2
    from P_w4, P_w5, P_e1 with r4, r5, |P_e1 P_e2|, P_e3 from P_w6, P_e1, P_e2 with r6,
    |P_e1 P_e3|, |P_e2 P_e3|), each with the mirror rule of its step (``side``: the sign of the
    oriented volume det[c2-c1, c3-c1, p-c1]; for the thesis setup P_e1 below the wire base plane,
    the thesis' "negative sign in eq. (52) and (60)"), then the proper rigid transform of the
    three points (SVD/Kabsch, eq. 63-66 with an exactly orthonormal rotation).  Because the
    triangle P_e1 P_e2 P_e3 is built with the model's edge lengths, the fit is exact and the
    tool frame has the chirality of the model (the tool origin on the correct side of the
    triangle) by construction.

    ``refine=True`` then runs Gauss-Newton on the six wire lengths from that start (it only
    changes the result at the rounding level, or when sphere misses were clamped).

    Raises :class:`~iwr_calib.errors.DataError` naming the rows whose wire lengths are not
    finite and positive, or are inconsistent (spheres missing each other by more than
    ``ws.intersection_tol``), or put three sphere centres on a line.
    """
    R_ = np.asarray(r, dtype=float)
    single = R_.ndim == 1
    if single:
        R_ = R_[None]
    if R_.ndim != 2 or R_.shape[1] != ws.n_wires:
        raise InputError(f"r must have shape (N, {ws.n_wires}) or ({ws.n_wires},), got {np.shape(r)}")
    bad = ~(np.isfinite(R_) & (R_ > 0.0) & (R_ < _MAX_LENGTH)).all(axis=1)
    if np.any(bad):
        raise DataError(f"wire lengths must be finite, positive and below {_MAX_LENGTH:g} m; "
                        f"row(s) {_rows(bad)} are not")
    n = len(R_)
    E = ws.effector_points
    pts = np.full((n, 3, 3), np.nan)
    for st in ws.steps:
        C = np.empty((n, 3, 3))
        rad = np.empty((n, 3))
        for k, ((kind, idx), w) in enumerate(zip(st.centres, st.wires)):
            if kind == "base":
                C[:, k] = ws.base_points[idx]
                rad[:, k] = R_[:, w]
            else:
                C[:, k] = pts[:, idx]
                rad[:, k] = np.linalg.norm(E[idx] - E[st.solve])
        p, miss, degenerate = _trilaterate(C, rad, np.full(n, float(st.side)))
        label = f"{ws.effector_names[st.solve]} (centres " + ", ".join(
            (ws.base_names[i] if kd == "base" else ws.effector_names[i]) for kd, i in st.centres) + ")"
        if np.any(degenerate):
            raise DataError(f"wire lengths at row(s) {_rows(degenerate)} put the centres for {label} on a line")
        if np.any(miss > ws.intersection_tol):
            m = miss > ws.intersection_tol
            raise DataError(f"inconsistent wire lengths at row(s) {_rows(m)}: the spheres for {label} "
                            f"miss each other by up to {np.max(miss[m]) * 1e3:.4g} mm "
                            f"(tolerance {ws.intersection_tol * 1e3:.4g} mm)")
        pts[:, st.solve] = p
    T = se3.rigid_fit(E, pts)
    if refine:
        T = _refine(ws, T, R_)
    if not np.all(np.isfinite(T)):  # pragma: no cover - defensive
        raise DataError(f"no finite pose for row(s) {_rows(~np.isfinite(T).all(axis=(1, 2)))}")
    return T[0] if single else T


def _refine(ws: WireSystem, T: np.ndarray, r: np.ndarray, iters: int = 8) -> np.ndarray:
    """Gauss-Newton on the wire residuals, per pose; only accepts steps that reduce them."""
    L, J = _wire_jacobian(ws, T)
    res = L - r
    cost = np.sum(res * res, axis=1)
    active = np.ones(len(T), dtype=bool)
    for _ in range(iters):
        if not np.any(active):
            break
        U, S, Vt = np.linalg.svd(J[active])
        Sinv = np.where(S > 1e-10 * S[:, :1], 1.0 / np.where(S > 0, S, 1.0), 0.0)
        step = -np.einsum("nji,nj,nkj,nk->ni", Vt, Sinv, U, res[active])
        Tn = T[active] @ se3.exp6(step)
        Ln, Jn = _wire_jacobian(ws, Tn)
        resn = Ln - r[active]
        costn = np.sum(resn * resn, axis=1)
        ok = np.isfinite(costn) & (costn < cost[active])
        idx = np.flatnonzero(active)
        acc = idx[ok]
        T[acc], J[acc], res[acc], cost[acc] = Tn[ok], Jn[ok], resn[ok], costn[ok]
        small = np.max(np.abs(step), axis=1) < 1e-13
        active[idx[~ok | small]] = False
    return T


# --------------------------------------------------------------------------------------------
# Uncertainty
# --------------------------------------------------------------------------------------------


def pose_covariance(ws: WireSystem, T_w_T: Any, sigma_r: Any = None) -> np.ndarray:
    """First-order covariance (N, 6, 6) of the pose measured by the wires at poses ``T_w_T``.

    Coordinates are the tool-frame twist ``xi = [v, omega]`` (m, rad) of the right
    perturbation ``T_w_T @ exp(xi)``: v is the position error along the tool axes, omega the
    rotation error about the tool axes.  ``sigma_r`` is the wire-length standard deviation (m),
    a scalar or one per wire (6,) (default ``ws.sigma_r``); wire errors are independent.
    ``Cov = J^-1 diag(sigma_r^2) J^-T`` with ``J = d r / d xi``.  A single pose gives (6, 6).
    Raises DataError at (near-)singular configurations, where the pose is not determined.
    """
    T, single = _as_poses(T_w_T)
    s = np.broadcast_to(np.asarray(ws.sigma_r if sigma_r is None else sigma_r, dtype=float), (ws.n_wires,))
    if not np.all(np.isfinite(s) & (s >= 0)):
        raise InputError("sigma_r must be finite and non-negative (m)")
    _, J = _wire_jacobian(ws, T)
    cond = np.linalg.cond(J)
    if np.any(~np.isfinite(cond) | (cond > 1e10)):
        raise DataError(f"the wire system is singular at pose row(s) {_rows(~np.isfinite(cond) | (cond > 1e10))}")
    Jinv = np.linalg.inv(J)
    cov = (Jinv * (s * s)[None, None, :]) @ np.swapaxes(Jinv, -1, -2)
    return cov[0] if single else cov


def pose_std(cov: Any) -> tuple[np.ndarray, np.ndarray]:
    """Standard deviations from :func:`pose_covariance`: position (..., 3) in m along the tool
    axes, and rotation (..., 3) in rad about the tool axes."""
    c = np.asarray(cov, dtype=float)
    if c.shape[-2:] != (6, 6):
        raise InputError(f"cov must have shape (..., 6, 6), got {c.shape}")
    sd = np.sqrt(np.maximum(np.diagonal(c, axis1=-2, axis2=-1), 0.0))
    return sd[..., :3], sd[..., 3:]
