"""The serial robot of ``--robot`` and ``--tip`` (:func:`load_serial`) and the URDF it came from
(:func:`source_urdf`).

``--robot`` names an example-robot-data robot (``ur10``, ``ur5``, ``kinova``...) or a URDF path
(which family a ``--robot`` names: :mod:`iwr_calib.family.registry`).  The constructors themselves
are :class:`~iwr_calib.serial.robot.SerialRobot`'s; ``robot_from_model``, ``robot_from_urdf`` and
``robot_from_example_robot_data`` are their old names.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from iwr_calib.errors import ConfigError, InputError  # noqa: F401 (InputError: re-exported)
from iwr_calib.serial.sources import ERD_PREFIX, example_robot_urdf  # noqa: F401 (re-exported)
from iwr_calib.serial.robot import SerialRobot


def robot_from_model(model: pin.Model, tool_frame: str | None = None, **kw) -> SerialRobot:
    """:meth:`SerialRobot.from_model <iwr_calib.serial.robot.SerialRobot.from_model>` (its keywords)."""
    return SerialRobot.from_model(model, tool_frame, **kw)


def robot_from_urdf(path, tool_frame: str | None = None, **kw) -> SerialRobot:
    """:meth:`SerialRobot.from_urdf <iwr_calib.serial.robot.SerialRobot.from_urdf>`: a URDF, kinematics only."""
    return SerialRobot.from_urdf(path, tool_frame, **kw)


def robot_from_example_robot_data(name: str, tool_frame: str | None = None, **kw) -> SerialRobot:
    """:meth:`SerialRobot.from_example_robot_data <iwr_calib.serial.robot.SerialRobot.from_example_robot_data>`."""
    return SerialRobot.from_example_robot_data(name, tool_frame, **kw)


def load_serial(robot: str, tip: str | None = None, *, n_targets: int = 1, joints=None,
                q_locked=None, target_placements=None) -> SerialRobot:
    """The serial robot of ``--robot`` (example-robot-data name or URDF path) and ``--tip``.

    ``n_targets`` targets at the tip frame (nominal placements ``target_placements (K, 4, 4)``,
    default the identity); ``joints`` restricts the moving joints (default: every joint that
    moves the tip).
    """
    P = np.repeat(np.eye(4)[None], max(int(n_targets), 1), axis=0) if target_placements is None else \
        np.asarray(target_placements, dtype=float)
    text = str(robot)
    if text.startswith(ERD_PREFIX):
        text = text[len(ERD_PREFIX):]
    else:
        p = Path(text)
        if p.suffix.lower() in (".urdf", ".xml") or p.exists():
            return robot_from_urdf(p, tip, target_placements=P, joints=joints, q_locked=q_locked)
    return robot_from_example_robot_data(text, tip, target_placements=P, joints=joints, q_locked=q_locked)


def source_urdf(robot: SerialRobot) -> Path:
    """The URDF file the robot was built from (for export)."""
    if robot.source.startswith(ERD_PREFIX):
        return example_robot_urdf(robot.source[len(ERD_PREFIX):])
    if robot.source:
        return Path(robot.source)
    raise ConfigError(f"robot {robot.name!r} was not built from a URDF; export needs one")

