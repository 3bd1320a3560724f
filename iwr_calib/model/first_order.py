"""The thesis' FIRST-ORDER DH carriage (Ch. 3.1.2, Eqs. 12-25) and its leg equation (Eqs. 28-29).

This is the thesis' approximation, not the exact kinematics of :mod:`iwr_calib.model.kinematics`.
Each DH link ``A_k = Rz(theta) Tz(d) Tx(a) Rx(alpha)`` with small errors is ``A_k (I + delta_k)``
(Eq. 12-13, 18), where ``delta_k`` is the matrix of Eq. 23 built from (dtheta, dd, da, dalpha) and
the nominal a_k, alpha_k.  Dropping the second- and higher-order products (Eq. 25), the carriage's
end frame {4} (our H) is

    0T4^p = (I + dT^1) 0T4,    dT^1 = sum_k 0A_k delta_k 0A_k^-1,

with ``0A_k`` the nominal frames after link k: affine in the errors, so ``0R4^p`` is not a rotation.
The legs follow Eq. 29: ``(l_i + dl_i) l_i^p = (0R4^p)^-1 [0P5^m - 0P4^p] - (a_i + da_i)`` with
``0P5^m + 0R5^m (b_i + db_i)`` the measured spherical-joint centre; the reading is the norm minus
the leg offset, as in the exact model.  Frame {0} is our S (``T_S_T = base^-1 T_M_T``).

:class:`FirstOrderGeometry` is a :class:`~iwr_calib.model.geometry.Geometry` whose ordinary fields
are the EXACT DH geometry with the same errors (what a calibration file stores and every other
command uses) and which also carries the nominal DH table and the DH errors: the inverse
kinematics (:func:`iwr_calib.model.kinematics.leg_lengths` and the compiled population kernel)
then evaluate Eq. 29 instead of the exact legs.  The forward kinematics of the first-order model
are not defined by the thesis (it identifies with Eq. 30, legs from measured poses): asking for
them is a :class:`~iwr_calib.errors.DataError`.  All values SI.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.model import se3
from iwr_calib.model.geometry import Geometry

__all__ = ["FirstOrderGeometry", "dh_matrix", "delta_basis", "carriage_first_order", "leg_lengths",
           "leg_terms", "DH_COLUMNS"]

#: Columns of the per-link tables: the DH parameters theta, d, a, alpha.
DH_COLUMNS = ("theta", "d", "a", "alpha")


def dh_matrix(theta, d, a, alpha) -> np.ndarray:
    """Paul's DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha) (Eq. 6), broadcast over leading dimensions."""
    theta, d, a, alpha = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (theta, d, a, alpha)))
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, d
    T[..., 3, 3] = 1.0
    return T


def delta_basis(a: float, alpha: float) -> np.ndarray:
    """``(4, 4, 4)``: the matrix delta of Eq. 23 per unit dtheta, dd, da, dalpha (in that order)."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    E = np.zeros((4, 4, 4))
    E[0, 0, 1], E[0, 0, 2], E[0, 1, 0], E[0, 2, 0] = -ca, sa, ca, -sa        # dtheta: rotation (0, sa, ca)
    E[0, 1, 3], E[0, 2, 3] = a * ca, -a * sa
    E[1, 1, 3], E[1, 2, 3] = sa, ca                                          # dd
    E[2, 0, 3] = 1.0                                                         # da
    E[3, 1, 2], E[3, 2, 1] = -1.0, 1.0                                       # dalpha: rotation about x
    return E


def _nominal_frames(dh: np.ndarray, kinds: tuple, q: np.ndarray) -> list[np.ndarray]:
    """Nominal frames ``0A_k`` after links 1..4 ``(N, 4, 4)`` (the joint variable added to theta or d)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    T = np.broadcast_to(np.eye(4), (len(q), 4, 4))
    out = []
    for k in range(4):
        rev = kinds[k] == "revolute"
        T = T @ dh_matrix(dh[k, 0] + (q[:, k] if rev else 0.0), dh[k, 1] + (0.0 if rev else q[:, k]), dh[k, 2],
                          dh[k, 3])
        out.append(T)
    return out


