"""Robustness of the command line and of the numerics under user mistakes and random inputs.

Every user mistake gives exit status 2 and one line ``iwr-calib: error: ...`` naming the file
(and, for data files, the row and the column), never a traceback.  Unclosable poses are
reported per row while the rest proceed; outliers are rejected and listed in CAL.json; outputs
are atomic, never overwrite an input, and overwrite an existing file only with ``--force``.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import errno
import hashlib
import io
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from iwr_calib.cli import app as cli
from iwr_calib.measure import csvio as iio
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.measure import wires as W
from iwr_calib.model.config import CONFIG_DIR
from iwr_calib.errors import ClosureError, ConfigError, DataError, InputError
from iwr_calib.calibrate.identify import calibrate
from iwr_calib.measure.csvio import Measurements, read_measurements, write_measurements
from iwr_calib.calibrate.objectives import Dataset
from iwr_calib.model.robot import load_robot
from iwr_calib.iwr.simulation import simulate
from iwr_calib.calibrate.validate import before_after

EXE = Path(sys.executable).with_name("iwr-calib")
HEADER = ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6", "x", "y", "z", "qx", "qy", "qz", "qw"]
UNCLOSABLE_LEGS = [0.36, 0.59, 0.36, 0.59, 0.36, 0.59]  # inside the stroke, but no platform pose has them
FUZZ = settings(max_examples=25, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


# BLAS threads: tests/conftest.py sets single-threaded BLAS before numpy is imported.


# ----------------------------------------------------------------------------- helpers
def run(capsys, *argv):
    """``cli.main(argv)`` -> (exit status, stdout, stderr)."""
    capsys.readouterr()
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def call(*argv):
    """``cli.main`` without pytest fixtures (for hypothesis tests)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main([str(a) for a in argv])
        except SystemExit as exc:
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


def one_error_line(rc, err) -> str:
    """Assert the user-error contract; return the message."""
    assert rc == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("iwr-calib: error: "), err
    return lines[0]


def sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_dataset(path, d: Dataset, extra=None) -> Path:
    meas = Measurements(q=d.q, legs=d.legs, position=d.T_M_T[:, :3, 3],
                        quat=se3.matrix_to_quat(d.T_M_T[:, :3, :3]), extra=extra or {})
    return write_measurements(path, meas, force=True)


