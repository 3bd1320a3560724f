"""Loop closure on the 25-DOF Pinocchio model: forward kinematics by closing the hexapod loops.

Given the ten readings, the 15 passive joint angles (universal joints of the six legs and the
spherical joint of leg 1) are found by Newton's method on the 15 residuals of the five
``PointAnchorConstraintModel`` loop constraints (their ``calc``/``jacobian``), with a damped
least-squares fallback.  The result is a full configuration (for display, or to check the fast
kinematics of :mod:`iwr_calib.model.kinematics`) and the tool pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from iwr_calib.errors import ClosureError
from iwr_calib.model.robot import Robot


@dataclass
class ClosureResult:
    """A closed configuration: ``q`` (25,), tool pose ``T_M_T`` (4,4), residual (m), iterations."""

    q: np.ndarray
    T_M_T: np.ndarray
    residual: float
    iterations: int


def constraint_residuals(robot: Robot, data: pin.Data, cdatas: list, q: np.ndarray, jacobian: bool = True):
    """Stacked loop residuals (15,) at ``q`` and, optionally, their Jacobian (15, nv)."""
    model = robot.model
    pin.forwardKinematics(model, data, q)
    if jacobian:
        pin.computeJointJacobians(model, data, q)
    res, jac = [], []
    for cm, cd in zip(robot.constraints, cdatas):
        cm.calc(model, data, cd)
        res.append(np.array(cd.constraint_position_error))
        if jacobian:
            jac.append(np.array(cm.jacobian(model, data, cd)))
    r = np.concatenate(res)
    return (r, np.vstack(jac)) if jacobian else r


def close_loops(robot: Robot, readings: np.ndarray, passive0: np.ndarray | None = None, *, tol: float = 1e-13,
                max_iter: int = 60) -> ClosureResult:
    """Close the loops for ten readings ``[q1..q4, l1..l6]`` (m, rad); warm start ``passive0``.

    Raises :class:`ClosureError` when the configuration cannot be closed (outside the
    workspace or at a singularity).
    """
    readings = np.asarray(readings, dtype=float)
    if readings.shape != (10,) or not np.all(np.isfinite(readings)):
        raise ClosureError(f"close_loops needs 10 finite readings, got {readings!r}")
    model = robot.model
    data = model.createData()
    cdatas = [c.createData() for c in robot.constraints]
    q = robot.configuration(readings, passive0)
    pidx = robot.passive_idx_q  # joints are 1-DOF: idx_q == idx_v
    r, J = constraint_residuals(robot, data, cdatas, q)
    err = np.max(np.abs(r))
    lam = 0.0
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is reported after the loop)
        if err < tol:
            break
        Jp = J[:, pidx]
        A = Jp.T @ Jp
        A = A + lam * (np.diag(np.diag(A)) + 1e-12 * np.eye(len(pidx)))
        step = -np.linalg.lstsq(A, Jp.T @ r, rcond=None)[0]
        qn = q.copy()
        qn[pidx] += step
        rn, Jn = constraint_residuals(robot, data, cdatas, qn)
        if np.all(np.isfinite(rn)) and rn @ rn < r @ r:
            q, r, J, err = qn, rn, Jn, np.max(np.abs(rn))
            lam = 0.0 if lam < 1e-8 else lam * 0.1
        else:
            lam = max(10 * lam, 1e-6)
            if lam > 1e8:
                break
    if err > max(tol * 100, 1e-10):
        raise ClosureError(f"loops could not be closed for readings {np.round(readings, 6).tolist()} "
                           f"(residual {err:.3g} m after {it} iterations)")
    pin.framesForwardKinematics(model, data, q)
    return ClosureResult(q=q, T_M_T=data.oMf[robot.tool_frame].homogeneous.copy(), residual=float(err),
                         iterations=it)


def full_configuration(robot: Robot, readings: np.ndarray, passive0: np.ndarray | None = None) -> np.ndarray:
    """The closed 25-DOF configuration (for display) of ten readings."""
    return close_loops(robot, readings, passive0).q
