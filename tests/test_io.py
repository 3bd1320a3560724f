"""Tests of iwr_calib.measure.csvio: the measurement CSV contract, its error messages, safe outputs."""

from __future__ import annotations

import contextlib
import math
import os
import stat
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from iwr_calib.measure import csvio as iio
from iwr_calib.errors import InputError, OutputError, UserError
from iwr_calib.files import atomic_write_bytes, atomic_write_text, check_output_path, file_sha256
from iwr_calib.measure.csvio import Measurements, read_measurements, write_measurements

HEADER_POSE = "q1,q2,q3,q4,l1,l2,l3,l4,l5,l6,x,y,z,qx,qy,qz,qw"
ROW_POSE = [
    "0.1,0.2,0.3,-0.4,0.35,0.36,0.37,0.38,0.39,0.40,1.0,2.0,3.0,0,0,0,1",
    "0.5,0.6,1.0,0.2,0.41,0.42,0.43,0.44,0.45,0.46,-1.5,0.25,0.75,0.5,0.5,0.5,0.5",
    "0,0,0,0,0.35,0.35,0.35,0.35,0.35,0.35,0,0,0,0,0.6,0,0.8",
]


def csv_text(header: str = HEADER_POSE, rows: list[str] = ROW_POSE) -> str:
    return header + "\n" + "\n".join(rows) + "\n"


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """Work in tmp_path so that messages show the plain file name 'data.csv'."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def put(text: str | bytes, name: str = "data.csv") -> str:
    """Write a file in the current directory; return its relative name."""
    if isinstance(text, str):
        text = text.encode("utf-8")
    Path(name).write_bytes(text)
    return name


def error_of(text: str | bytes, **kw) -> str:
    name = put(text)
    with pytest.raises(InputError) as info:
        read_measurements(name, **kw)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("data.csv: "), msg
    assert isinstance(info.value, UserError)
    return msg


def replace_cell(row: str, col: str, value: str, header: str = HEADER_POSE) -> str:
    cells = row.split(",")
    cells[header.split(",").index(col)] = value
    return ",".join(cells)


# --------------------------------------------------------------------------------------------
# Reading good files
# --------------------------------------------------------------------------------------------


def test_read_pose_file(in_tmp):
    text = csv_text("pose," + HEADER_POSE + ",set",
                    [f"{i + 10}," + r + f",s{i}" for i, r in enumerate(ROW_POSE)])
    name = put(text)
    m = read_measurements(name)
    assert m.n == 3 and m.has_pose and m.has_position and m.has_legs and not m.has_wires
    assert m.q.shape == (3, 4) and m.legs.shape == (3, 6)
    assert m.position.shape == (3, 3) and m.quat.shape == (3, 4) and m.wires is None
    np.testing.assert_array_equal(m.q[1], [0.5, 0.6, 1.0, 0.2])
    np.testing.assert_array_equal(m.legs[0], [0.35, 0.36, 0.37, 0.38, 0.39, 0.40])
    np.testing.assert_array_equal(m.position[1], [-1.5, 0.25, 0.75])
    np.testing.assert_array_equal(m.quat[2], [0, 0.6, 0, 0.8])
    np.testing.assert_array_equal(m.rows, [1, 2, 3])
    assert m.extra["pose"].dtype == np.int64 and list(m.extra["pose"]) == [10, 11, 12]
    assert m.extra["set"].dtype == object and list(m.extra["set"]) == ["s0", "s1", "s2"]
    assert m.source == "data.csv"
    assert m.sha256 == file_sha256(name)
    assert "n=3" in repr(m)


def test_position_only_and_wires(in_tmp):
    header = "q1,q2,q3,q4,l1,l2,l3,l4,l5,l6,x,y,z"
    rows = [",".join(r.split(",")[:13]) for r in ROW_POSE]
    m = read_measurements(put(csv_text(header, rows)))
    assert m.has_position and not m.has_pose and m.quat is None

    header = "q1,q2,q3,q4,l1,l2,l3,l4,l5,l6,r1,r2,r3,r4,r5,r6"
    rows = [",".join(r.split(",")[:10]) + ",1.1,1.2,1.3,1.4,1.5,1.6" for r in ROW_POSE]
    m = read_measurements(put(csv_text(header, rows)))
    assert m.has_wires and not m.has_position
    np.testing.assert_array_equal(m.wires[0], [1.1, 1.2, 1.3, 1.4, 1.5, 1.6])


def test_require_legs(in_tmp):
    name = put("q1,q2,q3,q4,x,y,z\n0,0,0,0,1,2,3\n")
    m = read_measurements(name, require_legs=False)
    assert m.legs is None and not m.has_legs and m.has_position
    msg = error_of("q1,q2,q3,q4,x,y,z\n0,0,0,0,1,2,3\n")
    assert "l1, l2, l3, l4, l5, l6 are missing" in msg


def test_bom_whitespace_blank_lines_crlf(in_tmp):
    body = [" " + r.replace(",", " , ") + " " for r in ROW_POSE]
    text = "\ufeff" + " " + HEADER_POSE.replace(",", " ,") + "\r\n" + "\r\n".join(body)
    text += "\r\n\r\n  \r\n"
    m = read_measurements(put(text))
    ref = read_measurements(put(csv_text(), "ref.csv"))
    np.testing.assert_array_equal(m.q, ref.q)
    np.testing.assert_array_equal(m.quat, ref.quat)
    assert m.n == 3


def test_blank_line_in_middle_keeps_row_numbers(in_tmp):
    text = HEADER_POSE + "\n" + ROW_POSE[0] + "\n\n" + ROW_POSE[1] + "\n"
    assert list(read_measurements(put(text)).rows) == [1, 3]
    bad = replace_cell(ROW_POSE[1], "l3", "abc")
    msg = error_of(HEADER_POSE + "\n" + ROW_POSE[0] + "\n\n" + bad + "\n")
    assert msg == "data.csv: row 3, column l3: 'abc' is not a number"


@pytest.mark.parametrize("sep", [";", "\t"])
def test_other_separators(in_tmp, sep):
    text = csv_text(HEADER_POSE.replace(",", sep), [r.replace(",", sep) for r in ROW_POSE])
    m = read_measurements(put(text))
    np.testing.assert_array_equal(m.legs, read_measurements(put(csv_text(), "r.csv")).legs)


def test_semicolon_with_decimal_comma_is_clear(in_tmp):
    rows = [r.replace(",", ";") for r in ROW_POSE]
    rows[0] = rows[0].replace("0.35", "0,35")
    msg = error_of(csv_text(HEADER_POSE.replace(",", ";"), rows))
    assert "row 1, column l1: '0,35' is not a number" in msg and "decimal separator" in msg


def test_trailing_commas_and_utf16(in_tmp):
    text = csv_text(HEADER_POSE + ",", [r + "," for r in ROW_POSE])
    assert read_measurements(put(text)).n == 3
    # a data row with one more, empty, cell than the header is accepted too
    text = csv_text(HEADER_POSE, [r + "," for r in ROW_POSE])
    assert read_measurements(put(text)).n == 3
    name = put(csv_text().encode("utf-16"))
    assert read_measurements(name).n == 3


def test_quaternion_near_unit_normalized(in_tmp):
    row = replace_cell(ROW_POSE[0], "qw", "1.0005")
    m = read_measurements(put(csv_text(rows=[row])))
    assert np.linalg.norm(m.quat[0]) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(m.quat[0], [0, 0, 0, 1])


def test_extra_columns_kept_not_checked(in_tmp):
    text = csv_text(HEADER_POSE + ",comment,w,l_3",
                    [r + f",hello {i},{i}.5,nan" for i, r in enumerate(ROW_POSE)])
    m = read_measurements(put(text))  # no complaint about 'l_3': nothing is missing
    assert list(m.extra) == ["comment", "w", "l_3"]
    assert m.extra["w"].dtype == float and list(m.extra["w"]) == [0.5, 1.5, 2.5]
    assert m.extra["comment"][1] == "hello 1"
    assert np.isnan(m.extra["l_3"]).all()


# --------------------------------------------------------------------------------------------
# Error messages
# --------------------------------------------------------------------------------------------


def test_missing_file_and_directory(in_tmp):
    with pytest.raises(InputError, match=r"^nope\.csv: no such file$"):
        read_measurements("nope.csv")
    os.mkdir("d.csv")
    with pytest.raises(InputError, match=r"^d\.csv: is a directory"):
        read_measurements("d.csv")


@pytest.mark.parametrize("text", ["", "\n\n", "   \n", ",,,\n"])
def test_empty_file(in_tmp, text):
    msg = error_of(text)
    assert "empty" in msg or "no header" in msg


@pytest.mark.parametrize("text", [HEADER_POSE, HEADER_POSE + "\n", HEADER_POSE + "\n\n \n"])
def test_header_only(in_tmp, text):
    assert error_of(text) == "data.csv: the file has a header line but no data rows"


def test_header_required(in_tmp):
    msg = error_of("\n".join(ROW_POSE) + "\n")
    assert "line 1" in msg and "header" in msg and "q1" in msg


def test_misspelt_column_suggestion(in_tmp):
    msg = error_of(csv_text(HEADER_POSE.replace("l3", "l_3")))
    assert msg == ("data.csv: header: required column l3 is missing; "
                   "column 'l_3' is not known; did you mean 'l3'?")
    msg = error_of(csv_text(HEADER_POSE.replace("q2", "Q2").replace("l6", "leg6")))
    assert "q2, l6 are missing" in msg
    assert "'Q2' is not known; did you mean 'q2'?" in msg
    assert "'leg6' is not known; did you mean 'l6'?" in msg


def test_missing_column_without_suggestion(in_tmp):
    header = HEADER_POSE.replace("q4,", "")
    rows = [",".join(c for k, c in enumerate(r.split(",")) if k != 3) for r in ROW_POSE]
    assert error_of(csv_text(header, rows)) == "data.csv: header: required column q4 is missing"


def test_single_column_header_hint(in_tmp):
    msg = error_of(HEADER_POSE.replace(",", " ") + "\n" + ROW_POSE[0].replace(",", " ") + "\n")
    assert "single column" in msg and "','" in msg


def test_case_sensitive_optional_group(in_tmp):
    msg = error_of(csv_text(HEADER_POSE.replace("x,y,z", "X,Y,Z")))
    assert "column 'X' is not known; did you mean 'x'?" in msg and "case-sensitive" in msg


def test_duplicate_header(in_tmp):
    msg = error_of(csv_text(HEADER_POSE.replace("l4", "l3")))
    assert msg == "data.csv: header: column 'l3' appears twice (columns 7 and 8)"
    msg = error_of(csv_text(HEADER_POSE + ",set,set", [r + ",a,b" for r in ROW_POSE]))
    assert "'set' appears twice" in msg


def test_unnamed_column_with_data(in_tmp):
    msg = error_of(csv_text(HEADER_POSE + ",", [r + ",7" for r in ROW_POSE]))
    assert msg == "data.csv: header: column 18 has no name but holds data"


def test_wrong_number_of_cells(in_tmp):
    rows = list(ROW_POSE)
    rows[1] = rows[1].rsplit(",", 1)[0]
    assert error_of(csv_text(rows=rows)) == (
        "data.csv: row 2: 16 cells, but the header has 17 columns")
    rows = list(ROW_POSE)
    rows[2] += ",5"
    assert "row 3: 18 cells, but the header has 17 columns" in error_of(csv_text(rows=rows))


@pytest.mark.parametrize(
    "cell, expected",
    [
        ("abc", "'abc' is not a number"),
        ("", "empty cell"),
        ("nan", "'nan' is not a finite number"),
        ("-inf", "'-inf' is not a finite number"),
        ("Infinity", "'Infinity' is not a finite number"),
        ("1e400", "'1e400' is too large a number"),
        ("1_0", "'1_0' is not a number"),
        ("0x10", "'0x10' is not a number"),
        ("٣", "'٣' is not a number"),
    ],
)
def test_bad_cells(in_tmp, cell, expected):
    rows = list(ROW_POSE)
    rows[1] = replace_cell(rows[1], "l3", cell)
    assert error_of(csv_text(rows=rows)).startswith("data.csv: row 2, column l3: " + expected)


def test_bad_cell_in_other_columns_named(in_tmp):
    for col in ("q1", "q4", "x", "qw"):
        rows = [replace_cell(ROW_POSE[0], col, "?")]
        expected = f"data.csv: row 1, column {col}: '?' is not a number"
        assert error_of(csv_text(rows=rows)) == expected


@pytest.mark.parametrize(
    "drop, missing",
    [("qw", "orientation column qw is missing"),
     ("z", "position column z is missing"),
     ("l6", "required column l6 is missing")],
)
def test_partial_groups(in_tmp, drop, missing):
    names = HEADER_POSE.split(",")
    k = names.index(drop)
    header = ",".join(n for n in names if n != drop)
    rows = [",".join(c for j, c in enumerate(r.split(",")) if j != k) for r in ROW_POSE]
    msg = error_of(csv_text(header, rows))
    assert msg.startswith("data.csv: header: " + missing), msg


def test_partial_group_with_misspelling(in_tmp):
    msg = error_of(csv_text(HEADER_POSE.replace("qw", "q_w")))
    assert "orientation column qw is missing" in msg and "did you mean 'qw'?" in msg
    assert "give all of qx,qy,qz,qw or none" in msg


def test_partial_wires(in_tmp):
    msg = error_of(csv_text(HEADER_POSE + ",r1,r2", [r + ",1,2" for r in ROW_POSE]))
    assert "wire columns r3, r4, r5, r6 are missing" in msg


def test_orientation_without_position(in_tmp):
    header = "q1,q2,q3,q4,l1,l2,l3,l4,l5,l6,qx,qy,qz,qw"
    rows = [",".join(r.split(",")[:10] + r.split(",")[13:]) for r in ROW_POSE]
    assert "need the position columns x,y,z" in error_of(csv_text(header, rows))


def test_zero_and_non_unit_quaternion(in_tmp):
    rows = list(ROW_POSE)
    rows[2] = ",".join(rows[2].split(",")[:13] + ["0", "0", "0", "0"])
    assert error_of(csv_text(rows=rows)) == (
        "data.csv: row 3, columns qx,qy,qz,qw: the quaternion is zero")
    rows[2] = ",".join(rows[2].split(",")[:13] + ["0", "0", "0", "0.5"])
    msg = error_of(csv_text(rows=rows))
    assert msg.startswith("data.csv: row 3, columns qx,qy,qz,qw: quaternion norm 0.5 is not 1")
    rows[2] = replace_cell(ROW_POSE[2], "qw", "0.802")  # norm 1.0016: beyond 1e-3
    assert "norm 1.0016" in error_of(csv_text(rows=rows))


def test_millimetres_in_si_file(in_tmp):
    rows = [replace_cell(ROW_POSE[0], "l2", "350")]
    msg = error_of(csv_text(rows=rows))
    assert msg.startswith("data.csv: row 1, column l2: 350 m")
    assert "looks like millimetres; use --units mm-deg" in msg
    rows = [ROW_POSE[0], replace_cell(ROW_POSE[1], "y", "-1200")]
    msg = error_of(csv_text(rows=rows))
    assert "row 2, column y" in msg and "looks like millimetres" in msg
    assert read_measurements(put(csv_text(rows=[replace_cell(ROW_POSE[0], "y", "-49")]))).n == 1


def test_metres_in_mm_file(in_tmp):
    msg = error_of(csv_text(), units="mm-deg")
    assert "columns l1,l2,l3,l4,l5,l6" in msg and "looks like metres" in msg
    assert "--units si" in msg


def test_degrees_in_si_file(in_tmp):
    rows = [ROW_POSE[0], replace_cell(ROW_POSE[1], "q4", "-90")]
    msg = error_of(csv_text(rows=rows))
    assert msg.startswith("data.csv: row 2, column q4: -90 rad") and "look like degrees" in msg


def test_ranges(in_tmp):
    stroke = {f"l{i}": (0.30, 0.45) for i in range(1, 7)}
    name = put(csv_text())
    msg = error_of(csv_text(), ranges=stroke)
    assert msg == "data.csv: row 2, column l6: 0.46 m is outside the leg stroke [0.3, 0.45] m"
    # inside within the tolerance
    read_measurements(name, ranges={"l6": (0.3, 0.46 - 1e-7)})
    with pytest.raises(InputError):
        read_measurements(name, ranges={"l6": (0.3, 0.46 - 1e-7)}, range_tolerance=0.0)
    msg = error_of(csv_text(), ranges={"q3": (-0.5, 0.5)})
    assert msg == "data.csv: row 2, column q3: 1 rad is outside the joint range [-0.5, 0.5] rad"
    assert "row 1, column q1: 0.1 m" in error_of(csv_text(), ranges={"q1": (0.2, 1.0)})


def test_ranges_shown_in_file_units(in_tmp):
    text = "q1,q2,q3,q4,l1,l2,l3,l4,l5,l6\n0,0,30,0,350,350,350,350,350,600\n"
    msg = error_of(text, units="mm-deg", ranges={"l6": (0.3, 0.55)})
    assert msg == "data.csv: row 1, column l6: 600 mm is outside the leg stroke [300, 550] mm"
    msg = error_of(text, units="mm-deg", ranges={"q3": (0.0, math.radians(20))})
    assert msg == "data.csv: row 1, column q3: 30 deg is outside the joint range [0, 20] deg"


def test_programming_errors_are_value_errors(in_tmp):
    name = put(csv_text())
    with pytest.raises(ValueError):
        read_measurements(name, units="mm")
    with pytest.raises(ValueError):
        read_measurements(name, ranges={"x": (0, 1)})
    with pytest.raises(ValueError):
        read_measurements(name, ranges={"l1": (1, 0)})


def test_not_utf8(in_tmp):
    msg = error_of(csv_text().encode("utf-8") + b"\xff\xfe\x00garbage\n")
    assert "not UTF-8" in msg


def test_nul_byte(in_tmp):
    rows = list(ROW_POSE)
    rows[0] = replace_cell(rows[0], "l1", "0.3\x005")
    msg = error_of(csv_text(rows=rows))
    assert "data.csv: " in msg  # a clear error, whatever the csv module makes of NUL


# --------------------------------------------------------------------------------------------
# Units
# --------------------------------------------------------------------------------------------


def test_mm_deg_conversion(in_tmp):
    text = (HEADER_POSE + ",r1,r2,r3,r4,r5,r6,pose\n"
            "1000,-250,90,-45,350,360,370,380,390,400,1500,-2,0.5,0,0,0.6,0.8,"
            "1200,1300,1400,1500,1600,1700,4\n")
    m = read_measurements(put(text), units="mm-deg")
    np.testing.assert_array_equal(m.q[0, :2], [1.0, -0.25])
    assert m.q[0, 2] == pytest.approx(math.pi / 2, abs=1e-15)
    assert m.q[0, 3] == pytest.approx(-math.pi / 4, abs=1e-15)
    np.testing.assert_array_equal(m.legs[0], [0.35, 0.36, 0.37, 0.38, 0.39, 0.40])
    np.testing.assert_array_equal(m.position[0], [1.5, -0.002, 0.0005])
    np.testing.assert_array_equal(m.quat[0], [0, 0, 0.6, 0.8])  # never scaled
    np.testing.assert_array_equal(m.wires[0], [1.2, 1.3, 1.4, 1.5, 1.6, 1.7])
    assert m.extra["pose"][0] == 4  # extra columns are not converted


# --------------------------------------------------------------------------------------------
# Writing and round trips
# --------------------------------------------------------------------------------------------


def test_round_trip_exact(in_tmp):
    rng = np.random.default_rng(1)
    n = 25
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    m = Measurements(
        q=rng.uniform(-1, 1, (n, 4)) * [3, 3, 3, 3],
        legs=rng.uniform(0.3, 0.55, (n, 6)),
        position=rng.normal(size=(n, 3)) * 5,
        quat=quat,
        wires=rng.uniform(0.5, 3, (n, 6)) / 3,
        rows=np.arange(n) * 2 + 1,
        extra={"pose": np.arange(n), "set": np.array(["a,b", 'q"t'] * 12 + ["é"], dtype=object),
               "w": rng.normal(size=n)},
    )
    out = write_measurements("out/m.csv", m)
    assert out == Path("out/m.csv")
    back = read_measurements("out/m.csv")
    for name in ("q", "legs", "position", "quat", "wires"):
        a, b = getattr(m, name), getattr(back, name)
        assert a.tobytes() == b.tobytes(), name  # bit for bit
    assert list(back.extra) == ["pose", "set", "w"]
    np.testing.assert_array_equal(back.extra["pose"], m.extra["pose"])
    assert list(back.extra["set"]) == list(m.extra["set"])
    assert back.extra["w"].tobytes() == m.extra["w"].tobytes()
    np.testing.assert_array_equal(back.rows, np.arange(1, n + 1))  # rows of the new file


def test_round_trip_from_mm_deg(in_tmp):
    text = "q1,q2,q3,q4,l1,l2,l3,l4,l5,l6,x,y,z\n1000,-250,90,-45,350,360,370,380,390,401,1,2,3\n"
    m = read_measurements(put(text), units="mm-deg")
    write_measurements("si.csv", m)
    back = read_measurements("si.csv")
    assert back.q.tobytes() == m.q.tobytes() and back.legs.tobytes() == m.legs.tobytes()
    assert "0.401" in Path("si.csv").read_text()


def test_write_position_only_and_no_legs(in_tmp):
    m = Measurements(q=np.zeros((2, 4)), legs=None, position=np.ones((2, 3)))
    write_measurements("a.csv", m)
    assert Path("a.csv").read_text().splitlines()[0] == "q1,q2,q3,q4,x,y,z"
    back = read_measurements("a.csv", require_legs=False)
    assert back.legs is None and back.position.tolist() == [[1, 1, 1]] * 2


def test_write_refuses_input_and_existing(in_tmp):
    name = put(csv_text())
    before = file_sha256(name)
    m = read_measurements(name)
    with pytest.raises(OutputError, match="refusing to overwrite the input file"):
        write_measurements(name, m, force=True)
    with pytest.raises(OutputError, match="refusing to overwrite the input file"):
        write_measurements(os.path.abspath(name), m, force=True)
    write_measurements("b.csv", m)
    with pytest.raises(OutputError, match=r"^b\.csv: already exists; use --force"):
        write_measurements("b.csv", m)
    write_measurements("b.csv", m, force=True)
    with pytest.raises(OutputError, match="refusing"):
        write_measurements("c.csv", m.subset([0]), inputs=["c.csv"])
    assert file_sha256(name) == before  # the input was never modified


# --------------------------------------------------------------------------------------------
# Safe outputs
# --------------------------------------------------------------------------------------------


def test_check_output_path(in_tmp):
    Path("in.csv").write_text("x")
    assert check_output_path("new.csv", inputs=["in.csv"]) == Path("new.csv")
    for out in ("in.csv", "./in.csv", str(in_tmp / "in.csv"), "sub/../in.csv"):
        os.makedirs("sub", exist_ok=True)
        with pytest.raises(OutputError, match="refusing to overwrite the input file in.csv"):
            check_output_path(out, inputs=["in.csv"], force=True)
    os.symlink("in.csv", "link.csv")
    with pytest.raises(OutputError, match="refusing"):
        check_output_path("link.csv", inputs=["in.csv"], force=True)
    with pytest.raises(OutputError, match="refusing"):
        check_output_path("in.csv", inputs=[Path("link.csv")], force=True)
    os.link("in.csv", "hard.csv")
    with pytest.raises(OutputError, match="refusing"):
        check_output_path("hard.csv", inputs=["in.csv"], force=True)
    with pytest.raises(OutputError, match="already exists"):
        check_output_path("hard.csv")
    assert check_output_path("hard.csv", force=True) == Path("hard.csv")
    with pytest.raises(OutputError, match="is a directory"):
        check_output_path("sub", force=True)
    # an input that does not exist yet (a planned output of the same run) is still compared
    with pytest.raises(OutputError, match="refusing"):
        check_output_path("later.csv", inputs=["./later.csv"])


def test_atomic_write_creates_parents_and_modes(in_tmp):
    old = os.umask(0o022)
    try:
        p = atomic_write_text("a/b/c.txt", "héllo\n")
        assert Path("a/b/c.txt").read_bytes() == "héllo\n".encode()
        assert stat.S_IMODE(os.stat(p).st_mode) == 0o644
        os.chmod(p, 0o600)
        atomic_write_bytes(p, b"new", force=True)
        assert p.read_bytes() == b"new" and stat.S_IMODE(os.stat(p).st_mode) == 0o600
    finally:
        os.umask(old)
    assert os.listdir("a/b") == ["c.txt"]


class _Boom(RuntimeError):
    pass


def test_atomic_write_failure_leaves_no_partial_file(in_tmp, monkeypatch):
    Path("out.txt").write_text("old content")
    real_fdopen = os.fdopen

    class HalfWriter:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, data):
            self.fh.write(data[: len(data) // 2])
            self.fh.flush()
            raise _Boom("disk on fire")

        def fileno(self):
            return self.fh.fileno()

    with monkeypatch.context() as mp:
        mp.setattr(os, "fdopen", lambda fd, mode: HalfWriter(real_fdopen(fd, mode)))
        with pytest.raises(_Boom):
            atomic_write_text("out.txt", "new content " * 1000, force=True)
        with pytest.raises(_Boom):
            atomic_write_text("fresh.txt", "new content " * 1000)
    assert Path("out.txt").read_text() == "old content"
    assert sorted(os.listdir(".")) == ["out.txt"]  # no temporary file, no partial fresh.txt


def test_atomic_write_os_error_is_output_error(in_tmp, monkeypatch):
    Path("out.txt").write_text("old content")

    def no_fsync(fd):
        raise OSError(28, "No space left on device")

    with monkeypatch.context() as mp:
        mp.setattr(os, "fsync", no_fsync)
        no_space = r"^out\.txt: cannot write \(No space left on device\)$"
        with pytest.raises(OutputError, match=no_space):
            atomic_write_text("out.txt", "new", force=True)
    assert Path("out.txt").read_text() == "old content"
    assert os.listdir(".") == ["out.txt"]

    def bad_replace(a, b):
        raise _Boom()

    with monkeypatch.context() as mp:
        mp.setattr(os, "replace", bad_replace)
        with pytest.raises(_Boom):
            atomic_write_text("out.txt", "new", force=True)
    assert os.listdir(".") == ["out.txt"] and Path("out.txt").read_text() == "old content"


def test_atomic_write_refuses_input(in_tmp):
    Path("in.csv").write_text("data")
    with pytest.raises(OutputError):
        atomic_write_bytes("in.csv", b"x", inputs=["in.csv"], force=True)
    assert Path("in.csv").read_text() == "data"


def test_file_sha256(in_tmp):
    Path("f").write_bytes(b"abc")
    assert file_sha256("f") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    with pytest.raises(InputError, match="no such file"):
        file_sha256("missing")


def test_reading_never_modifies_input(in_tmp):
    for text in (csv_text(), csv_text(HEADER_POSE.replace("l3", "l_3")), "\ufeffgarbage;;\n"):
        name = put(text)
        before, mtime = file_sha256(name), os.stat(name).st_mtime_ns
        with contextlib.suppress(InputError):
            read_measurements(name)
        assert file_sha256(name) == before and os.stat(name).st_mtime_ns == mtime


# --------------------------------------------------------------------------------------------
# Measurements
# --------------------------------------------------------------------------------------------


def test_subset_and_immutability(in_tmp):
    text = csv_text("pose," + HEADER_POSE, [f"p{i}," + r for i, r in enumerate(ROW_POSE)])
    m = read_measurements(put(text))
    s = m.subset(np.array([False, True, True]))
    assert s.n == 2 and list(s.rows) == [2, 3] and list(s.extra["pose"]) == ["p1", "p2"]
    assert s.source == m.source and s.sha256 == m.sha256
    np.testing.assert_array_equal(s.quat, m.quat[1:])
    assert m.subset(2).n == 1 and list(m.subset(2).rows) == [3]
    assert list(m.subset(slice(None, None, -1)).rows) == [3, 2, 1]
    assert m.subset([]).n == 0
    with pytest.raises(ValueError):
        m.q[0, 0] = 1.0
    with pytest.raises(AttributeError):
        m.q = m.q  # frozen


def test_measurements_validation():
    ok = dict(q=np.zeros((2, 4)), legs=np.full((2, 6), 0.35))
    m = Measurements(**ok)
    assert list(m.rows) == [1, 2] and m.extra == {} and not m.has_position
    src = np.zeros((2, 4))
    m = Measurements(q=src, legs=None)
    src[0, 0] = 1.0  # the caller's array is copied, not frozen
    assert m.q[0, 0] == 0.0
    with pytest.raises(ValueError):
        Measurements(q=np.zeros((2, 3)), legs=None)
    with pytest.raises(ValueError):
        Measurements(**ok, position=np.zeros((3, 3)))
    with pytest.raises(ValueError):
        Measurements(**ok, position=np.zeros((2, 3)), quat=np.zeros((2, 4)))
    with pytest.raises(ValueError):
        Measurements(**ok, quat=np.tile([0, 0, 0, 1.0], (2, 1)))  # no position
    with pytest.raises(ValueError):
        Measurements(q=np.full((2, 4), np.nan), legs=None)
    with pytest.raises(ValueError):
        Measurements(**ok, extra={"l1": np.zeros(2)})
    with pytest.raises(ValueError):
        Measurements(**ok, extra={"w": np.zeros(3)})
    m = Measurements(**ok, position=np.zeros((2, 3)), quat=np.tile([0, 0, 0, 2.0], (2, 1)))
    np.testing.assert_array_equal(m.quat, np.tile([0, 0, 0, 1.0], (2, 1)))


# --------------------------------------------------------------------------------------------
# Property tests: any content gives Measurements with finite arrays or an InputError
# --------------------------------------------------------------------------------------------

_FUZZ_DIR = tempfile.mkdtemp(prefix="iwr_io_fuzz_")
_FUZZ_FILE = os.path.join(_FUZZ_DIR, "fuzz.csv")

_NAMES = list(iio._KNOWN) + ["pose", "set", "", " l3 ", "L3", "l_3", "X", "qW", "é", "a,b", '"']
_CELLS = st.one_of(
    st.sampled_from(["", " ", "nan", "NaN", "inf", "-inf", "1e400", "-1e308", "1e-320", "0",
                     "0.35", "350", "90", "1,5", "abc", "ï»¿", "\u00a0", "٣", "1_0", '"', "0x1"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(min_value=-2, max_value=2).map(repr),
    st.integers(min_value=-10**30, max_value=10**30).map(str),
    st.text(max_size=6),
)


def _check_outcome(data: bytes, **kw) -> Measurements | None:
    with open(_FUZZ_FILE, "wb") as fh:
        fh.write(data)
    try:
        m = read_measurements(_FUZZ_FILE, **kw)
    except InputError as err:
        msg = str(err)
        assert msg.startswith(_FUZZ_FILE + ": ") and "\n" not in msg and "\r" not in msg
        return None
    assert isinstance(m, Measurements) and m.n >= 1
    for name in ("q", "legs", "position", "quat", "wires"):
        a = getattr(m, name)
        if a is not None:
            assert a.dtype == float and a.shape[0] == m.n and np.all(np.isfinite(a))
    if m.quat is not None:
        np.testing.assert_allclose(np.linalg.norm(m.quat, axis=1), 1.0, atol=1e-12)
    assert m.rows.shape == (m.n,) and np.all(np.diff(m.rows) > 0)
    for v in m.extra.values():
        assert v.shape == (m.n,)
    return m


_FUZZ = settings(max_examples=150, deadline=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@_FUZZ
@given(st.binary(max_size=300))
def test_fuzz_bytes(data):
    _check_outcome(data)


@_FUZZ
@given(st.text(max_size=300))
def test_fuzz_text(text):
    _check_outcome(text.encode("utf-8"))


def _plausible(name: str, scale: float) -> st.SearchStrategy[str]:
    """Mostly valid cells for a column (legs 0.3..0.5 m, unit quaternion (0,0,0,1), ...)."""
    if name in ("qx", "qy", "qz"):
        return st.sampled_from(["0", "0.0", "-0", "1e-5"])
    if name == "qw":
        return st.sampled_from(["1", "1.0", "0.9999", "-1"])
    if name.startswith("l") and name[1:].isdigit():
        return st.floats(0.3, 0.5).map(lambda v: repr(v * scale))
    if name in iio._KNOWN:
        return st.floats(-3, 3).map(lambda v: repr(v * scale))
    return st.one_of(st.integers(0, 20).map(str), st.text(max_size=4))


@st.composite
def _csv_like(draw):
    base = draw(st.sampled_from([list(iio._Q + iio._L + iio._P + iio._O), list(iio._Q + iio._L),
                                 list(iio._Q + iio._L + iio._R), list(iio._Q)]))
    names = draw(st.permutations(base))
    names = names + draw(st.lists(st.sampled_from(_NAMES), max_size=4))
    if draw(st.booleans()):
        names = [n for n in names if draw(st.integers(0, 9)) > 0]  # drop a few
    nrows = draw(st.integers(0, 5))
    junk_rate = draw(st.sampled_from([0, 2, 8, 50]))  # percent of cells drawn from _CELLS
    scale = draw(st.sampled_from([1.0, 1.0, 1000.0]))  # sometimes millimetres / degrees
    rows = []
    for _ in range(nrows):
        width = len(names) + draw(st.sampled_from([0] * 8 + [-1, 1]))
        row = []
        for k in range(max(width, 0)):
            name = names[k] if k < len(names) else ""
            if draw(st.integers(0, 99)) < junk_rate:
                row.append(draw(_CELLS))
            else:
                row.append(draw(_plausible(name, scale)))
        rows.append(row)
    sep = draw(st.sampled_from([",", ";", "\t"]))
    eol = draw(st.sampled_from(["\n", "\r\n"]))
    lines = [sep.join(names)] + [sep.join(r) for r in rows]
    if draw(st.booleans()):
        lines.insert(draw(st.integers(0, len(lines))), "")
    bom = draw(st.sampled_from(["", "\ufeff"]))
    return bom + eol.join(lines) + draw(st.sampled_from(["", eol]))


@_FUZZ
@given(_csv_like(), st.sampled_from(["si", "mm-deg"]), st.booleans(),
       st.sampled_from([None, {"l1": (0.3, 0.55)}, {"q3": (-1.0, 1.0), "l6": (0.0, 1.0)}]))
def test_fuzz_csv_like(text, units, require_legs, ranges):
    _check_outcome(text.encode("utf-8"), units=units, require_legs=require_legs, ranges=ranges)


_UNIT = st.floats(-1, 1, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(1, 6),
    seed=st.integers(0, 2**32 - 1),
    order=st.permutations(range(17)),
    sep=st.sampled_from([",", ";"]),
)
def test_property_valid_files_read_back(n, seed, order, sep):
    """Valid files in any column order give exactly the values written."""
    rng = np.random.default_rng(seed)
    quat = rng.normal(size=(n, 4)) + 1e-3
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    cols = np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(-6, 6, (n, 2)),
                            rng.uniform(0, 4.9, (n, 6)), rng.uniform(-40, 40, (n, 3)), quat])
    names = HEADER_POSE.split(",")
    lines = [sep.join(names[k] for k in order)]
    lines += [sep.join(repr(float(cols[i, k])) for k in order) for i in range(n)]
    m = _check_outcome(("\n".join(lines) + "\n").encode())
    assert m is not None
    np.testing.assert_array_equal(m.q, cols[:, :4])
    np.testing.assert_array_equal(m.legs, cols[:, 4:10])
    np.testing.assert_array_equal(m.position, cols[:, 10:13])
    np.testing.assert_allclose(m.quat, quat, rtol=0, atol=1e-15)
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "o.csv")
        write_measurements(out, m)
        back = read_measurements(out)
        assert back.quat.tobytes() == m.quat.tobytes() and back.q.tobytes() == m.q.tobytes()
