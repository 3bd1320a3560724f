"""Compensation for serial robots: joint commands from a calibrated model by inverse kinematics.

For a :class:`~iwr_calib.serial.chain.SerialRobot` and a (calibrated) Pinocchio model whose
world frame is the measurement frame M (``SerialCalibration.model``, or
``robot.perturbed_model(theta, base)``), :func:`serial_ik` finds joint readings that put a frame
of the model (default: the tip frame) at desired poses ``T_M_frame (N, 4, 4)`` or positions
``(N, 3)`` in M.

Method: damped least squares (Levenberg-Marquardt) with the joint limits, per pose, on the
*readings* (one value per moving joint; continuous joints by their angle):

* pose targets: residual ``r = log6(T_frame^-1 T_desired)`` (a local twist, m and rad) with its
  exact derivative ``-Jlog6(T_desired^-1 T_frame) J_local`` (Pinocchio's ``Jlog6`` and LOCAL
  frame Jacobian), so the last steps converge quadratically; position targets: ``r = p_frame -
  p_desired`` with the world-aligned translational Jacobian;
* step ``dq = -J^T (J J^T + lambda^2 I)^-1 r``, ``lambda`` adapted (divided by 10 after a
  successful step, multiplied by 10 after a failed one); the new readings are projected onto
  the joint limits (:func:`joint_limits`: the model's, or :meth:`SerialRobot.limits` where the
  model has none; continuous joints are unbounded and their result is wrapped to [-pi, pi)),
  so every command is within range; no joint moves more than :data:`MAX_STEP` per step;
* warm start: the row's own ``q0`` if given, else the previous converged row's solution, else
  the middle of the limits; if that does not converge, up to ``restarts`` seeded random
  starts within the limits (a local method: on a UR5 about half of the random starts reach a
  given pose).  A start that fails within the limits is also solved without them, revolute
  joints then moved by whole turns into their limits (the same pose).  A pose that still does not converge (outside the workspace or
  only reachable beyond the limits) is reported in ``converged``, never silently approximated;
  :func:`why_unreachable` says which.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

#: Convergence tolerance on the pose error (largest component, m and rad).
TOL = 1e-10
#: Largest change of one joint in one step (rad or m).
MAX_STEP = 0.3


@dataclass
class SerialCommands:
    """Joint readings ``q (N, n_joints)`` and, per pose, convergence and the remaining errors (m, rad)."""

    q: np.ndarray
    converged: np.ndarray
    position_error: np.ndarray
    rotation_error: np.ndarray

    @property
    def n_failed(self) -> int:
        return int(np.count_nonzero(~self.converged))


class _Chain:
    """Readings -> Pinocchio configuration and the error of one frame (one model, one frame)."""

    def __init__(self, robot, model: pin.Model, frame: str):
        if not model.existFrame(frame):
            raise ValueError(f"frame {frame!r} is not in the model")
        self.model, self.data = model, model.createData()
        self.fid = model.getFrameId(frame)
        self.idx_q, self.idx_v = np.asarray(robot.idx_q), np.asarray(robot.idx_v)
        self.cont = np.asarray(robot.joint_nq) == 2

    def config(self, q: np.ndarray) -> np.ndarray:
        c = pin.neutral(self.model)
        c[self.idx_q[~self.cont]] = q[~self.cont]
        c[self.idx_q[self.cont]], c[self.idx_q[self.cont] + 1] = np.cos(q[self.cont]), np.sin(q[self.cont])
        return c

    def placement(self, q: np.ndarray) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, self.config(q))
        return self.data.oMf[self.fid]

    def error(self, q: np.ndarray, target, position_only: bool):
        """(residual, its Jacobian w.r.t. the readings) at ``q``."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, self.config(q))
        pin.updateFramePlacements(m, d)
        oMf = d.oMf[self.fid]
        if position_only:                            # residual p_frame - p_des
            J = pin.getFrameJacobian(m, d, self.fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            return oMf.translation - target, J[:, self.idx_v]
        dM = oMf.actInv(target)                      # T_frame^-1 T_desired
        e = pin.log6(dM).vector
        J = -pin.Jlog6(dM.inverse()) @ pin.getFrameJacobian(m, d, self.fid, pin.LOCAL)
        return e, J[:, self.idx_v]                   # residual log6(T_frame^-1 T_des), J = its derivative


def _solve(chain: _Chain, q0, target, lo, hi, position_only, tol, max_iter):
    q = np.clip(np.asarray(q0, dtype=float), lo, hi)
    r, J = chain.error(q, target, position_only)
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
        rn, Jn = chain.error(qn, target, position_only)
        if rn @ rn < r @ r:
            q, r, J = qn, rn, Jn
            lam = max(lam / 10, 1e-6)
        else:
            lam *= 10
            if lam > 1e6:
                break
    return q, bool(np.max(np.abs(r)) < tol)


def joint_limits(robot, model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """Reading limits ``(n_joints,)`` (rad or m): the model's where finite, else :meth:`SerialRobot.limits`
    (continuous joints: [-pi, pi], the range their commands are wrapped into)."""
    lo, hi = (np.array(a, dtype=float) for a in robot.limits())
    for k, (i, nq) in enumerate(zip(robot.idx_q, robot.joint_nq)):
        a, b = float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i])
        if nq == 1 and np.isfinite(a) and np.isfinite(b) and b > a:
            lo[k], hi[k] = a, b
    return lo, hi


