"""Where a serial robot comes from: a URDF path or an example-robot-data robot.

A robot's ``source`` is :data:`ERD_PREFIX` and the robot's name (example-robot-data) or the path
of its URDF; :func:`example_robot_urdf` finds the URDF file of an example-robot-data robot.  Light
on purpose (no Pinocchio import): :mod:`iwr_calib.serial.family` uses it to claim ``--robot`` values.
"""

from __future__ import annotations

from pathlib import Path

from iwr_calib.errors import ConfigError

#: The ``source`` of a robot built from example-robot-data: this prefix, then the robot's name.
ERD_PREFIX = "example-robot-data:"


def example_robot_urdf(name: str) -> Path:
    """The URDF file of example-robot-data robot ``name``."""
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:
        raise ConfigError("example-robot-data is not installed (pip install example-robot-data)") from None
    if name not in ROBOTS:
        raise ConfigError(f"example-robot-data has no robot {name!r}")
    loader = ROBOTS[name]()
    return Path(loader.df_path)
