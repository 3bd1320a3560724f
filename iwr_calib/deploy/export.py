"""Geometry <-> robot config, and export of calibrated robots (config YAML and URDF).

A calibrated geometry is written as a robot config of the generic ``joints`` form (placements
as xyz + URDF rpy, offsets kept as offsets), which ``load_robot(path)`` reads back and the xacro
turns into a URDF whose joint values are the sensor readings.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

from iwr_calib.model.config import FORMAT, ROBOT_FAMILY, VERSION, validate_config
from iwr_calib.errors import ConfigError
from iwr_calib.model.geometry import Geometry
from iwr_calib.files import atomic_write_text
from iwr_calib.model.robot import pose_from_xyz_rpy

_AXIS_VEC = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}


def _xyz_rpy(T: np.ndarray) -> dict:
    return {"xyz": [float(x) for x in T[:3, 3]], "rpy": [float(x) for x in pin.rpy.matrixToRpy(T[:3, :3])]}


def geometry_to_config(geom: Geometry, template: dict, name: str, description: str = "") -> dict:
    """A robot config (generic ``joints`` form) carrying ``geom``; ranges and home from ``template``."""
    rows = template["carriage"]["joints"] if "joints" in template["carriage"] else template["carriage"]["dh"]
    joints = []
    for k in range(4):
        j = {"name": f"q{k + 1}", "type": geom.kinds[k], "axis": geom.axis_names[k]}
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


def config_yaml(cfg: dict, header: str = "") -> str:
    """YAML text of a robot config, with an optional comment header."""
    head = "".join(f"# {line}\n" for line in header.splitlines()) if header else ""
    return head + yaml.safe_dump(cfg, sort_keys=False, default_flow_style=None, width=120)


def export_robot(geom: Geometry, template: dict, out_dir: str | Path, name: str, *, header: str = "",
                 force: bool = False, inputs=()) -> tuple[Path, Path]:
    """Write ``<out_dir>/<name>.yaml`` (robot config) and ``<out_dir>/<name>.urdf``; return both paths."""
    from iwr_calib.model.robot import load_robot

    out = Path(out_dir)
    cfg = geometry_to_config(geom, template, name)
    yaml_path = atomic_write_text(out / f"{name}.yaml", config_yaml(cfg, header), force=force, inputs=inputs)
    robot = load_robot(yaml_path)
    urdf_path = atomic_write_text(out / f"{name}.urdf", robot.urdf, force=force, inputs=inputs)
    return yaml_path, urdf_path


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def export_calibration(calibration: str | Path, out_dir: str | Path, *, name: str | None = None,
                       force: bool = False) -> list[Path]:
    """Export a CAL.json as ``<out_dir>/<name>.yaml`` (config for ``load_robot``) and ``.urdf``.

    ``name`` defaults to the calibrated geometry's name.  Every output is checked first.
    """
    from iwr_calib.calibrate.calfile import load_calibration
    from iwr_calib.errors import OutputError, UserError
    from iwr_calib.files import check_output_path

    cal = load_calibration(calibration)
    if name is not None:
        if not _NAME.fullmatch(name):
            raise UserError(f"--name {name!r}: give a plain file name stem (letters, digits, '_', '-', '.'; "
                            "no directory)")
    else:
        name = re.sub(r"[^A-Za-z0-9_.-]", "_", str(cal.data.get("geometry", {}).get("name") or "iwr_calibrated"))
        name = name.lstrip("._-") or "iwr_calibrated"
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a directory (--out names the output directory)")
    for suffix in (".yaml", ".urdf"):
        check_output_path(out / f"{name}{suffix}", inputs=[calibration], force=force)
    header = (f"Calibrated IWR geometry exported by iwr-calib from {cal.path.name}\n"
              f"model {cal.data.get('model')}, method {cal.data.get('method')}; SI units; load with "
              f"iwr_calib.load_robot(path)")
    return list(export_robot(cal.geometry, cal.robot_config, out, name, header=header, force=force,
                             inputs=[calibration]))
