"""The IWR under load: elastostatics in the ten actuated joints, exact, batched, with Jacobians.

The model (issue 25's contract; ``docs/stiffness.md``):

* an external wrench ``W = (f, m)`` acts on the platform, components in the tool frame T, moment
  about T's origin (N, N m), one row per pose;
* each actuated joint j (q1..q4, l1..l6) carries ``tau_j = f . v_j + m . w_j``, where
  ``(v_j, w_j)`` (:func:`actuated_twists`) is the tool's body twist (in T) per unit motion of
  reading j with the other nine held, at the UNLOADED readings (the controller's set-points);
* joint j yields by ``tau_j c_j`` (``c_j = 1/k_j``, the legs' k from Eq. 26 at the unloaded
  stroke; :func:`iwr_calib.model.stiffness.joint_compliances`), in the direction the load pushes
  it (the load does positive work);
* the loaded pose is the exact forward kinematics (:func:`iwr_calib.model.kinematics.tool_poses`)
  at the yielded readings.  To first order the deflection is ``Z C Z^T W``, the thesis' Eq. 23
  (carriage, ``G lambda^-1 G^T F``) plus Eq. 27 (hexapod, ``K^-1 W``, ``K = H^T K_cyl H``).

A pose whose wrench is exactly zero gets today's ``tool_poses`` result bit for bit.  One geometry
(no population), N poses, no loop over poses.  SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.errors import ClosureError, DataError
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.cylinders import CylinderSpec, cylinder_stiffness
from iwr_calib.model.geometry import Geometry
from iwr_calib.model.stiffness import (N_STIFFNESS, STIFFNESS_NAMES, StiffnessSpec, StiffnessValues, joint_compliances,
                                       leg_compliance_stroke_derivative, s_from_stiffness, stiffness_from_s)

__all__ = ["CylinderSpec", "LoadedJacobians", "LoadedState", "N_STIFFNESS", "STIFFNESS_NAMES", "StiffnessSpec",
           "StiffnessValues", "actuated_twists", "cylinder_stiffness", "joint_compliances", "loaded_jacobians",
           "loaded_readings", "loaded_tool_poses", "s_from_stiffness", "stiffness_from_s", "yielded_readings"]


def _unit_twists(geom: Geometry) -> list[np.ndarray]:
    """The local twist ``[v, w]`` of each carriage joint per unit value (its axis)."""
    out = []
    for k in range(4):
        u = np.zeros(6)
        if geom.kinds[k] == "prismatic":
            u[:3] = geom.axes[k]
        else:
            u[3:] = geom.axes[k]
        out.append(u)
    return out


def actuated_twists(geom: Geometry, q: np.ndarray, legs: np.ndarray,
                    fk: K.ForwardResult | None = None) -> np.ndarray:
    """Body twists of T (in T, ``[v, w]``) per unit reading q1..q4, l1..l6, the other nine held, ``(N, 6, 10)``.

    Carriage column j: the twist of joint j's axis carried to T, ``Ad(T_M_T^-1 F_j) u_j`` (the
    legs held, the platform moves rigidly with H).  Leg column i: column i of ``J^-1``, with
    ``J = d legs / d(local twist of T)`` (:func:`~iwr_calib.model.kinematics.platform_jacobian`).
    Units: m and rad per m (q1, q2, legs) or per rad (q3, q4).  ``fk`` is the forward kinematics
    at these readings (computed when None; it must have converged).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if fk is None:
        fk = K.tool_poses(geom, q, legs)
    frames = K.carriage_frames(geom, q)
    T_inv = se3.inv(fk.T_M_T)
    Z = np.empty(fk.T_M_T.shape[:-2] + (6, N_STIFFNESS))
    for k, u in enumerate(_unit_twists(geom)):
        Z[..., :, k] = se3.adjoint(T_inv @ frames[k]) @ u
    Z[..., :, 4:] = np.linalg.inv(K.platform_jacobian(geom, fk.T_H_T))
    return Z


