"""Serial robots from a URDF: the same calibration machinery on a plain chain (compatibility names).

The implementation lives in one module per concept:

* :mod:`iwr_calib.serial.robot`: :class:`SerialRobot` (chain, tip, targets, error model, exact
  perturbed Pinocchio model, analytic target Jacobians; built from URDF files, Pinocchio models
  and example-robot-data);
* :mod:`iwr_calib.serial.load`: the robot of ``--robot`` and ``--tip``;
* :mod:`iwr_calib.serial.objective`: weighted residuals, Jacobians, identifiability;
* :mod:`iwr_calib.serial.calibration`: :func:`calibrate_serial` (registration, LM/MAP, outliers);
* :mod:`iwr_calib.serial.validation` and :mod:`iwr_calib.serial.simulate`.

This module re-exports their public names (tests, notebooks and examples import them here).
"""

from iwr_calib.serial.calibration import (  # noqa: F401
    SERIAL_MODELS,
    SerialCalibration,
    _unit,
    calibrate_serial,
    model_parameters,
    param_unit,
    register_serial_base,
)
from iwr_calib.serial.objective import ROUNDOFF, SerialObjective, analyse_serial, base_parameter_values  # noqa: F401
from iwr_calib.serial.robot import BASE, TOOL, SerialRobot, _jexp6, _se3  # noqa: F401
from iwr_calib.serial.simulate import DEFAULT_TRACKER_BASE, SerialExperiment, random_errors, simulate_serial  # noqa
from iwr_calib.serial.validation import (  # noqa: F401
    STATS_KEYS,
    serial_pose_errors,
    summarize_serial,
    summarize_targets,
    target_errors,
    validate_serial,
    validate_targets,
)
