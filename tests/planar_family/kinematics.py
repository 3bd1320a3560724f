"""The planar two-link arm of the test family: robot, parameters, closed-form kinematics (numpy only).

Two revolute joints about z, link lengths ``a1 = 0.40 m`` and ``a2 = 0.30 m``, joint 1 at the base
``b = (bx, by)`` in the plane ``z = 0`` of the measurement frame M, the tip (the tool frame, x along
link 2) at the end of link 2.  Everything is planar: z, roll and pitch are fixed (the tip's z is 0
in M, its rotation is about z only), so a measured point is ``(x, y, 0)`` in M.

The parameter vector ``theta`` (six, SI) perturbs the nominal robot (base at M's origin):

=====  ==============================  ====================================================
0, 1   ``base.placement.x``, ``.y``     where joint 1 stands in M (m)
2      ``q1.offset`` (revolute)         model angle 1 = reading q1 + offset (rad); it also
                                        carries the base's yaw, which it cannot be told from
3      ``q2.offset`` (revolute)         model angle 2 = reading q2 + offset (rad)
4      ``q2.placement.x``               link 1's length error da1 (m): joint 2 is at x = a1 + da1
5      ``tool.placement.x``             link 2's length error da2 (m): the tip is at x = a2 + da2
=====  ==============================  ====================================================

Forward kinematics, with ``phi1 = q1 + dq1`` and ``phi2 = phi1 + q2 + dq2``::

    p = b + (a1 + da1) (cos phi1, sin phi1) + (a2 + da2) (cos phi2, sin phi2),   R = Rz(phi2)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.calibrate.parameters import Parameter

A1, A2 = 0.40, 0.30
#: The readings, in order, and their ranges (rad).
READINGS = ("q1", "q2")
LIMITS = {"q1": (-np.pi, np.pi), "q2": (-2.8, 2.8)}

PARAMETERS = (
    Parameter("base", "placement", "x"),
    Parameter("base", "placement", "y"),
    Parameter("q1", "offset", "", "revolute"),
    Parameter("q2", "offset", "", "revolute"),
    Parameter("q2", "placement", "x"),
    Parameter("tool", "placement", "x"),
)
N_PAR = len(PARAMETERS)


@dataclass(frozen=True)
class PlanarRobot:
    """The nominal planar two-link arm (module docstring); lengths in m, limits in rad."""

    name: str = "planar2"
    a1: float = A1
    a2: float = A2

    @property
    def lower(self) -> np.ndarray:
        return np.array([LIMITS[n][0] for n in READINGS])

    @property
    def upper(self) -> np.ndarray:
        return np.array([LIMITS[n][1] for n in READINGS])


def _angles(rob: PlanarRobot, theta: np.ndarray, q: np.ndarray):
    theta = np.asarray(theta, dtype=float)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    phi1 = q[:, 0] + theta[2]
    phi2 = phi1 + q[:, 1] + theta[3]
    return phi1, phi2, rob.a1 + theta[4], rob.a2 + theta[5]


def tip_poses(rob: PlanarRobot, theta: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The tip poses ``T_M_tip (N, 4, 4)`` of readings ``q (N, 2)`` (rad) under parameters ``theta`` (SI)."""
    phi1, phi2, l1, l2 = _angles(rob, theta, q)
    T = np.zeros((len(phi1), 4, 4))
    c, s = np.cos(phi2), np.sin(phi2)
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
    T[:, 2, 2] = T[:, 3, 3] = 1.0
    T[:, 0, 3] = theta[0] + l1 * np.cos(phi1) + l2 * c
    T[:, 1, 3] = theta[1] + l1 * np.sin(phi1) + l2 * s
    return T