def _wrench(wrench: np.ndarray, n: int) -> np.ndarray:
    W = np.asarray(wrench, dtype=float)
    if W.shape not in ((6,), (n, 6)):
        raise ValueError(f"wrench must be (6,) or ({n}, 6) [fx, fy, fz, mx, my, mz], got shape {W.shape}")
    W = np.broadcast_to(W, (n, 6))
    bad = ~np.all(np.isfinite(W), axis=1)
    if np.any(bad):
        raise DataError(f"wrench of pose {int(np.argmax(bad))} (0-based) is not finite: {W[np.argmax(bad)].tolist()}")
    return W


@dataclass
class LoadedState:
    """The yielded joints of N poses under load (SI; columns q1..q4, l1..l6).

    ``q (N, 4)``, ``legs (N, 6)``: the loaded (yielded) readings; ``tau (N, 10)``: the joints'
    generalised forces (N for q1, q2 and the legs, N m for q3, q4); ``compliance``, ``compliance_ds``
    ``(N, 10)``: c and dc/ds (NaN in the leg columns of poses without load); ``twists (N, 6, 10)``:
    :func:`actuated_twists` at the unloaded readings (NaN without load); ``unloaded``: the forward
    kinematics at the unloaded readings ``q0``, ``legs0``; ``wrench (N, 6)``; ``loaded_rows (N,)``:
    poses whose readings moved (nonzero yield).
    """

    q: np.ndarray
    legs: np.ndarray
    q0: np.ndarray
    legs0: np.ndarray
    tau: np.ndarray
    compliance: np.ndarray
    compliance_ds: np.ndarray
    twists: np.ndarray
    unloaded: K.ForwardResult
    wrench: np.ndarray
    loaded_rows: np.ndarray


def yielded_readings(geom: Geometry, q: np.ndarray, legs: np.ndarray, wrench: np.ndarray, compliance: np.ndarray,
                     unloaded: K.ForwardResult) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The contract's yield for given compliances ``(N, 10)`` (e.g. one subsystem set to zero).

    Returns ``(q_loaded, legs_loaded, tau, twists)``; poses whose ``unloaded`` kinematics did not
    converge, or without load, keep their readings (``tau`` 0 without load, NaN unconverged).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    legs = np.atleast_2d(np.asarray(legs, dtype=float))
    W = _wrench(wrench, len(q))
    ok = unloaded.converged & np.any(W != 0, axis=1)
    Z = np.full((len(q), 6, N_STIFFNESS), np.nan)
    tau = np.where(unloaded.converged[:, None], 0.0, np.nan) * np.ones((1, N_STIFFNESS))
    if np.any(ok):
        fk_ok = K.ForwardResult(T_M_T=unloaded.T_M_T[ok], T_H_T=unloaded.T_H_T[ok], converged=unloaded.converged[ok],
                                residual=unloaded.residual[ok], iterations=unloaded.iterations)
        Z[ok] = actuated_twists(geom, q[ok], legs[ok], fk_ok)
        tau[ok] = np.einsum("naj,na->nj", Z[ok], W[ok])
    dr = np.where(ok[:, None], compliance * np.where(ok[:, None], tau, 0.0), 0.0)
    r = np.hstack([q, legs])
    r_loaded = np.where(dr == 0, r, r + dr)     # no yield: the readings' own bits
    return r_loaded[:, :4], r_loaded[:, 4:], tau, Z


