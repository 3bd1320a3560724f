"""The IWR's pose model: its targets' poses in M for readings and an error model, with Jacobians.

The :class:`~iwr_calib.calibrate.loads.ReadingsPoseModel` of the IWR (the forward objective's
kinematics, re-evaluable at other readings): exact closed-loop forward kinematics
(:func:`iwr_calib.model.kinematics.tool_poses`) of the error model's geometry, its targets'
poses ``T_M_T @ placement_k`` (or the tool frame T itself when no targets are declared), and
local twists per parameter (:func:`~iwr_calib.calibrate.objectives.forward_tangent` composed with
the error model's tangent map) and per reading (the offset columns of the same tangent).
"""

from __future__ import annotations

import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.objectives import READING_COLUMNS, forward_tangent, target_twists
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3


class IWRPoseModel:
    """Targets' poses of an error model ``em`` at readings ``q (n, 4)``, ``legs (n, 6)`` (module docstring).

    ``tool_only``: the instrument measures T itself (one target, the identity); ``T0``: poses that
    warm-start the forward kinematics (the measured ones, or the unloaded ones under load).
    """

    def __init__(self, em: EM.ErrorModel, q: np.ndarray, legs: np.ndarray, *, tool_only: bool,
                 T0: np.ndarray | None = None):
        self.em = em
        self.q, self.legs = np.atleast_2d(np.asarray(q, dtype=float)), np.atleast_2d(np.asarray(legs, dtype=float))
        self.tool_only, self.T0 = tool_only, T0
        self._cache: tuple | None = None
        self._eps: tuple | None = None

    @property
    def parameters(self):
        return self.em.parameters

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def readings(self) -> np.ndarray:
        return np.concatenate([self.q, self.legs], axis=1)

    def with_readings(self, readings: np.ndarray) -> IWRPoseModel:
        """The same model at other readings, warm-started from this one's last poses."""
        r = np.asarray(readings, dtype=float)
        T0 = self._cache[2].T_M_T if self._cache is not None and self._cache[2].T_M_T.ndim == 3 else self.T0
        return IWRPoseModel(self.em, r[:, :4], r[:, 4:], tool_only=self.tool_only, T0=T0)

    def subset(self, idx) -> IWRPoseModel:
        idx = np.asarray(idx)
        return IWRPoseModel(self.em, self.q[idx], self.legs[idx], tool_only=self.tool_only,
                            T0=None if self.T0 is None else self.T0[idx])

    def _forward(self, theta: np.ndarray):
        key = np.asarray(theta, dtype=float).tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1], self._cache[2]
        geom = self.em.geometry(theta)
        fk = K.tool_poses(geom, self.q, self.legs, self.T0, raise_on_failure=False)
        self._cache = (key, geom, fk)
        return geom, fk

    def _targets(self, geom, T: np.ndarray) -> np.ndarray:
        if self.tool_only:
            return T[..., :, None, :, :]
        return T[..., :, None, :, :] @ np.asarray(geom.targets)[..., None, :, :, :]

    def target_poses(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        geom, fk = self._forward(theta)
        return self._targets(geom, fk.T_M_T), fk.converged

    def _tangent(self, theta: np.ndarray):
        """Geometry, poses and the full-tangent twists of T (every pose must close: ClosureError)."""
        key = np.asarray(theta, dtype=float).tobytes()
        if self._eps is not None and self._eps[0] == key:
            return self._eps[1:]
        geom, fk = self._forward(theta)
        if not np.all(fk.converged):
            fk = K.tool_poses(geom, self.q, self.legs, self.T0, raise_on_failure=True)
        self._eps = (key, geom, fk, forward_tangent(geom, self.q, fk))
        return self._eps[1:]

    def _target_twists(self, eps: np.ndarray, geom) -> np.ndarray:
        return eps[:, None] if self.tool_only else target_twists(eps, geom)

    def target_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        geom, fk, eps = self._tangent(theta)
        G = self._target_twists(eps, geom) @ self.em.tangent_jacobian(theta)
        return self._targets(geom, fk.T_M_T), G

    def reading_twists(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        geom, fk = self._forward(theta)
        ok = fk.converged
        nr = len(READING_COLUMNS)
        if np.all(ok):
            geom, fk, eps = self._tangent(theta)
            Z = eps[:, :, READING_COLUMNS]
        else:                       # the closed poses only
            Z = np.zeros((self.n, 6, nr))
            if np.any(ok):
                sub = K.ForwardResult(T_M_T=fk.T_M_T[ok], T_H_T=fk.T_H_T[ok], converged=fk.converged[ok],
                                      residual=fk.residual[ok], iterations=fk.iterations)
                Z[ok] = forward_tangent(geom, self.q[ok], sub)[:, :, READING_COLUMNS]
        if self.tool_only:
            Zt = Z[:, None]
        else:
            Zt = np.stack([se3.adjoint(se3.inv(np.asarray(geom.targets[k]))) @ Z for k in range(geom.n_targets)],
                          axis=1)
        return Z, Zt, ok


class IWRCompliance:
    """The IWR's joint compliances for :class:`~iwr_calib.calibrate.loads.LoadedPoseModel`: q1..q4 with
    ``1/lambda_j = (1 + s_j) / lambda_j,nominal``, the legs by Eq. 26 with ``1/B_h,i = (1 + s_i) / B_h,nominal``
    (:func:`iwr_calib.model.stiffness.joint_compliances`)."""

    def __init__(self, spec):
        self.spec = spec

    @property
    def parameters(self):
        from iwr_calib.calibrate.parameters import Parameter
        from iwr_calib.model.stiffness import STIFFNESS_NAMES

        return tuple(Parameter(name, "compliance") for name in STIFFNESS_NAMES)

    def compliance(self, readings: np.ndarray, s: np.ndarray, rows: np.ndarray):
        from iwr_calib.model.stiffness import joint_compliances

        return joint_compliances(np.asarray(readings)[:, 4:], s, self.spec, rows=rows)
