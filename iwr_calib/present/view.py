"""Robot scenes for meshcat, written as standalone HTML files that open offline.

The rooms of the 3-D views (one concept each; their public names are re-exported here):

* :mod:`~iwr_calib.present.palette`: the one palette (each colour means one thing),
* :mod:`~iwr_calib.present.scene_html`: recording meshcat commands, the offline HTML page,
* :mod:`~iwr_calib.present.drawing`: visual models, cylinder poses, scene-tree names,
* :mod:`~iwr_calib.present.scene`: :class:`RobotScene` (robots, frames, targets, error vectors, camera),
* :mod:`~iwr_calib.present.animation`: before/after views stepping through the poses.

This module holds the entry points: :func:`robot_scene`, :func:`write_robot_html`,
:func:`show_robot`.  Error vectors are drawn :data:`DEFAULT_ERROR_SCALE` (100) times their length
unless told otherwise, and the scale is written in the legend and on the label.

>>> from iwr_calib.model.robot import load_robot
>>> robot = load_robot("iwr")
>>> write_robot_html(robot, [robot.home_readings()], "robot.html")   # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from iwr_calib.errors import DataError
from iwr_calib.present import palette
from iwr_calib.present.animation import DWELL_S, Target, pose_scene, pose_texts, tool_target
from iwr_calib.present.drawing import as_robot, check_labels, pose_label, pose_labels, positions, readings_rows
from iwr_calib.present.palette import AXIS_COLORS, GHOST_OPACITY, PALETTE
from iwr_calib.present.scene import CAMERA_FOV_DEG, DEFAULT_ERROR_SCALE, RobotScene
from iwr_calib.present.scene_html import SceneRecorder, import_meshcat, scene_html, viewer_js

_import_meshcat = import_meshcat  # the name of release 0.1
#: colours by their old names (see :mod:`iwr_calib.present.palette`)
GHOST_COLOR = palette.rgb(palette.GHOST)
MEASURED_COLOR = palette.TARGET
ERROR_COLOR = palette.ERROR_AFTER


def robot_scene(robot, readings_list=None, labels: Sequence[str] | None = None, ghost=None, *,
                measured=None, error_scale: float = DEFAULT_ERROR_SCALE, name: str = "robot",
                ghost_name: str = "nominal", ghost_opacity: float = GHOST_OPACITY, title: str | None = None,
                animate: bool = False) -> RobotScene:
    """A :class:`RobotScene` with ``robot`` at each row of ``readings_list`` (default: home).

    ``robot``/``ghost``: a :class:`~iwr_calib.model.robot.Robot` or a config name/path.  ``ghost``
    (e.g. the nominal robot when ``robot`` is the calibrated one) is drawn translucent at the
    same readings under ``/meshcat/<ghost_name>``.  ``measured`` (one tool position (3,) or pose
    (4,4) in M per configuration) adds the measured tool poses and the error vectors from the
    tool positions ``robot`` predicts, drawn ``error_scale`` times longer.  All configurations
    are drawn at once; ``animate=True`` gives the pose-by-pose view of
    :func:`~iwr_calib.present.animation.pose_scene` instead (``labels`` then are pose numbers,
    default 1..N, and the robots are named ``calibrated``/``nominal``).
    """
    robot = as_robot(robot)
    ghost = None if ghost is None else as_robot(ghost)
    R = readings_rows(robot.home_readings() if readings_list is None else readings_list)
    if animate:
        try:
            numbers = None if labels is None else [int(x) for x in labels]
        except ValueError:
            raise DataError("an animated view names poses by their numbers: give integer labels") from None
        return pose_scene(robot, R, nominal=ghost, pose_numbers=numbers, measured=measured,
                          error_scale=error_scale, title=title)
    labels = check_labels(labels, len(R))
    scene = RobotScene(title or f"iwr-calib: {robot.name}")
    scene.add_frames(robot.geometry)
    if ghost is not None:
        for r, lab in zip(R, labels):
            scene.add_robot(ghost, r, name=ghost_name, label=lab, color=GHOST_COLOR, opacity=ghost_opacity)
        scene.add_legend(f"{ghost_name}: {ghost.name} (ghost, opacity {ghost_opacity:g})", palette.GHOST)
    T_pred = np.array([scene.add_robot(robot, r, name=name, label=lab) for r, lab in zip(R, labels)])
    scene.add_legend(f"{name}: {robot.name} (solid), {len(R)} configuration{'s' * (len(R) != 1)}", palette.ROBOT)
    if measured is not None:
        P, _ = positions(measured, "measured tool poses")
        if len(P) != len(R):
            raise DataError(f"{len(P)} measured tool poses for {len(R)} configurations: give one per configuration")
        scene.add_measured(measured, labels=labels)
        scene.add_errors(T_pred[:, :3, 3], P, scale=error_scale, labels=labels)
        scene.recorder.label = f"error vectors drawn x{error_scale:g} (black), predicted -> measured"
    return scene


def write_robot_html(robot, readings_list, path: str | Path, labels: Sequence[str] | None = None, ghost=None,
                     **options) -> Path:
    """Write an offline meshcat HTML page of ``robot`` at each of ``readings_list`` to ``path``.

    ``readings_list``: (10,) or (N, 10) readings ``[q1..q4, l1..l6]`` (m, rad), or None for home.
    ``labels``: one name per configuration (default ``home`` or ``config000``...).
    ``ghost``: a second robot (e.g. nominal) drawn translucent at the same readings.
    ``options``: those of :func:`robot_scene` (``measured``, ``error_scale``, ``name``,
    ``ghost_name``, ``ghost_opacity``, ``title``, ``animate``) and ``overwrite`` (default True).
    Returns the path written.  Raises :class:`~iwr_calib.errors.UserError` subclasses for bad
    readings (``DataError``, ``ClosureError``) and unwritable paths (``OutputError``).
    """
    overwrite = options.pop("overwrite", True)
    scene = robot_scene(robot, readings_list, labels, ghost, **options)
    return scene.save_html(path, overwrite=overwrite)


def show_robot(config="iwr", readings=None, out: str | Path = "robot.html", **options) -> Path:
    """``iwr-calib show``: write ``out`` showing robot ``config`` (name, path or Robot) at ``readings``.

    ``readings`` None shows the home configuration; several rows are animated one at a time
    unless ``animate=False`` (all at once).  Other options as :func:`write_robot_html`.
    """
    if readings is not None:
        options.setdefault("animate", np.ndim(readings) == 2 and len(readings) > 1)
    return write_robot_html(config, readings, out, **options)


__all__ = ["RobotScene", "SceneRecorder", "Target", "robot_scene", "pose_scene", "pose_texts", "tool_target",
           "write_robot_html", "show_robot", "scene_html", "viewer_js", "pose_label", "pose_labels",
           "DEFAULT_ERROR_SCALE", "CAMERA_FOV_DEG", "DWELL_S", "AXIS_COLORS", "PALETTE"]