def loaded_readings(geom: Geometry, q: np.ndarray, legs: np.ndarray, wrench: np.ndarray,
                    s: np.ndarray | None = None, spec: StiffnessSpec | None = None, *,
                    unloaded: K.ForwardResult | None = None, T_M_T0: np.ndarray | None = None,
                    tol: float = 1e-12, max_iter: int = 50, what: str = "leg readings",
                    compliance: np.ndarray | None = None) -> LoadedState:
    """The yielded readings of unloaded set-points ``q (N, 4)``, ``legs (N, 6)`` under ``wrench (N, 6)``.

    ``wrench`` rows are ``[fx, fy, fz, mx, my, mz]`` in T, moment about T's origin (N, N m), or one
    row for all poses; ``s (10,)`` the stiffness parameters (None: nominal ``spec``, default
    :class:`StiffnessSpec`).  ``unloaded`` (the forward kinematics at the set-points) is computed
    with ``T_M_T0``, ``tol``, ``max_iter`` when not given.  A loaded pose with a leg stroke
    outside the cylinder raises :class:`DataError` (``what`` names the readings).  ``compliance
    (N, 10)`` replaces the compliances of ``s`` and ``spec`` (e.g. zeros for a rigid subsystem; its
    ``compliance_ds`` is then NaN).
    """
    spec = StiffnessSpec() if spec is None else spec
    q = np.atleast_2d(np.asarray(q, dtype=float))
    legs = np.atleast_2d(np.asarray(legs, dtype=float))
    W = _wrench(wrench, len(q))
    if unloaded is None:
        unloaded = K.tool_poses(geom, q, legs, T_M_T0, tol=tol, max_iter=max_iter, raise_on_failure=False)
    rows = np.any(W != 0, axis=1)
    if compliance is None:
        c, dc = joint_compliances(legs, s, spec, what=what, rows=rows)
    else:
        c = np.broadcast_to(np.asarray(compliance, dtype=float), (len(q), N_STIFFNESS))
        dc = np.full((len(q), N_STIFFNESS), np.nan)
    qL, legsL, tau, Z = yielded_readings(geom, q, legs, W, c, unloaded)
    moved = np.any(np.hstack([qL, legsL]) != np.hstack([q, legs]), axis=1)
    return LoadedState(q=qL, legs=legsL, q0=q, legs0=legs, tau=tau, compliance=c, compliance_ds=dc, twists=Z, unloaded=unloaded,
                       wrench=W, loaded_rows=moved)


def _solve_loaded(geom: Geometry, state: LoadedState, tol: float, max_iter: int) -> K.ForwardResult:
    """Forward kinematics at the loaded readings, warm-started from the unloaded platform pose;
    poses that did not move keep the unloaded result (bit for bit)."""
    base = state.unloaded
    out = K.ForwardResult(T_M_T=base.T_M_T.copy(), T_H_T=base.T_H_T.copy(), converged=base.converged.copy(),
                          residual=base.residual.copy(), iterations=base.iterations)
    idx = np.flatnonzero(state.loaded_rows & base.converged)
    if len(idx):
        T_M_H = K.carriage_poses(geom, state.q[idx])
        res = K.solve_platform(geom, state.legs[idx], base.T_H_T[idx], tol=tol, max_iter=max_iter)
        T = T_M_H @ res.T_H_T
        out.T_M_T[idx], out.T_H_T[idx] = T, res.T_H_T
        out.converged[idx] = res.converged & np.all(np.isfinite(T), axis=(-2, -1))
        out.residual[idx] = res.residual
        out.iterations = max(base.iterations, res.iterations)
    return out


def loaded_tool_poses(geom: Geometry, q: np.ndarray, legs: np.ndarray, wrench: np.ndarray,
                      s: np.ndarray | None = None, spec: StiffnessSpec | None = None, T_M_T0: np.ndarray | None = None,
                      *, tol: float = 1e-12, max_iter: int = 50, raise_on_failure: bool = True,
                      state: LoadedState | None = None) -> K.ForwardResult:
    """Tool poses ``T_M_T (N, 4, 4)`` under load: exact forward kinematics at the yielded readings.

    Arguments as :func:`loaded_readings` (``T_M_T0`` warm-starts the unloaded solve exactly as
    :func:`~iwr_calib.model.kinematics.tool_poses` does); ``state`` reuses a computed
    :class:`LoadedState`.  A zero wrench returns ``tool_poses(geom, q, legs, T_M_T0, ...)`` bit for
    bit; ``raise_on_failure`` raises :class:`ClosureError` naming unclosed poses, as there.
    """
    if state is None:
        state = loaded_readings(geom, q, legs, wrench, s, spec, T_M_T0=T_M_T0, tol=tol, max_iter=max_iter)
    out = _solve_loaded(geom, state, tol, max_iter)
    if raise_on_failure and not np.all(out.converged):
        idx = np.flatnonzero(~out.converged).tolist()
        raise ClosureError(f"forward kinematics under load did not converge for {len(idx)} pose(s) (0-based: "
                           f"{idx[:10]}{' ...' if len(idx) > 10 else ''}); readings outside the workspace?")
    return out


