"""Calibrate a plain serial robot (the UR5 of example-robot-data) with iwr-calib's machinery.

Simulates a laser-tracker experiment (random geometric errors of 0.5 mm / 0.1 deg on every
joint placement, joint offset, base and tool; random configurations within the joint limits;
3 um / 3 urad noise; the tracker 2 m away), calibrates from full poses and from positions only
(a reflector mounted 7 cm off the flange), and prints the before/after accuracy on held-out
poses.  Run:  .venv/bin/python examples/serial_ur5.py
"""

from __future__ import annotations

import numpy as np

from iwr_calib.model import se3
from iwr_calib.calibrate.objectives import LASER_TRACKER
from iwr_calib.serial.chain import SerialRobot, calibrate_serial, simulate_serial, validate_serial


def row(label: str, s: dict) -> str:
    out = f"  {label:<30}{s['pos_rms_m'] * 1e3:12.4f}{s['pos_max_m'] * 1e3:12.4f}"
    if s["rot_rms_rad"] is not None:
        out += f"{np.rad2deg(s['rot_rms_rad']):12.5f}{np.rad2deg(s['rot_max_rad']):12.5f}"
    return out


def main(seed: int = 0) -> None:
    target = se3.exp6(np.array([0.05, 0.03, 0.04, 0.0, 0.0, 0.0]))
    cases = [("full pose, tool0", SerialRobot.from_example_robot_data("ur5"), False),
             ("position only, reflector", SerialRobot.from_example_robot_data("ur5", tool_offset=target), True)]
    for title, robot, position_only in cases:
        ex = simulate_serial(robot, n_identification=60, n_validation=40, noise=LASER_TRACKER, seed=seed)
        data = {"p_meas": ex.p_id} if position_only else {"T_meas": ex.T_id}
        cal = calibrate_serial(robot, ex.q_id, noise=LASER_TRACKER, **data)
        held = {"p_meas": ex.p_va} if position_only else {"T_meas": ex.T_va}
        v = validate_serial(robot, ex.q_va, calibration=cal, **held)
        ident = cal.identifiability
        print(f"\n{robot.name} ({title}): {robot.n_parameters} parameters, rank {ident.rank}, "
              f"{len(ident.dropped)} held at nominal; fit rms {cal.fit['pos_rms_m'] * 1e6:.2f} um, "
              f"reduced chi2 {cal.fit['reduced_chi2']:.2f}, {cal.fit['seconds']:.1f} s")
        head = f"  {'held-out: ' + str(len(ex.q_va)) + ' poses':<30}{'pos rms mm':>12}{'pos max mm':>12}"
        print(head + ("" if position_only else f"{'rot rms deg':>12}{'rot max deg':>12}"))
        print(row("before (nominal, registered)", v["before"]))
        print(row("after calibration", v["after"]))
        if position_only:
            print("  (the tool orientation is not measured, hence not calibrated)")


if __name__ == "__main__":
    main()
