"""The pose-by-pose 3-D view of the calibration report (``view.html``), for every robot family.

The view steps through (at most :data:`MAX_VIEW_POSES`, evenly spread) poses of the report's
data: the family draws its nominal robot (a translucent grey ghost) and its calibrated robot
(solid orange) at each (``family.draw_report_robots``: the IWR's meshes, a serial robot's
skeleton); the measured targets, their error vectors before/after (drawn ``error_scale`` times),
the labels and the animation are the same for every family
(:func:`iwr_calib.present.animation.finish_pose_scene`; ``view.html#pose=N``, ``#all``).
Without data the calibrated and nominal robots are drawn at rest.  Positions in M, m.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.present.animation import Target, finish_pose_scene
from iwr_calib.family.report_records import ReportErrors
from iwr_calib.present.scene import DEFAULT_ERROR_SCALE, RobotScene

__all__ = ["MAX_VIEW_POSES", "shown_poses", "pose_view", "pose_view_html"]

MAX_VIEW_POSES = 60  # poses of the 3-D view (evenly spread when the data have more)


def shown_poses(n: int, max_poses: int = MAX_VIEW_POSES) -> np.ndarray:
    """Indices of the ``n`` rows the view shows: all, or ``max_poses`` evenly spread (first and last kept)."""
    if n <= max_poses:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_poses).round().astype(int))


def _rows(a, idx):
    return None if a is None else np.asarray(a, float)[idx]


def pose_view(family, rob, cal, errors: ReportErrors | None, *, title: str,
              error_scale: float = DEFAULT_ERROR_SCALE, max_poses: int = MAX_VIEW_POSES) -> tuple[RobotScene, str]:
    """(the scene, a sentence describing it) of calibration ``cal`` of ``family``'s robot ``rob`` on
    the data whose :class:`ReportErrors` are ``errors`` (None: the robots at rest, no data)."""
    scene = RobotScene(title)
    if errors is None:
        drawn = family.draw_report_robots(scene, rob, cal, None, np.arange(0), [])
        scene.recorder.label = drawn.label
        return scene, drawn.words + "."
    idx = shown_poses(errors.n, max_poses)
    numbers = [int(errors.numbers[i]) for i in idx]
    drawn = family.draw_report_robots(scene, rob, cal, errors.view, idx, numbers)
    targets = [Target(t.name, _rows(t.measured, idx), _rows(t.before, idx), _rows(t.after, idx))
               for t in errors.view_targets]
    finish_pose_scene(scene, numbers, drawn.drawn, drawn.groups, targets, measured=_rows(errors.measured, idx),
                      rot_before=_rows(errors.rot_before, idx), rot_after=_rows(errors.rot_after, idx),
                      error_scale=error_scale)
    text = (f"{len(idx)} of the {errors.n} poses, one at a time (add #all to the view's address for all at once): "
            f"{drawn.words}, {errors.measured_words} (magenta) and the position errors predicted -> measured, "
            f"drawn x{error_scale:g}, of the nominal robot (teal) and of the calibrated one (black); the label gives "
            "the pose number and its errors")
    return scene, text + "."


def pose_view_html(family, rob, cal, errors: ReportErrors | None, *, title: str,
                   error_scale: float = DEFAULT_ERROR_SCALE, max_poses: int = MAX_VIEW_POSES) -> tuple[str, str]:
    """(HTML of the view, a sentence describing it): :func:`pose_view` as one offline page."""
    scene, text = pose_view(family, rob, cal, errors, title=title, error_scale=error_scale, max_poses=max_poses)
    return scene.static_html(), text
