"""The jobs behind the commands, one per command, for every robot family: file in, result (and files) out.

The command line (:mod:`iwr_calib.cli`) resolves the robot family once (:mod:`iwr_calib.family.registry`),
calls one of these and prints the result, so the Python API and the CLI give the same results
by construction.  Without ``family=`` a job resolves it from ``robot`` / the calibration file.
Warnings go to the ``iwr_calib`` logger (:mod:`iwr_calib.messages`).

>>> from iwr_calib.jobs import calibrate_file, validate_file, predict_file   # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> module of :mod:`iwr_calib.jobs` defining it (imported on first use).
_NAMES = {"calibrate_file": "calibrate", "validate_file": "validate", "identifiability_file": "identifiability",
          "predict_file": "predict", "export_calibration": "export", "simulate_files": "simulate",
          "compensate_file": "compensate", "plan_file": "plan"}

__all__ = list(_NAMES)


def __getattr__(name: str) -> Any:
    if name in _NAMES:
        return getattr(importlib.import_module(f"iwr_calib.jobs.{_NAMES[name]}"), name)
    raise AttributeError(f"module 'iwr_calib.jobs' has no attribute {name!r}")
