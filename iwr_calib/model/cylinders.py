"""The water-hydraulic legs as springs: Publication 4's Eq. 26, the stiffness of one cylinder.

A leg of the IWR is a double-acting cylinder whose two chambers (1: bore side, area ``A1``;
2: rod side, the annulus ``A2``) hold water behind a hose.  Its axial stiffness at stroke ``x``
(m; 0 = fully retracted, ``l`` = fully extended) is Eq. 26 of the thesis' Publication 4::

    k = A1^2 / ((A1 x + V_h)/B_w + A1 x / B_c + V_h / B_h)
      + A2^2 / ((A2 (l - x) + V_h)/B_w + A2 (l - x) / B_c + V_h / B_h)

with ``V_h`` the hose and dead volume of each chamber, ``B_w``, ``B_c``, ``B_h`` the bulk moduli of
the water, the cylinder and the hose.  The stroke of leg i is its reading minus the reading at
stroke zero: ``x = l_i - stroke_zero``.

The thesis gives no cylinder data: :class:`CylinderSpec`'s defaults are the project's documented
defaults (issue 25, ``docs/stiffness.md``), overridden by a robot config's ``stiffness.cylinder``.
SI units throughout (m, m^2, m^3, Pa, N/m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from iwr_calib.errors import DataError

__all__ = ["CylinderSpec", "CylinderStiffness", "STROKE_TOLERANCE", "check_strokes", "cylinder_stiffness", "strokes"]

#: Slack (m) on the stroke interval [0, l], the same as the CSV readers' slack on reading ranges
#: (a reading at the end of its range plus rounding is accepted; Eq. 26 is evaluated there as is).
STROKE_TOLERANCE = 1e-6


@dataclass(frozen=True)
class CylinderSpec:
    """Geometry and fluid data of the six (identical) leg cylinders, SI.

    ``bore`` and ``rod`` diameters (m), ``dead_volume`` V_h per chamber (hose and dead volume, m^3),
    ``water_bulk_modulus`` B_w and ``cylinder_bulk_modulus`` B_c (Pa), ``stroke_zero`` (the leg
    READING at stroke 0, m) and ``length`` l (the full stroke, m).
    """

    bore: float = 0.063
    rod: float = 0.036
    dead_volume: float = 2.0e-4
    water_bulk_modulus: float = 2.2e9
    cylinder_bulk_modulus: float = 15.0e9
    stroke_zero: float = 0.350
    length: float = 0.250

    def __post_init__(self):
        for name in ("bore", "rod", "dead_volume", "water_bulk_modulus", "cylinder_bulk_modulus", "length"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"CylinderSpec.{name} must be a positive finite number, got {value!r}")
        if not self.rod < self.bore:
            raise ValueError(f"CylinderSpec: the rod ({self.rod} m) must be thinner than the bore ({self.bore} m)")
        if not math.isfinite(self.stroke_zero):
            raise ValueError(f"CylinderSpec.stroke_zero must be finite, got {self.stroke_zero!r}")

    @property
    def area_bore(self) -> float:
        """A1 = pi bore^2 / 4 (m^2), the piston area of chamber 1."""
        return math.pi * self.bore ** 2 / 4

    @property
    def area_annulus(self) -> float:
        """A2 = pi (bore^2 - rod^2) / 4 (m^2), the annulus of chamber 2 (rod side)."""
        return math.pi * (self.bore ** 2 - self.rod ** 2) / 4


class CylinderStiffness(NamedTuple):
    """Eq. 26 and its partial derivatives, each shaped like the strokes."""

    k: np.ndarray            #: axial stiffness (N/m)
    dk_dhose: np.ndarray     #: dk / dB_h (N/m per Pa)
    dk_dstroke: np.ndarray   #: dk / dx (N/m per m)


def strokes(legs: np.ndarray, cyl: CylinderSpec) -> np.ndarray:
    """Strokes ``x = l_i - stroke_zero`` (m) of leg readings ``legs (..., 6)`` (m)."""
    return np.asarray(legs, dtype=float) - cyl.stroke_zero


def check_strokes(legs: np.ndarray, cyl: CylinderSpec, what: str = "leg readings",
                  rows: np.ndarray | None = None) -> None:
    """:class:`DataError` naming the first pose (0-based) and leg whose stroke is outside [0, l].

    ``legs (N, 6)`` are readings (m); NaN is refused too.  Within :data:`STROKE_TOLERANCE` of the
    ends the stroke is accepted (and used as it is, not clipped).  ``rows (N,)`` (bool) restricts
    the check to some poses (those under load).
    """
    x = strokes(legs, cyl)
    bad = ~((x >= -STROKE_TOLERANCE) & (x <= cyl.length + STROKE_TOLERANCE))
    if rows is not None:
        bad &= np.asarray(rows, dtype=bool)[..., None]
    if np.any(bad):
        idx = np.argwhere(bad)[0]
        pose = int(idx[-2]) if x.ndim >= 2 else 0
        leg = int(idx[-1])
        reading = float(np.asarray(legs, dtype=float)[tuple(idx)])
        raise DataError(f"{what}: pose {pose} (0-based), l{leg + 1} = {reading:.6g} m is outside the cylinder "
                        f"stroke [{cyl.stroke_zero:g}, {cyl.stroke_zero + cyl.length:g}] m (stroke 0 .. "
                        f"{cyl.length:g} m); the stiffness model (Eq. 26) is not defined there")


def cylinder_stiffness(x: np.ndarray, hose_bulk: np.ndarray | float, cyl: CylinderSpec) -> CylinderStiffness:
    """Publication 4's Eq. 26 at strokes ``x`` (m) and hose bulk moduli ``hose_bulk`` (Pa), batched.

    ``x`` and ``hose_bulk`` broadcast (e.g. ``(N, 6)`` strokes and ``(6,)`` moduli).  Strokes
    outside ``[0, l]`` (beyond :data:`STROKE_TOLERANCE`) raise :class:`DataError`; nothing is
    clipped.  Returns k (N/m) with its exact derivatives w.r.t. B_h and x.
    """
    x = np.asarray(x, dtype=float)
    bad = ~((x >= -STROKE_TOLERANCE) & (x <= cyl.length + STROKE_TOLERANCE))
    if np.any(bad):
        raise DataError(f"cylinder stroke {float(x[bad].flat[0]):.6g} m is outside [0, {cyl.length:g}] m: "
                        "the stiffness model (Eq. 26) is not defined there")
    Bh = np.asarray(hose_bulk, dtype=float)
    A1, A2, Vh = cyl.area_bore, cyl.area_annulus, cyl.dead_volume
    Bw, Bc = cyl.water_bulk_modulus, cyl.cylinder_bulk_modulus
    x2 = cyl.length - x
    D1 = (A1 * x + Vh) / Bw + A1 * x / Bc + Vh / Bh      # compliance of chamber 1 times A1^2 (m^3/Pa)
    D2 = (A2 * x2 + Vh) / Bw + A2 * x2 / Bc + Vh / Bh
    k1, k2 = A1 * A1 / D1, A2 * A2 / D2
    # d(Vh/Bh)/dBh = -Vh/Bh^2, dk/dD = -k/D
    dk_dhose = (k1 / D1 + k2 / D2) * Vh / (Bh * Bh)
    dD1_dx = A1 / Bw + A1 / Bc
    dD2_dx = -(A2 / Bw + A2 / Bc)
    dk_dstroke = -k1 / D1 * dD1_dx - k2 / D2 * dD2_dx
    return CylinderStiffness(k=k1 + k2, dk_dhose=dk_dhose, dk_dstroke=dk_dstroke)
