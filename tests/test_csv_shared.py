"""One measurement reader for every robot family (issues 24, 27 K and Q; the wrench and station columns).

The IWR's file and a serial robot's are read by the same streaming reader
(:func:`iwr_calib.measure.csvio.read_measurements`, the serial robot's reading columns from
:func:`iwr_calib.serial.csvdata.serial_columns`).  A serial chain whose joints are named like the
IWR's readings (``q1..q4`` with q3, q4 revolute, the others prismatic) reads the very same file
as the IWR: the row numbers and every message must be the same, and the same as the desired-poses
reader's (:func:`iwr_calib.deploy.poses.read_table`) numbering.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from iwr_calib.errors import ConfigError, InputError
from iwr_calib.measure import csv_read
from iwr_calib.measure.csv_columns import is_measurement_column
from iwr_calib.measure.csvio import Measurements, read_measurements, write_measurements
from iwr_calib.measure.load import target_data
from iwr_calib.serial.csvdata import read_serial_csv, write_serial_csv
from iwr_calib.serial.load import load_serial

READINGS = ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6"]
LIMIT = '<limit lower="{lo}" upper="{hi}" effort="1" velocity="1"/>'


def chain_urdf(names, kinds=None, limits=None, robot="twin") -> str:
    """A serial chain base -> ... -> tool0 with one joint per name (revolute about z unless ``kinds``)."""
    kinds = kinds or ["revolute"] * len(names)
    limits = limits or [(-3.0, 3.0)] * len(names)
    links = ["base_link"] + [f"link{i}" for i in range(1, len(names) + 1)] + ["tool0"]
    body = []
    for i, (name, kind, (lo, hi)) in enumerate(zip(names, kinds, limits)):
        axis = "0 0 1" if i % 2 == 0 else "0 1 0"
        lim = "" if kind == "continuous" else LIMIT.format(lo=lo, hi=hi)
        body.append(f'<joint name="{name}" type="{kind}"><parent link="{links[i]}"/><child link="{links[i + 1]}"/>'
                    f'<origin xyz="0 0.05 0.1" rpy="0 0 0"/><axis xyz="{axis}"/>{lim}</joint>')
    body.append(f'<joint name="tip" type="fixed"><parent link="{links[-2]}"/><child link="tool0"/>'
                '<origin xyz="0.1 0 0" rpy="0 0 0"/></joint>')
    return (f'<?xml version="1.0"?>\n<robot name="{robot}">' + "".join(f'<link name="{n}"/>' for n in links)
            + "".join(body) + "</robot>\n")


@pytest.fixture(scope="module")
def twin(tmp_path_factory):
    """A serial robot whose joints are named q1..q4, l1..l6 (q3, q4 revolute, the others prismatic)."""
    d = tmp_path_factory.mktemp("twin")
    kinds = ["prismatic", "prismatic", "revolute", "revolute"] + ["prismatic"] * 6
    (d / "twin.urdf").write_text(chain_urdf(READINGS, kinds, [(-2.0, 2.0)] * 10))
    return load_serial(str(d / "twin.urdf"))


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("tiny")
    (d / "tiny.urdf").write_text(chain_urdf(["j1", "j2", "j3"], limits=[(-2.0, 2.0)] * 3, robot="tiny"))
    return load_serial(str(d / "tiny.urdf"))


def _row(k: int) -> list[str]:
    """Readings of data row k (plausible for the IWR and inside the twin's limits)."""
    return [repr(0.3 + 0.01 * k + 0.001 * j) for j in range(10)]


def _write(path: Path, lines) -> Path:
    path.write_text("\n".join(lines) + "\n")
    return path


def _iwr(path):
    """What the IWR's loading reads of a file: the measurements, then its targets."""
    meas = read_measurements(path)
    return meas, target_data(path, meas)


def _outcome(read, path):
    try:
        return read(path)
    except InputError as err:
        return str(err)


HEAD = READINGS + ["x1", "y1", "z1"]
BASE = [",".join(HEAD)] + [",".join(_row(k) + ["1.0", "2.0", "3.0"]) for k in range(6)]


def _variant(kind: str) -> list[str]:
    """The base file with blank lines, a line of separators and one defect (``kind``)."""
    lines = BASE[:3] + ["", "   ", ",,,"] + BASE[3:]          # data rows 1, 2, then 3 blank lines, rows 6..9
    cells = lines[7].split(",")                               # the 7th line after the header: row 7
    if kind == "text":
        cells[6] = "abc"
    elif kind == "empty reading":
        cells[3] = ""
    elif kind == "long row":
        cells += ["1"]
    elif kind == "short row":
        cells = cells[:-1]
    elif kind == "target partly empty":
        cells[11] = ""
    elif kind == "nan target":
        cells[12] = "nan"
    elif kind == "trailing comment":
        return lines + ["# measured on 2024-05-02"]
    elif kind == "quote":
        cells[0] = '"' + cells[0]
    lines[7] = ",".join(cells)
    return lines


KINDS = ["text", "empty reading", "long row", "short row", "target partly empty", "nan target", "trailing comment",
         "quote"]


@pytest.mark.parametrize("kind", KINDS)
def test_the_same_file_gets_the_same_message_for_both_families(twin, tmp_path, kind):
    """Blank lines, a line of separators and a trailing comment line count as rows the same way."""
    path = _write(tmp_path / "f.csv", _variant(kind))
    iwr = _outcome(_iwr, path)
    serial = _outcome(lambda p: read_serial_csv(p, twin), path)
    assert isinstance(iwr, str) and iwr == serial, (iwr, serial)
    if kind == "trailing comment":
        assert iwr == f"{path}: row 10: 1 cells, but the header has 13 columns"
    elif kind != "quote":
        assert iwr.startswith(f"{path}: row 7"), iwr


def test_the_same_rows_for_both_families_and_the_poses_reader(twin, tmp_path):
    """A valid file with blank lines: the IWR's rows, the serial rows and read_table's are one numbering."""
    from iwr_calib.deploy.poses import read_table

    path = _write(tmp_path / "ok.csv", [""] + _variant("none") + ["", ""])
    meas, td = _iwr(path)
    data = read_serial_csv(path, twin)
    header_line, *_, body = read_table(str(path), "q1,...")
    expected = [1, 2, 6, 7, 8, 9]
    assert meas.rows.tolist() == data.rows.tolist() == [line - header_line for line, _ in body] == expected
    np.testing.assert_array_equal(data.q, np.column_stack([meas.q, meas.legs]))
    np.testing.assert_array_equal(data.p, td.position)
    assert data.sha256 == meas.sha256


# ----------------------------------------------------------------------------- issue 27 K: the size limit
def test_a_serial_file_over_the_limit_is_refused_at_once_with_its_name(tiny, tmp_path):
    """700 MB (sparse): refused by its size before anything is read, as for the IWR (was: out of memory)."""
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:
        fh.write(b"j1,j2,j3,x1,y1,z1\n")
        fh.truncate(700 * 2**20)
    t0 = time.perf_counter()
    with pytest.raises(InputError) as err:
        read_serial_csv(big, tiny)
    assert time.perf_counter() - t0 < 5.0      # not read (a generous bound: a refusal by the file's size)
    assert str(err.value) == f"{big}: 700 MiB is larger than 512 MiB, the limit for a measurement file; split the file"
    with pytest.raises(InputError) as err_iwr:
        read_measurements(big)
    assert str(err_iwr.value) == str(err.value)


def test_a_serial_device_without_end_is_refused_when_the_limit_is_passed(tiny):
    with pytest.raises(InputError, match=r"^/dev/zero: more than 1 MiB of data, the limit for a measurement file"):
        read_serial_csv("/dev/zero", tiny, max_bytes=2**20)


def test_too_many_serial_rows_are_refused(tiny, tmp_path):
    path = _write(tmp_path / "rows.csv", ["j1,j2,j3,x1,y1,z1"] + ["0.1,0.2,0.3,1,2,3"] * 12)
    with pytest.raises(InputError, match="more than 10 data rows, the limit"):
        read_serial_csv(path, tiny, max_rows=10)


# ----------------------------------------------------------------------------- issue 27 Q: a trailing delimiter
def test_a_trailing_delimiter_is_accepted_for_both_families(twin, tmp_path):
    """An empty last header cell with empty cells below: read as without it (it was refused for serial robots)."""
    plain = _write(tmp_path / "plain.csv", BASE)
    trailing = _write(tmp_path / "trailing.csv", [line + "," for line in BASE])
    a, b = read_serial_csv(plain, twin), read_serial_csv(trailing, twin)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.p, b.p)
    m1, m2 = read_measurements(plain), read_measurements(trailing)
    np.testing.assert_array_equal(m1.q, m2.q)
    np.testing.assert_array_equal(m1.legs, m2.legs)
    np.testing.assert_array_equal(m1.extra["y1"], m2.extra["y1"])
    # data under the unnamed column: the same refusal for both
    lines = [line + "," for line in BASE]
    lines[3] += "7"
    bad = _write(tmp_path / "bad.csv", lines)
    msg = f"{bad}: header: column 14 has no name but holds data"
    for read in (read_measurements, lambda p: read_serial_csv(p, twin)):
        with pytest.raises(InputError) as err:
            read(bad)
        assert str(err.value) == msg