# ---------------------------------------------------------------------------------------------- Jacobians


@dataclass
class LoadedJacobians:
    """Jacobians of the loaded tool pose, as body twists of the loaded T (in T) per unit parameter.

    ``s (N, 6, 10)``: per unit stiffness parameter s_j; ``readings (N, 6, 10)``: per unit unloaded
    reading q1..q4, l1..l6 (m, rad); ``loaded_twists (N, 6, 10)``: :func:`actuated_twists` at the
    loaded readings (the tangent of the forward kinematics there); ``poses``: the loaded poses.
    """

    s: np.ndarray
    readings: np.ndarray
    loaded_twists: np.ndarray
    poses: K.ForwardResult
    state: LoadedState


def _ad_pairs(Z: np.ndarray, W: np.ndarray) -> np.ndarray:
    """``P[n, j, k] = W^T ad(Z_k) Z_j`` for j = 0..3 (carriage columns), k = 0..9, ``(N, 4, 10)``.

    ad([v, w]) = [[w x, v x], [0, w x]], so W^T ad(Z_k) Z_j = f.(w_k x v_j + v_k x w_j) + m.(w_k x w_j)."""
    v, w = np.swapaxes(Z[:, :3], 1, 2), np.swapaxes(Z[:, 3:], 1, 2)      # (N, 10, 3)
    f, m = W[:, None, None, :3], W[:, None, None, 3:]
    vj, wj = v[:, :4, None, :], w[:, :4, None, :]
    vk, wk = v[:, None, :, :], w[:, None, :, :]
    return (np.sum(f * (np.cross(wk, vj) + np.cross(vk, wj)), -1) + np.sum(m * np.cross(wk, wj), -1))


def _dtau_dreadings(geom: Geometry, state: LoadedState, rows: np.ndarray) -> np.ndarray:
    """``d tau_j / d r_k (n, 10, 10)`` at the unloaded readings of ``rows`` (W held).

    Carriage j: Z_j = Ad(T^-1 F_j) u_j is unchanged by the joints k <= j (they move F_j and T
    together) and changes by -ad(Z_k) Z_j for k > j.  Legs: Z_legs = J(X)^-1 depends on the legs
    only; d(J^-1)/dl_k = -J^-1 (D_{e_k} J) J^-1 along e_k = Z_{l_k}, with the row derivative
    d w_i = (I - w_i w_i^T)(v + omega x a_i) / |A_i B_i| (a_i: A_i in T).
    """
    Z, W, tau = state.twists[rows], state.wrench[rows], state.tau[rows]
    X = state.unloaded.T_H_T[rows]
    n = len(Z)
    D = np.zeros((n, N_STIFFNESS, N_STIFFNESS))
    later = np.arange(N_STIFFNESS)[None, :] > np.arange(4)[:, None]               # k > j
    D[:, :4, :] = np.where(later, -_ad_pairs(Z, W), 0.0)
    R, p = X[:, :3, :3], X[:, :3, 3]
    a = np.einsum("nji,nkj->nki", R, geom.A[None, :, :] - p[:, None, :])          # A_i in T (n, 6, 3)
    d = geom.B[None] - a                                                         # A_i -> B_i in T
    length = np.linalg.norm(d, axis=-1)
    u = d / length[..., None]
    Jinv = Z[:, :, 4:]                                                           # (n, 6, 6) [twist, leg]
    v_e, w_e = np.swapaxes(Jinv[:, :3], 1, 2), np.swapaxes(Jinv[:, 3:], 1, 2)    # (n, k, 3)
    dd = v_e[:, :, None, :] + np.cross(w_e[:, :, None, :], a[:, None, :, :])     # (n, k, i, 3)
    dw = (dd - np.sum(dd * u[:, None], -1)[..., None] * u[:, None]) / length[:, None, :, None]
    dJ = np.concatenate([dw, np.cross(np.broadcast_to(geom.B, dw.shape), dw)], axis=-1)   # (n, k, i, 6)
    # d tau_legs,j / d l_k = -(tau_legs^T dJ_k J^-1)_j
    D[:, 4:, 4:] = -np.einsum("ni,nkia,naj->njk", tau[:, 4:], dJ, Jinv)
    return D