def _solve_limits(robot, model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo, hi = joint_limits(robot, model)
    cont = np.asarray(robot.joint_nq) == 2
    slo, shi = lo.copy(), hi.copy()
    slo[cont], shi[cont] = -np.inf, np.inf       # unbounded while solving; wrapped at the end
    return slo, shi, cont


def _wrap(q: np.ndarray, cont: np.ndarray) -> np.ndarray:
    q = q.copy()
    q[cont] = (q[cont] + np.pi) % (2 * np.pi) - np.pi
    return q


def _fold(q: np.ndarray, lo: np.ndarray, hi: np.ndarray, revolute: np.ndarray) -> np.ndarray:
    """Revolute readings moved by whole turns into their limits where that is possible (same pose)."""
    q = q.copy()
    for k in np.nonzero(revolute & ~((q >= lo) & (q <= hi)))[0]:
        cand = q[k] + 2 * np.pi * np.arange(-3, 4)
        inside = cand[(cand >= lo[k]) & (cand <= hi[k])]
        if inside.size:
            q[k] = inside[np.argmin(np.abs(inside - q[k]))]
    return q


def _unbounded(chain, robot, model, start, tgt, position_only, tol):
    """Solve without the joint limits, then fold whole turns: ``(readings, converged, within limits)``."""
    lim_lo, lim_hi = joint_limits(robot, model)
    free = np.full(robot.n_joints, np.inf)
    q, conv = _solve(chain, start, tgt, -free, free, position_only, tol, 200)
    cont = np.asarray(robot.joint_nq) == 2
    q = _fold(_wrap(q, cont), lim_lo, lim_hi, np.array([k == "revolute" for k in robot.kinds]))
    if conv:        # whole turns do not change the pose; check anyway
        r, _ = chain.error(q, tgt, position_only)
        conv = bool(np.max(np.abs(r)) < tol)
    return q, conv, bool(np.all((q >= lim_lo) & (q <= lim_hi)))


def _attempt(chain, robot, model, start, tgt, lo, hi, position_only, tol, max_iter):
    """One start: within the limits; failing there at a limit, without them and whole turns folded back in."""
    q, conv = _solve(chain, start, tgt, lo, hi, position_only, tol, max_iter)
    if not conv and np.any((q <= lo) | (q >= hi)):
        qu, conv_u, inside = _unbounded(chain, robot, model, start, tgt, position_only, tol)
        if conv_u and inside:
            return qu, True
    return q, conv


def _target(t: np.ndarray, position_only: bool):
    return t.copy() if position_only else pin.SE3(t[:3, :3].copy(), t[:3, 3].copy())


def serial_ik(robot, model: pin.Model, T_desired: np.ndarray | None = None, p_desired: np.ndarray | None = None,
              *, frame: str | None = None, q0: np.ndarray | None = None, tol: float = TOL, max_iter: int = 200,
              restarts: int = 16, seed: int = 0) -> SerialCommands:
    """Joint readings that put ``frame`` (default the tip) at ``T_desired (N, 4, 4)`` or ``p_desired (N, 3)``.

    ``model``: the (calibrated) Pinocchio model, world frame = M (e.g. ``SerialCalibration.model``);
    ``frame``: a frame of it (the tip ``robot.tool_frame``, or a target frame
    ``robot.target_frame_names()[k]``).  ``q0 (N, n_joints)``: optional starting readings (nan
    rows: warm start; see the module docstring).  ``tol``: largest remaining error component (m,
    rad).  Readings are the model's joint values (``SerialRobot``'s offsets are part of
    ``model``), always within :func:`joint_limits`.
    """
    if (T_desired is None) == (p_desired is None):
        raise ValueError("give desired poses T_desired (N, 4, 4) or positions p_desired (N, 3)")
    position_only = p_desired is not None
    targets = np.asarray(p_desired if position_only else T_desired, dtype=float)
    targets = targets.reshape((-1, 3) if position_only else (-1, 4, 4))
    n = len(targets)
    chain = _Chain(robot, model, robot.tool_frame if frame is None else frame)
    lo, hi, cont = _solve_limits(robot, model)
    lim_lo, lim_hi = joint_limits(robot, model)
    starts = None if q0 is None else np.asarray(q0, dtype=float).reshape(n, robot.n_joints)
    rng = np.random.default_rng(seed)
    q_out = np.empty((n, robot.n_joints))
    ok = np.zeros(n, dtype=bool)
    pos, rot = np.empty(n), np.full(n, np.nan)
    previous = (lim_lo + lim_hi) / 2
    for i in range(n):
        tgt = _target(targets[i], position_only)
        start = previous if starts is None or not np.all(np.isfinite(starts[i])) else starts[i]
        q, conv = _attempt(chain, robot, model, start, tgt, lo, hi, position_only, tol, max_iter)
        for _ in range(restarts if not conv else 0):
            q, conv = _attempt(chain, robot, model, rng.uniform(lim_lo, lim_hi), tgt, lo, hi, position_only, tol,
                               max_iter)
            if conv:
                break
        q = _wrap(q, cont)
        q_out[i], ok[i] = q, conv
        if conv:
            previous = q
        X = chain.placement(q)
        if position_only:
            pos[i] = np.linalg.norm(X.translation - targets[i])
        else:
            pos[i] = np.linalg.norm(X.translation - targets[i][:3, 3])
            rot[i] = np.linalg.norm(pin.log3(X.rotation.T @ targets[i][:3, :3]))
    return SerialCommands(q=q_out, converged=ok, position_error=pos, rotation_error=rot)


def why_unreachable(robot, model: pin.Model, target: np.ndarray, q_start: np.ndarray, *, frame: str | None = None,
                    tol: float = TOL, restarts: int = 4, seed: int = 0) -> str:
    """Why :func:`serial_ik` found no reading for one desired pose ``(4, 4)`` or position ``(3,)``.

    Solves again without the joint limits: if that converges, names the first joint outside its
    limits (value and range); otherwise the pose is outside the workspace of the model (the
    smallest remaining error is given).  A message for a user, not a proof.
    """
    target = np.asarray(target, dtype=float)
    position_only = target.shape == (3,)
    chain = _Chain(robot, model, robot.tool_frame if frame is None else frame)
    lim_lo, lim_hi = joint_limits(robot, model)
    tgt = _target(target, position_only)
    rng = np.random.default_rng(seed)
    best_err = np.inf
    for k in range(restarts + 1):
        start = q_start if k == 0 else rng.uniform(lim_lo, lim_hi)
        q, conv, inside = _unbounded(chain, robot, model, start, tgt, position_only, tol)
        if conv:
            for name, kind, v, a, b in zip(robot.joint_names, robot.kinds, q, lim_lo, lim_hi):
                if not a <= v <= b:
                    unit = "m" if kind == "prismatic" else "rad"
                    return (f"needs {name} = {v:.6g} {unit}, outside its limits [{a:.6g}, {b:.6g}] "
                            "(no solution within the limits found)")
            return "the inverse kinematics did not converge within the joint limits"
        r, _ = chain.error(q, tgt, position_only)
        best_err = min(best_err, float(np.linalg.norm(r)))
    what = "position" if position_only else "pose"
    return (f"the {what} is outside the workspace (the inverse kinematics stops {best_err:.3g} away, "
            f"m{'' if position_only else ' and rad'}, tolerance {tol:g})")
