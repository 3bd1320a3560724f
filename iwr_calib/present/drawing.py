"""Geometry helpers of the 3-D views: robot visual models, cylinder poses, scene-tree names, input checks.

Everything here is in the measurement frame M, in metres.  Scene-tree names are made safe for
meshcat paths by :func:`safe_name`; :func:`pose_label` names a pose by its number in the data
file (``pose_07``), the one name robots, targets and error vectors of that pose share.
"""

from __future__ import annotations

import re
from typing import Sequence

import numpy as np

from iwr_calib.errors import DataError


def axis_cylinder_pose(axis: int, length: float) -> np.ndarray:
    """Pose of a meshcat cylinder (along its local y) lying on ``axis`` from 0 to ``length``."""
    T = np.eye(4)
    if axis == 0:  # y -> x
        T[:3, :3] = [[0, 1, 0], [-1, 0, 0], [0, 0, 1]]
    elif axis == 2:  # y -> z
        T[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    T[axis, 3] = length / 2
    return T


def segment_pose(p0, p1) -> tuple[np.ndarray, float]:
    """Pose of a cylinder (local y axis) from ``p0`` to ``p1`` (m, in M) and its length (m)."""
    d = np.asarray(p1, float) - np.asarray(p0, float)
    n = float(np.linalg.norm(d))
    T = np.eye(4)
    T[:3, 3] = (np.asarray(p0, float) + np.asarray(p1, float)) / 2
    if n > 0:
        y = d / n
        a = np.array([1.0, 0, 0]) if abs(y[0]) < 0.9 else np.array([0, 0, 1.0])
        x = np.cross(y, a)
        x /= np.linalg.norm(x)
        z = np.cross(x, y)
        T[:3, :3] = np.column_stack([x, y, z])
    return T, n


def safe_name(label) -> str:
    """``label`` as one meshcat path element (letters, digits, ``_.+-``)."""
    name = re.sub(r"[^A-Za-z0-9_.+-]+", "_", str(label)).strip("_")
    return name or "_"


def pose_label(number: int, width: int = 2) -> str:
    """The scene-tree name of the pose numbered ``number`` in the data file: ``pose_07``."""
    return f"pose_{int(number):0{width}d}"


def pose_labels(numbers: Sequence[int]) -> list[str]:
    """:func:`pose_label` of each number, all with the width of the largest (``pose_07``, ``pose_25``)."""
    numbers = [int(n) for n in numbers]
    width = max(2, len(str(max(numbers)))) if numbers else 2
    return [pose_label(n, width) for n in numbers]


def positions(X, what: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Positions (N,3) and, for poses, rotations (N,3,3) from (N,3), (3,), (N,4,4) or (4,4)."""
    X = np.asarray(X, dtype=float)
    if X.shape[-2:] == (4, 4):
        X = X.reshape(-1, 4, 4)
        return X[:, :3, 3], X[:, :3, :3]
    if X.shape[-1:] == (3,) and X.ndim <= 2:
        return X.reshape(-1, 3), None
    raise DataError(f"{what}: expected positions (N, 3) or poses (N, 4, 4), got an array of shape {X.shape}")


def readings_rows(readings_list) -> np.ndarray:
    """Readings as rows (N, 10) ``[q1..q4, l1..l6]`` (m, rad); a DataError names a wrong shape."""
    R = np.asarray(readings_list, dtype=float)
    if R.ndim == 1:
        R = R[None, :]
    if R.ndim != 2 or R.shape[1] != 10 or len(R) == 0:
        raise DataError(f"robot configurations need rows of 10 readings [q1..q4, l1..l6], got shape {R.shape}")
    return R


def check_labels(labels, n: int) -> list[str]:
    """``n`` configuration labels, unique as meshcat names (default ``home`` or ``config000``...)."""
    if labels is None:
        return ["home"] if n == 1 else [f"config{i:03d}" for i in range(n)]
    labels = [str(x) for x in labels]
    if len(labels) != n:
        raise DataError(f"{len(labels)} labels for {n} configurations")
    safe = [safe_name(x) for x in labels]
    if len(set(safe)) != n:
        dup = sorted({x for x in safe if safe.count(x) > 1})
        raise DataError(f"configuration labels must be unique (as meshcat names): {dup} repeat")
    return labels


_TEMPLATE_MODELS: dict[str, object] = {}


def _template_model(robot):
    """The unmodified model of the robot's URDF (where its visual placements were measured)."""
    import pinocchio as pin

    m = _TEMPLATE_MODELS.get(robot.urdf)
    if m is None:
        m = pin.buildModelFromXML(robot.urdf)
        if len(_TEMPLATE_MODELS) > 8:
            _TEMPLATE_MODELS.clear()
        _TEMPLATE_MODELS[robot.urdf] = m
    return m


def visual_model(robot, color: Sequence[float] | None = None, opacity: float | None = None):
    """A copy of the robot's visual model, re-anchored on the robot's (perturbed) frames, recoloured.

    ``Robot.with_geometry`` moves joints and frames but keeps the URDF visual model, whose
    placements are relative to the parent *joints* of the URDF: each visual is moved with its
    parent frame so that, e.g., the base sphere follows a changed base pose.  ``color`` (r, g, b
    in 0..1) replaces every visual's colour, ``opacity`` its alpha.
    """
    vm = robot.visual_model.copy()
    tmpl = _template_model(robot)
    model = robot.model
    for go in vm.geometryObjects:
        f = go.parentFrame
        if 0 <= f < min(tmpl.nframes, model.nframes) and tmpl.frames[f].name == model.frames[f].name:
            old, new = tmpl.frames[f].placement, model.frames[f].placement
            if not old.isApprox(new):
                go.placement = new * old.inverse() * go.placement
        rgba = np.array(go.meshColor, dtype=float)
        if color is not None:
            rgba[:3] = color[:3]
        if opacity is not None:
            rgba[3] = opacity
        go.meshColor = rgba
    return vm


def as_robot(robot):
    """A :class:`~iwr_calib.model.robot.Robot` from a Robot or a config name/path."""
    from iwr_calib.model.robot import Robot, load_robot

    return robot if isinstance(robot, Robot) else load_robot(robot)


class Bounds:
    """Axis-aligned bounds (m, in M) of what the camera must show; NaN/inf points are ignored."""

    def __init__(self) -> None:
        self.lo = np.full(3, np.inf)
        self.hi = np.full(3, -np.inf)

    def add(self, P) -> None:
        P = np.asarray(P, float).reshape(-1, 3)
        P = P[np.all(np.isfinite(P), axis=1)]
        if len(P):
            self.lo = np.minimum(self.lo, P.min(0))
            self.hi = np.maximum(self.hi, P.max(0))

    def frame(self, fov_deg: float = 75.0, margin: float = 1.15) -> tuple[np.ndarray, np.ndarray]:
        """(camera position, target) that show the whole box in a camera of vertical ``fov_deg``.

        The target is the box's centre; the camera looks at it from the (+x, +y, +z) side, at the
        distance where the box's bounding sphere fits the field of view, times ``margin``.
        """
        if not np.all(np.isfinite(self.lo)):
            lo = hi = np.zeros(3)
        else:
            lo, hi = self.lo, self.hi
        target = (lo + hi) / 2
        radius = max(0.15, float(np.linalg.norm(hi - lo)) / 2)
        dist = margin * radius / np.sin(np.radians(fov_deg) / 2)
        d = np.array([1.0, 0.8, 0.65])
        return target + d / np.linalg.norm(d) * dist, target


__all__ = ["axis_cylinder_pose", "segment_pose", "safe_name", "pose_label", "pose_labels", "positions",
           "readings_rows", "check_labels", "visual_model", "as_robot", "Bounds"]
