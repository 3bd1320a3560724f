"""The thesis' assumed ("preset") errors, as parameter vectors of our error models (SI units).

* :func:`table3_dh54` -- Table 3 (and Tables 4/8): the 54 errors of the DH hybrid model.
* :func:`table7_8_poe60` -- Tables 7 and 8: the 60 errors of the POE model (twist errors of
  the carriage joints, hexapod point and leg errors).

Values are transcribed from the thesis (mm and degrees there); Table 8's b_t6z nominal 231.6
is a copy error for 0 (data README) and does not affect the errors.  Table 3's rows 25-54 (the
A_5, A_6, B_i and leg rows), absent from the transcribed thesis text, are printed in full in
Publication 6, Table 1 and Publication 1, Table 3 (``data/publication6_table1.csv``,
``data/publication1_tables_2_3.csv``): the same errors as Table 8 and as here, on all 54 rows
(``tests/test_publications.py``).
"""

from __future__ import annotations

import math

import numpy as np

from iwr_calib.calibrate.errormodels import ErrorModel
from iwr_calib.calibrate.parameters import Parameter

MM = 1e-3
DEG = math.pi / 180

DH_ERRORS = {  # thesis order, Table 3 rows 1-12
    ("link1", "theta"): 0.0213 * DEG, ("link1", "alpha"): 0.0782 * DEG,
    ("link2", "theta"): 0.0794 * DEG, ("link2", "alpha"): 0.0571 * DEG,
    ("link3", "theta"): 0.0464 * DEG, ("link3", "alpha"): -0.048 * DEG,
    ("link3", "d"): 0.1681 * MM, ("link3", "a"): -0.2164 * MM,
    ("link4", "theta"): 0.0345 * DEG, ("link4", "alpha"): 0.0417 * DEG,
    ("link4", "d"): -0.3857 * MM, ("link4", "a"): -0.4451 * MM,
}
A_ERRORS = np.array([[-0.0654, 0.0687, 0.0928], [0.0448, -0.0942, -0.0731], [0.0229, 0.0133, -0.0136],
                     [-0.0752, -0.0976, 0.0167], [0.0576, -0.0486, 0.0329], [-0.0117, 0.0676, 0.0273]]) * MM
B_ERRORS = np.array([[0.0581, -0.0648, 0.0717], [0.0847, -0.0478, 0.0324], [-0.0139, -0.0266, -0.0281],
                     [-0.0594, 0.0375, 0.0088], [0.0228, -0.0566, -0.0368], [-0.0638, -0.0087, -0.0736]]) * MM
LEG_ERRORS = np.array([-0.3794, -0.0895, 0.1650, -0.3048, 0.3233, 0.0774]) * MM

_c, _s = math.cos(0.02) - 1.0, math.sin(0.02)
TWIST_ERRORS = {  # Table 7 (v of revolute joints in mm there)
    ("q1", "vx"): _c, ("q1", "vy"): _s, ("q1", "vz"): 0.0,
    ("q2", "vx"): 0.0, ("q2", "vy"): _s, ("q2", "vz"): _c,
    ("q3", "wx"): 0.0, ("q3", "wy"): _c, ("q3", "wz"): _s, ("q3", "vx"): 0.2 * MM, ("q3", "vy"): 0.0, ("q3", "vz"): 0.0,
    ("q4", "wx"): _c, ("q4", "wy"): _s, ("q4", "wz"): 0.0, ("q4", "vx"): 0.0, ("q4", "vy"): 0.0, ("q4", "vz"): 0.2 * MM,
}


def _hexapod_value(p: Parameter) -> float:
    i = int(p.element[1:]) - 1
    if p.kind == "offset":
        return float(LEG_ERRORS[i])
    table = A_ERRORS if p.element[0] == "A" else B_ERRORS
    return float(table[i, "xyz".index(p.axis)])


def thesis_errors(model: ErrorModel) -> np.ndarray:
    """The thesis' preset errors as a parameter vector of ``model`` (dh54, dh36 or poe60)."""
    theta = np.zeros(model.n)
    for j, p in enumerate(model.parameters):
        if p.kind == "dh":
            theta[j] = DH_ERRORS[(p.element, p.axis)]
        elif p.kind == "twist":
            theta[j] = TWIST_ERRORS[(p.element, p.axis)]
        elif p.kind in ("point", "offset") and p.element[0] in "ABl":
            theta[j] = _hexapod_value(p)
        else:
            raise ValueError(f"the thesis has no preset error for {p.name}")
    return theta


def tolerances(model: ErrorModel) -> np.ndarray:
    """Tolerance per parameter for random errors (Publication 4: 0.5 mm lengths and leg
    offsets, 0.1 mm joint centres, 0.1 deg angles; base 1 mm and 0.1 deg; twist components
    0.002 rad-equivalent for axes, 0.5 mm for moments)."""
    out = []
    for p in model.parameters:
        if p.kind == "point":
            out.append(0.1 * MM)
        elif p.kind == "offset":
            out.append(0.5 * MM if p.unit == "m" else 0.1 * DEG)
        elif p.kind == "placement":
            if p.element == "base":
                out.append(1.0 * MM if p.axis.startswith("t") else 0.1 * DEG)
            else:
                out.append(0.5 * MM if p.axis.startswith("t") else 0.1 * DEG)
        elif p.kind == "dh":
            out.append(0.1 * DEG if p.axis in ("theta", "alpha") else 0.5 * MM)
        elif p.kind == "twist":
            out.append(0.1 * DEG if (p.axis.startswith("w") or p.element in ("q1", "q2")) else 0.5 * MM)
        else:
            out.append(0.1 * MM)
    return np.array(out)
