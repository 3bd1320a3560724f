"""Geometry <-> robot config, and export of robots (config YAML, URDF, loops file, MJCF).

A calibrated geometry is written as a robot config of the generic ``joints`` form (placements
as xyz + URDF rpy, offsets kept as offsets), which ``load_robot(path)`` reads back and the xacro
turns into a URDF whose joint values are the sensor readings.  Next to it go the loop closures
(``<name>_loops.yaml``, the format of ``robots/iwr_loops.yaml``) and an MJCF model
(``<name>.xml``, :mod:`iwr_calib.deploy.mjcf`) with the loops as equality constraints.  All of
them are in the measurement frame M (the URDF root link ``world`` is M).

Measured targets plug in as fixed frames on the tool: ``targets`` is a sequence of
``(name, placement)`` with ``placement`` the 4x4 pose of the target in the tool frame T; each
becomes a link ``name`` (and an MJCF body) attached to ``tool`` by the fixed joint ``name_joint``.

:func:`export_calibration` is the export of every robot family (the ``export`` command): it
resolves the family of a calibration and lets the family write its files.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import yaml

from iwr_calib.errors import ConfigError, UserError
from iwr_calib.family.registry import family_of, load_calibration, resolve
from iwr_calib.model.geometry import Geometry
from iwr_calib.files import atomic_write_text, check_output_path

if TYPE_CHECKING:
    from iwr_calib.model.robot import Robot

from iwr_calib.model.geometry_config import geometry_from_config, geometry_to_config  # noqa: E402,F401


def config_yaml(cfg: dict, header: str = "") -> str:
    """YAML text of a robot config, with an optional comment header."""
    head = "".join(f"# {line}\n" for line in header.splitlines()) if header else ""
    return head + yaml.safe_dump(cfg, sort_keys=False, default_flow_style=None, width=120)


def exported_robot(geom: Geometry, template: dict, name: str = "iwr_calibrated") -> "Robot":
    """The robot :func:`export_robot` writes for ``geom``: the xacro expanded from its config.

    Its joint values are those of the exported URDF and MJCF (its universal-joint frames follow
    the geometry's home pose), so :func:`~iwr_calib.model.jointstate.joint_states` of this robot
    drives the exported files.
    """
    from iwr_calib.model.robot import load_robot_from_dict

    return load_robot_from_dict(geometry_to_config(geom, template, name), source=f"{name}.yaml")


def _target_list(targets) -> list[tuple[str, np.ndarray]]:
    out = []
    for item in targets or ():
        if hasattr(item, "placement") and hasattr(item, "name"):  # a measure.targets.Target
            item = (item.name, item.placement)
        name, T = item
        T = np.asarray(T, dtype=float)
        if not _NAME.fullmatch(str(name)) or T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ConfigError(f"target {name!r}: needs a plain name and a finite 4x4 placement in the tool frame")
        if not np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-9) or np.linalg.det(T[:3, :3]) < 0:
            raise ConfigError(f"target {name!r}: the rotation of its placement is not a rotation matrix")
        out.append((str(name), T))
    return out


def add_target_frames(urdf: str, targets, parent: str = "tool") -> str:
    """The URDF with one fixed link per target ``(name, 4x4 placement in the parent frame)``."""
    import xml.etree.ElementTree as ET

    items = _target_list(targets)
    if not items:
        return urdf
    root = ET.fromstring(urdf)
    taken = {e.get("name") for e in root if e.tag in ("link", "joint")}
    lines = []
    for name, T in items:
        if name in taken or f"{name}_joint" in taken:
            raise ConfigError(f"target {name!r}: the robot already has a link or joint of that name")
        taken |= {name, f"{name}_joint"}
        xyz = " ".join(repr(float(x)) for x in T[:3, 3])
        rpy = " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(T[:3, :3]))
        lines += [f'  <joint name="{name}_joint" type="fixed">', f'    <parent link="{parent}"/>',
                  f'    <child link="{name}"/>', f'    <origin xyz="{xyz}" rpy="{rpy}"/>', "  </joint>",
                  f'  <link name="{name}">',
                  '    <inertial><mass value="0.001"/><origin xyz="0 0 0"/>'
                  '<inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/></inertial>',
                  "  </link>"]
    end = urdf.rindex("</robot>")
    return urdf[:end] + "\n".join(lines) + "\n" + urdf[end:]


def loops_yaml(loops: list[dict], header: str = "") -> str:
    """Text of a loops file (format ``iwr-calib/loops``, version 1) for ``loops``."""
    head = "".join(f"# {line}\n" for line in header.splitlines()) if header else ""
    body = yaml.safe_dump({"format": "iwr-calib/loops", "version": 1}, sort_keys=False)
    rows = "".join("  - " + yaml.safe_dump({k: loop[k] for k in ("name", "frame1", "frame2", "type") if k in loop},
                                          sort_keys=False, default_flow_style=True, width=200)
                   for loop in loops)
    return head + body + "loops:\n" + rows


def robot_files(robot: "Robot", name: str, *, header: str = "", targets=()) -> dict[str, str]:
    """The texts export writes for ``robot``: ``{suffix: text}`` for ``.urdf``, ``_loops.yaml``, ``.xml``.

    The MJCF carries a keyframe ``home`` (the closed home configuration).
    """
    from iwr_calib.deploy.mjcf import urdf_to_mjcf
    from iwr_calib.model.jointstate import joint_states

    urdf = add_target_frames(robot.urdf, targets)
    home = joint_states(robot, robot.home_readings()[None])
    note = " ".join(header.splitlines()) if header else f"robot {name} exported by iwr-calib"
    mjcf = urdf_to_mjcf(urdf, robot.loops, keyframes={"home": home.as_dict(0)} if home.converged[0] else None,
                        comment=f"{note}; loops as equality constraints; frame M = worldbody; SI units")
    loops = loops_yaml(robot.loops, header=(f"{header.splitlines()[0]}\n" if header else "") +
                       f"Loop closures of {name}.urdf / {name}.xml: frame1 and frame2 coincide (3-D point "
                       "constraint).")
    return {".urdf": urdf, "_loops.yaml": loops, ".xml": mjcf}


def export_robot(geom: Geometry, template: dict, out_dir: str | Path, name: str, *, header: str = "",
                 force: bool = False, inputs=(), targets=()) -> tuple[Path, Path]:
    """:func:`export_geometry`, returning only the config and URDF paths (the release 0.2 API)."""
    paths = export_geometry(geom, template, out_dir, name, header=header, force=force, inputs=inputs,
                            targets=targets)
    return paths[0], paths[1]


def export_geometry(geom: Geometry, template: dict, out_dir: str | Path, name: str, *, header: str = "",
                    force: bool = False, inputs=(), targets=()) -> list[Path]:
    """Write ``<out_dir>/<name>.yaml`` (robot config), ``.urdf``, ``_loops.yaml`` and ``.xml`` (MJCF).

    Returns the paths written, in that order.  ``targets``: fixed target frames on the tool
    (see the module docstring).
    """
    from iwr_calib.model.robot import load_robot

    out = Path(out_dir)
    cfg = geometry_to_config(geom, template, name)
    targets = _target_list(targets)
    _check_outputs(out, name, inputs, force)
    paths = [atomic_write_text(out / f"{name}.yaml", config_yaml(cfg, header), force=force, inputs=inputs)]
    robot = load_robot(paths[0])
    for suffix, text in robot_files(robot, name, header=header, targets=targets).items():
        paths.append(atomic_write_text(out / f"{name}{suffix}", text, force=force, inputs=inputs))
    return paths


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
SUFFIXES = (".yaml", ".urdf", "_loops.yaml", ".xml")


def _check_outputs(out: Path, name: str, inputs, force: bool) -> None:
    from iwr_calib.errors import OutputError

    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a directory (--out names the output directory)")
    for suffix in SUFFIXES:
        check_output_path(out / f"{name}{suffix}", inputs=inputs, force=force)


def export_nominal(rob, out_dir: str | Path, *, name: str | None = None, force: bool = False,
                   targets=()) -> list[Path]:
    """Export a nominal robot (a :class:`~iwr_calib.model.robot.Robot`, or a config name or path): its
    config as ``<name>.yaml``, and the URDF, loops file and MJCF of the loader's model."""
    from iwr_calib.model.robot import load_robot

    if rob is None or isinstance(rob, (str, Path)):
        rob = load_robot(rob or "iwr")
    name = _check_name(name, rob.name)
    out = Path(out_dir)
    inputs = [p for p in [rob.config_path] if p is not None and Path(p).is_file()]
    _check_outputs(out, name, inputs, force)
    header = (f"Nominal IWR robot {rob.name} exported by iwr-calib from config {Path(rob.config_path).name}\n"
              f"SI units; load with iwr_calib.load_robot(path)")
    paths = [atomic_write_text(out / f"{name}.yaml", config_yaml(rob.config, header), force=force, inputs=inputs)]
    for suffix, text in robot_files(rob, name, header=header, targets=targets).items():
        paths.append(atomic_write_text(out / f"{name}{suffix}", text, force=force, inputs=inputs))
    return paths


def _check_name(name: str | None, default: str) -> str:
    from iwr_calib.errors import UserError

    if name is not None:
        if not _NAME.fullmatch(name):
            raise UserError(f"--name {name!r}: give a plain file name stem (letters, digits, '_', '-', '.'; "
                            "no directory)")
        return name
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", str(default or "iwr_calibrated"))
    return name.lstrip("._-") or "iwr_calibrated"


def export_calibrated(cal, out_dir: str | Path, *, name: str | None = None, force: bool = False,
                      targets=None) -> list[Path]:
    """Export a loaded CAL.json to ``out_dir``: ``<name>.yaml`` (config for ``load_robot``), ``<name>.urdf``,
    ``<name>_loops.yaml``, ``<name>.xml``.

    ``name`` defaults to the calibrated geometry's name.  Every output is checked before any is
    written.  ``targets`` (``(name, 4x4 placement in T)`` pairs) default to the targets of the
    calibrated geometry, if it has any.
    """
    name = _check_name(name, cal.data.get("geometry", {}).get("name") or "iwr_calibrated")
    out = Path(out_dir)
    _check_outputs(out, name, [cal.path], force)
    if targets is None:
        g = cal.geometry
        targets = list(zip(getattr(g, "target_names", ()), getattr(g, "targets", ())))
    header = (f"Calibrated IWR geometry exported by iwr-calib from {cal.path.name}\n"
              f"model {cal.data.get('model')}, method {cal.data.get('method')}; SI units; load with "
              f"iwr_calib.load_robot(path)")
    return export_geometry(cal.geometry, cal.robot_config, out, name, header=header, force=force,
                           inputs=[cal.path], targets=targets)


def export_calibration(calibration: str | Path | None, out_dir: str | Path, *, name: str | None = None,
                       force: bool = False, nominal: bool = False, robot: str | None = None, targets=None,
                       tip: str | None = None, family=None) -> list[Path]:
    """Export a CAL.json (or, with ``nominal``, the nominal robot of ``robot``) to ``out_dir``; the paths.

    The ``export`` command's job for every robot family (:mod:`iwr_calib.jobs.export`): the family is
    ``family`` when the caller resolved it, else the one the calibration (or ``robot``) names; the
    family's own ``export`` writes the files.
    """
    if nominal and calibration is not None:
        raise UserError("give either a calibration file or --nominal, not both")
    if not nominal and calibration is None:
        raise UserError("give a calibration file (CAL.json) to export, or --nominal for the nominal robot")
    fam = family_of(family, robot if nominal else None, calibration)
    if nominal:
        return fam.export(fam.load_robot(robot, tip=tip), None, out_dir, name=name, force=force, targets=targets)
    if robot is not None:
        other = resolve(robot)
        if other.name != fam.name:
            raise ConfigError(f"{calibration}: the calibration is of a {fam.name} robot, --robot {robot} names a "
                              f"{other.name} robot; leave out --robot (a calibration carries its own robot)")
        raise UserError("--robot applies to --nominal; a calibration carries its own robot")
    cal = load_calibration(fam, calibration)
    return fam.export(fam.robot_for(None, tip, cal), cal, out_dir, name=name, force=force, targets=targets)