def _error_generators(dh: np.ndarray, kinds: tuple, q: np.ndarray):
    """``G (4, 4, N, 4, 4)``: ``0A_k delta(unit error c of link k) 0A_k^-1`` and the nominal ``0T4 (N, 4, 4)``."""
    frames = _nominal_frames(dh, kinds, q)
    G = np.zeros((4, 4) + frames[0].shape)
    for k, F in enumerate(frames):
        Finv = se3.inv(F)
        G[k] = F[None] @ delta_basis(dh[k, 2], dh[k, 3])[:, None] @ Finv[None]
    return G, frames[-1]


def carriage_first_order(dh: np.ndarray, kinds: tuple, dh_errors: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``0T4^p = (I + dT^1) 0T4`` of Eq. 25, ``(..., N, 4, 4)`` (not rigid), for errors ``(..., 4, 4)``
    (rows: links 1..4; columns :data:`DH_COLUMNS`)."""
    G, T4 = _error_generators(dh, kinds, q)
    dT = np.einsum("...kc,kcnij->...nij", np.asarray(dh_errors, dtype=float), G)
    return (np.eye(4) + dT) @ T4


def leg_terms(dh, kinds, dh_errors, A, B, base, q, T_M_T):
    """The pieces of Eq. 29 for the Jacobian: ``(v, Rinv, y, G, T4)`` with ``v (..., N, 6, 3)`` the leg
    vectors in {4}, ``Rinv = (0R4^p)^-1``, ``y = Rinv (B_i - 0P4^p)`` (so ``v = y - a_i'``)."""
    G, T4 = _error_generators(dh, kinds, q)
    dT = np.einsum("...kc,kcnij->...nij", np.asarray(dh_errors, dtype=float), G)
    T4p = (np.eye(4) + dT) @ T4
    T_S_T = np.linalg.solve(np.asarray(base, dtype=float)[..., None, :, :], np.asarray(T_M_T, dtype=float))
    Bs = np.asarray(B, dtype=float)[..., None, :, :] @ np.swapaxes(T_S_T[..., :3, :3], -1, -2) \
        + T_S_T[..., None, :3, 3]                                            # B_i in {0}, (..., N, 6, 3)
    Rinv = np.linalg.inv(T4p[..., :3, :3])
    y = (Bs - T4p[..., None, :3, 3]) @ np.swapaxes(Rinv, -1, -2)
    v = y - np.asarray(A, dtype=float)[..., None, :, :]
    return v, Rinv, y, G, T4, T_S_T


def leg_lengths(geom: "FirstOrderGeometry", q: np.ndarray, T_M_T: np.ndarray) -> np.ndarray:
    """Leg readings ``(..., N, 6)`` (m) of Eq. 29 for carriage readings ``q`` and measured tool poses."""
    v = leg_terms(geom.dh, geom.kinds, geom.dh_errors, geom.A, geom.B, geom.base, q, T_M_T)[0]
    return np.linalg.norm(v, axis=-1) - np.asarray(geom.leg_offsets)[..., None, :]


@dataclass(frozen=True, eq=False)
class FirstOrderGeometry(Geometry):
    """An exact DH geometry (the ordinary fields) that also carries the first-order carriage of the
    thesis: ``dh (4, 4)`` the nominal DH table (rows links 1..4, columns :data:`DH_COLUMNS`, the
    joint variable's constant part) and ``dh_errors (..., 4, 4)`` the DH errors.  The inverse
    kinematics of this geometry are Eq. 29 (:func:`leg_lengths`); :meth:`exact` drops the
    approximation."""

    dh: np.ndarray = None            # type: ignore[assignment]  # required: set by the error model
    dh_errors: np.ndarray = None     # type: ignore[assignment]  # required: set by the error model

    def exact(self) -> Geometry:
        """The exact DH geometry with the same errors (what CAL.json stores)."""
        from dataclasses import fields

        return Geometry(**{f.name: getattr(self, f.name) for f in fields(Geometry)})
