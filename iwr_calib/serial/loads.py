"""A serial robot under load: one spring per moving joint (the shared contract of :mod:`iwr_calib.calibrate.loads`).

A wrench ``W = (f, m)`` on the tip frame (components in the tip frame, moment about its origin,
N and N m) gives joint j the torque (or force) ``tau_j = W . J_j``, ``J_j`` the tip's LOCAL
(body) twist per unit joint motion (Pinocchio's LOCAL frame Jacobian), at the unloaded
readings; the joint yields by ``tau_j c_j`` with ``c_j = (1 + s_j) / k_j,nominal``; the loaded
poses are the exact forward kinematics at the yielded readings.

The thesis gives no stiffness of serial robots: the nominal ``k_j`` are the project's documented
defaults, :data:`NOMINAL_REVOLUTE` (N m/rad) and :data:`NOMINAL_PRISMATIC` (N/m), of the order of
an industrial arm's joint (``docs/stiffness.md``).  A calibration under load identifies ``s``;
the nominal only sets the scale of ``s``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from iwr_calib.calibrate.loads import yield_readings
from iwr_calib.calibrate.parameters import Parameter

#: Default stiffness of a revolute (or continuous) joint, N m/rad.
NOMINAL_REVOLUTE = 1.0e5
#: Default stiffness of a prismatic joint, N/m.
NOMINAL_PRISMATIC = 1.0e7


def nominal_stiffness(robot) -> np.ndarray:
    """``(n_joints,)`` nominal stiffnesses (N m/rad or N/m) of the robot's moving joints."""
    return np.array([NOMINAL_PRISMATIC if k == "prismatic" else NOMINAL_REVOLUTE for k in robot.kinds])


class SerialCompliance:
    """The :class:`~iwr_calib.calibrate.loads.ComplianceModel` of a serial robot: ``c = (1 + s) / k_nominal``."""

    def __init__(self, robot, nominal: np.ndarray | None = None):
        self.robot = robot
        self.nominal = nominal_stiffness(robot) if nominal is None else np.asarray(nominal, dtype=float)

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        return tuple(Parameter(nm, "compliance", joint_type="prismatic" if kind == "prismatic" else "revolute")
                     for nm, kind in zip(self.robot.joint_names, self.robot.kinds))

    def compliance(self, readings: np.ndarray, s: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c0 = 1.0 / self.nominal
        n = len(readings)
        return np.broadcast_to((1.0 + np.asarray(s, dtype=float)) * c0, (n, len(c0))).copy(), \
            np.broadcast_to(c0, (n, len(c0))).copy()


def tip_twists(robot, model: pin.Model, q: np.ndarray) -> np.ndarray:
    """The tip frame's LOCAL twists per unit joint reading ``(N, 6, n_joints)`` of ``model`` at readings ``q``."""
    qc = robot.configuration(q)
    data = model.createData()
    tip = model.getFrameId(robot.tool_frame)
    out = np.empty((len(qc), 6, robot.n_joints))
    for i in range(len(qc)):
        pin.computeJointJacobians(model, data, qc[i])
        pin.updateFramePlacements(model, data)
        out[i] = pin.getFrameJacobian(model, data, tip, pin.LOCAL)[:, robot.idx_v]
    return out


def loaded_joint_readings(robot, model: pin.Model, q: np.ndarray, wrench: np.ndarray,
                          s: np.ndarray | None = None, nominal: np.ndarray | None = None) -> np.ndarray:
    """The yielded joint readings ``(N, n_joints)`` of set-points ``q`` under ``wrench (N, 6)`` (module docstring)."""
    q = robot.check_q(q)
    W = np.asarray(wrench, dtype=float)
    s = np.zeros(robot.n_joints) if s is None else np.asarray(s, dtype=float)
    c, _ = SerialCompliance(robot, nominal).compliance(q, s, np.ones(len(q), dtype=bool))
    loaded = np.any(W != 0, axis=1)
    Z = np.zeros((len(q), 6, robot.n_joints))
    if np.any(loaded):
        Z[loaded] = tip_twists(robot, model, q[loaded])
    return yield_readings(q, W, Z, c)[0]
