"""The IWR's ISO 9283 test plan: the cube's centre and the readings that reach the five positions.

The family's part of ``iwr-calib iso9283 --plan`` (the geometry of the cube and its search are
:mod:`iwr_calib.metrology.iso_plan`, the same for every family):

* the centre pose (:func:`iwr_centre`): the tool at the middle of every carriage range and of the
  platform excursions that :mod:`iwr_calib.model.workspace` samples (home, raised by the middle of
  ``WorkspaceLimits.z``, untilted), so every joint has the same margin both ways; with a
  calibration its geometry gives the pose in the calibration's M;
* the readings (:func:`iwr_reach`): the family's compensation capability
  (:func:`iwr_calib.iwr.compensation.solve_commands`, what ``iwr-calib compensate`` uses) with the
  carriage chosen (legs near mid-stroke, hexapod well conditioned, within the joint ranges,
  warm-started from P1), the legs by the exact inverse kinematics, checked by the forward
  kinematics to 1e-9 m.

Readings ``q1..q4`` (m, m, rad, rad), ``l1..l6`` (m); poses ``T_M_T`` in M.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.metrology.iso_plan import IsoPlan, Reach, Reached, iso_plan

__all__ = ["iwr_centre", "iwr_reach", "iso_positions"]


def iwr_centre(geometry, ranges: dict, limits=None) -> np.ndarray:
    """The IWR's centre pose ``T_M_T (4, 4)``: carriage at the middle of its ranges, platform at home raised by
    the middle of ``limits.z`` (:class:`~iwr_calib.model.workspace.WorkspaceLimits`), untilted."""
    from iwr_calib.iwr.carriage import joint_bounds
    from iwr_calib.model import kinematics as K
    from iwr_calib.model import se3
    from iwr_calib.model.workspace import WorkspaceLimits

    lim = limits or WorkspaceLimits()
    lo, hi = joint_bounds(ranges)
    X = np.asarray(geometry.home, dtype=float) @ se3.exp6(np.r_[0.0, 0.0, float(np.mean(lim.z)), 0.0, 0.0, 0.0])
    return K.carriage_poses(geometry, ((lo + hi) / 2)[None])[0] @ X


def iwr_reach(rob, cal) -> Reach:
    """The IWR's ``reach``: :func:`~iwr_calib.iwr.compensation.solve_commands` of the calibrated (``cal``) or
    nominal robot with the whole carriage chosen; readings ``q1..q4, l1..l6``."""
    from iwr_calib.family.protocol import DesiredPoses
    from iwr_calib.iwr.compensation import solve_commands

    def reach(T_M_T: np.ndarray) -> Reached:
        T = np.asarray(T_M_T, dtype=float).reshape(-1, 4, 4)
        cmd = solve_commands(rob, cal, DesiredPoses(T=T, p=T[:, :3, 3], source="iso9283 --plan"))
        return Reached(readings=cmd.readings, reachable=np.asarray(cmd.reachable, dtype=bool),
                       reasons=list(cmd.reasons))

    return reach


def iso_positions(rob, cal, side: float | None = None) -> IsoPlan:
    """The five ISO 9283 test poses of the calibrated (``cal``) or nominal IWR around :func:`iwr_centre` and
    their readings (module docstring); ``side`` (m) default the largest cube that fits."""
    from iwr_calib.iwr.prediction import geometry_of

    plan = iso_plan(iwr_reach(rob, cal), iwr_centre(geometry_of(rob, cal), rob.ranges), side)
    plan.how = "the carriage at mid-range, the platform at mid-height, untilted; carriage chosen per position"
    return plan
