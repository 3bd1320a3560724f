"""Plain serial robots (any URDF chain, e.g. from example-robot-data): the same calibration.

Re-exports the public names of :mod:`iwr_calib.serial.chain`, imported on first use (PEP 562):
``iwr_calib.serial.family``, which every hybrid command consults, stays light (no Pinocchio,
no scipy.optimize at start-up).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

__all__ = ["SerialCalibration", "SerialExperiment", "SerialObjective", "SerialRobot", "analyse_serial",
           "base_parameter_values", "calibrate_serial", "random_errors", "register_serial_base",
           "serial_pose_errors", "simulate_serial", "summarize_serial", "validate_serial"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        return getattr(importlib.import_module("iwr_calib.serial.chain"), name)
    raise AttributeError(f"module 'iwr_calib.serial' has no attribute {name!r}")
