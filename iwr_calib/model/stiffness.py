"""Stiffness of the ten actuated joints of the IWR and its identification parameters ``s``.

Compliance lives in the actuated joints (issue 25, Publication 4): the carriage joints q1..q4 with
equivalent stiffnesses lambda_1..4 (N/m for the prismatic q1, q2; N m/rad for the revolute q3, q4;
Eqs. 19-23) and the six cylinders with stiffness k_i from Eq. 26 (:mod:`iwr_calib.model.cylinders`),
whose uncertain part is each cylinder's effective hose bulk modulus B_h,i (entrained air).

:class:`StiffnessSpec` holds the nominal values (a robot config's ``stiffness`` block, defaults in
``docs/stiffness.md``).  Identification uses ten dimensionless parameters ``s`` (4 carriage + 6
legs), ``s = 0`` nominal:

* carriage joint j: compliance ``1/lambda_j = (1 + s_j) / lambda_j,nominal``;
* leg i: ``1/B_h,i = (1 + s_i) / B_h,nominal,i`` in both chambers of Eq. 26 (the water and the
  cylinder wall keep their moduli).

:func:`joint_compliances` gives the ten compliances ``c (N, 10)`` (m/N for q1, q2 and the legs,
rad/(N m) for q3, q4) at the unloaded leg strokes, with their (diagonal) derivative w.r.t. ``s``;
:func:`stiffness_from_s` and :func:`s_from_stiffness` convert, with first-order standard deviations.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from iwr_calib.errors import DataError
from iwr_calib.model.cylinders import CylinderSpec, check_strokes, cylinder_stiffness, strokes

__all__ = ["N_STIFFNESS", "STIFFNESS_NAMES", "StiffnessSpec", "StiffnessValues", "joint_compliances",
           "s_from_stiffness", "stiffness_from_s", "spec_from_config"]

#: The ten stiffness parameters, in the order of ``s`` and of the compliance columns.
STIFFNESS_NAMES = ("q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6")
N_STIFFNESS = 10

#: Nominal carriage stiffnesses lambda_1..4 (N/m, N/m, N m/rad, N m/rad): issue 25's defaults.
DEFAULT_CARRIAGE = (5.0e7, 4.0e7, 2.0e7, 1.0e7)
#: Nominal hose bulk modulus B_h of each cylinder (Pa): issue 25's default.
DEFAULT_HOSE_BULK = 0.7e9


@dataclass(frozen=True, eq=False)
class StiffnessSpec:
    """Nominal stiffness of the ten actuated joints (SI).

    ``carriage (4,)``: lambda_1..4 (N/m, N/m, N m/rad, N m/rad); ``hose_bulk (6,)``: B_h,1..6 (Pa);
    ``cylinder``: the cylinders' data of Eq. 26.
    """

    carriage: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_CARRIAGE))
    hose_bulk: np.ndarray = field(default_factory=lambda: np.full(6, DEFAULT_HOSE_BULK))
    cylinder: CylinderSpec = field(default_factory=CylinderSpec)

    def __post_init__(self):
        car = np.array(self.carriage, dtype=float).reshape(-1)
        hose = np.broadcast_to(np.array(self.hose_bulk, dtype=float), (6,)).copy()
        if car.shape != (4,) or not np.all(np.isfinite(car) & (car > 0)):
            raise ValueError(f"StiffnessSpec.carriage must be 4 positive stiffnesses, got {self.carriage!r}")
        if not np.all(np.isfinite(hose) & (hose > 0)):
            raise ValueError(f"StiffnessSpec.hose_bulk must be 6 positive bulk moduli (Pa), got {self.hose_bulk!r}")
        car.flags.writeable = False
        hose.flags.writeable = False
        object.__setattr__(self, "carriage", car)
        object.__setattr__(self, "hose_bulk", hose)

    def to_config(self) -> dict:
        """The ``stiffness`` block of a robot config carrying these values (plain floats)."""
        c = self.cylinder
        return {"carriage": {f"q{j + 1}": float(v) for j, v in enumerate(self.carriage)},
                "hose_bulk_modulus": [float(v) for v in self.hose_bulk],
                "cylinder": {"bore": c.bore, "rod": c.rod, "dead_volume": c.dead_volume,
                             "water_bulk_modulus": c.water_bulk_modulus,
                             "cylinder_bulk_modulus": c.cylinder_bulk_modulus,
                             "stroke_zero": c.stroke_zero, "length": c.length}}


def spec_from_config(block: dict[str, Any] | None) -> StiffnessSpec:
    """The :class:`StiffnessSpec` of a validated ``stiffness`` block (None or missing keys: defaults)."""
    if not block:
        return StiffnessSpec()
    default = StiffnessSpec()
    car = block.get("carriage") or {}
    carriage = [float(car.get(f"q{j + 1}", default.carriage[j])) for j in range(4)]
    hose = block.get("hose_bulk_modulus", DEFAULT_HOSE_BULK)
    cyl = CylinderSpec(**{k: float(v) for k, v in (block.get("cylinder") or {}).items()})
    return StiffnessSpec(carriage=np.array(carriage), hose_bulk=np.broadcast_to(np.array(hose, dtype=float), (6,)),
                         cylinder=cyl)


def _s_array(s: np.ndarray | None) -> np.ndarray:
    s = np.zeros(N_STIFFNESS) if s is None else np.asarray(s, dtype=float)
    if s.shape != (N_STIFFNESS,):
        raise ValueError(f"stiffness parameters s must have {N_STIFFNESS} components (q1..q4, l1..l6), got shape {s.shape}")
    return s


def _hose_bulk(s: np.ndarray, spec: StiffnessSpec) -> np.ndarray:
    """B_h,i of ``s``: 1/B_h,i = (1 + s_i) / B_h,nominal,i (exactly the nominal at s = 0)."""
    return spec.hose_bulk / (1.0 + s[4:])


def joint_compliances(legs: np.ndarray, s: np.ndarray | None, spec: StiffnessSpec, *,
                      what: str = "leg readings", rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Compliances ``c (N, 10)`` of q1..q4, l1..l6 at the unloaded leg readings, and ``dc/ds (N, 10)``.

    ``legs (N, 6)`` are leg readings (m); ``s (10,)`` the dimensionless parameters (None: nominal).
    ``c`` is in m/N (q1, q2, legs) and rad/(N m) (q3, q4); ``dc/ds`` is diagonal (column j is
    d c_j / d s_j).  A leg stroke outside the cylinder raises :class:`DataError` naming the pose
    and the leg (``what`` names the readings in that message).  ``rows (N,)`` (bool) limits the
    check and the legs' columns to some poses (the others' leg columns are NaN).
    """
    legs = np.atleast_2d(np.asarray(legs, dtype=float))
    if legs.ndim != 2 or legs.shape[1] != 6:
        raise ValueError(f"leg readings must be (N, 6), got shape {legs.shape}")
    s = _s_array(s)
    check_strokes(legs, spec.cylinder, what, rows)
    n = len(legs)
    c = np.empty((n, N_STIFFNESS))
    dc = np.empty((n, N_STIFFNESS))
    c_nom = 1.0 / spec.carriage
    c[:, :4] = (1.0 + s[:4]) * c_nom
    dc[:, :4] = c_nom
    sel = slice(None) if rows is None else np.asarray(rows, dtype=bool)
    if rows is not None:
        c[:, 4:] = np.nan
        dc[:, 4:] = np.nan
    hose = _hose_bulk(s, spec)
    cyl = cylinder_stiffness(strokes(legs[sel], spec.cylinder), hose, spec.cylinder)
    c[sel, 4:] = 1.0 / cyl.k
    # dc/ds = -1/k^2 dk/dB_h dB_h/ds, dB_h/ds = -B_h^2 / B_h,nominal (from 1/B_h = (1 + s) / B_h,nominal)
    dc[sel, 4:] = cyl.dk_dhose * hose * hose / spec.hose_bulk / (cyl.k * cyl.k)
    return c, dc


