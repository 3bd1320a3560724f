"""Unit-system checks of the measurement reader, for EVERY column (measure/csvio.py).

A file in SI with one cell written in millimetres (length columns) or degrees (q3, q4) must be
refused naming that row and column; a file read as mm-deg converts every column by exactly
1/1000 or pi/180 (checked against the test's own SI values), and one whose legs are all in
metres is refused.  Limits are tested on both sides of their edge.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from iwr_calib.errors import InputError
from iwr_calib.measure.csvio import read_measurements

LENGTHS_Q = ("q1", "q2")
LEGS = tuple(f"l{i}" for i in range(1, 7))
POS = ("x", "y", "z")
WIRES = tuple(f"r{i}" for i in range(1, 7))
ANGLES = ("q3", "q4")
QUAT = ("qx", "qy", "qz", "qw")
HEADER = ("q1", "q2", "q3", "q4") + LEGS + POS + QUAT + WIRES
# SI values of two rows (m, rad); every length column is plausible, every angle below one turn
SI_ROWS = [
    dict(q1=0.10, q2=0.25, q3=0.30, q4=-0.40, l1=0.35, l2=0.36, l3=0.37, l4=0.38, l5=0.39, l6=0.40,
         x=0.5, y=-0.25, z=0.75, qx=0.0, qy=0.0, qz=0.0, qw=1.0, r1=0.41, r2=0.42, r3=0.43, r4=0.44, r5=0.45,
         r6=0.46),
    dict(q1=0.20, q2=0.05, q3=1.20, q4=2.00, l1=0.45, l2=0.44, l3=0.43, l4=0.42, l5=0.41, l6=0.40,
         x=-0.1, y=0.2, z=-0.3, qx=0.0, qy=0.6, qz=0.0, qw=0.8, r1=0.31, r2=0.32, r3=0.33, r4=0.34, r5=0.35,
         r6=0.36),
]
LIMIT = {**{c: 5.0 for c in LEGS}, **{c: 50.0 for c in LENGTHS_Q + POS + WIRES}}


def _write(tmp_path, rows, name="data.csv"):
    path = tmp_path / name
    lines = [",".join(HEADER)] + [",".join(repr(float(r[c])) for c in HEADER) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def _error(path, **kw) -> str:
    with pytest.raises(InputError) as info:
        read_measurements(str(path), **kw)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def test_si_file_reads_unchanged(tmp_path):
    m = read_measurements(str(_write(tmp_path, SI_ROWS)))
    for k, c in enumerate(("q1", "q2", "q3", "q4")):
        assert list(m.q[:, k]) == [r[c] for r in SI_ROWS]
    assert np.array_equal(m.legs, [[r[c] for c in LEGS] for r in SI_ROWS])
    assert np.array_equal(m.position, [[r[c] for c in POS] for r in SI_ROWS])
    assert np.array_equal(m.wires, [[r[c] for c in WIRES] for r in SI_ROWS])


@pytest.mark.parametrize("col", LENGTHS_Q + LEGS + POS + WIRES)
@pytest.mark.parametrize("row", [0, 1])
def test_millimetres_read_as_metres_are_refused(tmp_path, col, row):
    rows = [dict(r) for r in SI_ROWS]
    rows[row][col] = rows[row][col] * 1000.0 if abs(rows[row][col]) * 1000 > LIMIT[col] else LIMIT[col] * 1.5
    msg = _error(_write(tmp_path, rows))
    assert msg.startswith(f"data.csv: row {row + 1}, column {col}: ") or f"row {row + 1}, column {col}:" in msg, msg
    assert "millimetres" in msg and "--units mm-deg" in msg


@pytest.mark.parametrize("col", LENGTHS_Q + LEGS + POS + WIRES)
def test_length_limits_at_their_edge(tmp_path, col):
    rows = [dict(r) for r in SI_ROWS]
    for sign in (1.0, -1.0):
        if col in LEGS and sign < 0:
            continue
        rows[1][col] = sign * LIMIT[col] * 0.999
        read_measurements(str(_write(tmp_path, rows)))    # just inside: accepted
        rows[1][col] = sign * LIMIT[col] * 1.001
        msg = _error(_write(tmp_path, rows))
        assert f"row 2, column {col}:" in msg and "millimetres" in msg, msg


@pytest.mark.parametrize("col", ANGLES)
@pytest.mark.parametrize("row", [0, 1])
def test_degrees_read_as_radians_are_refused(tmp_path, col, row):
    rows = [dict(r) for r in SI_ROWS]
    rows[row][col] = math.degrees(rows[row][col])
    msg = _error(_write(tmp_path, rows))
    assert f"row {row + 1}, column {col}:" in msg and "degrees" in msg, msg


@pytest.mark.parametrize("col", ANGLES)
def test_angle_limit_at_one_turn(tmp_path, col):
    rows = [dict(r) for r in SI_ROWS]
    for sign in (1.0, -1.0):
        rows[0][col] = sign * 2 * math.pi * 0.999
        read_measurements(str(_write(tmp_path, rows)))
        rows[0][col] = sign * 2 * math.pi * 1.001
        assert "row 1, column " + col in _error(_write(tmp_path, rows))


def _to_mm_deg(r):
    return {c: (math.degrees(v) if c in ANGLES else v if c in QUAT else v * 1000.0) for c, v in r.items()}


def test_mm_deg_converts_every_column(tmp_path):
    m = read_measurements(str(_write(tmp_path, [_to_mm_deg(r) for r in SI_ROWS])), units="mm-deg")
    cols = {"q1": m.q[:, 0], "q2": m.q[:, 1], "q3": m.q[:, 2], "q4": m.q[:, 3]}
    cols.update({c: m.legs[:, i] for i, c in enumerate(LEGS)})
    cols.update({c: m.position[:, i] for i, c in enumerate(POS)})
    cols.update({c: m.wires[:, i] for i, c in enumerate(WIRES)})
    cols.update({c: m.quat[:, i] for i, c in enumerate(QUAT)})   # quaternions: never converted
    for c in HEADER:
        np.testing.assert_allclose(cols[c], [r[c] for r in SI_ROWS], rtol=1e-14, atol=0, err_msg=c)


def test_metres_read_as_millimetres_are_refused_at_the_edge(tmp_path):
    rows = [dict(r) for r in SI_ROWS]          # SI legs (< 1 m) in a mm-deg file: all below 5 mm
    msg = _error(_write(tmp_path, rows), units="mm-deg")
    assert "columns l1,l2,l3,l4,l5,l6" in msg and "metres" in msg and "--units si" in msg
    rows[1]["l4"] = 5.001                      # one leg above 5 mm: plausible, accepted
    m = read_measurements(str(_write(tmp_path, rows)), units="mm-deg")
    assert m.legs[1, 3] == pytest.approx(5.001e-3, rel=1e-14)
    rows[1]["l4"] = -5.001                     # the largest magnitude counts
    read_measurements(str(_write(tmp_path, rows)), units="mm-deg")
    rows[1]["l4"] = 4.999
    assert "metres" in _error(_write(tmp_path, rows), units="mm-deg")


def test_extra_integer_columns_at_the_int64_edge(tmp_path):
    """Extra columns of integers stay exact int64 up to +-(2^63 - 1); beyond they become floats."""
    big = 2**63 - 1
    path = tmp_path / "data.csv"
    for values, dtype in (([-big, big], np.int64), ([-big - 1, 3], float), ([3, big + 1], float)):
        rows = [",".join(repr(float(r[c])) for c in HEADER) + f",{v}" for r, v in zip(SI_ROWS, values)]
        path.write_text(",".join(HEADER) + ",pose\n" + "\n".join(rows) + "\n")
        pose = read_measurements(str(path)).extra["pose"]
        assert pose.dtype == dtype, values
        if dtype == np.int64:
            assert pose.tolist() == values


@pytest.mark.parametrize("pad", [0, 70_000, (1 << 16) - 1])
def test_undecodable_byte_offset_is_exact(tmp_path, pad):
    """The message gives the file offset of the first byte that is not UTF-8, also past the
    first 64 KiB read chunk and when a multi-byte character straddles the chunk boundary."""
    head = (",".join(HEADER) + ",note\n").encode()
    row = ",".join(repr(float(SI_ROWS[0][c])) for c in HEADER).encode()
    body = head + row + b"," + b"a" * pad + "é".encode() + b"\xff" + b"\n"
    path = tmp_path / "data.csv"
    path.write_bytes(body)
    msg = _error(path)
    at = body.index(b"\xff")
    assert f"undecodable byte at offset {at}" in msg, msg
