"""A :class:`~iwr_calib.model.geometry.Geometry` as a robot config (the generic ``joints`` form) and back.

Used by calibration files (the calibrated geometry is stored as a config) and by export.
Units SI; placements as ``xyz`` (m) and ``rpy`` (rad).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from iwr_calib.errors import ConfigError
from iwr_calib.model.config import FORMAT, ROBOT_FAMILY, VERSION, validate_config
from iwr_calib.model.geometry import Geometry
from iwr_calib.model.robot import pose_from_xyz_rpy

_AXIS_VEC = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}


def _xyz_rpy(T: np.ndarray) -> dict:
    return {"xyz": [float(x) for x in T[:3, 3]], "rpy": [float(x) for x in pin.rpy.matrixToRpy(T[:3, :3])]}


def geometry_to_config(geom: Geometry, template: dict, name: str, description: str = "") -> dict:
    """A robot config (generic ``joints`` form) carrying ``geom``; ranges and home from ``template``."""
    rows = template["carriage"]["joints"] if "joints" in template["carriage"] else template["carriage"]["dh"]
    joints = []
    for k in range(4):
        j: dict = {"name": f"q{k + 1}", "type": geom.kinds[k], "axis": geom.axis_names[k]}
        j.update(_xyz_rpy(geom.placements[k]))
        j["offset"] = float(geom.joint_offsets[k])
        j["range"] = [float(x) for x in rows[k]["range"]]
        joints.append(j)
    cfg = {"format": FORMAT, "version": VERSION, "robot": ROBOT_FAMILY, "name": name,
           "description": description or f"calibrated from {template.get('name', '?')}",
           "base": _xyz_rpy(geom.base),
           "carriage": {"joints": joints, "tip": _xyz_rpy(geom.tip)},
           "hexapod": {"A": [[float(x) for x in a] for a in geom.A], "B": [[float(x) for x in b] for b in geom.B],
                       "leg_offsets": [float(x) for x in geom.leg_offsets],
                       "leg_range": [float(x) for x in template["hexapod"]["leg_range"]],
                       "home": _xyz_rpy(geom.home)}}
    return validate_config(cfg, name)


def geometry_from_config(cfg: dict) -> Geometry:
    """The :class:`Geometry` of a validated config of the generic ``joints`` form (no xacro needed)."""
    car = cfg["carriage"]
    if "joints" not in car:
        raise ConfigError("geometry_from_config needs the generic 'joints' form; load DH configs with load_robot")
    rows = car["joints"]
    return Geometry(base=pose_from_xyz_rpy(cfg["base"]["xyz"], cfg["base"]["rpy"]),
                    placements=np.array([pose_from_xyz_rpy(r["xyz"], r["rpy"]) for r in rows]),
                    axes=np.array([_AXIS_VEC[r["axis"]] for r in rows]), kinds=tuple(r["type"] for r in rows),
                    joint_offsets=np.array([r.get("offset", 0.0) for r in rows], dtype=float),
                    tip=pose_from_xyz_rpy(car["tip"]["xyz"], car["tip"]["rpy"]),
                    A=np.array(cfg["hexapod"]["A"], dtype=float), B=np.array(cfg["hexapod"]["B"], dtype=float),
                    leg_offsets=np.array(cfg["hexapod"]["leg_offsets"], dtype=float),
                    home=pose_from_xyz_rpy(cfg["hexapod"]["home"]["xyz"], cfg["hexapod"]["home"]["rpy"]),
                    axis_names=tuple(r["axis"] for r in rows))
