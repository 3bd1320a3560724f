"""End-to-end happy path of the command line on small simulated data.

simulate -> calibrate -> validate --json -> identifiability --json -> predict -> export ->
``load_robot(exported yaml)`` reproduces the calibrated predictions to 1e-9 m; plus ``show``,
``--units mm-deg``, ``--help`` of every command and a real ``.venv/bin/iwr-calib`` run.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iwr_calib.model import kinematics as K
from iwr_calib.calibrate.calfile import load_calibration
from iwr_calib.cli.app import build_parser, main
from iwr_calib.model.closure import close_loops
from iwr_calib.measure.csvio import read_measurements
from iwr_calib.model.robot import load_robot

N_ID, N_VA, SEED = 20, 8, 3
SIX_KEYS = ("legs_rms_m", "legs_max_m", "pos_rms_m", "pos_max_m", "rot_rms_rad", "rot_max_rad")
EXE = Path(sys.executable).with_name("iwr-calib")


# BLAS threads: tests/conftest.py sets single-threaded BLAS before numpy is imported.


def run(capsys, *argv):
    """``main(argv)`` -> (exit status, stdout, stderr)."""
    capsys.readouterr()
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse (--help, usage errors)
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """Run the whole chain once; every test below checks one step of it."""
    import contextlib
    import io

    d = tmp_path_factory.mktemp("cli")
    results = {}

    def call(name, *argv):
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main([str(a) for a in argv])
        results[name] = (rc, out.getvalue(), err.getvalue())
        assert rc == 0, (name, err.getvalue())
        return out.getvalue()

    sim = d / "sim"
    call("simulate", "simulate", "--out", sim, "--poses", N_ID, "--validation-poses", N_VA, "--seed", SEED)
    ident, valid = sim / "identification.csv", sim / "validation.csv"
    hashes = {p: sha(p) for p in (ident, valid)}
    cal = d / "cal.json"
    call("calibrate", "calibrate", ident, "--out", cal, "--quiet")
    call("validate", "validate", valid, "--calibration", cal, "--json")
    call("identifiability", "identifiability", ident, "--json")
    pred = d / "pred.csv"
    call("predict", "predict", valid, "--calibration", cal, "--out", pred)
    exp = d / "export"
    call("export", "export", cal, "--out", exp)
    return {"dir": d, "ident": ident, "valid": valid, "cal": cal, "pred": pred, "export": exp,
            "results": results, "hashes": hashes}


def test_simulate_writes_identification_validation_and_truth(chain):
    sim = chain["ident"].parent
    assert sorted(p.name for p in sim.iterdir()) == ["identification.csv", "truth.json", "validation.csv"]
    assert read_measurements(chain["ident"]).n == N_ID
    m = read_measurements(chain["valid"])
    assert m.n == N_VA and m.has_pose and m.has_legs
    truth = json.loads((sim / "truth.json").read_text())
    assert truth["format"] == "iwr-calib/simulation-truth" and truth["seed"] == SEED
    assert len(truth["validation_true_poses"]) == N_VA
    assert not list(sim.glob(".*.tmp")), "temporary files left behind"


def test_calibrate_writes_cal_json_with_base_and_outliers(chain):
    d = json.loads(chain["cal"].read_text())
    assert d["format"] == "iwr-calib/calibration" and d["version"] == 1 and d["robot"] == "iwr"
    assert d["outliers"] == []  # clean simulated data: nothing flagged
    assert len(d["base"]["xyz"]) == 3 and len(d["base"]["quat"]) == 4
    assert math.isclose(float(np.linalg.norm(d["base"]["quat"])), 1.0, abs_tol=1e-12)
    # the random true base errors are ~1 mm: the base is not the nominal identity
    assert 1e-5 < np.linalg.norm(d["base"]["xyz"]) < 5e-3
    assert d["fit"]["n_used"] == d["fit"]["n_poses"] == N_ID
    assert d["fit"]["unclosed_rows"] == []
    assert d["fit"]["legs_rms_m"] < 1e-5
    assert len(d["unidentifiable"]) == len(d["parameters"]) - len(d["identifiable"]) > 0
    rc, out, err = chain["results"]["calibrate"]
    assert "poses used" in out and f"wrote {chain['cal']}" in out and err == ""


def test_validate_json_before_after(chain):
    ba = json.loads(chain["results"]["validate"][1])
    for stage in ("before", "after"):
        for key in SIX_KEYS:
            assert isinstance(ba[stage][key], float) and math.isfinite(ba[stage][key]), (stage, key)
        assert ba[stage]["n_closed"] == N_VA
    assert ba["unclosed_rows"] == {"before": [], "after": []}
    assert ba["after"]["pos_rms_m"] < 3e-5 < ba["before"]["pos_rms_m"]
    assert ba["after"]["pos_rms_m"] < ba["before"]["pos_rms_m"] / 10
    assert ba["after"]["rot_rms_rad"] < ba["before"]["rot_rms_rad"] / 10


def test_identifiability_json(chain):
    d = json.loads(chain["results"]["identifiability"][1])
    assert d["n_parameters"] == 82 and d["rank"] == 54
    assert math.isfinite(d["condition_number"]) and d["condition_number"] >= 1
    assert len(d["unidentifiable"]) == 82 - 54
    assert set(d["observability"]) == {"O1", "O2", "O3", "O4", "O5"}
    assert all(v > 0 for v in d["observability"].values())
    assert d["joints_never_moved"] == [] and d["n_poses"] == N_ID
    assert "singular_values" not in d


def test_predict_writes_one_pose_per_row(chain):
    with open(chain["pred"], newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == N_VA
    assert list(rows[0])[:17] == ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6",
                                  "x", "y", "z", "qx", "qy", "qz", "qw"]
    pred = read_measurements(chain["pred"])
    meas = read_measurements(chain["valid"])
    np.testing.assert_array_equal(pred.q, meas.q)
    np.testing.assert_array_equal(pred.legs, meas.legs)
    # calibrated predictions match the measured (noisy) poses to the simulated noise level
    assert np.max(np.linalg.norm(pred.position - meas.position, axis=1)) < 3e-5
    assert f"predicted {N_VA} of {N_VA}" in chain["results"]["predict"][1]


def test_exported_robot_reproduces_calibrated_predictions(chain):
    exp = chain["export"]
    yaml_path = exp / "iwr_calibrated.yaml"
    urdf_path = exp / "iwr_calibrated.urdf"
    assert yaml_path.is_file() and urdf_path.is_file()
    robot = load_robot(yaml_path)
    meas = read_measurements(chain["valid"])
    pred = read_measurements(chain["pred"])
    fk = K.tool_poses(robot.geometry, meas.q, meas.legs)
    assert np.max(np.abs(fk.T_M_T[:, :3, 3] - pred.position)) < 1e-9
    cal = load_calibration(chain["cal"])
    fk_cal = K.tool_poses(cal.geometry, meas.q, meas.legs)
    assert np.max(np.abs(fk.T_M_T - fk_cal.T_M_T)) < 1e-9
    # ... and so does the exported Pinocchio model itself (loops closed on the 25-DOF tree)
    for j in range(2):
        closed = close_loops(robot, np.r_[meas.q[j], meas.legs[j]])
        assert np.max(np.abs(closed.T_M_T - fk_cal.T_M_T[j])) < 1e-9


def test_inputs_untouched_and_no_temporary_files(chain):
    for path, digest in chain["hashes"].items():
        assert sha(path) == digest
    assert not list(chain["dir"].rglob(".*.tmp"))


def test_units_mm_deg_reads_the_same_data(chain, tmp_path, capsys):
    m = read_measurements(chain["valid"])
    mm = tmp_path / "validation_mm.csv"
    with open(mm, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6", "x", "y", "z",
                    "qx", "qy", "qz", "qw"])
        for j in range(m.n):
            q = [m.q[j, 0] * 1e3, m.q[j, 1] * 1e3, math.degrees(m.q[j, 2]), math.degrees(m.q[j, 3])]
            w.writerow([repr(float(v)) for v in q + list(m.legs[j] * 1e3) + list(m.position[j] * 1e3)
                        + list(m.quat[j])])
    rc_si, out_si, _ = run(capsys, "validate", chain["valid"], "--calibration", chain["cal"], "--json")
    rc_mm, out_mm, err = run(capsys, "validate", mm, "--calibration", chain["cal"], "--json", "--units", "mm-deg")
    assert rc_si == rc_mm == 0, err
    a, b = json.loads(out_si), json.loads(out_mm)
    for stage in ("before", "after"):
        for key in SIX_KEYS:
            assert math.isclose(a[stage][key], b[stage][key], rel_tol=1e-6, abs_tol=1e-12), (stage, key)
    # without the option the millimetre file is refused, naming the file, row and column
    rc, _, err = run(capsys, "validate", mm)
    assert rc == 2 and "looks like millimetres" in err and "row 1, column l1" in err and str(mm) in err


def test_show_writes_html(tmp_path, capsys):
    out = tmp_path / "robot.html"
    rc, stdout, err = run(capsys, "show", "--out", out)
    assert rc == 0, err
    assert out.read_text(encoding="utf-8").lstrip().lower().startswith("<!doctype html")
    rc, _, err = run(capsys, "show", "--out", out)
    assert rc == 2 and "already exists; use --force" in err


def test_show_prints_the_tool_pose_of_the_readings(tmp_path, capsys):
    """The printed tool pose, put through the closed-form inverse kinematics, gives back the legs
    (an independent check of show's forward kinematics); readings outside a range are refused."""
    import re

    import pinocchio as pin

    from iwr_calib import load_robot
    from iwr_calib.model import kinematics as K

    readings = [0.1, -0.3, 0.6, 0.5, 0.42, 0.45, 0.40, 0.43, 0.44, 0.41]
    out = tmp_path / "robot.html"
    rc, stdout, err = run(capsys, "show", "--out", out, "--readings", ",".join(map(str, readings)))
    assert rc == 0, err
    m = re.search(r"xyz \[([^\]]+)\] m, quaternion xyzw \[([^\]]+)\]", stdout)
    assert m, stdout
    xyz = np.array([float(v) for v in m.group(1).split(",")])
    quat = np.array([float(v) for v in m.group(2).split(",")])
    T = np.eye(4)
    T[:3, :3] = pin.Quaternion(quat[3], *quat[:3]).normalized().toRotationMatrix()
    T[:3, 3] = xyz
    robot = load_robot("iwr")
    legs = K.leg_lengths(robot.geometry, np.array([readings[:4]]), T[None])[0]
    assert np.allclose(legs, readings[4:], atol=5e-6)            # 6 printed decimals (um)
    bad = tmp_path / "bad.html"
    rc, _, err = run(capsys, "show", "--out", bad, "--readings", "5," + ",".join(map(str, readings[1:])))
    assert rc == 2 and "q1 = 5 m is outside its range [0, 0.8] m" in err and not bad.exists()


@pytest.mark.parametrize("command", ["show", "simulate", "calibrate", "predict", "validate", "identifiability",
                                     "export", "report", "solidworks", "demo"])
def test_every_command_has_help(command, capsys):
    rc, out, _ = run(capsys, command, "--help")
    assert rc == 0 and f"iwr-calib {command}" in out


def test_parser_lists_the_contract_commands():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert {"simulate", "calibrate", "predict", "validate", "identifiability", "export"} <= set(sub.choices)


def test_real_executable_end_to_end(chain):
    """The installed console script: JSON on stdout, status 0, nothing on stderr."""
    assert EXE.exists(), EXE
    proc = subprocess.run([str(EXE), "validate", str(chain["valid"]), "--calibration", str(chain["cal"]), "--json"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    ba = json.loads(proc.stdout)
    assert ba["after"]["pos_rms_m"] < 3e-5


def test_show_range_slack_is_one_micrometre():
    """show accepts a reading up to 1e-6 (m or rad) outside its range, as the measurement reader does,
    and refuses one further out; the unit in the message is rad for q3, q4 and m otherwise."""
    from iwr_calib.errors import UserError
    from iwr_calib.model.config import ACTUATED_JOINTS
    from iwr_calib.iwr.show import check_ranges

    ranges = {n: (0.0, 1.0) for n in ACTUATED_JOINTS}
    for k, name in enumerate(ACTUATED_JOINTS):
        for v, accepted in ((1.0 + 1e-6, True), (-1e-6, True), (1.0 + 2e-6, False), (-2e-6, False)):
            r = np.full(10, 0.5)
            r[k] = v
            if accepted:
                check_ranges(r, ranges)
                continue
            unit = "rad" if name in ("q3", "q4") else "m"
            with pytest.raises(UserError, match=f"{name} = .* {unit} is outside its range"):
                check_ranges(r, ranges)
