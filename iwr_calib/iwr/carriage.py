"""Choosing the carriage readings of the redundant IWR for a desired tool pose.

The IWR has ten joints for a six-DoF tool pose: for any carriage readings ``q (4,)`` the six
leg readings follow exactly from the inverse kinematics
(:func:`iwr_calib.model.kinematics.leg_lengths`).  :func:`choose_carriage` picks the carriage by
minimising, within the joint ranges (``Robot.ranges``, readings), the sum of squares of

* ``u_i = (l_i - m_i) / h_i`` for the six legs, with ``m_i`` the middle and ``h_i`` the half
  length of leg i's stroke: the hexapod works near the middle of its strokes;
* ``w * log(kappa)``, ``kappa`` the condition number of the hexapod's leg Jacobian
  ``d l / d (v, omega L)`` (:func:`~iwr_calib.model.kinematics.platform_jacobian`, its rotation
  columns divided by the platform radius ``L`` = mean ``|B_i|`` so both halves are in metres):
  away from singular poses (``kappa`` is 1 for an isotropic hexapod and grows without bound
  near a singularity); ``w`` = :data:`CONDITIONING_WEIGHT`;
* ``log3(R_home^T R_X) / a`` (3 residuals): the rotation of the platform relative to H from
  its home orientation, ``a`` = :data:`PLATFORM_ROTATION` rad: the passive joints stay near
  their middle and the hexapod in its working assembly mode (a flipped platform can have legs
  at mid-stroke too);
* ``p * max(0, |u_i| - (1 - margin))`` for the six legs, a hinge that keeps the legs
  :data:`STROKE_MARGIN` (a fraction of the half stroke) inside their strokes; ``p`` =
  :data:`HINGE_WEIGHT`;
* ``p * max(0, e_min - e_i)`` for the six legs, ``e_i = n . (B_i - A_i) / l_i`` (in H) the sine
  of leg i's elevation above the plane of the universal joints (``n`` its unit normal, towards
  the home platform), ``e_min`` = :data:`MIN_ELEVATION`: a hinge that keeps the platform on the
  working side of the base plane.  The mirror image of a platform pose in that plane has the
  same leg lengths and nearly the same orientation, so neither the legs nor the rotation
  residuals tell the two apart, yet the forward kinematics (from home, as the robot and
  ``predict`` do) closes the loops at the working one: a carriage that puts the desired pose
  in the mirror assembly would give legs that send the robot elsewhere.

The minimiser is scipy's bounded trust-region least squares (``trf``) over the free carriage
joints (``keep`` fixes the others), warm-started from the previous row's solution.  On the first row, and
whenever the warm start ends doubtful (a leg within the hinge margin of its stroke end, the
platform rotated more than ``a`` from home, or a leg below ``e_min``), the best point of a coarse grid over the free
joints (bounds included) is a second start, and the better result is kept.  The
choice is a preference, not a constraint: whether the legs are inside their strokes is checked
afterwards, exactly, by the caller.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.geometry import Geometry

#: Weight ``w`` of the conditioning residual ``w log(kappa)``.
CONDITIONING_WEIGHT = 0.25
#: Hinge keeping the legs this fraction of their half stroke inside the stroke.
STROKE_MARGIN = 0.02
#: Scale ``a`` (rad) of the platform-rotation residuals.
PLATFORM_ROTATION = 0.5
#: Weight ``p`` of the hinge residuals.
HINGE_WEIGHT = 10.0
#: Smallest sine ``e_min`` of a leg's elevation above the base plane the hinge accepts (about 17 deg).
MIN_ELEVATION = 0.3
#: Points per free joint of the coarse grid that backs up the warm start.
GRID_POINTS = 7
#: Central-difference step (m or rad) of the criterion's derivatives.
FD_STEP = 1e-6

CARRIAGE = ("q1", "q2", "q3", "q4")
LEGS = ("l1", "l2", "l3", "l4", "l5", "l6")


def joint_bounds(ranges: dict) -> tuple[np.ndarray, np.ndarray]:
    """Carriage reading ranges ``(low (4,), high (4,))`` (m, m, rad, rad) from ``Robot.ranges``."""
    return (np.array([ranges[k][0] for k in CARRIAGE], dtype=float),
            np.array([ranges[k][1] for k in CARRIAGE], dtype=float))


def leg_bounds(ranges: dict) -> tuple[np.ndarray, np.ndarray]:
    """Leg reading ranges (strokes) ``(low (6,), high (6,))`` in m from ``Robot.ranges``."""
    return (np.array([ranges[k][0] for k in LEGS], dtype=float),
            np.array([ranges[k][1] for k in LEGS], dtype=float))


@dataclass
class Criterion:
    """The carriage criterion of the module docstring for one geometry and its ranges."""

    geometry: Geometry
    ranges: dict
    conditioning_weight: float = CONDITIONING_WEIGHT
    margin: float = STROKE_MARGIN
    hinge_weight: float = HINGE_WEIGHT
    platform_rotation: float = PLATFORM_ROTATION
    min_elevation: float = MIN_ELEVATION

    def __post_init__(self):
        lo, hi = leg_bounds(self.ranges)
        self.mid, self.half = (lo + hi) / 2, (hi - lo) / 2
        self.radius = float(np.mean(np.linalg.norm(np.asarray(self.geometry.B, dtype=float), axis=1)))
        A = np.asarray(self.geometry.A, dtype=float)
        n = np.linalg.svd(A - A.mean(axis=0))[2][-1]               # normal of the base plane (in H)
        home_platform = se3.transform_points(self.geometry.home, np.asarray(self.geometry.B, dtype=float)).mean(axis=0)
        self.normal = n if n @ (home_platform - A.mean(axis=0)) > 0 else -n

    def platform(self, q: np.ndarray, T_M_T: np.ndarray) -> np.ndarray:
        """Platform poses ``X = T_H_T (N, 4, 4)`` at carriage ``q (N, 4)`` for tool poses ``T_M_T``."""
        return se3.inv(K.carriage_poses(self.geometry, q)) @ T_M_T

    def condition(self, J: np.ndarray) -> np.ndarray:
        """Condition numbers ``kappa (N,)`` of leg Jacobians ``J (N, 6, 6)`` (rotation columns scaled by L)."""
        J = np.array(J, dtype=float)
        J[..., 3:] /= self.radius
        s = np.linalg.svd(J, compute_uv=False)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(s[..., -1] > 0, s[..., 0] / s[..., -1], np.inf)

    def residuals(self, q: np.ndarray, T_M_T: np.ndarray) -> np.ndarray:
        """Residuals ``(N, 22)`` [u (6), w log kappa, platform rotation (3), stroke hinges (6),
        elevation hinges (6)] at carriage ``q (N, 4)`` for tool poses ``T_M_T (N, 4, 4)`` (or one pose)."""
        q = np.atleast_2d(q)
        X = self.platform(q, np.broadcast_to(T_M_T, (len(q), 4, 4)))
        length, J = K._legs_in_H(self.geometry, X)       # the kinematics' own leg routine
        u = (length - self.geometry.leg_offsets - self.mid) / self.half
        kappa = self.condition(J)
        cond = self.conditioning_weight * np.log(np.where(np.isfinite(kappa), kappa, 1e12))
        tilt = se3.log3(np.swapaxes(self.geometry.home[:3, :3], -1, -2) @ X[:, :3, :3]) / self.platform_rotation
        hinge = self.hinge_weight * np.maximum(0.0, np.abs(u) - (1.0 - self.margin))
        low = self.hinge_weight * np.maximum(0.0, self.min_elevation - self.elevation(X, J))
        r = np.concatenate([u, cond[:, None], tilt, hinge, low], axis=1)
        return np.where(np.isfinite(r), r, 1e6)

    def elevation(self, X: np.ndarray, J: np.ndarray) -> np.ndarray:
        """Sines ``e (N, 6)`` of the legs' elevations above the base plane for platform poses
        ``X (N, 4, 4)`` (T in H) and their leg Jacobians ``J`` (whose first columns are the unit
        leg vectors in T); negative for a platform on the far side of the plane."""
        return (J[..., :3] @ np.swapaxes(X[..., :3, :3], -1, -2)) @ self.normal

    def cost(self, q: np.ndarray, T_M_T: np.ndarray) -> np.ndarray:
        """Sum of squared residuals ``(N,)``."""
        r = self.residuals(q, T_M_T)
        return np.sum(r * r, axis=1)


def _grid(lo: np.ndarray, hi: np.ndarray, free: np.ndarray, fixed_values: np.ndarray, n: int) -> np.ndarray:
    """Carriage candidates ``(n**k, 4)``: a grid inside the bounds over the ``k`` free joints."""
    axes = [np.linspace(lo[j], hi[j], n) if free[j] else [fixed_values[j]] for j in range(4)]
    return np.array(list(itertools.product(*axes)), dtype=float)


def choose_carriage(crit: Criterion, T_M_T: np.ndarray, start: np.ndarray, free: np.ndarray, *,
                    search: bool = True) -> np.ndarray:
    """Carriage readings ``(4,)`` minimising the criterion for one tool pose ``T_M_T (4, 4)``.

    ``start (4,)``: the warm start of the free joints and the values of the fixed ones;
    ``free (4,)``: bool, which joints are chosen.  ``search``: also try the best point of the
    coarse grid (always done when the warm start ends with a leg near or beyond its stroke end,
    the platform rotated more than :data:`PLATFORM_ROTATION` or a leg below :data:`MIN_ELEVATION`).  The result stays within
    the joint ranges.
    """
    lo, hi = joint_bounds(crit.ranges)
    free = np.asarray(free, dtype=bool)
    q = np.asarray(start, dtype=float).copy()
    if not free.any():
        return q
    T = np.asarray(T_M_T, dtype=float)[None]
    span = hi - lo
    # strictly inside the bounds (trf needs it); fixed joints keep their values exactly
    q[free] = np.clip(q[free], lo[free] + 1e-9 * span[free], hi[free] - 1e-9 * span[free])

    k = int(free.sum())
    steps = np.zeros((2 * k, 4))
    steps[np.arange(k), np.nonzero(free)[0]] = FD_STEP
    steps[k + np.arange(k), np.nonzero(free)[0]] = -FD_STEP

    def full(x):
        qq = q.copy()
        qq[free] = x
        return qq

    def fun(x):
        return crit.residuals(full(x)[None], T)[0]

    def jac(x):  # central differences, all in one batched evaluation
        r = crit.residuals(full(x)[None] + steps, T)
        return ((r[:k] - r[k:]) / (2 * FD_STEP)).T

    def solve(x0: np.ndarray) -> tuple[np.ndarray, float]:
        res = least_squares(fun, x0, jac=jac, bounds=(lo[free], hi[free]), method="trf", x_scale=span[free],
                            xtol=1e-8, ftol=1e-8, gtol=1e-8, max_nfev=100)
        return full(res.x), float(2 * res.cost)

    best, best_cost = solve(q[free])
    r = crit.residuals(best[None], T)[0]
    doubtful = (np.any(np.abs(r[:6]) > 1.0 - crit.margin) or np.linalg.norm(r[7:10]) > 1.0
                or np.any(r[16:22] > 0))
    if search or doubtful:
        grid = _grid(lo, hi, free, q, GRID_POINTS)
        costs = crit.cost(grid, T)
        g = int(np.argmin(costs))
        if costs[g] < best_cost:
            other, other_cost = solve(grid[g][free])
            if other_cost < best_cost:
                best = other
    best[free] = np.clip(best[free], lo[free], hi[free])   # round-off of trf only
    return best