def rows_of(path) -> list[list[str]]:
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def write_rows(path, rows) -> Path:
    with open(path, "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    return Path(path)


@pytest.fixture(scope="module")
def robot():
    return load_robot("iwr")


@pytest.fixture(scope="module")
def base(robot, tmp_path_factory):
    """A small clean simulated experiment written as CSV files, and a calibration of it."""
    d = tmp_path_factory.mktemp("base")
    ex = simulate(robot, n_identification=14, n_validation=6, seed=7)
    ident = write_dataset(d / "ident.csv", ex.identification)
    valid = write_dataset(d / "valid.csv", ex.validation)
    rc, _, err = call("calibrate", ident, "--out", d / "cal.json", "--quiet")
    assert rc == 0, err
    return {"dir": d, "ident": ident, "valid": valid, "cal": d / "cal.json", "ex": ex}


# ----------------------------------------------------------------------------- input files
def _set(row, col, value):
    def edit(rows):
        rows[row][HEADER.index(col)] = value
        return rows
    return edit


def _rename(old, new):
    def edit(rows):
        rows[0][rows[0].index(old)] = new
        return rows
    return edit


def _drop(col):
    def edit(rows):
        j = rows[0].index(col)
        return [r[:j] + r[j + 1:] for r in rows]
    return edit


def _scale_quat(row, factor):
    def edit(rows):
        for c in ("qx", "qy", "qz", "qw"):
            j = HEADER.index(c)
            rows[row][j] = repr(float(rows[row][j]) * factor)
        return rows
    return edit


def _to_mm_deg(rows):
    out = [rows[0]]
    for r in rows[1:]:
        new = list(r)
        for j, name in enumerate(HEADER):
            if name in ("q3", "q4"):
                new[j] = repr(math.degrees(float(r[j])))
            elif not name.startswith("q") or name in ("q1", "q2"):
                new[j] = repr(float(r[j]) * 1000.0)
        out.append(new)
    return out


INPUT_CASES = {
    # name: (edit of the parsed rows, extra CLI options, substrings of the message)
    "missing column": (_drop("l3"), [], ["header", "l3", "missing"]),
    "misspelt column (case)": (_rename("l3", "L3"), [], ["'L3'", "did you mean 'l3'"]),
    "misspelt column (punctuation)": (_rename("qw", "q_w"), [], ["'q_w'", "did you mean 'qw'"]),
    "incomplete position": (_drop("z"), [], ["z", "missing", "x,y,z"]),
    "non-numeric cell": (_set(3, "l2", "abc"), [], ["row 3, column l2", "'abc' is not a number"]),
    "decimal comma": (_set(2, "x", "0,5"), [], ["row 2, column x", "decimal separator"]),
    "empty cell": (_set(4, "q1", ""), [], ["row 4, column q1", "empty cell"]),
    "nan": (_set(2, "x", "nan"), [], ["row 2, column x", "not a finite number"]),
    "inf": (_set(5, "q3", "-inf"), [], ["row 5, column q3", "not a finite number"]),
    "duplicate header": (_rename("l4", "l2"), [], ["'l2' appears twice", "columns 6 and 8"]),
    "ragged row (short)": (lambda r: r[:5] + [r[5][:-1]] + r[6:], [], ["row 5", "16 cells", "17 columns"]),
    "ragged row (long)": (lambda r: r[:2] + [r[2] + ["1.0"]] + r[3:], [], ["row 2", "18 cells", "17 columns"]),
    "zero quaternion": (lambda r: _scale_quat(3, 0.0)(r), [], ["row 3", "qx,qy,qz,qw", "zero"]),
    "non-unit quaternion": (_scale_quat(4, 1.5), [], ["row 4", "qx,qy,qz,qw", "norm 1.5", "not 1"]),
    "millimetres read as metres": (_to_mm_deg, [], ["row 1, column l1", "millimetres", "--units mm-deg"]),
    "metres read as millimetres": (lambda r: r, ["--units", "mm-deg"], ["l1,l2,l3,l4,l5,l6", "metres",
                                                                       "--units si"]),
    "degrees read as radians": (_set(2, "q4", "45.0"), [], ["row 2, column q4", "degrees"]),
    "joint outside its range": (_set(2, "q2", "0.5"), [], ["row 2, column q2", "outside the joint range",
                                                          "[-0.3, 0]"]),
    "leg outside the stroke": (_set(3, "l5", "0.7"), [], ["row 3, column l5", "outside the leg stroke",
                                                         "[0.35, 0.6]"]),
    "header only": (lambda r: r[:1], [], ["header line but no data rows"]),
    "numbers instead of a header": (lambda r: r[1:], [], ["line 1", "numbers, not column names"]),
    "no measured pose": (lambda r: [x[:10] for x in r], [], ["no measured tool pose"]),
}


@pytest.mark.parametrize("case", sorted(INPUT_CASES))
def test_bad_input_file_gives_one_line_naming_file_row_column(case, base, tmp_path, capsys):
    edit, options, expected = INPUT_CASES[case]
    bad = write_rows(tmp_path / "bad.csv", edit(rows_of(base["valid"])))
    rc, out, err = run(capsys, "validate", bad, *options)
    msg = one_error_line(rc, err)
    assert str(bad) in msg
    for text in expected:
        assert text in msg, (case, msg)
    assert out == ""


@pytest.mark.parametrize("command", ["calibrate", "predict", "identifiability", "validate"])
@pytest.mark.parametrize("case", ["non-numeric cell", "leg outside the stroke", "non-unit quaternion",
                                  "misspelt column (case)"])
def test_every_reading_command_reports_bad_input(command, case, base, tmp_path, capsys):
    edit, options, expected = INPUT_CASES[case]
    bad = write_rows(tmp_path / "bad.csv", edit(rows_of(base["ident"])))
    extra = {"calibrate": ["--out", tmp_path / "cal.json"], "predict": ["--out", tmp_path / "p.csv"]}
    rc, _, err = run(capsys, command, bad, *extra.get(command, []), *options)
    msg = one_error_line(rc, err)
    assert str(bad) in msg and all(t in msg for t in expected), msg
    assert not (tmp_path / "cal.json").exists() and not (tmp_path / "p.csv").exists()


@pytest.mark.parametrize("content, expected", [
    (b"", "the file is empty"),
    (b"\n\n  \n", "the file is empty"),
    (b"q1,q2\xff\xfe\x00,l1\n", "not UTF-8"),
])
def test_empty_and_binary_files(content, expected, tmp_path, capsys):
    f = tmp_path / "data.csv"
    f.write_bytes(content)
    msg = one_error_line(*run(capsys, "validate", f)[::2])
    assert str(f) in msg and expected in msg


def test_missing_file_and_directory(tmp_path, capsys):
    msg = one_error_line(*run(capsys, "validate", tmp_path / "nope.csv")[::2])
    assert "nope.csv: no such file" in msg
    msg = one_error_line(*run(capsys, "predict", tmp_path, "--out", tmp_path / "p.csv")[::2])
    assert "is a directory" in msg


@FUZZ
@given(row=st.integers(1, 6), col=st.sampled_from(HEADER),
       token=st.sampled_from(["", "abc", "nan", "-inf", "1,5", "0x10", "1e999", "--1", "1.2.3", "NaN", "∞"]))
def test_any_corrupted_cell_is_named(base, row, col, token):
    rows = rows_of(base["valid"])
    rows[row][HEADER.index(col)] = token
    with tempfile.TemporaryDirectory() as tmp:
        bad = write_rows(Path(tmp) / "bad.csv", rows)
        rc, _, err = call("validate", bad)
    msg = one_error_line(rc, err)
    assert f"row {row}, column {col}:" in msg, msg


_OUT_OF_RANGE = {"q1": (0.81, 49.0), "q2": (0.01, 49.0), "q3": (3.2, 6.2), "q4": (1.6, 6.2),
                 "l1": (0.61, 4.9), "l6": (0.0, 0.34)}


@FUZZ
@given(row=st.integers(1, 6), col=st.sampled_from(sorted(_OUT_OF_RANGE)), u=st.floats(0, 1))
def test_any_reading_outside_its_range_is_named(base, row, col, u):
    lo, hi = _OUT_OF_RANGE[col]
    rows = rows_of(base["valid"])
    rows[row][HEADER.index(col)] = repr(lo + u * (hi - lo))
    with tempfile.TemporaryDirectory() as tmp:
        bad = write_rows(Path(tmp) / "bad.csv", rows)
        rc, _, err = call("predict", bad, "--out", Path(tmp) / "p.csv")
        assert not (Path(tmp) / "p.csv").exists()
    msg = one_error_line(rc, err)
    assert f"row {row}, column {col}:" in msg and "outside the" in msg, msg


def test_wire_lengths_that_give_no_pose_name_the_row(tmp_path, capsys):
    src = Path(__file__).resolve().parent.parent / "data" / "solidworks_ch5.csv"
    rows = rows_of(src)
    r1 = rows[0].index("r1")
    rows[4][r1] = "-0.1"
    bad = write_rows(tmp_path / "wires.csv", rows)
    msg = one_error_line(*run(capsys, "validate", bad)[::2])
    assert "row 4, columns r1..r6" in msg and "no tool pose" in msg, msg
    rows[4][r1] = "5.0"  # the spheres of P_e1 do not meet
    bad = write_rows(tmp_path / "wires.csv", rows)
    msg = one_error_line(*run(capsys, "validate", bad)[::2])
    assert "row 4, columns r1..r6" in msg and "inconsistent wire lengths" in msg, msg


def test_usage_errors_are_one_line(capsys, base):
    msg = one_error_line(*run(capsys, "calibrate", base["ident"])[::2])
    assert "--out" in msg and "iwr-calib calibrate --help" in msg
    msg = one_error_line(*run(capsys, "frobnicate")[::2])
    assert "invalid choice" in msg
    for argv, text in ((["simulate", "--out", "x", "--poses", "0"], "--poses"),
                       (["simulate", "--out", "x", "--seed", "-1"], "--seed"),
                       (["calibrate", "d.csv", "--out", "c.json", "--generations", "zero"], "--generations"),
                       (["calibrate", base["ident"], "--out", "c.json", "--noise", "0"], "--noise"),
                       (["calibrate", base["ident"], "--out", "c.json", "--noise", "3"], "--noise"),
                       (["show", "--readings", "1,2,3"], "--readings")):
        msg = one_error_line(*run(capsys, *argv)[::2])
        assert text in msg, msg


def test_debug_shows_the_traceback(base, tmp_path, capsys):
    # issue 16: --debug adds the traceback but keeps the exit status of a user mistake (2)
    for argv in (["validate", str(tmp_path / "nope.csv"), "--debug"], ["--debug", "validate", str(tmp_path / "nope.csv")]):
        rc, _, err = run(capsys, *argv)
        assert rc == 2 and "Traceback" in err and "InputError" in err and "nope.csv" in err


def test_internal_errors_are_one_line_too(monkeypatch, capsys, base):
    def boom(*a, **k):
        raise RuntimeError("something broke\nsecond line")

    import iwr_calib.measure.load as load_module

    monkeypatch.setattr(load_module, "read_measurements", boom)
    rc, _, err = run(capsys, "validate", base["valid"])
    assert rc == 1 and len(err.strip().splitlines()) == 1 and "internal error: RuntimeError: something broke" in err
    assert "Traceback" not in err


def test_real_subprocess_errors_have_no_traceback(base, tmp_path):
    bad = write_rows(tmp_path / "bad.csv", INPUT_CASES["nan"][0](rows_of(base["valid"])))
    proc = subprocess.run([str(EXE), "validate", str(bad)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == f"iwr-calib: error: {bad}: row 2, column x: 'nan' is not a finite number"
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("format: iwr-calib/robot\nversion: 1\nrobot: [\n")
    proc = subprocess.run([str(EXE), "predict", str(base["valid"]), "--robot", str(cfg), "--out",
                           str(tmp_path / "p.csv")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "bad.yaml: cannot read robot config" in proc.stderr
    assert not (tmp_path / "p.csv").exists()


# ----------------------------------------------------------------------------- too few poses
def test_three_poses_say_how_many_are_needed(base, tmp_path, capsys):
    three = write_rows(tmp_path / "three.csv", rows_of(base["ident"])[:4])
    msg = one_error_line(*run(capsys, "calibrate", three, "--out", tmp_path / "c.json")[::2])
    assert "3 pose(s) are too few" in msg and "need at least 10 poses" in msg and "full 6-DOF pose" in msg, msg
    assert not (tmp_path / "c.json").exists()


def test_position_only_data_need_more_poses(base, tmp_path, capsys):
    pos = write_rows(tmp_path / "pos.csv", [r[:13] for r in rows_of(base["ident"])[:6]])
    msg = one_error_line(*run(capsys, "calibrate", pos, "--out", tmp_path / "c.json")[::2])
    assert "5 pose(s) are too few" in msg and "position (x,y,z)" in msg and "need at least 18 poses" in msg, msg


@pytest.fixture(scope="module")
def idle_q1_q3(robot, tmp_path_factory):
    """Data where q1 and q3 never move (as in the thesis' Solidworks set)."""
    ranges = dict(robot.ranges, q1=(0.1, 0.1), q3=(1.0, 1.0))
    ex = simulate(dataclasses.replace(robot, ranges=ranges), n_identification=20, n_validation=6, seed=5)
    d = tmp_path_factory.mktemp("idle")
    return write_dataset(d / "idle.csv", ex.identification)


def test_idle_joints_calibrate_and_list_the_lost_directions(idle_q1_q3, tmp_path, capsys):
    cal = tmp_path / "cal.json"
    rc, out, err = run(capsys, "calibrate", idle_q1_q3, "--out", cal, "--quiet")
    assert rc == 0, err
    assert "joints never moved in these data: q1, q3" in out
    d = json.loads(cal.read_text())
    lost = d["unidentifiable"]
    assert len(lost) == len(d["parameters"]) - len(d["identifiable"]) == 82 - 48
    assert any(s.startswith("q1.") for s in lost) and any(s.startswith("q3.") for s in lost)
    assert f"{len(lost)} unidentifiable direction(s)" in out
    held = {p["name"]: p for p in d["parameters"] if not p["identifiable"]}
    assert all(p["value"] == 0.0 for p in held.values())  # held at nominal
    rc, out, err = run(capsys, "identifiability", idle_q1_q3, "--json")
    assert rc == 0, err
    ident = json.loads(out)
    assert ident["joints_never_moved"] == ["q1", "q3"] and ident["rank"] == 48


def test_idle_joints_with_too_few_poses(idle_q1_q3, tmp_path, capsys):
    few = write_rows(tmp_path / "few.csv", rows_of(idle_q1_q3)[:6])
    msg = one_error_line(*run(capsys, "calibrate", few, "--out", tmp_path / "c.json")[::2])
    assert "48 identifiable parameters" in msg and "need at least 9 poses" in msg, msg


def test_data_that_move_no_carriage_joint(robot, tmp_path, capsys):
    ranges = dict(robot.ranges, q1=(0.1, 0.1), q2=(-0.2, -0.2), q3=(1.0, 1.0), q4=(0.5, 0.5))
    ex = simulate(dataclasses.replace(robot, ranges=ranges), n_identification=12, n_validation=2, seed=2)
    f = write_dataset(tmp_path / "still.csv", ex.identification)
    rc, out, err = run(capsys, "calibrate", f, "--out", tmp_path / "c.json", "--quiet")
    assert rc == 0, err
    assert "joints never moved in these data: q1, q2, q3, q4" in out
    few = write_rows(tmp_path / "few.csv", rows_of(f)[:5])
    msg = one_error_line(*run(capsys, "calibrate", few, "--out", tmp_path / "c2.json")[::2])
    assert "42 identifiable parameters" in msg and "need at least 8 poses" in msg, msg


# ----------------------------------------------------------------------------- unclosable poses
@pytest.fixture
def unclosable(base, tmp_path):
    rows = rows_of(base["valid"])
    for k, c in enumerate(("l1", "l2", "l3", "l4", "l5", "l6")):
        rows[3][HEADER.index(c)] = repr(UNCLOSABLE_LEGS[k])
    return write_rows(tmp_path / "unclosable.csv", rows)


def test_predict_reports_unclosable_rows_and_writes_the_rest(unclosable, base, tmp_path, capsys):
    out = tmp_path / "pred.csv"
    rc, stdout, err = run(capsys, "predict", unclosable, "--calibration", base["cal"], "--out", out)
    assert rc == 3, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("iwr-calib: warning:") and f"{unclosable}: row 3:" in lines[0]
    assert "predicted 5 of 6" in stdout
    rows = rows_of(out)
    target1 = ["x1", "y1", "z1", "qx1", "qy1", "qz1", "qw1"]        # the tool pose is also target 1
    assert rows[0] == HEADER + target1 and len(rows) == 7
    for i, r in enumerate(rows[1:], start=1):
        pose = r[10:]
        assert pose[7:] == pose[:7]
        if i == 3:
            assert pose == [""] * 14
        else:
            assert all(math.isfinite(float(v)) for v in pose)
    with pytest.raises(InputError, match="row 3, column x: empty cell"):  # never used silently
        read_measurements(out)


def test_validate_reports_unclosable_rows_and_uses_the_rest(unclosable, base, capsys):
    rc, out, err = run(capsys, "validate", unclosable, "--calibration", base["cal"], "--json")
    assert rc == 0, err
    ba = json.loads(out)
    assert ba["unclosed_rows"] == {"before": [3], "after": [3]}
    for stage in ("before", "after"):
        assert ba[stage]["n_closed"] == 5 and ba[stage]["n_poses"] == 6
        assert all(math.isfinite(ba[stage][k]) for k in ("pos_rms_m", "rot_rms_rad", "legs_rms_m"))
    assert err.count("warning") == 2 and "row 3" in err


def test_forward_objective_leaves_out_unclosable_poses(robot, tmp_path, capsys):
    ex = simulate(robot, n_identification=15, n_validation=2, seed=4)
    f = write_dataset(tmp_path / "ident.csv", ex.identification)
    rows = rows_of(f)
    for k in range(6):
        rows[5][4 + k] = repr(UNCLOSABLE_LEGS[k])
    write_rows(f, rows)
    cal = tmp_path / "cal.json"
    rc, out, err = run(capsys, "calibrate", f, "--out", cal, "--objective", "forward", "--quiet")
    assert rc == 0, err
    assert "row 5: loops could not be closed" in err and "14/15 poses used" in out
    d = json.loads(cal.read_text())
    assert d["fit"]["unclosed_rows"] == [5] and d["fit"]["n_used"] == 14 and d["outliers"] == []
    rc, out, err = run(capsys, "identifiability", f, "--objective", "forward", "--json")
    assert rc == 0 and json.loads(out)["unclosed_rows"] == [5] and "row 5" in err


# ----------------------------------------------------------------------------- outliers
GROSS = {3: 4e-3, 9: 6e-3}            # a slipped reflector: mm on the measured position
SMALL = {14: 0.08e-3, 19: 0.12e-3, 25: 0.2e-3}


def _corrupt(d: Dataset, errors: dict, seed: int) -> Dataset:
    rng = np.random.default_rng(seed)
    T = d.T_M_T.copy()
    for row, mag in errors.items():
        v = rng.normal(size=3)
        T[row - 1, :3, 3] += mag * v / np.linalg.norm(v)
    return Dataset(q=d.q, legs=d.legs, T_M_T=T)


@pytest.fixture(scope="module")
def outlier_runs(robot, tmp_path_factory):
    d = tmp_path_factory.mktemp("outliers")
    ex = simulate(robot, n_identification=30, n_validation=15, seed=21)
    clean = write_dataset(d / "clean.csv", ex.identification)
    dirty = write_dataset(d / "dirty.csv", _corrupt(ex.identification, {**GROSS, **SMALL}, 1))
    small = write_dataset(d / "small.csv", _corrupt(ex.identification, SMALL, 1))
    valid = write_dataset(d / "valid.csv", ex.validation)
    rest = write_rows(d / "rest.csv", [r for i, r in enumerate(rows_of(dirty))
                                       if i not in set(GROSS) | set(SMALL)])
    out = {"dirty_path": dirty, "dir": d, "valid": valid}
    for name, data, opts in (("clean", clean, []), ("dirty", dirty, []), ("kept", small, ["--keep-outliers"]),
                             ("rest", rest, [])):
        rc, stdout, err = call("calibrate", data, "--out", d / f"{name}.json", "--quiet", *opts)
        assert rc == 0, err
        rc, js, err = call("validate", valid, "--calibration", d / f"{name}.json", "--json")
        assert rc == 0, err
        out[name] = {"cal": json.loads((d / f"{name}.json").read_text()), "stdout": stdout,
                     "held_out": json.loads(js)["after"]}
    return out


def test_outliers_are_flagged_with_their_residuals(outlier_runs):
    cal = outlier_runs["dirty"]["cal"]
    flagged = {o["row"]: o for o in cal["outliers"]}
    assert set(flagged) == set(GROSS) | set(SMALL)  # every corrupted row, and no clean one
    for row, o in flagged.items():
        assert o["rejected"] is True and o["score"] > 6
        assert len(o["residuals"]) == 6 and o["units"] == "m (legs)"
        worst = max(abs(x) for x in o["residuals"])
        if row in GROSS:
            assert worst > 1e-3
        else:
            assert 1.5e-5 < worst < 0.3e-3
    assert cal["fit"]["n_used"] == 30 - len(flagged)
    for row in flagged:
        assert f"outlier: data row {row} " in outlier_runs["dirty"]["stdout"]
    assert outlier_runs["clean"]["cal"]["outliers"] == []


def test_fit_without_outliers_is_the_result(outlier_runs):
    """CAL.json is the fit of the other rows: the same predictions as calibrating them alone."""
    from iwr_calib.calibrate.calfile import load_calibration

    assert outlier_runs["rest"]["cal"]["outliers"] == []
    d = outlier_runs["dir"]
    meas = read_measurements(outlier_runs["valid"])
    a = K.tool_poses(load_calibration(d / "dirty.json").geometry, meas.q, meas.legs).T_M_T
    b = K.tool_poses(load_calibration(d / "rest.json").geometry, meas.q, meas.legs).T_M_T
    assert np.max(np.abs(a[:, :3, 3] - b[:, :3, 3])) < 1e-8


def test_fit_without_outliers_is_as_good_as_the_clean_fit(outlier_runs):
    clean = outlier_runs["clean"]["held_out"]
    dirty = outlier_runs["dirty"]["held_out"]
    kept = outlier_runs["kept"]["held_out"]
    # 25 of the 30 poses are left: close to the clean fit of all 30
    assert dirty["pos_rms_m"] < 1.5 * clean["pos_rms_m"] and dirty["pos_rms_m"] < 2e-5
    assert dirty["rot_rms_rad"] < 2.0 * clean["rot_rms_rad"] and dirty["rot_rms_rad"] < 3e-5
    assert kept["pos_rms_m"] > 1.5 * dirty["pos_rms_m"]  # what the rejection is worth, even for small errors


def test_keep_outliers_flags_without_rejecting(outlier_runs, capsys):
    cal = outlier_runs["kept"]["cal"]
    assert {o["row"] for o in cal["outliers"]} == set(SMALL)
    assert all(o["rejected"] is False and o["score"] > 6 for o in cal["outliers"])
    assert cal["fit"]["n_used"] == 30
    assert "flagged, kept (--keep-outliers)" in outlier_runs["kept"]["stdout"]
    # keeping mm errors in the fit pulls the geometry far away: refused, with the reason
    out = outlier_runs["dir"] / "kept_gross.json"
    msg = one_error_line(*run(capsys, "calibrate", outlier_runs["dirty_path"], "--out", out, "--keep-outliers",
                              "--quiet")[::2])
    assert "the fit diverged" in msg and "rows 3, 9, 14, 19, 25 look like outliers" in msg, msg
    assert not out.exists()


@pytest.mark.parametrize("seed", [31, 32])
def test_no_clean_pose_is_flagged(robot, seed):
    ex = simulate(robot, n_identification=24, n_validation=10, seed=seed)
    dirty = _corrupt(ex.identification, {2: 5e-3, 11: 0.1e-3, 20: 0.2e-3}, seed)
    cal = calibrate(robot, dirty)
    assert {o["row"] for o in cal.outliers} == {2, 11, 20}
    ref = calibrate(robot, ex.identification)
    assert ref.outliers == []
    a = before_after(robot.geometry, cal.geometry, ex.validation)["after"]["pos_rms_m"]
    b = before_after(robot.geometry, ref.geometry, ex.validation)["after"]["pos_rms_m"]
    assert a < 1.5 * b


# ----------------------------------------------------------------------------- outputs
def _writers(base, d):
    """command name -> (argv writing `target`, target path)"""
    cfg = CONFIG_DIR / "iwr.yaml"
    return {
        "simulate": (["simulate", "--out", d, "--poses", 4, "--validation-poses", 2], d / "identification.csv"),
        "calibrate": (["calibrate", base["ident"], "--out", d / "cal.json", "--quiet"], d / "cal.json"),
        "predict": (["predict", base["valid"], "--out", d / "p.csv"], d / "p.csv"),
        "export": (["export", base["cal"], "--out", d], d / "iwr_calibrated.yaml"),
        "show": (["show", "--robot", cfg, "--out", d / "r.html"], d / "r.html"),
    }


@pytest.mark.parametrize("command", ["simulate", "calibrate", "predict", "export", "show"])
def test_existing_output_needs_force(command, base, tmp_path, capsys):
    argv, target = _writers(base, tmp_path)[command]
    target.write_text("old\n")
    msg = one_error_line(*run(capsys, *argv)[::2])
    assert "already exists; use --force" in msg
    assert target.read_text() == "old\n"
    rc, _, err = run(capsys, *argv, "--force")
    assert rc == 0, err
    assert target.read_text() != "old\n"
    assert not list(tmp_path.rglob(".*.tmp"))


@pytest.mark.parametrize("command", ["simulate", "calibrate", "predict", "export", "show"])
def test_writes_are_atomic(command, base, tmp_path, capsys, monkeypatch):
    argv, target = _writers(base, tmp_path)[command]
    target.write_text("old\n")

    def no_space(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(iio.os, "replace", no_space)
    msg = one_error_line(*run(capsys, *argv, "--force")[::2])
    assert "No space left on device" in msg
    assert target.read_text() == "old\n"  # the old file is intact ...
    assert not list(tmp_path.rglob(".*.tmp"))  # ... and no temporary file is left behind


def test_inputs_are_never_overwritten(base, tmp_path, capsys):
    data = tmp_path / "data.csv"
    data.write_bytes(base["ident"].read_bytes())
    cal = tmp_path / "cal.json"
    cal.write_bytes(base["cal"].read_bytes())
    cfg = tmp_path / "robot.yaml"
    cfg.write_bytes((CONFIG_DIR / "iwr.yaml").read_bytes())
    as_yaml = tmp_path / "x.yaml"  # a calibration named like the export's output
    as_yaml.write_bytes(cal.read_bytes())
    robot_in_out = tmp_path / "sim" / "identification.csv"
    robot_in_out.parent.mkdir()
    robot_in_out.write_bytes(cfg.read_bytes())
    inputs = [data, cal, cfg, as_yaml, robot_in_out]
    before = {p: sha(p) for p in inputs}
    cases = [
        ["calibrate", data, "--out", data],
        ["calibrate", data, "--out", cfg, "--robot", cfg],
        ["predict", data, "--out", data],
        ["predict", data, "--out", cal, "--calibration", cal],
        ["predict", data, "--out", cfg, "--robot", cfg],
        ["export", as_yaml, "--out", tmp_path, "--name", "x"],
        ["simulate", "--robot", robot_in_out, "--out", robot_in_out.parent],
        ["show", "--robot", cfg, "--out", cfg],
    ]
    for argv in cases:
        msg = one_error_line(*run(capsys, *argv, "--force")[::2])
        assert "refusing to overwrite the input file" in msg, (argv, msg)
    # through a symbolic link too
    link = tmp_path / "link.csv"
    link.symlink_to(data)
    msg = one_error_line(*run(capsys, "predict", data, "--out", link, "--force")[::2])
    assert "refusing to overwrite the input file" in msg
    assert {p: sha(p) for p in inputs} == before


def test_export_name_must_be_a_plain_file_name(base, tmp_path, capsys):
    msg = one_error_line(*run(capsys, "export", base["cal"], "--out", tmp_path, "--name", "../evil")[::2])
    assert "--name" in msg
    assert not (tmp_path.parent / "evil.yaml").exists()


# ----------------------------------------------------------------------------- configs and calibrations
def _iwr_config() -> dict:
    return yaml.safe_load((CONFIG_DIR / "iwr.yaml").read_text())


def _cfg_edit(fn):
    def make():
        c = _iwr_config()
        fn(c)
        return yaml.safe_dump(c).encode()
    return make


ROBOT_CASES = {
    "yaml syntax": (lambda: b"format: iwr-calib/robot\nhexapod: [\n", "cannot read robot config"),
    "binary": (lambda: b"\xff\xfe\x00garbage\x80", "not UTF-8"),
    "empty": (lambda: b"", "not a robot config"),
    "a list": (lambda: b"- 1\n- 2\n", "not a robot config"),
    "other format": (_cfg_edit(lambda c: c.update(format="urdf")), "not a robot config"),
    "other version": (_cfg_edit(lambda c: c.update(version=2)), "version 2 is not supported"),
    "other robot": (_cfg_edit(lambda c: c.update(robot="abb")), "config is for robot 'abb'"),
    "no hexapod": (_cfg_edit(lambda c: c.pop("hexapod")), "missing 'hexapod'"),
    "five legs": (_cfg_edit(lambda c: c["hexapod"]["A"].pop()), "hexapod.A must list 6 points"),
    "text number": (_cfg_edit(lambda c: c["hexapod"]["B"][2].__setitem__(1, "0.1")), "hexapod.B[2]"),
    "millimetres": (_cfg_edit(lambda c: c["hexapod"].__setitem__("A", [[x * 1000 for x in a]
                                                                       for a in c["hexapod"]["A"]])),
                    "looks like millimetres"),
    "bad axis": (_cfg_edit(lambda c: c["carriage"]["joints"][2].__setitem__("axis", "w")), "axis must be x, y or z"),
}


@pytest.mark.parametrize("case", sorted(ROBOT_CASES))
def test_bad_robot_config(case, base, tmp_path, capsys):
    make, expected = ROBOT_CASES[case]
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(make())
    msg = one_error_line(*run(capsys, "validate", base["valid"], "--robot", bad)[::2])
    assert "bad.yaml" in msg and expected in msg, msg
    with pytest.raises(ConfigError):
        load_robot(bad)


def test_unknown_robot_config(base, capsys):
    msg = one_error_line(*run(capsys, "validate", base["valid"], "--robot", "nosuch.yaml")[::2])
    assert "'nosuch.yaml' not found" in msg


def _cal_edit(fn):
    def make(cal_path):
        d = json.loads(Path(cal_path).read_text())
        fn(d)
        return json.dumps(d).encode()
    return make


CAL_CASES = {
    "not json": (lambda p: b"{not json", "not a readable calibration file"),
    "binary": (lambda p: b"\x89PNG\r\n\x1a\n\x00\xff", "not a readable calibration file"),
    "empty": (lambda p: b"", "not a readable calibration file"),
    "a list": (lambda p: b"[1, 2]", "not an iwr-calib calibration file"),
    "other format": (_cal_edit(lambda d: d.update(format="something/else")), "not an iwr-calib calibration file"),
    "other version": (_cal_edit(lambda d: d.update(version=7)), "version 7 is not supported"),
    "other robot": (_cal_edit(lambda d: d.update(robot="ur5")), "calibration is for robot 'ur5'"),
    "no geometry": (_cal_edit(lambda d: d.pop("geometry")), "lacks 'geometry'"),
    "no base": (_cal_edit(lambda d: d.pop("base")), "lacks 'base'"),
    "nan in geometry": (_cal_edit(lambda d: d["geometry"]["hexapod"]["A"][0].__setitem__(0, float("nan"))),
                        "not a finite number"),
    "broken geometry": (_cal_edit(lambda d: d["geometry"].update(carriage=None)), "carriage"),
    "robot config of another version": (_cal_edit(lambda d: d["robot_config"].update(version=3)),
                                        "robot_config: robot config version 3"),
}


@pytest.mark.parametrize("command", ["validate", "predict", "export"])
@pytest.mark.parametrize("case", sorted(CAL_CASES))
def test_bad_calibration_file(case, command, base, tmp_path, capsys):
    make, expected = CAL_CASES[case]
    bad = tmp_path / "bad.json"
    bad.write_bytes(make(base["cal"]))
    argv = {"validate": ["validate", base["valid"], "--calibration", bad],
            "predict": ["predict", base["valid"], "--calibration", bad, "--out", tmp_path / "p.csv"],
            "export": ["export", bad, "--out", tmp_path / "exp"]}[command]
    msg = one_error_line(*run(capsys, *argv)[::2])
    assert "bad.json" in msg and expected in msg, msg
    assert not (tmp_path / "p.csv").exists() and not (tmp_path / "exp").exists()


def test_calibration_for_another_robot_config(base, tmp_path, capsys):
    rc, _, err = run(capsys, "validate", base["valid"], "--calibration", base["cal"], "--robot", "thesis_dh")
    msg = one_error_line(rc, err)
    assert "made for robot config 'iwr', not 'thesis_dh'" in msg
    # without --robot the calibration's own config is used, whatever its name
    other = tmp_path / "other.json"
    other.write_bytes(_cal_edit(lambda d: d["robot_config"].update(name="my_iwr"))(base["cal"]))
    rc, out, err = run(capsys, "validate", base["valid"], "--calibration", other, "--json")
    assert rc == 0, err
    msg = one_error_line(*run(capsys, "validate", base["valid"], "--calibration", other, "--robot", "iwr")[::2])
    assert "'my_iwr'" in msg


def _leaves(x, path=()):
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _leaves(v, path + (i,))
    else:
        yield path


def _put(x, path, value):
    for k in path[:-1]:
        x = x[k]
    x[path[-1]] = value


_ODD = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.text(max_size=5),
                 st.floats(allow_nan=True, allow_infinity=True), st.lists(st.integers(), max_size=3),
                 st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


@FUZZ
@given(data=st.data(), value=_ODD)
def test_mutated_calibration_file_never_crashes(base, data, value):
    d = json.loads(base["cal"].read_text())
    paths = [p for p in _leaves({k: d[k] for k in ("format", "version", "robot", "geometry", "robot_config",
                                                   "base")})]
    path = data.draw(st.sampled_from(paths))
    _put(d, path, value)
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "cal.json"
        f.write_text(json.dumps(d))
        rc, _, err = call("predict", base["valid"], "--calibration", f, "--out", Path(tmp) / "p.csv")
    assert rc in (0, 2, 3), err
    assert "Traceback" not in err and "internal error" not in err
    if rc == 2:
        one_error_line(rc, err)


@FUZZ
@given(data=st.data(), value=_ODD)
def test_mutated_robot_config_never_crashes(data, value):
    cfg = _iwr_config()
    path = data.draw(st.sampled_from(list(_leaves(cfg))))
    _put(cfg, path, value)
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "robot.yaml"
        f.write_text(yaml.safe_dump(cfg))
        try:
            load_robot(f)
        except ConfigError as err:
            assert "robot.yaml" in str(err) and "\n" not in str(err).strip()


# ----------------------------------------------------------------------------- random numerics
_READING = st.one_of(st.floats(-1.0, 4.0), st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e300, math.inf,
                                                            -math.inf, math.nan]))


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(q=st.lists(_READING, min_size=4, max_size=4), legs=st.lists(_READING, min_size=6, max_size=6),
       near=st.booleans())
def test_forward_kinematics_never_leaks_nan(robot, q, legs, near):
    g = robot.geometry
    real = near and all(math.isfinite(v) for v in q)
    if real:  # legs of a real platform pose near home: closing must succeed (the success path)
        xi = np.clip(np.nan_to_num(np.array(legs, dtype=float)), -1.0, 4.0) / 4.0 * [0.02, 0.02, 0.03, 0.05, 0.05, 0.05]
        home = robot.home_readings()
        qq = np.array([[home[k] + np.clip(v, -1, 1) * 0.3 for k, v in enumerate(q)]])
        T = K.carriage_poses(g, qq) @ g.home @ se3.exp6(xi)
        res = K.tool_poses(g, qq, K.leg_lengths(g, qq, T), raise_on_failure=False)
        assert res.converged[0]
        np.testing.assert_allclose(res.T_M_T[0], T[0], atol=1e-9)
    if near:  # readings close to the workspace, where closing mostly succeeds
        home = robot.home_readings()
        q = [home[k] + np.clip(v, -1, 1) * 0.3 if math.isfinite(v) else v for k, v in enumerate(q)]
        legs = [0.35 + (np.clip(v, -1, 4) + 1) * 0.05 if math.isfinite(v) else v for v in legs]
    Q, L = np.array([q]), np.array([legs])
    with np.errstate(all="ignore"):
        res = K.tool_poses(g, Q, L, raise_on_failure=False)
        assert res.converged.shape == (1,)
        if res.converged[0]:
            assert np.all(np.isfinite(res.T_M_T))
            R = res.T_M_T[0, :3, :3]
            assert np.allclose(R.T @ R, np.eye(3), atol=1e-9)
            assert np.max(np.abs(K.leg_lengths(g, Q, res.T_M_T) - L)) < 1e-9
        try:
            strict = K.tool_poses(g, Q, L)
        except ClosureError as err:
            assert not res.converged[0] and "did not converge" in str(err)
        else:
            assert res.converged[0] and np.all(np.isfinite(strict.T_M_T))


_WS = W.load_wire_system()
_WIRE = st.one_of(st.floats(0.0, 2.0), st.sampled_from([0.0, -1.0, 1e-300, 1e6, math.inf, math.nan]))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(r=st.lists(_WIRE, min_size=6, max_size=6), xi=st.lists(st.floats(-0.4, 0.4), min_size=6, max_size=6),
       from_pose=st.booleans())
def test_trilateration_never_leaks_nan(r, xi, from_pose):
    if from_pose:  # consistent wire lengths of a real pose below the wire base
        T0 = np.eye(4)
        T0[:3, 3] = [0.0, 0.0, -0.5]
        r = W.wire_lengths(_WS, T0 @ se3.exp6(np.array(xi) * [0.3, 0.3, 0.3, 1, 1, 1]))
    r = np.array(r, dtype=float)
    with np.errstate(all="ignore"):
        try:
            T = W.pose_from_wires(_WS, r)
        except DataError as err:
            assert str(err) and "\n" not in str(err)
            assert not from_pose, f"wire lengths of a real pose refused: {err}"   # the success path is tested
            return
    assert np.all(np.isfinite(T))
    assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-9)
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)
    assert np.max(np.abs(W.wire_lengths(_WS, T) - r)) < 2 * _WS.intersection_tol


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(C=st.lists(st.floats(-2, 2), min_size=9, max_size=9), rad=st.lists(st.floats(0, 3), min_size=3, max_size=3),
       side=st.sampled_from([-1, 1]), point=st.one_of(st.none(), st.lists(st.floats(-2, 2), min_size=3, max_size=3)))
def test_three_sphere_intersection_is_a_point_or_an_error(C, rad, side, point):
    C = np.array(C).reshape(3, 3)
    rad = np.array(rad)
    if point is not None:   # spheres through a real point: they meet, so a point must come back
        rad = np.linalg.norm(C - np.array(point), axis=1)
    e1, e2 = C[1] - C[0], C[2] - C[0]
    spread = np.linalg.norm(np.cross(e1, e2)) / max(np.linalg.norm(e1) * np.linalg.norm(e2), 1e-300)
    with np.errstate(all="ignore"):
        try:
            p = W.trilaterate(C, rad, side)
        except DataError as err:
            # only clearly non-collinear centres must succeed (sin of the angle at c1 > 1e-3)
            assert point is None or spread < 1e-3 or min(np.linalg.norm(e1), np.linalg.norm(e2)) < 1e-3, err
            return
    assert np.all(np.isfinite(p))
    assert np.max(np.abs(np.linalg.norm(p - C, axis=1) - rad)) < 1e-3


@FUZZ
@given(readings=st.lists(st.tuples(st.lists(st.floats(-0.2, 3.3), min_size=4, max_size=4),
                                   st.lists(st.floats(0.33, 0.62), min_size=6, max_size=6)),
                         min_size=1, max_size=4))
def test_predict_on_random_readings(robot, readings):
    """Random readings: a clear error (out of range) or poses that are finite or empty, never nan."""
    rows = [HEADER[:10]] + [[repr(float(v)) for v in q + legs] for q, legs in readings]
    with tempfile.TemporaryDirectory() as tmp:
        src = write_rows(Path(tmp) / "readings.csv", rows)
        out = Path(tmp) / "pred.csv"
        rc, stdout, err = call("predict", src, "--out", out)
        assert "Traceback" not in err and "internal error" not in err
        if rc == 2:
            msg = one_error_line(rc, err)
            assert "row " in msg and "column " in msg and "outside the" in msg, msg
            assert not out.exists()
            return
        assert rc in (0, 3), err
        text = out.read_text()
        got = rows_of(out)
    assert "nan" not in text.lower() and "inf" not in text.lower()
    assert got[0] == HEADER + ["x1", "y1", "z1", "qx1", "qy1", "qz1", "qw1"] and len(got) == len(rows)
    empty = []
    for i, r in enumerate(got[1:], start=1):
        assert r[17:24] == r[10:17]                   # the tool pose is also target 1
        if r[10:17] == [""] * 7:
            empty.append(i)
        else:
            vals = np.array([float(v) for v in r[10:17]])
            assert np.all(np.isfinite(vals)) and math.isclose(np.linalg.norm(vals[3:]), 1.0, abs_tol=1e-9)
    assert (rc == 3) == bool(empty)
    for i in empty:
        assert f"row {i}: loops could not be closed" in err


def test_fuzz_success_paths(base, robot, tmp_path):
    """The fuzz tests above accept a clean error; here the unmutated inputs must succeed."""
    rc, _, err = call("predict", base["valid"], "--calibration", base["cal"], "--out", tmp_path / "p.csv")
    assert rc == 0, err
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "robot.yaml"
        f.write_text(yaml.safe_dump(_iwr_config()))
        assert load_robot(f).geometry.A.shape == (6, 3)
    home = robot.home_readings()
    rows = [HEADER[:10], [repr(float(v)) for v in home]]
    src = write_rows(tmp_path / "readings.csv", rows)
    rc, _, err = call("predict", src, "--out", tmp_path / "pred.csv")
    assert rc == 0, err
    got = rows_of(tmp_path / "pred.csv")
    assert len(got) == 2 and all(v != "" for v in got[1][10:])
