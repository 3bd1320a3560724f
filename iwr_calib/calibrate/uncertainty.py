"""The uncertainty of every prediction: the calibration's parameter covariance carried to predicted poses.

The fit's covariance ``C`` of the identified parameters (:mod:`iwr_calib.calibrate.engine`: the
linearised ``(J^T J)^-1`` at the optimum, scaled by the reduced chi-square ``s2``; see
:func:`covariance_record`) is carried to a predicted target (or tool) pose by the pose model's
local twists per parameter ``G (6, n)``: the position's covariance in M is
``R G_v C G_v^T R^T`` (``G_v`` the translation rows, ``R`` the predicted rotation), the
rotation's ``G_w C G_w^T`` (a rotation vector in the predicted frame, rad^2).  Linear in the
parameters' errors: exact to first order, as the fit's covariance itself.

The 95 % ellipsoid of a predicted point holds ``e^T Sigma^-1 e <= 7.815`` (chi-square with 3
degrees of freedom); :func:`mahalanobis2` and :func:`coverage` check the prediction against
held-out errors (true ones, or measured ones with the measurement's own covariance added).
"""

from __future__ import annotations

import numpy as np

#: 95 % quantile of the chi-square distribution with 3 degrees of freedom.
CHI2_3_95 = 7.814727903251178

#: Why the covariance is scaled by the reduced chi-square (said in CAL.json and by validate).
SCALED_WHY = ("the covariance is (J^T J)^-1 of the residuals weighted by the stated noise, times the reduced "
              "chi-square s2 of the fit: with the right noise s2 is about 1 and the scaling changes nothing; when the "
              "stated noise is off (or the model misses an effect), s2 measures by how much, and scaling keeps the "
              "predicted uncertainty true to the residuals' actual scatter instead of the stated one")


def covariance_record(names, C: np.ndarray | None, s2: float, coordinates: str) -> dict | None:
    """CAL.json's ``covariance``: parameter names, the matrix (SI), how it was scaled and why."""
    if C is None:
        return None
    C = np.asarray(C, dtype=float)
    return {"coordinates": coordinates, "parameters": list(names), "matrix": [[float(x) for x in row] for row in C],
            "scaled_by_reduced_chi2": float(s2), "why": SCALED_WHY}


def read_covariance(record: dict, names) -> np.ndarray:
    """The covariance of a CAL.json record reordered to ``names`` (parameters it lacks: zero rows)."""
    pos = {n: i for i, n in enumerate(record["parameters"])}
    M = np.asarray(record["matrix"], dtype=float)
    idx = [pos.get(n, -1) for n in names]
    C = np.zeros((len(names), len(names)))
    ok = np.array([i >= 0 for i in idx])
    sel = np.array([i for i in idx if i >= 0], dtype=int)
    C[np.ix_(ok, ok)] = M[np.ix_(sel, sel)]
    return C