# ----------------------------------------------------------------------------- the wrench fx..mz
WRENCH_HEAD = "j1,j2,j3,x1,y1,z1,fx,fy,fz,mx,my,mz"


def test_wrench_columns_serial_si_whatever_the_units(tiny, tmp_path):
    path = _write(tmp_path / "w.csv", [WRENCH_HEAD, "10,20,30,100,200,300,1,-2,3.5,0.25,-0.5,7",
                                       "11,21,31,100,200,300,,,,,,", "12,22,32,100,200,300, , ,,\t,,"])
    data = read_serial_csv(path, tiny, units="mm-deg")
    np.testing.assert_allclose(data.q[:, 0], np.deg2rad([10, 11, 12]), rtol=1e-15)
    np.testing.assert_allclose(data.p[0, 0], [0.1, 0.2, 0.3], rtol=1e-15)
    np.testing.assert_array_equal(data.wrench, [[1, -2, 3.5, 0.25, -0.5, 7], [0] * 6, [0] * 6])
    assert "fx" not in data.extra
    np.testing.assert_array_equal(data.subset([2, 0]).wrench, data.wrench[[2, 0]])
    si = read_serial_csv(_write(tmp_path / "si.csv", [WRENCH_HEAD, "0.1,0.2,0.3,0.1,0.2,0.3,1,-2,3.5,0.25,-0.5,7"]),
                         tiny)
    np.testing.assert_array_equal(si.wrench, data.wrench[:1])


