"""The job of ``iwr-calib show``: one robot configuration as an offline meshcat HTML page."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iwr_calib.errors import UserError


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


def show_readings(robot: str | None, readings: str | None, out: str, *, force: bool = False) -> Path:
    """Write ``out``: the robot (config name or path, default ``iwr``) at ``readings`` (default home)."""
    from iwr_calib.calibrate.pipeline import input_files, robot_for
    from iwr_calib.files import atomic_write_text, check_output_path
    from iwr_calib.present.view import robot_scene

    rob = robot_for(robot)
    values = parse_readings(readings)
    check_output_path(out, inputs=input_files(rob), force=force)
    scene = robot_scene(rob, [values if values is not None else rob.home_readings()])
    return atomic_write_text(out, scene.static_html(), force=force, inputs=input_files(rob))
