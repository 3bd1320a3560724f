"""Closed-form registration of the robot base frame S in the measurement frame M.

With the nominal geometry the tool positions predicted in S (forward kinematics of the
readings) and the measured positions in M are two point sets related by ``T_M_S``; Horn/Kabsch
(SVD) gives it in closed form.  Calibration starts from this estimate so a measurement frame
hundreds of millimetres away (the Solidworks data) or a 1 mm base offset does not stop the fit.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.errors import DataError
from iwr_calib.model.geometry import Geometry


def kabsch(p_src: np.ndarray, p_dst: np.ndarray) -> np.ndarray:
    """Rigid transform ``T (4,4)`` minimising sum |T p_src - p_dst|^2 (points (N,3), N >= 3)."""
    p_src, p_dst = np.asarray(p_src, float), np.asarray(p_dst, float)
    cs, cd = p_src.mean(0), p_dst.mean(0)
    H = (p_src - cs).T @ (p_dst - cd)
    s = np.linalg.svd(H, compute_uv=False)
    if s[1] < 1e-9 * max(s[0], 1e-300):
        raise DataError("cannot register the measurement frame: the measured tool positions are (nearly) "
                        "collinear; measure at least 3 well-spread poses")
    return se3.rigid_fit(p_src, p_dst)


def register_base(geom: Geometry, q: np.ndarray, legs: np.ndarray, position_M: np.ndarray) -> np.ndarray:
    """Estimate ``T_M_S`` from readings and measured tool positions (closed form)."""
    g0 = geom.copy(base=np.eye(4))
    fk = K.tool_poses(g0, q, legs, raise_on_failure=False)
    ok = fk.converged
    if ok.sum() < 3:
        raise DataError(f"cannot register the measurement frame: only {int(ok.sum())} poses could be closed "
                        "with the nominal geometry (need 3)")
    src, dst = fk.T_M_T[ok, :3, 3], np.asarray(position_M)[ok]
    T = kabsch(src, dst)
    # one trimming pass: a gross error in a measured position (several mm: a slipped reflector, a
    # mistyped value) must not move the frame for every other pose; the nominal robot's own errors
    # (~1 mm) spread evenly and are kept
    d = np.linalg.norm(src @ T[:3, :3].T + T[:3, 3] - dst, axis=1)
    far = d > max(5.0 * float(np.median(d)), 2e-3)
    if far.any() and (~far).sum() >= 3:
        try:
            T = kabsch(src[~far], dst[~far])
        except DataError:
            pass
    return T
