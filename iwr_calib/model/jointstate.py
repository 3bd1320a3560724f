"""Full joint states of the 25-DOF tree for recorded readings (what URDF/MJCF users need).

The URDF, the MJCF and the Pinocchio model of a robot are open trees whose 25 joints are the ten
actuated joints (their values are the readings ``q1..q4, l1..l6``) and the 15 passive ones
(universal joints ``leg{i}_u1, leg{i}_u2`` and the spherical joint ``leg1_s1..s3``).  Setting a
tree to the values of :func:`joint_states` closes the five loops and puts the ``tool`` frame at
the pose the closed-loop forward kinematics predicts.

>>> robot = load_robot("iwr")
>>> states = joint_states(robot, robot.home_readings()[None])
>>> states.names[:4], states.q.shape
(('q1', 'q2', 'q3', 'q4'), (1, 25))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.errors import ClosureError
from iwr_calib.model.closure import close_loops
from iwr_calib.model.robot import Robot


def joint_names(robot: Robot) -> tuple[str, ...]:
    """Names of the tree's joints in configuration-vector order (all joints are 1-DOF: nq = nv)."""
    model = robot.model
    names: list[str] = [""] * model.nq   # every slot is filled below
    for j in range(1, model.njoints):
        names[model.idx_qs[j]] = model.names[j]
    return tuple(names)


@dataclass
class JointStates:
    """Joint states of N readings: ``q (N, nq)`` (m, rad; nan rows where the loops did not close),
    ``names`` (nq,) in the order of ``q``, ``converged (N,)`` and the largest loop residual (m)."""

    q: np.ndarray
    names: tuple[str, ...]
    converged: np.ndarray
    residual: np.ndarray

    def as_dict(self, row: int = 0) -> dict[str, float]:
        """``{joint name: value}`` of one row (for ``yourdfpy.URDF.update_cfg``, MuJoCo, ...)."""
        return {n: float(v) for n, v in zip(self.names, self.q[row])}


def joint_states(robot: Robot, readings: np.ndarray, *, tol: float = 1e-13) -> JointStates:
    """Closed 25-DOF configurations of readings ``(N, 10)`` ``[q1..q4, l1..l6]`` (m, rad).

    Each row is closed by Newton's method on the loop constraints of ``robot``
    (:func:`~iwr_calib.model.closure.close_loops`), warm-started from the previous closed row.
    The values belong to ``robot``'s own tree (its universal-joint frames): use the robot the
    URDF/MJCF was exported from.  Rows that cannot be closed are nan with ``converged`` False.
    """
    readings = np.atleast_2d(np.asarray(readings, dtype=float))
    if readings.ndim != 2 or readings.shape[1] != 10:
        raise ValueError(f"joint_states needs readings of shape (N, 10), got {readings.shape}")
    n = len(readings)
    q = np.full((n, robot.model.nq), np.nan)
    converged = np.zeros(n, dtype=bool)
    residual = np.full(n, np.nan)
    warm = None
    for j in range(n):
        if not np.all(np.isfinite(readings[j])):
            continue
        for start in ((warm, None) if warm is not None else (None,)):
            try:
                res = close_loops(robot, readings[j], start, tol=tol)
            except ClosureError:
                continue
            q[j], residual[j], converged[j] = res.q, res.residual, True
            warm = res.q[robot.passive_idx_q]
            break
    return JointStates(q=q, names=joint_names(robot), converged=converged, residual=residual)


__all__ = ["JointStates", "joint_names", "joint_states"]
