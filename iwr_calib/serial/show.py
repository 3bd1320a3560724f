"""``iwr-calib show --robot <serial robot>``: the nominal robot at given joint readings, as an offline page.

The robot is drawn as in the report's view (:func:`iwr_calib.serial.view.draw_skeleton`: spheres at
the root and the moving joints' origins, cylinders between them, the tip frame's triad), in its
URDF world frame W (the nominal robot has no measurement frame).  Readings: one per moving joint,
in the URDF's order (:attr:`SerialRobot.joint_names`), SI (rad; m for prismatic joints); default
zeros brought into the joint ranges.  A reading outside its URDF range is refused, as in a
measurement file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iwr_calib.errors import UserError

__all__ = ["SerialShown", "parse_serial_readings", "show_serial_readings"]

#: Slack at the ends of a range (m or rad), as for the IWR's readings (computed, not typed values).
RANGE_SLACK = 1e-6


@dataclass
class SerialShown:
    """What ``show`` drew: the page, the joint readings (SI) and the tip pose ``T_W_tip`` they give."""

    path: Path
    names: tuple[str, ...]
    readings: np.ndarray
    T_W_tip: np.ndarray
    tip: str

    def lines(self) -> list[str]:
        """The console report: readings and the tip pose (m, quaternion xyzw, and degrees of rotation)."""
        import pinocchio as pin

        q = ", ".join(f"{n} {v:.6g}" for n, v in zip(self.names, self.readings))
        xyz = self.T_W_tip[:3, 3]
        quat = pin.Quaternion(self.T_W_tip[:3, :3]).coeffs()
        angle = np.degrees(np.linalg.norm(pin.log3(self.T_W_tip[:3, :3])))
        return [f"readings (SI: m, rad): {q}",
                f"tip {self.tip} in the URDF world frame: xyz [{xyz[0]:.6f}, {xyz[1]:.6f}, {xyz[2]:.6f}] m, "
                f"quaternion xyzw [{quat[0]:.6f}, {quat[1]:.6f}, {quat[2]:.6f}, {quat[3]:.6f}] (rotation "
                f"{angle:.4f} deg)",
                f"wrote {self.path}"]


def parse_serial_readings(rob, text: str | None) -> np.ndarray:
    """``--readings`` of ``rob``: one number per moving joint (SI), each within its URDF range; without
    ``text``, zeros brought into the ranges.  :class:`UserError` (one line) otherwise."""
    from iwr_calib.serial.prediction import reading_limits

    names = tuple(rob.joint_names)
    lo, hi = reading_limits(rob)
    if not text or not text.strip():
        return np.clip(np.zeros(len(names)), lo, hi)
    try:
        values = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise UserError(f"--readings takes {len(names)} comma-separated numbers ({', '.join(names)}; m, rad)") from None
    if len(values) != len(names):
        raise UserError(f"--readings takes {len(names)} numbers for {rob.name!r} ({', '.join(names)}), got {len(values)}")
    if not np.all(np.isfinite(values)):
        raise UserError("--readings: every reading must be a finite number (m, rad)")
    for n, v, a, b, kind in zip(names, values, lo, hi, rob.kinds):
        if not a - RANGE_SLACK <= v <= b + RANGE_SLACK:
            unit = "m" if kind == "prismatic" else "rad"
            raise UserError(f"--readings: {n} = {v:g} {unit} is outside its range [{a:g}, {b:g}] {unit}")
    return values


def show_serial_readings(rob, readings: str | None, out: str | Path, *, force: bool = False,
                         inputs=()) -> SerialShown:
    """Write ``out``: the nominal ``rob`` at ``readings`` (:func:`parse_serial_readings`), its tip pose."""
    from iwr_calib.files import atomic_write_text, check_output_path
    from iwr_calib.present import palette as C
    from iwr_calib.present.scene import RobotScene
    from iwr_calib.serial.view import draw_skeleton, skeleton_points

    values = parse_serial_readings(rob, readings)
    check_output_path(out, inputs=list(inputs), force=force)
    model = rob.perturbed_model(rob.zero())
    pts, tips = skeleton_points(rob, model, values[None], np.eye(4))
    scene = RobotScene(f"iwr-calib: {rob.name} (tip {rob.tool_frame})")
    draw_skeleton(scene, "robot", pts[0], tips[0], C.ROBOT, 1.0)
    scene.add_legend(f"{rob.name}: skeleton of the joint origins and the tip {rob.tool_frame}", C.ROBOT)
    path = atomic_write_text(out, scene.static_html(), force=force, inputs=list(inputs))
    return SerialShown(path=Path(path), names=tuple(rob.joint_names), readings=values, T_W_tip=tips[0],
                       tip=rob.tool_frame)