def test_wrench_columns_iwr_into_the_dataset(tmp_path):
    from iwr_calib.measure.dataset import Dataset

    head = ",".join(READINGS + ["x", "y", "z", "fx", "fy", "fz", "mx", "my", "mz"])
    mm_deg = "300,310,15,-20,400,401,402,403,404,405,100,200,300"       # readings and position in mm and deg
    rows = [mm_deg + ",3000,0,-1,0,2,0", mm_deg + ",,,,,,"]
    meas = read_measurements(_write(tmp_path / "w.csv", [head] + rows), units="mm-deg")
    np.testing.assert_allclose(meas.q[0], [0.3, 0.31, np.deg2rad(15), np.deg2rad(-20)], rtol=1e-15)
    np.testing.assert_array_equal(meas.wrench, [[3000, 0, -1, 0, 2, 0], [0] * 6])   # N, N m: never converted
    np.testing.assert_allclose(meas.position[0], [0.1, 0.2, 0.3], rtol=1e-15)
    data = Dataset.from_measurements(meas)
    np.testing.assert_array_equal(data.wrench, meas.wrench)
    np.testing.assert_array_equal(data.subset([1]).wrench, [[0] * 6])
    assert Dataset.from_measurements(read_measurements(_write(tmp_path / "n.csv", BASE))).wrench is None


@pytest.mark.parametrize("head,row,needle", [
    ("fx,fy,fz,mx,my", "1,2,3,4,5", "header: wrench column mz is missing (give all of fx,fy,fz,mx,my,mz or none)"),
    ("fx,mz", "1,2", "header: wrench columns fy, fz, mx, my are missing"),
    ("fx,fy,fz,mx,my,mz", "1,2,,4,5,6", "row 2, column fz: empty cell (this row gives a wrench: fill all of "
                                        "fx,fy,fz,mx,my,mz, or leave all six empty for no load)"),
    ("fx,fy,fz,mx,my,mz", "1,2,abc,4,5,6", "row 2, column fz: 'abc' is not a number"),
    ("fx,fy,fz,mx,my,mz", "1,2,3,nan,5,6", "row 2, column mx: 'nan' is not a finite number"),
    ("fx,fy,fz,mx,my,mz", "1,2,3,4,-inf,6", "row 2, column my: '-inf' is not a finite number"),
    ("fx,fy,fz,mx,my,mz", "1,2,3,4,5,1e999", "row 2, column mz: '1e999' is too large a number"),
    ("FX,FY,FZ,MX,MY,MZ", "1,2,3,4,5,6", "header: column 'FX' is not known; did you mean 'fx'?"),
])
def test_bad_wrench_cells_same_message_for_both_families(twin, tmp_path, head, row, needle):
    lines = [BASE[0] + "," + head, BASE[1] + "," + ",".join("0" * len(row.split(",")))]
    lines += [BASE[2] + "," + row] + [line + "," + ",".join("0" * len(row.split(","))) for line in BASE[3:]]
    path = _write(tmp_path / "bad.csv", lines)
    iwr, serial = _outcome(_iwr, path), _outcome(lambda p: read_serial_csv(p, twin), path)
    assert isinstance(iwr, str) and iwr == serial
    assert iwr.startswith(f"{path}: {needle}"), iwr
    assert "\n" not in iwr