def loaded_jacobians(geom: Geometry, q: np.ndarray, legs: np.ndarray, wrench: np.ndarray,
                     s: np.ndarray | None = None, spec: StiffnessSpec | None = None, *,
                     state: LoadedState | None = None, poses: K.ForwardResult | None = None,
                     T_M_T0: np.ndarray | None = None, tol: float = 1e-12, max_iter: int = 50) -> LoadedJacobians:
    """Exact Jacobians of the loaded tool pose w.r.t. ``s`` and the (unloaded) readings.

    * ``s``: ``Z_L[:, :, j] * dc_j/ds_j * tau_j`` with ``Z_L`` the :func:`actuated_twists` at the
      loaded readings (tau does not depend on s: exact);
    * readings: ``Z_L (I + diag(dc/dr tau) + diag(c) dtau/dr)``, the legs' compliance changing with
      their stroke and tau with the configuration (exact, :func:`_dtau_dreadings`).
    * geometry (not computed here): the exact part is the forward-kinematics tangent at the LOADED
      readings with tau held, i.e. the calibration's unloaded pose Jacobian evaluated at
      ``state.q, state.legs``; neglected is ``Z_L diag(c) dtau/dgeometry``, the change of the joint
      loads with the geometry (relative size |deflection| x |geometry error| / lever arm; the
      bound measured in tests/test_elastostatics.py and docs/stiffness.md).

    ``state`` (from :func:`loaded_readings` with the same ``s`` and ``spec``) and ``poses`` (from
    :func:`loaded_tool_poses`) reuse computed results.  Poses must have converged
    (:class:`ClosureError` otherwise).
    """
    if state is None:
        state = loaded_readings(geom, q, legs, wrench, s, spec, T_M_T0=T_M_T0, tol=tol, max_iter=max_iter)
    elif np.any(np.isnan(state.compliance_ds[:, :4])):
        raise ValueError("loaded_jacobians needs a state of loaded_readings with s and spec (not a compliance override)")
    spec = StiffnessSpec() if spec is None else spec
    if poses is None:
        poses = loaded_tool_poses(geom, q, legs, wrench, s, spec, state=state, tol=tol, max_iter=max_iter)
    elif not np.all(poses.converged):
        raise ClosureError("loaded_jacobians needs closed loaded poses")
    Z_L = actuated_twists(geom, state.q, state.legs, poses)
    n = len(state.q)
    tau = np.where(np.isfinite(state.tau), state.tau, 0.0)
    J_s = Z_L * np.where(tau != 0, state.compliance_ds * tau, 0.0)[:, None, :]
    dr = np.broadcast_to(np.eye(N_STIFFNESS), (n, N_STIFFNESS, N_STIFFNESS)).copy()
    rows = state.loaded_rows
    if np.any(rows):
        dc_dl = leg_compliance_stroke_derivative(state.legs0[rows], s, spec)
        dr[rows, 4:, 4:] += np.einsum("nj,jk->njk", dc_dl * tau[rows, 4:], np.eye(6))
        dr[rows] += state.compliance[rows][:, :, None] * _dtau_dreadings(geom, state, rows)
    return LoadedJacobians(s=J_s, readings=Z_L @ dr, loaded_twists=Z_L, poses=poses, state=state)
