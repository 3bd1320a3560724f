"""Compensation for serial robots: joint commands from a calibrated model by inverse kinematics.

For a :class:`~iwr_calib.serial.chain.SerialRobot` and a (calibrated) Pinocchio model whose
world frame is the measurement frame M (``SerialCalibration.model``, or
``robot.perturbed_model(theta, base)``), :func:`serial_ik` finds joint readings that put the
tool frame at desired poses ``T_M_tool (N, 4, 4)`` or positions ``(N, 3)`` in M.

Method: damped least squares (Levenberg-Marquardt) with the joint limits, per pose:

* pose targets: residual ``r = log6(T_tool^-1 T_desired)`` (a local twist, m and rad) with its
  exact derivative ``-Jlog6(T_desired^-1 T_tool) J_local`` (Pinocchio's ``Jlog6`` and LOCAL frame
  Jacobian), so the last steps converge quadratically; position targets: ``r = p_tool -
  p_desired`` with the world-aligned translational Jacobian;
* step ``dq = -J^T (J J^T + lambda^2 I)^-1 r``, ``lambda`` adapted (divided by 10 after a
  successful step, multiplied by 10 after a failed one); the new configuration is projected
  onto the joint limits (:func:`joint_limits`: the model's, or :meth:`SerialRobot.limits`
  where the model has none), so every command is within range; no joint
  moves more than :data:`MAX_STEP` per step;
* warm start: the row's own ``q0`` if given, else the previous converged row's solution, else
  the middle of the limits; if that does not converge, up to ``restarts`` seeded random
  starts within the limits.  A pose that still does not converge (outside the workspace or
  only reachable beyond the limits) is reported in ``converged``, never silently approximated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

#: Convergence tolerance on the pose error (m and rad).
TOL = 1e-10
#: Largest change of one joint in one step (rad or m).
MAX_STEP = 0.3


@dataclass
class SerialCommands:
    """Joint readings ``q (N, nq)`` and, per pose, convergence and the remaining errors (m, rad)."""

    q: np.ndarray
    converged: np.ndarray
    position_error: np.ndarray
    rotation_error: np.ndarray

    @property
    def n_failed(self) -> int:
        return int(np.count_nonzero(~self.converged))


def _error(model, data, fid: int, q: np.ndarray, target, position_only: bool):
    """(error vector, Jacobian of the error w.r.t. q) at ``q``."""
    pin.framesForwardKinematics(model, data, q)
    pin.computeJointJacobians(model, data, q)
    oMf = data.oMf[fid]
    if position_only:                            # residual p_tool - p_des
        return oMf.translation - target, pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    dM = oMf.actInv(target)                      # T_tool^-1 T_desired
    e = pin.log6(dM).vector
    J = -pin.Jlog6(dM.inverse()) @ pin.getFrameJacobian(model, data, fid, pin.LOCAL)
    return e, J                                  # residual log6(T_tool^-1 T_des), J = its derivative


def _solve(model, data, fid, q0, target, lo, hi, position_only, tol, max_iter):
    q = np.clip(np.asarray(q0, dtype=float), lo, hi)
    r, J = _error(model, data, fid, q, target, position_only)
    lam = 1e-3
    for _ in range(max_iter):
        if np.max(np.abs(r)) < tol:
            return q, True
        try:
            dq = -J.T @ np.linalg.solve(J @ J.T + lam * lam * np.eye(len(r)), r)
        except np.linalg.LinAlgError:            # exactly singular: damp more
            lam *= 10
            continue
        size = np.max(np.abs(dq))
        if size > MAX_STEP:                      # a trust region on each joint
            dq *= MAX_STEP / size
        qn = np.clip(q + dq, lo, hi)             # project onto the joint limits
        rn, Jn = _error(model, data, fid, qn, target, position_only)
        if rn @ rn < r @ r:
            q, r, J = qn, rn, Jn
            lam = max(lam / 10, 1e-6)
        else:
            lam *= 10
            if lam > 1e6:
                break
    return q, bool(np.max(np.abs(r)) < tol)


def joint_limits(robot, model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """The model's joint limits where finite (readings, rad or m), else :meth:`SerialRobot.limits`."""
    lo0, hi0 = robot.limits()
    lo = np.array(model.lowerPositionLimit, dtype=float)
    hi = np.array(model.upperPositionLimit, dtype=float)
    bad = ~(np.isfinite(lo) & np.isfinite(hi) & (hi > lo))
    lo[bad], hi[bad] = lo0[bad], hi0[bad]
    return lo, hi


def serial_ik(robot, model: pin.Model, T_desired: np.ndarray | None = None, p_desired: np.ndarray | None = None,
              *, q0: np.ndarray | None = None, tol: float = TOL, max_iter: int = 200, restarts: int = 8,
              seed: int = 0) -> SerialCommands:
    """Joint readings that put ``robot``'s tool frame at ``T_desired (N, 4, 4)`` or ``p_desired (N, 3)``.

    ``model``: the (calibrated) Pinocchio model, world frame = M (e.g. ``SerialCalibration.model``).
    ``q0 (N, nq)``: optional starting configurations (see the module docstring for the warm
    start).  ``tol``: largest remaining error component (m, rad).  Readings are the model's
    joint values (``SerialRobot``'s offsets are part of ``model``), always within the limits.
    """
    if (T_desired is None) == (p_desired is None):
        raise ValueError("give desired poses T_desired (N, 4, 4) or positions p_desired (N, 3)")
    position_only = p_desired is not None
    targets = np.asarray(p_desired if position_only else T_desired, dtype=float)
    targets = targets.reshape((-1, 3) if position_only else (-1, 4, 4))
    n = len(targets)
    lo, hi = joint_limits(robot, model)
    data = model.createData()
    fid = model.getFrameId(robot.tool_frame)
    rng = np.random.default_rng(seed)
    q_out = np.empty((n, model.nq))
    ok = np.zeros(n, dtype=bool)
    previous = (lo + hi) / 2
    for i in range(n):
        tgt = targets[i].copy() if position_only else pin.SE3(targets[i][:3, :3].copy(), targets[i][:3, 3].copy())
        start = previous if q0 is None else np.asarray(q0, dtype=float).reshape(n, -1)[i]
        q, conv = _solve(model, data, fid, start, tgt, lo, hi, position_only, tol, max_iter)
        for _ in range(restarts if not conv else 0):
            q, conv = _solve(model, data, fid, rng.uniform(lo, hi), tgt, lo, hi, position_only, tol, max_iter)
            if conv:
                break
        q_out[i], ok[i] = q, conv
        if conv:
            previous = q
    T = robot.tool_poses(q_out, model=model)
    ref_p = targets if position_only else targets[:, :3, 3]
    pos = np.linalg.norm(T[:, :3, 3] - ref_p, axis=1)
    if position_only:
        rot = np.full(n, np.nan)
    else:
        from iwr_calib.model import se3

        rot = se3.rotation_error(T[:, :3, :3], targets[:, :3, :3])
    return SerialCommands(q=q_out, converged=ok, position_error=pos, rotation_error=rot)