def pose_covariances(T: np.ndarray, G: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(position covariance in M (..., 3, 3), rotation covariance in the pose's frame (..., 3, 3))``
    of poses ``T (..., 4, 4)`` with local twists per parameter ``G (..., 6, n)`` and covariance ``C (n, n)``."""
    Gv = T[..., :3, :3] @ G[..., :3, :]
    Gw = G[..., 3:, :]
    return Gv @ C @ np.swapaxes(Gv, -1, -2), Gw @ C @ np.swapaxes(Gw, -1, -2)


def joint_position_covariance(T: np.ndarray, G: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The joint covariance ``(N, 3, N, 3)`` (m^2, in M) of the positions of poses ``T (N, 4, 4)`` with local
    twists per parameter ``G (N, 6, n)`` and parameter covariance ``C (n, n)``: block ``[i, :, j, :]`` is
    ``(R_i G_v,i) C (R_j G_v,j)^T``, the cross-covariance of the predicted positions i and j (the
    diagonal blocks are :func:`pose_covariances`' position covariances).  Two predictions share the
    parameters' errors, so their errors are correlated: what a predicted distance needs."""
    A = T[:, :3, :3] @ G[:, :3, :]                     # (N, 3, n): position in M per unit parameter
    S = np.einsum("iak,kl,jbl->iajb", A, np.asarray(C, dtype=float), A)
    return 0.5 * (S + S.transpose(2, 3, 0, 1))        # exactly symmetric (the sums' rounding is not)


def mahalanobis2(e: np.ndarray, S: np.ndarray) -> np.ndarray:
    """``e^T S^-1 e`` of errors ``e (..., 3)`` under covariances ``S (..., 3, 3)`` (NaN where singular)."""
    out = np.full(e.shape[:-1], np.nan)
    ok = np.all(np.isfinite(e), axis=-1) & np.all(np.isfinite(S), axis=(-2, -1))
    if np.any(ok):
        try:
            sol = np.linalg.solve(S[ok], e[ok][..., None])[..., 0]
            out[ok] = np.sum(e[ok] * sol, axis=-1)
        except np.linalg.LinAlgError:
            pinv = np.linalg.pinv(S[ok])
            out[ok] = np.einsum("ni,nij,nj->n", e[ok], pinv, e[ok])
    return out


def coverage(d2: np.ndarray) -> dict:
    """Summary of squared Mahalanobis distances: their mean (3 when the covariance is right), the share
    inside the 95 % ellipsoid (0.95), the count."""
    d2 = np.asarray(d2, dtype=float)
    d2 = d2[np.isfinite(d2)]
    if not d2.size:
        return {"n": 0, "mean_mahalanobis2": None, "inside_95": None}
    return {"n": int(d2.size), "mean_mahalanobis2": float(np.mean(d2)), "inside_95": float(np.mean(d2 <= CHI2_3_95))}


def radius_95(S: np.ndarray) -> np.ndarray:
    """Largest semi-axis of the 95 % ellipsoid of covariances ``S (..., 3, 3)`` (m)."""
    w = np.linalg.eigvalsh(S)
    return np.sqrt(CHI2_3_95 * np.maximum(w[..., -1], 0.0))


def noise_from_dict(d: dict | None):
    """The stated noise of a CAL.json ``noise`` record (isotropic, or a tracker's), None when absent."""
    if not d:
        return None
    if d.get("kind") == "tracker":
        from iwr_calib.measure.tracker import TrackerNoise

        return TrackerNoise(float(d["along_m"]), float(d["across_rad"]), rotation=float(d["rotation_rad"]),
                            leg=float(d["leg_m"]))
    from iwr_calib.measure.dataset import Noise

    return Noise(leg=float(d.get("leg_m", 3e-6)), position=float(d.get("position_m", 3e-6)),
                 rotation=float(d.get("rotation_rad", 3e-6)))


def measurement_covariance(noise, points: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` covariance of measured points (in their instrument's frame) under ``noise``."""
    cov = getattr(noise, "covariance", None)
    p = np.asarray(points, dtype=float)
    if callable(cov):
        flat = np.where(np.isfinite(p), p, 1.0).reshape(-1, 3)
        return cov(flat).reshape(p.shape + (3,))
    return np.broadcast_to(noise.position ** 2 * np.eye(3), p.shape + (3,)).copy()


def stored_covariance(cal, what: str = "--uncertainty") -> dict:
    """CAL.json's ``covariance`` block of a loaded calibration ``cal`` (``.data``, ``.path``); a one-line
    :class:`~iwr_calib.errors.ConfigError` saying that ``what`` needs it when the file has none."""
    from iwr_calib.errors import ConfigError

    record = cal.data.get("covariance")
    if not record:
        raise ConfigError(f"{cal.path}: {what} needs the calibration's parameter covariance, which this file does not "
                          "hold (made by an older release, or the fit's covariance was singular); calibrate again")
    return record
