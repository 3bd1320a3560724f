"""The schema of CAL.json (see :mod:`iwr_calib.calibrate.calfile` for the meaning of the keys).

Checked on every load (``report``, ``predict``, ``validate``, ``export``): a field of the wrong type,
shape or non-finite value is one :class:`~iwr_calib.errors.ConfigError` (exit 2) naming the file and
the field.  Optional fields may be absent or ``null`` (older files); present, they must be well
formed.  The two robot configs inside (``robot_config``, ``geometry``) are checked by
:func:`iwr_calib.model.config.validate_config`.  Units are SI (m, rad).
"""

from __future__ import annotations

from iwr_calib.schema import (
    LENGTH,
    POSE,
    Anything,
    Bool,
    Integer,
    ListOf,
    Number,
    Record,
    String,
    Vector,
)

__all__ = ["CALIBRATION_SCHEMA"]

_N = Number(nullable=True)  # a statistic that may be unknown
_STD = Number(nullable=True, minimum=0.0)
_COUNT = Integer(minimum=0)
_NAMES = ListOf(String())
_NUMBERS = ListOf(Number(nullable=True))

PARAMETER = Record(
    required={"name": String(), "value": Number()},
    optional={"element": String(), "kind": String(), "axis": String(), "unit": String(), "joint_type": String(),
              "std": _STD, "identifiable": Bool()},
)

NOISE = Record(optional={"leg_m": Number(minimum=0.0, unit="m"), "position_m": Number(minimum=0.0, unit="m"),
                         "rotation_rad": Number(minimum=0.0, unit="rad")}, nullable=True)

FIT = Record(
    optional={
        "n_poses": _COUNT, "n_used": _COUNT, "n_residuals": _COUNT, "dof": Integer(),
        "chi2": _N, "reduced_chi2": _STD, "rms_weighted": _STD, "seconds": _STD,
        "function_evaluations": Integer(nullable=True), "registered_base": Bool(nullable=True),
        "unclosed_rows": ListOf(Integer(), nullable=True),
        "outlier_test": Record(optional={"threshold": _N, "scale": _N, "rejecting": Bool(nullable=True)},
                               nullable=True),
        "legs_rms_m": _STD, "legs_max_m": _STD, "pos_rms_m": _STD, "pos_max_m": _STD,
        "rot_rms_rad": _STD, "rot_max_rad": _STD,
    },
    nullable=True,
)

OUTLIER = Record(
    required={"row": Integer()},
    optional={"score": _N, "rejected": Bool(), "residuals": _NUMBERS, "units": String(nullable=True)},
)

HISTORY_ENTRY = Record(required={"generation": Integer(), "cost": Number(finite=False)},
                       optional={"seconds": _STD})

IDENTIFIABILITY = Record(
    optional={"n_parameters": _COUNT, "rank": _COUNT, "condition_number": Number(nullable=True, finite=False),
              "rtol": _STD, "singular_values": _NUMBERS, "dropped": _NAMES,
              "observability": Record(nullable=True)},
    nullable=True,
)

POSTERIOR = Record(
    optional={"names": _NAMES, "mean": _NUMBERS, "std": _NUMBERS, "ess": _NUMBERS, "rhat": _NUMBERS,
              "summary": ListOf(Record(required={"name": String()},
                                       optional={k: _N for k in ("mean", "std", "lo", "hi", "ess", "rhat")})),
              "diagnostics": Record(nullable=True)},
    nullable=True,
)

TARGET = Record(
    required={"name": String(), "kind": String(choices=("point", "frame")), "placement": POSE},
    optional={"known": Bool(), "std": Record(nullable=True), "prior_std": Vector(2, Number(minimum=0.0), nullable=True)},
)

#: CAL.json, top level (``format``, ``version`` and ``robot`` are checked first, with their own messages).
CALIBRATION_SCHEMA = Record(
    required={"robot_config": Record(), "geometry": Record(), "parameters": ListOf(PARAMETER), "base": POSE},
    optional={
        "robot_name": String(nullable=True), "model": String(nullable=True), "objective": String(nullable=True),
        "method": String(nullable=True), "noise": NOISE, "identifiable": ListOf(String(), nullable=True),
        "unidentifiable": ListOf(String(), nullable=True), "identifiability": IDENTIFIABILITY, "fit": FIT,
        "outliers": ListOf(OUTLIER, nullable=True), "nominal_base": Record(
            required={"xyz": Vector(3, LENGTH), "quat": POSE.required["quat"]}, nullable=True),
        "posterior": POSTERIOR, "history": ListOf(HISTORY_ENTRY, nullable=True),
        "provenance": Record(optional={"source": String(nullable=True), "sha256": String(nullable=True),
                                       "created": String(nullable=True)}, nullable=True),
        "targets": ListOf(TARGET, nullable=True),
        "stations": Record(required={"reference": String(), "frames": Record()}, nullable=True),
        "covariance": Record(required={"parameters": ListOf(String()), "matrix": ListOf(ListOf(Number()))},
                             nullable=True),
        "stiffness": Record(required={"s": Vector(10)}, optional={"s_std": ListOf(Number(nullable=True, minimum=0.0)),
                                                                 "joints": ListOf(Record())}, nullable=True),
        "format": Anything(), "version": Anything(), "robot": Anything(),
    },
)
