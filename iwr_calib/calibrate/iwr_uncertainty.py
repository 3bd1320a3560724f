"""The uncertainty of the IWR's predicted poses, from a calibration's parameter covariance.

:func:`prediction_covariances` propagates CAL.json's ``covariance`` (stored in the full tangent at the
calibrated geometry; under load with the compliances) through the IWR's pose model
(:class:`~iwr_calib.calibrate.iwr_poses.IWRPoseModel`) to the tool and the targets
(:mod:`iwr_calib.calibrate.uncertainty`).  SI: positions in M (m^2), rotations in T (rad^2).
Used by the IWR family's ``predict --uncertainty`` and by the report's 95 % radius map.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["measured_rotations", "prediction_covariances"]


def measured_rotations(cal) -> bool:
    """Whether the calibration's data measured orientations (full poses, wires or frame targets)."""
    fit = cal.data.get("fit") or {}
    return cal.data.get("objective") == "inverse" or fit.get("rot_rms_rad") is not None or \
        "frame" in tuple(cal.geometry.target_kinds)


def prediction_covariances(cal, readings: np.ndarray, wrench: np.ndarray | None = None, spec=None) -> dict:
    """Covariances of the predicted tool and target poses from the calibration's parameter covariance
    (:mod:`iwr_calib.calibrate.uncertainty`): ``tool_position (N, 3, 3)`` in M (m^2), ``tool_rotation
    (N, 3, 3)`` in T (rad^2; None for a position-only calibration), ``target_position (N, K, 3, 3)``,
    ``target_rotation``.  The pose model is the full model around the calibrated geometry, in whose
    tangent CAL.json stores the covariance (under load: with the compliances)."""
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.calibrate.iwr_poses import IWRCompliance, IWRPoseModel
    from iwr_calib.calibrate.loads import LoadedPoseModel, has_loads
    from iwr_calib.calibrate.uncertainty import stored_covariance, pose_covariances, read_covariance

    record = stored_covariance(cal)
    em = EM.make_error_model("full", cal.geometry, cal.robot_config)
    readings = np.asarray(readings, dtype=float)
    loaded = has_loads(wrench)
    s = cal.stiffness if cal.stiffness is not None else np.zeros(10)
    out: dict = {}
    for tool_only in (True, False):
        if not tool_only and not cal.geometry.n_targets:
            out["target_position"], out["target_rotation"] = np.zeros((len(readings), 0, 3, 3)), None
            continue
        model: Any = IWRPoseModel(em, readings[:, :4], readings[:, 4:], tool_only=tool_only)
        theta = em.zero()
        if loaded:
            model = LoadedPoseModel(model, np.asarray(wrench, dtype=float), IWRCompliance(spec))
            theta = np.concatenate([theta, s])
        T, G = model.target_jacobian(theta)
        C = read_covariance(record, [p.name for p in model.parameters])
        Sp, Sr = pose_covariances(T, G, C)
        if tool_only:
            out["tool_position"], out["tool_rotation"] = Sp[:, 0], Sr[:, 0] if measured_rotations(cal) else None
        else:
            frames = np.array([k == "frame" for k in cal.geometry.target_kinds])
            out["target_position"], out["target_rotation"] = Sp, (Sr if frames.any() else None)
    return out