# ----------------------------------------------------------------------------- the station column
def test_station_labels_integers_or_names(twin, tiny, tmp_path):
    lines = [BASE[0] + ",station"] + [line + "," + s for line, s in zip(BASE[1:], ["1", "1", "south", "07", "1", "B"])]
    path = _write(tmp_path / "st.csv", lines)
    meas, _ = _iwr(path)
    data = read_serial_csv(path, twin)
    assert meas.station.tolist() == data.station.tolist() == ["1", "1", "south", "07", "1", "B"]
    assert meas.station.dtype.kind == "U" and "station" not in meas.extra and "station" not in data.extra
    assert data.subset([2, 5]).station.tolist() == ["south", "B"]
    assert meas.subset([3]).station.tolist() == ["07"]
    from iwr_calib.measure.load import load_dataset

    class NoRanges:
        ranges = None
    ds = load_dataset(str(path), NoRanges())
    assert ds.station.tolist() == meas.station.tolist() and ds.subset([2]).station.tolist() == ["south"]
    assert read_serial_csv(_write(tmp_path / "n.csv", ["j1,j2,j3,x1,y1,z1", "0.1,0.2,0.3,1,2,3"]), tiny).station is None


def test_an_empty_station_cell_names_row_and_column(twin, tmp_path):
    lines = [BASE[0] + ",station"] + [line + ",A" for line in BASE[1:]]
    lines[4] = lines[4][:-1] + "  "
    path = _write(tmp_path / "st.csv", lines[:3] + [""] + lines[3:])
    msg = (f"{path}: row 5, column station: empty cell (every row names the tracker station it is measured from: "
           "an integer or a name)")
    assert _outcome(_iwr, path) == _outcome(lambda p: read_serial_csv(p, twin), path) == msg


def test_written_measurements_read_back_with_wrench_station_and_unseen_targets(tmp_path):
    path = _write(tmp_path / "in.csv", [BASE[0] + ",fx,fy,fz,mx,my,mz,station"]
                  + [line + (",1,2,3,4,5,6,A" if k % 2 else ",,,,,,,B") for k, line in enumerate(BASE[1:])])
    lines = path.read_text().splitlines()
    lines[2] = lines[2].replace(",1.0,2.0,3.0,", ",,,,")                      # target 1 unseen in row 2
    meas = read_measurements(_write(tmp_path / "in.csv", lines))
    assert np.isnan(meas.extra["x1"][1]) and np.isfinite(meas.extra["x1"][0])
    back = read_measurements(write_measurements(tmp_path / "out.csv", meas))
    for name in ("q", "legs", "wrench", "rows"):
        np.testing.assert_array_equal(getattr(back, name), getattr(meas, name))
    assert back.station.tolist() == meas.station.tolist()
    np.testing.assert_array_equal(back.extra["y1"], meas.extra["y1"])


def test_measurements_check_station_and_wrench_shapes():
    ok = dict(q=np.zeros((2, 4)), legs=np.full((2, 6), 0.4))
    with pytest.raises(ValueError, match="wrench"):
        Measurements(**ok, wrench=np.zeros((2, 5)))
    with pytest.raises(ValueError, match="station"):
        Measurements(**ok, station=["A"])
    with pytest.raises(ValueError, match="empty label"):
        Measurements(**ok, station=["A", ""])
    with pytest.raises(ValueError, match="free column name"):
        Measurements(**ok, extra={"fx": np.zeros(2)})
    m = Measurements(**ok, wrench=np.ones((2, 6)), station=[3, "B"])
    assert m.station.tolist() == ["3", "B"] and m.subset([1]).wrench.shape == (1, 6)


