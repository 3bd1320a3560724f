"""The IWR's part of ``iwr-calib show`` (:mod:`iwr_calib.jobs.show`): one configuration as an offline meshcat HTML page."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iwr_calib.errors import UserError
from iwr_calib.model.config import ACTUATED_JOINTS


def parse_readings(text: str | None) -> np.ndarray | None:
    """``q1..q4,l1..l6`` comma-separated (m, rad) -> (10,) array; None for None/empty."""
    if not text:
        return None
    try:
        readings = [float(x) for x in text.split(",")]
    except ValueError:
        raise UserError("--readings takes 10 comma-separated numbers q1..q4,l1..l6 (m, rad)") from None
    if len(readings) != 10:
        raise UserError(f"--readings takes 10 numbers q1..q4,l1..l6, got {len(readings)}")
    if not all(np.isfinite(readings)):
        raise UserError("--readings: every reading must be a finite number (m, rad)")
    return np.array(readings)


@dataclass
class Shown:
    """What ``iwr-calib show`` drew: the page, the readings and the tool pose they give (SI)."""

    path: Path
    readings: np.ndarray                 # (10,) q1..q4, l1..l6 (m, m, rad, rad, m x 6)
    T_S_T: np.ndarray                    # (4, 4) tool frame T in the robot base S (nominal robot)

    def lines(self) -> list[str]:
        """The console report: readings and tool pose (m, quaternion xyzw, and degrees of rotation)."""
        import pinocchio as pin

        names = ACTUATED_JOINTS
        q = ", ".join(f"{n} {v:.6g}" for n, v in zip(names, self.readings))
        xyz = self.T_S_T[:3, 3]
        quat = pin.Quaternion(self.T_S_T[:3, :3]).coeffs()            # x, y, z, w
        angle = np.degrees(np.linalg.norm(pin.log3(self.T_S_T[:3, :3])))
        return [f"readings (SI: m, rad): {q}",
                f"tool T in S: xyz [{xyz[0]:.6f}, {xyz[1]:.6f}, {xyz[2]:.6f}] m, quaternion xyzw "
                f"[{quat[0]:.6f}, {quat[1]:.6f}, {quat[2]:.6f}, {quat[3]:.6f}] (rotation {angle:.4f} deg)",
                f"wrote {self.path}"]


#: Slack at the ends of a range (m or rad), as the measurement files' reader allows
#: (:func:`iwr_calib.measure.csv_read.read_measurements`, ``range_tolerance``): the home legs are
#: computed (0.35 m to 3e-7 m), not typed.
RANGE_SLACK = 1e-6


def check_ranges(readings: np.ndarray, ranges: dict) -> None:
    """:class:`UserError` naming the first reading outside its range (SI: m for q1, q2, l1..l6; rad for q3, q4)."""
    for name, v in zip(ACTUATED_JOINTS, readings):
        lo, hi = ranges[name]
        if not lo - RANGE_SLACK <= v <= hi + RANGE_SLACK:
            unit = "rad" if name in ("q3", "q4") else "m"
            raise UserError(f"--readings: {name} = {v:g} {unit} is outside its range [{lo:g}, {hi:g}] {unit}")


def default_readings(robot) -> np.ndarray:
    """The readings ``show`` draws without ``--readings``: the home configuration's (carriage 0, legs
    closing the loops), each brought into its range.  The legs of a geometry whose coordinates are
    rounded (thesis_dh: Table 3's, to 0.1 mm) fall a few um short of their range at home
    (0.349998 m for [0.35, 0.6]); the nearest valid reading is drawn instead (SI: m, rad)."""
    home = np.asarray(robot.home_readings(), dtype=float)
    lo = np.array([robot.ranges[n][0] for n in ACTUATED_JOINTS], dtype=float)
    hi = np.array([robot.ranges[n][1] for n in ACTUATED_JOINTS], dtype=float)
    return np.clip(home, lo, hi)


def show_readings(robot: str | None, readings: str | None, out: str, *, force: bool = False) -> Shown:
    """Write ``out``: the robot (config name or path, default ``iwr``) at ``readings`` (default: home,
    :func:`default_readings`).

    Readings outside the joint and leg ranges are refused (:class:`UserError`), as for measurement
    files; the tool pose is solved by the forward kinematics of the nominal robot (frame S).
    """
    from iwr_calib.files import atomic_write_text, check_output_path
    from iwr_calib.model import kinematics as K
    from iwr_calib.model.robot import load_robot
    from iwr_calib.present.view import robot_scene

    rob = load_robot(robot or "iwr")
    config = getattr(rob, "config_path", None)
    inputs = [config] if config is not None and Path(config).is_file() else []
    values = parse_readings(readings)
    values = default_readings(rob) if values is None else values
    check_ranges(values, rob.ranges)
    check_output_path(out, inputs=inputs, force=force)
    scene = robot_scene(rob, [values])
    path = atomic_write_text(out, scene.static_html(), force=force, inputs=inputs)
    fk = K.tool_poses(rob.geometry, values[None, :4], values[None, 4:], raise_on_failure=False)
    return Shown(path=Path(path), readings=np.asarray(values, dtype=float), T_S_T=fk.T_M_T[0])
