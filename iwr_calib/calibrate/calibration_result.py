"""The result of an IWR calibration: the :class:`Calibration` record (everything CAL.json holds), the
fit's covariance carried to the ``full`` tangent (:func:`tangent_covariance`) and the residual statistics
per measured target (:func:`target_fit_statistics`).

Made by :func:`iwr_calib.calibrate.identify.calibrate` and
:func:`iwr_calib.calibrate.identify_forward.calibrate_forward`; :mod:`iwr_calib.calibrate.identify`
re-exports the names here (``from iwr_calib.calibrate.identify import Calibration``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.identifiability import Identifiability
from iwr_calib.calibrate.objectives import Noise, Objective
from iwr_calib.model.geometry import Geometry


@dataclass
class Calibration:
    """The result of :func:`calibrate` (everything CAL.json holds)."""

    robot_name: str
    robot_config: dict
    model: str
    objective: str
    method: str
    noise: Noise
    parameters: tuple
    theta: np.ndarray
    std: np.ndarray
    identifiability: Identifiability
    nominal: Geometry
    geometry: Geometry
    fit: dict
    outliers: list = field(default_factory=list)
    history: list = field(default_factory=list)
    posterior: dict | None = None
    provenance: dict = field(default_factory=dict)
    posterior_samples: object = None   # the mcmc.Posterior after bayes.run_mcmc (not saved in CAL.json)
    targets: tuple = ()                # the declared targets (iwr_calib.measure.targets.Target), if any
    stiffness: np.ndarray | None = None  # s (10,): relative compliances of q1..q4, l1..l6 (loaded data only)
    stations: dict | None = None       # several tracker stations: reference, frames T_M_s, std (identify_forward)
    covariance: dict | None = None     # the fit's covariance in the full tangent at the calibrated geometry

    @property
    def base(self) -> np.ndarray:
        """Pose of the robot base frame S in the measurement frame M (4x4)."""
        return self.geometry.base


def tangent_covariance(em: EM.ErrorModel, theta: np.ndarray, out, extra: tuple = (),
                       covariance: np.ndarray | None = None) -> dict | None:
    """The fit's covariance carried to the ``full`` tangent at the calibrated geometry (right twists of
    its placements, offsets and points: :func:`~iwr_calib.calibrate.errormodels.full_parameters`, then
    the targets'), followed by ``extra`` parameters (compliances, stations) as they are: a
    :func:`~iwr_calib.calibrate.uncertainty.covariance_record` that predictions need only the
    calibrated geometry to use.  ``out``: the engine's :class:`~iwr_calib.calibrate.engine.FitOutcome`
    (``covariance`` replaces its covariance)."""
    from iwr_calib.calibrate.uncertainty import covariance_record

    C = out.covariance if covariance is None else covariance
    if C is None:
        return None
    n = em.n
    T = em.tangent_jacobian(np.asarray(theta, dtype=float)[:n])                       # (n_tan, n)
    names = [p.name for p in EM.FULL] + [p.name for p in EM.target_parameters(em.geometry(theta[:n]))]
    names += [p.name for p in extra]
    M = np.zeros((len(names), len(out.idx)))
    for j, i in enumerate(out.idx):
        if i < n:
            M[:T.shape[0], j] = T[:, i]
        else:
            M[T.shape[0] + (i - n), j] = 1.0
    return covariance_record(names, M @ C @ M.T, out.stats["reduced_chi2"], "full tangent at the calibrated geometry")


def target_fit_statistics(obj: Objective, phys: np.ndarray) -> dict:
    """Residual statistics per measured target (m, rad) over the rows where it was seen."""
    td = obj.data.targets
    assert td is not None  # called only for measured targets
    out, allp, j = {}, [], 0
    for k, tg in enumerate(td.targets):
        seen = td.seen[:, k]
        e = np.linalg.norm(phys[seen, j:j + 3], axis=1)
        allp.append(e)
        d = {"n_seen": int(seen.sum()), "pos_rms_m": float(np.sqrt(np.mean(e**2))) if e.size else None,
             "pos_max_m": float(np.max(e)) if e.size else None}
        if tg.kind == "frame" and e.size:
            d["rot_rms_rad"] = float(np.sqrt(np.mean(np.sum(phys[seen, j + 3:j + 6] ** 2, 1))))
        out[tg.name] = d
        j += tg.dim
    e = np.concatenate(allp)
    return {"targets": out, "pos_rms_m": float(np.sqrt(np.mean(e**2))) if e.size else None}
