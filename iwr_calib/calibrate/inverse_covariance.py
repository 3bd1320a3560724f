"""The covariance of the IWR's inverse (legs) estimator: the measured poses' noise carried through it.

The inverse objective (the thesis' Eq. 30) computes leg readings from the MEASURED tool poses, so
the residuals' noise is not the stated ``sigma_leg`` of independent legs but the pose noise seen
through the inverse kinematics: per pose, ``Sigma_r = Q Sigma_xi Q^T`` with ``Q = J_X / sigma_leg``
(``J_X`` the legs' derivative w.r.t. the measured pose's local twist,
:func:`iwr_calib.model.kinematics.platform_jacobian`) and ``Sigma_xi = diag(sigma_p^2 I, sigma_r^2 I)``
(position noise in M is isotropic, so the same in T; a tracker's anisotropic position covariance
is rotated into T).  The least-squares estimate ``theta = A^-1 J^T r`` (``A = J^T J``) then has
the sandwich covariance ``A^-1 (sum_i J_i^T Sigma_r,i J_i) A^-1``, scaled by the ratio of the fit's
chi-square to its expectation under that noise, ``trace((I - H) Sigma_r)``.  Used for the
uncertainty of predictions; the parameters' ``std`` keep the classical ``(J^T J)^-1 s2`` of the
thesis' tables.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.model import kinematics as K
from iwr_calib.model import se3


def pose_noise(noise, T: np.ndarray) -> np.ndarray:
    """``(N, 6, 6)`` covariance of the measured poses' local twists ``[v, w]`` (in T)."""
    N = len(T)
    S = np.zeros((N, 6, 6))
    cov_fn = getattr(noise, "covariance", None)
    if callable(cov_fn):                                     # a tracker: its covariance in M, rotated into T
        R = T[:, :3, :3]
        S[:, :3, :3] = np.swapaxes(R, 1, 2) @ cov_fn(T[:, :3, 3]) @ R
    else:
        S[:, :3, :3] = noise.position ** 2 * np.eye(3)
    S[:, 3:, 3:] = noise.rotation ** 2 * np.eye(3)
    return S


def inverse_covariance(problem, theta: np.ndarray, idx, noise, reduced_chi2_classic: float,
                       prior_std: np.ndarray | None = None) -> np.ndarray | None:
    """The sandwich covariance (module docstring) of the fitted parameters ``idx`` of an inverse
    :class:`~iwr_calib.calibrate.problem.ModelProblem` (its kept poses), or None when singular."""
    obj = problem.objective
    d = obj.data
    geom = problem.em.geometry(theta)
    T_M_H = K.carriage_poses(geom, d.q)
    X = se3.inv(T_M_H) @ d.T_M_T                                   # measured T in H
    Q = K.platform_jacobian(geom, X) / obj.noise.leg                 # (N, 6 legs, 6 twist)
    Sr = Q @ pose_noise(noise, d.T_M_T) @ np.swapaxes(Q, 1, 2)       # (N, 6, 6) residual covariance
    J = problem.jacobian(theta)[:, idx].reshape(d.n, 6, len(idx))
    A = np.einsum("nik,nil->kl", J, J)
    if prior_std is not None:
        w = 1.0 / np.asarray(prior_std, dtype=float)[idx]
        A = A + np.diag(w ** 2)
    try:
        Ainv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return None
    B = np.einsum("nik,nij,njl->kl", J, Sr, J)
    C = Ainv @ B @ Ainv
    r = problem.residuals(theta)
    chi2 = float(r @ r)
    # E[r^T r] = trace(Sigma_r) - trace(A^-1 J^T Sigma_r J) for the linearised fit
    expected = float(np.einsum("nii->", Sr)) - float(np.trace(Ainv @ B))
    scale = chi2 / expected if expected > 0 else reduced_chi2_classic
    return C * scale