# ----------------------------------------------------------------------------- reserved names
@pytest.mark.parametrize("name", ["x", "qw", "z1", "qx12", "tip_y", "fx", "mz", "station"])
def test_a_joint_named_like_a_measurement_column_is_refused(tmp_path, name):
    path = tmp_path / "r.urdf"
    path.write_text(chain_urdf(["j1", name, "j3"], robot="clash"))
    try:
        rob = load_serial(str(path))
    except ConfigError as err:           # refused when loaded (serial/robot.py, where that check is added)
        assert name in str(err) and "\n" not in str(err)
        return
    csv = _write(tmp_path / "m.csv", [f"j1,{name},j3,x2,y2,z2", "0.1,0.2,0.3,1,2,3"])
    with pytest.raises(ConfigError) as err:
        read_serial_csv(csv, rob)
    assert str(err.value).startswith(f"joint {name!r} of {rob.name!r} has the name of a measurement column (")
    with pytest.raises(ConfigError, match="has the name of a measurement column"):
        write_serial_csv(tmp_path / "w.csv", rob, np.zeros((1, 3)))


def test_is_measurement_column():
    yes = ["x", "y", "z", "qx", "qy", "qz", "qw", "x1", "qw3", "z10", "tip_x", "tip_qw", "fx", "fy", "fz", "mx",
           "my", "mz", "station"]
    no = ["q1", "l1", "r1", "j1", "x0", "x01", "X", "Fx", "stations", "tip", "tip_q", "shoulder_pan_joint", "px"]
    assert all(is_measurement_column(n) for n in yes)
    assert not any(is_measurement_column(n) for n in no)


# ----------------------------------------------------------------------------- a locked joint
def test_a_locked_joint_reads_its_value_within_the_slack(tmp_path):
    path = tmp_path / "locked.urdf"
    path.write_text(chain_urdf(["j1", "j2", "j3"], limits=[(-2, 2), (0.5, 0.5), (-2, 2)]))
    rob = load_serial(str(path))
    good = _write(tmp_path / "q.csv", ["j1,j2,j3", "0.1,0.5,0.2", "0.1,0.5000009,0.2", "0.1,0.4999991,0.2"])
    assert read_serial_csv(good, rob, need_targets=False).n == 3
    bad = _write(tmp_path / "b.csv", ["j1,j2,j3", "0.1,0.5,0.2", "", "0.3,0.500002,0.1", "0.3,2.0,0.1"])
    with pytest.raises(InputError) as err:
        read_serial_csv(bad, rob, need_targets=False)
    assert str(err.value) == (f"{bad}: row 3, column j2: 0.500002 rad but joint j2 is locked at 0.5 rad in the URDF "
                              "(lower = upper) (2 such row(s); the file is read in SI (m, rad): give --units mm-deg "
                              "for mm and degrees)")
    # lower = upper = 0 is urdfdom's value when no limits are written: unlimited, as before
    path.write_text(chain_urdf(["j1", "j2", "j3"], limits=[(-2, 2), (0, 0), (-2, 2)]))
    assert read_serial_csv(bad, load_serial(str(path)), need_targets=False).n == 3


def test_a_range_joint_keeps_its_five_percent_margin(tiny, tmp_path):
    ok = _write(tmp_path / "ok.csv", ["j1,j2,j3", "2.19,-2.19,0"])          # 5 % of [-2, 2] is 0.2
    assert read_serial_csv(ok, tiny, need_targets=False).n == 1
    bad = _write(tmp_path / "bad.csv", ["j1,j2,j3", "0,0,0", "0,2.21,0"])
    with pytest.raises(InputError, match=r"row 2, column j2: 2\.21 rad is outside the limits \[-2, 2\] rad of joint "
                                         r"j2 in the URDF \(1 such row\(s\); "):
        read_serial_csv(bad, tiny, need_targets=False)


# ----------------------------------------------------------------------------- fast path = careful path
def _both(monkeypatch, read):
    """(fast result or error text, careful result or error text, blocks the fast path took)."""
    from csv_paths import fast_and_careful

    return fast_and_careful(monkeypatch, lambda: read(None), fast_lines=7)