def leg_compliance_stroke_derivative(legs: np.ndarray, s: np.ndarray | None, spec: StiffnessSpec) -> np.ndarray:
    """d c_i / d l_i ``(N, 6)`` (m/N per m): how a leg's compliance changes with its reading."""
    legs = np.atleast_2d(np.asarray(legs, dtype=float))
    s = _s_array(s)
    cyl = cylinder_stiffness(strokes(legs, spec.cylinder), _hose_bulk(s, spec), spec.cylinder)
    return -cyl.dk_dstroke / (cyl.k * cyl.k)


class StiffnessValues(NamedTuple):
    """Physical stiffness values of an ``s``: lambda_1..4 and B_h,1..6 with standard deviations (SI)."""

    carriage: np.ndarray         #: lambda_1..4 (N/m, N/m, N m/rad, N m/rad)
    hose_bulk: np.ndarray        #: B_h,1..6 (Pa)
    carriage_std: np.ndarray     #: first-order standard deviations (NaN when not given)
    hose_bulk_std: np.ndarray


def _nominal(spec: StiffnessSpec) -> np.ndarray:
    return np.concatenate([spec.carriage, spec.hose_bulk])


def stiffness_from_s(s: np.ndarray, spec: StiffnessSpec, s_std: np.ndarray | None = None) -> StiffnessValues:
    """lambda_j = lambda_j,nominal / (1 + s_j) and B_h,i = B_h,nominal,i / (1 + s_i), with the
    first-order standard deviations ``nominal / (1 + s)^2 * s_std``.

    A parameter with ``1 + s <= 0`` (a compliance that is zero or negative) is not a physical
    stiffness: :class:`DataError` naming it.
    """
    s = _s_array(s)
    one = 1.0 + s
    for j in np.flatnonzero(~(one > 0)):
        raise DataError(f"stiffness {STIFFNESS_NAMES[j]}: s = {s[j]:.6g} gives a compliance that is not positive "
                        "(1 + s <= 0); the data do not support a physical stiffness there")
    nominal = _nominal(spec)
    values = nominal / one
    std = np.full(N_STIFFNESS, np.nan) if s_std is None else nominal / one ** 2 * np.asarray(s_std, dtype=float)
    return StiffnessValues(values[:4], values[4:], std[:4], std[4:])


