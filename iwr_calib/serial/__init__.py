"""Plain serial robots (any URDF chain, e.g. from example-robot-data): the same calibration.

Re-exports the public names of :mod:`iwr_calib.serial.chain`.
"""

from iwr_calib.serial.chain import (  # noqa: F401
    SerialCalibration,
    SerialExperiment,
    SerialObjective,
    SerialRobot,
    analyse_serial,
    base_parameter_values,
    calibrate_serial,
    random_errors,
    register_serial_base,
    serial_pose_errors,
    simulate_serial,
    summarize_serial,
    validate_serial,
)
