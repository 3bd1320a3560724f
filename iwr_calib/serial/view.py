"""How a serial robot is drawn in a 3-D view: its kinematic skeleton (the report's view, a plan's view).

A serial robot is drawn cheaply and without meshes: a sphere at the root (the robot's base W) and
at every moving joint's origin, a cylinder from each to the next and on to the tip frame, with the
tip's triad.  In the report's pose-by-pose view (:mod:`iwr_calib.present.report_view`, the same for
every family) the calibrated robot is solid orange (``/meshcat/calibrated/pose_07``), the nominal
one with its base registered to the data a translucent grey ghost (``/meshcat/nominal/pose_07``).
Positions in M, m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.present import palette as C
from iwr_calib.present.drawing import pose_labels, safe_name, segment_pose
from iwr_calib.family.report_records import DrawnRobots
from iwr_calib.present.report_view import MAX_VIEW_POSES
from iwr_calib.present.scene import RobotScene

__all__ = ["skeleton_points", "draw_skeleton", "draw_report_robots", "SerialView", "MAX_VIEW_POSES",
           "JOINT_RADIUS", "LINK_RADIUS"]

JOINT_RADIUS = 0.025  # m
LINK_RADIUS = 0.012   # m


def skeleton_points(robot, model, q, root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(points (N, n_joints + 2, 3), tip poses (N, 4, 4))`` in M: the root ``root`` (T_M_W, 4x4),
    every moving joint's origin and the tip frame, for readings ``q (N, n_joints)`` of ``model``.

    The robot's own forward kinematics (:meth:`SerialRobot.frame_poses`) of the joints' frames
    (a joint's frame is its origin) and the tip frame."""
    import pinocchio as pin

    ids = [model.getFrameId(model.names[j], pin.FrameType.JOINT) for j in robot.joint_ids] + [robot.tool_id]
    T = robot.frame_poses(robot.configuration(q), model, ids)
    N = len(T)
    pts = np.empty((N, robot.n_joints + 2, 3))
    pts[:, 0] = np.asarray(root, float)[:3, 3]
    pts[:, 1:] = T[:, :, :3, 3]
    return pts, T[:, -1].copy()


def draw_skeleton(scene: RobotScene, path: str, points: np.ndarray, tip: np.ndarray, color: int,
                  opacity: float) -> None:
    """Draw one skeleton under ``/meshcat/<path>``: spheres ``joint0..`` at ``points (n, 3)`` (m, in M),
    cylinders ``link0..`` between consecutive points, the triad of the ``tip`` pose (4x4)."""
    import meshcat.geometry as mg

    mat = mg.MeshLambertMaterial(color=color, opacity=opacity, transparent=opacity < 1)
    node = scene.vis[path]
    for k, p in enumerate(points):
        T = np.eye(4)
        T[:3, 3] = p
        node[f"joint{k}"].set_object(mg.Sphere(JOINT_RADIUS), mat)
        node[f"joint{k}"].set_transform(T)
    for k in range(len(points) - 1):
        T, n = segment_pose(points[k], points[k + 1])
        if n > 0:
            node[f"link{k}"].set_object(mg.Cylinder(n, LINK_RADIUS), mat)
            node[f"link{k}"].set_transform(T)
    scene.add_triad(f"{path}/tool", tip, length=0.06, opacity=max(opacity, 0.3))
    scene.include_in_view(points)


@dataclass
class SerialView:
    """A serial report view's drawing state: the nominal model with its base registered to the data
    (``nominal``, ``base`` T_M_W) and the readings ``q (N, n_joints)``."""

    nominal: object
    base: np.ndarray
    q: np.ndarray


def draw_report_robots(scene: RobotScene, rob, cal, view: SerialView | None, idx, numbers) -> DrawnRobots:
    """The frame M and the skeletons of the calibrated (solid) and nominal (ghost) robots at rows ``idx``
    of the view's readings, or, without data (``view`` None), the calibrated one at zero readings."""
    scene.add_triad("frames/M", np.eye(4), length=0.25)
    scene.add_legend("frame M (measurement): axes x/y/z red/green/blue, 0.25 m; the tip frames: smaller triads",
                     C.AXIS_COLORS[0])
    cal_root = rob.base_pose(cal.theta, cal.base_registered)
    if view is None:
        pts, tips = skeleton_points(rob, cal.model, np.zeros((1, rob.n_joints)), cal_root)
        draw_skeleton(scene, "calibrated/pose_00", pts[0], tips[0], C.ROBOT, 1.0)
        scene.add_legend(f"calibrated: {rob.name} skeleton (joint origins and tip), zero readings", C.ROBOT)
        return DrawnRobots([0], [["calibrated/pose_00"]], "the calibrated robot's skeleton at zero readings (no data)",
                           label="zero readings (no data)")
    labels = pose_labels(numbers)
    q = view.q[idx]
    for model, root, name, color, opacity in ((view.nominal, view.base, "nominal", C.GHOST, C.GHOST_OPACITY),
                                              (cal.model, cal_root, "calibrated", C.ROBOT, 1.0)):
        pts, tips = skeleton_points(rob, model, q, root)
        for i, lab in enumerate(labels):
            draw_skeleton(scene, f"{name}/{safe_name(lab)}", pts[i], tips[i], color, opacity)
    scene.add_legend(f"nominal: {rob.name} as designed, base registered to the data (translucent grey ghost)",
                     C.GHOST)
    scene.add_legend(f"calibrated: {rob.name} (solid), skeleton of joint origins and tip, {len(idx)} of "
                     f"{len(view.q)} pose(s)", C.ROBOT)
    groups = [[f"calibrated/{lab}", f"nominal/{lab}"] for lab in labels]
    return DrawnRobots(list(range(len(labels))), groups,
                       "the calibrated robot's skeleton (solid orange: spheres at the joint origins, the tip's triad), "
                       "the nominal one (grey ghost)")
