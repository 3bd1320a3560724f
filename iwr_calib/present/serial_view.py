"""The pose-by-pose 3-D view of a serial calibration (``view.html`` of its report).

A serial robot is drawn as its kinematic skeleton, cheaply and without meshes: a sphere at the
root (the robot's base W) and at every moving joint's origin, a cylinder from each to the next
and on to the tip frame, with the tip's triad.  The calibrated robot is solid orange
(``/meshcat/calibrated/pose_07``), the nominal one with its base registered to the data a
translucent grey ghost (``/meshcat/nominal/pose_07``).  The measured targets, their error
vectors before/after (drawn ``error_scale`` times), the labels and the animation are those of
the IWR's view (:func:`iwr_calib.present.animation.finish_pose_scene`; ``view.html#pose=N``,
``#all``).  Positions in M, m.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from iwr_calib.present import palette as C
from iwr_calib.present.drawing import pose_labels, safe_name, segment_pose
from iwr_calib.present.scene import DEFAULT_ERROR_SCALE, RobotScene

__all__ = ["skeleton_points", "serial_pose_scene", "serial_view_html", "MAX_VIEW_POSES"]

MAX_VIEW_POSES = 60   # poses of the view (evenly spread when the data have more)
JOINT_RADIUS = 0.025  # m
LINK_RADIUS = 0.012   # m


def skeleton_points(robot, model, q, root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(points (N, n_joints + 2, 3), tip poses (N, 4, 4))`` in M: the root ``root`` (T_M_W, 4x4),
    every moving joint's origin and the tip frame, for readings ``q (N, n_joints)`` of ``model``."""
    import pinocchio as pin

    qc = robot.configuration(q)
    data = model.createData()
    pts = np.empty((len(qc), robot.n_joints + 2, 3))
    tips = np.empty((len(qc), 4, 4))
    for i in range(len(qc)):
        pin.forwardKinematics(model, data, qc[i])
        pts[i, 0] = np.asarray(root, float)[:3, 3]
        for k, j in enumerate(robot.joint_ids):
            pts[i, k + 1] = data.oMi[j].translation
        tips[i] = pin.updateFramePlacement(model, data, robot.tool_id).homogeneous
        pts[i, -1] = tips[i][:3, 3]
    return pts, tips


def _draw_skeleton(scene: RobotScene, path: str, points: np.ndarray, tip: np.ndarray, color: int,
                   opacity: float) -> None:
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
    scene._bounds.add(points)


def serial_view_html(cal, data, errors: dict | None, *, error_scale: float = DEFAULT_ERROR_SCALE,
                     max_poses: int = MAX_VIEW_POSES) -> tuple[str, str]:
    """(HTML of the view, a sentence describing it): :func:`serial_pose_scene` as one offline page."""
    scene, text = serial_pose_scene(cal, data, errors, error_scale=error_scale, max_poses=max_poses)
    return scene.static_html(), text


def serial_pose_scene(cal, data, errors: dict | None, *, error_scale: float = DEFAULT_ERROR_SCALE,
                      max_poses: int = MAX_VIEW_POSES) -> tuple[RobotScene, str]:
    """(the scene, a sentence describing it) for a loaded serial calibration ``cal``.

    ``data``: the :class:`~iwr_calib.serial.csvdata.SerialData` shown (None: the calibrated robot
    at its zero readings); ``errors``: the ``{"before", "after", "base"}`` of
    :func:`iwr_calib.serial.validation.target_before_after` on them.
    """
    from iwr_calib.present.animation import Target, finish_pose_scene

    rob = cal.robot
    scene = RobotScene(f"iwr-calib: {rob.name} calibrated ({cal.data.get('model')})")
    scene.add_triad("frames/M", np.eye(4), length=0.25)
    scene.add_legend("frame M (measurement): axes x/y/z red/green/blue, 0.25 m; the tip frames: smaller triads",
                     C.AXIS_COLORS[0])
    cal_root = rob.base_pose(cal.theta, cal.base_registered)
    if data is None or errors is None:
        pts, tips = skeleton_points(rob, cal.model, np.zeros((1, rob.n_joints)), cal_root)
        _draw_skeleton(scene, "calibrated/pose_00", pts[0], tips[0], C.ROBOT, 1.0)
        scene.add_legend(f"calibrated: {rob.name} skeleton (joint origins and tip), zero readings", C.ROBOT)
        scene.recorder.label = "zero readings (no data)"
        return scene, "the calibrated robot's skeleton at zero readings (no data)."
    idx = np.arange(data.n)
    if data.n > max_poses:
        idx = np.unique(np.linspace(0, data.n - 1, max_poses).round().astype(int))
    numbers = [int(r) for r in np.asarray(data.rows)[idx]]
    labels = pose_labels(numbers)
    q = data.q[idx]
    nominal = rob.perturbed_model(rob.zero(), errors["base"])
    drawn = list(range(len(idx)))
    for model, root, name, color, opacity in ((nominal, errors["base"], "nominal", C.GHOST, C.GHOST_OPACITY),
                                              (cal.model, cal_root, "calibrated", C.ROBOT, 1.0)):
        pts, tips = skeleton_points(rob, model, q, root)
        for i, lab in enumerate(labels):
            _draw_skeleton(scene, f"{name}/{safe_name(lab)}", pts[i], tips[i], color, opacity)
    scene.add_legend(f"nominal: {rob.name} as designed, base registered to the data (translucent grey ghost)",
                     C.GHOST)
    scene.add_legend(f"calibrated: {rob.name} (solid), skeleton of joint origins and tip, {len(idx)} of "
                     f"{data.n} pose(s)", C.ROBOT)
    groups = [[f"calibrated/{lab}", f"nominal/{lab}"] for lab in labels]
    names: Sequence[str] = [t["name"] for t in cal.data["targets"]]
    tgts = [Target(nm, data.p[idx, k], errors["before"]["predicted"][idx, k, :3, 3],
                   errors["after"]["predicted"][idx, k, :3, 3]) for k, nm in enumerate(names)]
    rot_b, rot_a = errors["before"]["rotation"][idx, 0], errors["after"]["rotation"][idx, 0]
    finish_pose_scene(scene, numbers, drawn, groups, tgts, rot_before=rot_b,
                      rot_after=None if cal.position_only else rot_a, error_scale=error_scale)
    text = (f"{len(idx)} of the {data.n} poses, one at a time (add #all to the view's address for all at once): "
            "the calibrated robot's skeleton (solid orange: spheres at the joint origins, the tip's triad), the "
            "nominal one (grey ghost), the measured targets (magenta) and the position errors predicted -> "
            f"measured, drawn x{error_scale:g}, of the nominal robot (teal) and of the calibrated one (black); "
            "the label gives the pose number and its errors")
    return scene, text + "."
