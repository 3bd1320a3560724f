"""Export of a calibrated serial robot as a URDF for plain Pinocchio (``iwr-calib export``).

The source URDF is copied with:

* the ``<origin>`` of every moving joint replaced by its calibrated placement (the joint offset
  is folded in as a rotation/translation about the joint's own axis, so the joint values stay
  the sensor readings);
* a new root link ``measurement_frame`` (the tracker frame M) and a fixed joint to the old root
  carrying the calibrated base ``T_M_W``: the world frame of the loaded model is M;
* one link ``<tip>_target<k>`` per target, fixed to the tip link at its calibrated placement.

``pin.buildModelFromUrdf`` of the file then predicts, at the readings (and the locked joints at
the calibration's ``q_locked``), exactly the calibrated target poses of ``iwr-calib predict``.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from iwr_calib.errors import ConfigError, OutputError, UserError
from iwr_calib.files import atomic_write_text, check_output_path
from iwr_calib.serial.load import source_urdf
from iwr_calib.serial.robot import SerialRobot, _se3

ROOT = "measurement_frame"
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def _fmt(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _set_origin(joint: ET.Element, X: pin.SE3) -> None:
    o = joint.find("origin")
    if o is None:
        o = ET.SubElement(joint, "origin")
    o.set("xyz", _fmt(X.translation))
    o.set("rpy", _fmt(pin.rpy.matrixToRpy(X.rotation)))


def _body_frame(model: pin.Model, name: str) -> pin.Frame:
    if not model.existFrame(name, pin.FrameType.BODY):
        raise ConfigError(f"export: link {name!r} is not a body of the model")
    return model.frames[model.getFrameId(name, pin.FrameType.BODY)]


def _tip_link(model: pin.Model, tip_id: int) -> str:
    """The URDF link whose frame coincides with the tip frame."""
    tip = model.frames[tip_id]
    if tip.type == pin.FrameType.BODY:
        return tip.name
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == tip.parentJoint and \
                np.allclose(f.placement.homogeneous, tip.placement.homogeneous, atol=1e-12):
            return f.name
    raise ConfigError(f"export: the tip frame {tip.name!r} is not at a link of the URDF; give --tip a link name")


def calibrated_urdf(cal) -> str:
    """URDF text of a :class:`~iwr_calib.serial.calfile.LoadedSerialCalibration` (module docstring)."""
    rob, theta = cal.robot, cal.theta
    src = source_urdf(rob)
    try:
        tree = ET.parse(src)
    except (OSError, ET.ParseError) as err:
        raise ConfigError(f"{src}: cannot read the URDF to export ({err})") from None
    root = tree.getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    children = {c.get("link") for c in (j.find("child") for j in joints.values()) if c is not None}
    links = [nm for link in root.findall("link") if (nm := link.get("name")) is not None]
    roots = [nm for nm in links if nm not in children]
    if len(roots) != 1:
        raise ConfigError(f"{src}: the URDF has {len(roots)} root links; export needs one")
    if ROOT in links:
        raise ConfigError(f"{src}: the URDF already has a link {ROOT!r}")
    m = rob.model
    smod = rob.source_model
    tip_parent = smod.frames[smod.getFrameId(rob.tool_frame)].parentJoint if smod.existFrame(rob.tool_frame) else None
    if tip_parent is not None:
        locked = [smod.names[j] for j in smod.supports[tip_parent][1:] if smod.names[j] not in rob.joint_names]
        if locked:
            raise ConfigError(f"export: joints {', '.join(locked)} on the chain are locked; export needs every "
                              "joint between the root and the tip to be calibrated")
    for k, j in enumerate(rob.joint_ids):
        nm = rob.joint_names[k]
        if nm not in joints:
            raise ConfigError(f"{src}: joint {nm!r} is not in the URDF")
        parent = joints[nm].find("parent")
        parent_link = parent.get("link") if parent is not None else None
        if parent_link is None:
            raise ConfigError(f"{src}: joint {nm!r} has no <parent link=...>")
        F = _body_frame(m, parent_link)
        M = rob.joint_placements[k] * pin.exp6(pin.Motion(theta[rob.s_joint[k]])) * \
            pin.exp6(pin.Motion(theta[rob.i_offset[k]] * rob.motion[j]))
        _set_origin(joints[nm], F.placement.inverse() * M)
    B = _se3(rob.base_pose(theta, cal.base_registered))
    ET.SubElement(root, "link", name=ROOT)
    j0 = ET.SubElement(root, "joint", name=f"{ROOT}_joint", type="fixed")
    ET.SubElement(j0, "parent", link=ROOT)
    ET.SubElement(j0, "child", link=roots[0])
    _set_origin(j0, B)
    tip_link = _tip_link(m, rob.tool_id)
    Ft = _body_frame(m, tip_link)
    for k, nm in enumerate(rob.target_frame_names()):
        if nm in links:
            raise ConfigError(f"{src}: the URDF already has a link {nm!r}")
        X = rob.tool_placement * _se3(rob.target_placements[k]) * pin.exp6(pin.Motion(theta[rob.s_targets[k]]))
        ET.SubElement(root, "link", name=nm)
        jt = ET.SubElement(root, "joint", name=f"{nm}_joint", type="fixed")
        ET.SubElement(jt, "parent", link=tip_link)
        ET.SubElement(jt, "child", link=nm)
        _set_origin(jt, Ft.placement.inverse() * X)
    ET.indent(tree, space="  ")
    what = f"calibrated by iwr-calib ({cal.path.name})" if cal.path is not None else "nominal, exported by iwr-calib"
    head = (f"<?xml version=\"1.0\"?>\n<!-- {rob.name} {what}: world = measurement "
            f"frame M; targets {', '.join(rob.target_frame_names())}; SI units -->\n")
    return head + ET.tostring(root, encoding="unicode") + "\n"


@dataclass
class NominalCalibration:
    """The nominal robot in the shape of a calibration (``theta`` zero, world frame = M), for export."""

    robot: SerialRobot
    path: Path | None = None

    @property
    def theta(self) -> np.ndarray:
        return self.robot.zero()

    @property
    def base_registered(self) -> np.ndarray:
        return np.eye(4)


def export_serial(cal, out_dir, *, name: str | None = None, force: bool = False) -> list[Path]:
    """Write ``<out_dir>/<name>.urdf`` (name default ``<robot>_calibrated``, nominal: ``<robot>_nominal``);
    return the path.  ``cal``: a loaded serial calibration or a :class:`NominalCalibration`."""
    if name is not None and not _NAME.fullmatch(name):
        raise UserError(f"--name {name!r}: give a plain file name stem (letters, digits, '_', '-', '.'; no directory)")
    suffix = "calibrated" if cal.path is not None else "nominal"
    name = name or re.sub(r"[^A-Za-z0-9_.-]", "_", f"{cal.robot.name}_{suffix}").lstrip("._-")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a directory (--out names the output directory)")
    inputs = ([cal.path] if cal.path is not None else []) + \
        ([cal.robot.source] if not cal.robot.source.startswith("example-robot-data:") else [])
    path = check_output_path(out / f"{name}.urdf", inputs=inputs, force=force)
    return [atomic_write_text(path, calibrated_urdf(cal), force=force, inputs=inputs)]