def tip_jacobian(rob: PlanarRobot, theta: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(T (N, 4, 4), G (N, 6, 6))``: the tip poses and their local twists ``[v, w]`` per unit
    parameter, ``T(theta + d) = T(theta) exp(G d)`` to first order (analytic)."""
    phi1, phi2, l1, l2 = _angles(rob, theta, q)
    T = tip_poses(rob, theta, q)
    n = len(phi1)
    dp = np.zeros((n, 3, N_PAR))                          # dp / dtheta in M
    rel = T[:, :2, 3] - np.asarray(theta[:2], dtype=float)
    dp[:, 0, 0] = dp[:, 1, 1] = 1.0
    dp[:, 0, 2], dp[:, 1, 2] = -rel[:, 1], rel[:, 0]
    dp[:, 0, 3], dp[:, 1, 3] = -l2 * np.sin(phi2), l2 * np.cos(phi2)
    dp[:, 0, 4], dp[:, 1, 4] = np.cos(phi1), np.sin(phi1)
    dp[:, 0, 5], dp[:, 1, 5] = np.cos(phi2), np.sin(phi2)
    G = np.zeros((n, 6, N_PAR))
    G[:, :3] = np.swapaxes(T[:, :3, :3], 1, 2) @ dp       # v in the tip frame: R^T dp
    G[:, 5, 2] = G[:, 5, 3] = 1.0                         # w about z (the same in M and in the tip frame)
    return T, G


def inverse(rob: PlanarRobot, theta: np.ndarray, p: np.ndarray, elbow: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form inverse kinematics: readings ``(N, 2)`` (rad, wrapped to [-pi, pi)) that put the tip at
    ``p (N, 2 or 3)`` (m, in M), branch ``elbow (N,)`` (+1: model angle 2 >= 0, -1: below), and
    ``reach (N,)``: whether the point lies in the annulus of the calibrated link lengths."""
    theta = np.asarray(theta, dtype=float)
    p = np.atleast_2d(np.asarray(p, dtype=float))
    l1, l2 = rob.a1 + theta[4], rob.a2 + theta[5]
    d = p[:, :2] - theta[:2]
    r2 = np.sum(d ** 2, axis=1)
    c2 = (r2 - l1 ** 2 - l2 ** 2) / (2 * l1 * l2)
    reach = np.abs(c2) <= 1.0
    rel2 = np.where(elbow >= 0, 1.0, -1.0) * np.arccos(np.clip(c2, -1.0, 1.0))   # phi2 - phi1
    phi1 = np.arctan2(d[:, 1], d[:, 0]) - np.arctan2(l2 * np.sin(rel2), l1 + l2 * np.cos(rel2))
    q = np.column_stack([phi1 - theta[2], rel2 - theta[3]])
    return (q + np.pi) % (2 * np.pi) - np.pi, reach


def register_base(rob: PlanarRobot, q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Closed-form registration: ``theta`` with the base ``(bx, by)`` and its yaw (carried by
    ``q1.offset``) that best put the nominal tip positions of ``q`` on the measured ``p (N, 2 or 3)``
    (2-D Kabsch: least squares rotation about z and translation), the other errors zero."""
    nominal = tip_poses(rob, np.zeros(N_PAR), q)[:, :2, 3]
    meas = np.asarray(p, dtype=float)[:, :2]
    cn, cm = nominal.mean(axis=0), meas.mean(axis=0)
    a, b = nominal - cn, meas - cm
    yaw = np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    c, s = np.cos(yaw), np.sin(yaw)
    t = cm - np.array([[c, -s], [s, c]]) @ cn
    theta = np.zeros(N_PAR)
    theta[:3] = t[0], t[1], yaw
    return theta


def sample_readings(rob: PlanarRobot, n: int, rng: np.random.Generator, region: dict | None = None) -> np.ndarray:
    """``n`` readings uniform in the joint ranges (``region``: ``{name: (lo, hi)}`` narrower ones), rad."""
    ranges = dict(LIMITS, **(region or {}))
    lo = np.array([ranges[k][0] for k in READINGS])
    hi = np.array([ranges[k][1] for k in READINGS])
    return lo + (hi - lo) * rng.random((n, len(READINGS)))
