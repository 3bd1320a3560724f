"""The schema of a serial CAL.json (``robot: "serial"``, keys in :mod:`iwr_calib.serial.calfile`).

Checked by :func:`iwr_calib.serial.calfile.load_serial_calibration`, so by ``predict``, ``validate``,
``export``, ``report`` and ``compensate``: a field of the wrong type, shape or a non-finite value is
one :class:`~iwr_calib.errors.ConfigError` (exit 2) naming the file and the field.  Optional fields
may be absent or ``null``.  Units are SI (m, rad).  The statistics blocks are the hybrid file's
(:mod:`iwr_calib.calibrate.calschema`).
"""

from __future__ import annotations

from iwr_calib.calibrate.calschema import FIT, IDENTIFIABILITY, NOISE, OUTLIER, PARAMETER
from iwr_calib.schema import POSE, Bool, Integer, ListOf, Number, Record, String, Vector

__all__ = ["SERIAL_CALIBRATION_SCHEMA"]

SERIAL_TARGET = Record(
    required={"kind": String(choices=("point", "frame")), "column": Integer(minimum=1), "placement": POSE},
    optional={"name": String(), "known": Bool(), "std": Vector(2, Number(minimum=0.0), nullable=True)},
)

PRIOR = Record(optional={"scale": Number(nullable=True, minimum=0.0, finite=False), "std": Record(nullable=True),
                         "cross_validation": Record(nullable=True)}, nullable=True)

#: A serial CAL.json, top level (``format``, ``version`` and ``robot`` are checked first).
SERIAL_CALIBRATION_SCHEMA = Record(
    required={
        "urdf": Record(required={"source": String()}, optional={"sha256": String(nullable=True)}),
        "tip": String(),
        "joints": ListOf(String(), min_length=1),
        "targets": ListOf(SERIAL_TARGET, min_length=1),
        "parameters": ListOf(PARAMETER),
        "base_registered": POSE,
        "q_locked": ListOf(Number()),        # the locked joints' values: no default would be right
    },
    optional={
        "robot_name": String(nullable=True), "joint_kinds": ListOf(String(), nullable=True),
        "model": String(choices=("full", "offsets"), nullable=True),
        "method": String(choices=("lm", "map"), nullable=True), "noise": NOISE, "base": Record(required=POSE.required, nullable=True),
        "identifiable": ListOf(String(), nullable=True), "unidentifiable": ListOf(String(), nullable=True),
        "identifiability": IDENTIFIABILITY, "prior": PRIOR, "fit": FIT, "outliers": ListOf(OUTLIER, nullable=True),
        "provenance": Record(optional={"source": String(nullable=True), "sha256": String(nullable=True),
                                       "created": String(nullable=True)}, nullable=True),
        "stations": Record(required={"reference": String(), "frames": Record()}, nullable=True),
        "covariance": Record(required={"parameters": ListOf(String()), "matrix": ListOf(ListOf(Number()))},
                             nullable=True),
        "stiffness": Record(required={"s": ListOf(Number())}, optional={"s_std": ListOf(Number(nullable=True)),
                                                                        "joints": ListOf(Record())}, nullable=True),
    },
)