def s_from_stiffness(carriage: np.ndarray, hose_bulk: np.ndarray, spec: StiffnessSpec,
                     carriage_std: np.ndarray | None = None,
                     hose_bulk_std: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``s (10,)`` of physical values (inverse of :func:`stiffness_from_s`) and its first-order std
    ``nominal / value^2 * std`` (NaN where no std is given).  Values must be positive."""
    values = np.concatenate([np.broadcast_to(np.asarray(carriage, dtype=float), (4,)),
                             np.broadcast_to(np.asarray(hose_bulk, dtype=float), (6,))])
    for j in np.flatnonzero(~(np.isfinite(values) & (values > 0))):
        raise DataError(f"stiffness {STIFFNESS_NAMES[j]}: {values[j]!r} is not a positive finite value")
    nominal = _nominal(spec)
    s = nominal / values - 1.0
    std = np.full(N_STIFFNESS, np.nan)
    if carriage_std is not None:
        std[:4] = nominal[:4] / values[:4] ** 2 * np.asarray(carriage_std, dtype=float)
    if hose_bulk_std is not None:
        std[4:] = nominal[4:] / values[4:] ** 2 * np.asarray(hose_bulk_std, dtype=float)
    return s, std


def carriage_units() -> tuple[str, ...]:
    """Units of lambda_1..4 (for reports)."""
    return ("N/m", "N/m", "N m/rad", "N m/rad")