def _serial_lines(n: int, seed: int = 0, empty: float = 0.2) -> list[str]:
    rng = np.random.default_rng(seed)
    lines = ["j1,j2,j3,x1,y1,z1,qx1,qy1,qz1,qw1,x2,y2,z2,fx,fy,fz,mx,my,mz,"]
    for _ in range(n):
        q = rng.uniform(-1.5, 1.5, 3)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        t1 = [*rng.uniform(-1, 1, 3), *quat] if rng.uniform() > empty else [""] * 7
        t2 = list(rng.uniform(-1, 1, 3)) if rng.uniform() > empty else [""] * 3
        w = list(rng.uniform(-50, 50, 6)) if rng.uniform() > 0.5 else [""] * 6
        lines.append(",".join(x if isinstance(x, str) else repr(float(x)) for x in [*q, *t1, *t2, *w]) + ",")
    return lines


@pytest.mark.parametrize("defect", [None, "text late", "partial target late", "blank lines"])
def test_fast_and_careful_paths_agree_serial(tiny, tmp_path, monkeypatch, defect):
    lines = _serial_lines(60)
    if defect == "text late":
        lines[50] = lines[50].replace(",", ",zz", 1)
    elif defect == "partial target late":
        cells = lines[44].split(",")
        cells[3], cells[4] = "0.5", ""
        lines[44] = ",".join(cells)
    elif defect == "blank lines":
        lines[30:30] = ["", ",,,,", "  "]
    path = _write(tmp_path / "s.csv", lines)
    fast, careful, blocks = _both(monkeypatch, lambda _: read_serial_csv(path, tiny))
    if defect in ("text late", "partial target late"):
        assert isinstance(fast, str) and fast == careful and "row " in fast
        return
    assert blocks >= 3
    for name in ("q", "p", "R", "wrench", "rows"):
        a, b = getattr(fast, name), getattr(careful, name)
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name
    assert fast.sha256 == careful.sha256
    assert np.isnan(fast.p).any() and (fast.wrench == 0).all(axis=1).any()


def test_fast_and_careful_paths_agree_iwr_with_targets_and_wrench(tmp_path, monkeypatch):
    rng = np.random.default_rng(2)
    lines = [",".join(READINGS + ["x1", "y1", "z1", "fx", "fy", "fz", "mx", "my", "mz"])]
    for k in range(50):
        t = [repr(float(v)) for v in rng.uniform(-1, 1, 3)] if k % 3 else [""] * 3
        w = [repr(float(v)) for v in rng.uniform(-9, 9, 6)] if k % 2 else [""] * 6
        lines.append(",".join(_row(k) + t + w))
    path = _write(tmp_path / "i.csv", lines)
    fast, careful, blocks = _both(monkeypatch, lambda _: read_measurements(path))
    assert blocks >= 3
    for a, b in [(fast.q, careful.q), (fast.legs, careful.legs), (fast.wrench, careful.wrench),
                 (fast.extra["x1"], careful.extra["x1"]), (fast.rows, careful.rows)]:
        assert a.tobytes() == b.tobytes()
    assert np.isnan(fast.extra["z1"][0]) and fast.wrench[0].tolist() == [0.0] * 6


def test_100k_serial_rows_read_with_the_fast_path(tiny, tmp_path, monkeypatch):
    """Every block of a 100k-row file (two targets, one frame) goes through np.loadtxt; the values are
    those written.  The time is printed, not asserted."""
    rng = np.random.default_rng(5)
    n = 100_000
    q = rng.uniform(-1.5, 1.5, (n, 3))
    p = rng.uniform(-1, 1, (n, 2, 3))
    R = np.full((n, 2, 3, 3), np.nan)
    R[:, 0] = np.eye(3)
    path = write_serial_csv(tmp_path / "big.csv", tiny, q, p, R, kinds=["frame", "point"])
    real, used = csv_read._fast_block, []

    def spy(*a):
        block = real(*a)
        used.append(block is not None)
        return block
    monkeypatch.setattr(csv_read, "_fast_block", spy)
    t0 = time.perf_counter()
    data = read_serial_csv(path, tiny)
    print(f"\n100k serial rows read in {time.perf_counter() - t0:.2f} s ({len(used)} fast blocks)")
    assert used and all(used)
    np.testing.assert_array_equal(data.q, q)
    np.testing.assert_array_equal(data.p, p)
    np.testing.assert_array_equal(data.R[:, 0], np.broadcast_to(np.eye(3), (n, 3, 3)))
    assert data.rows[-1] == n
