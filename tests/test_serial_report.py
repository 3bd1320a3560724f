"""Serial robots: ``simulate``, ``report`` and ``validate``'s rows (issue 13).

* ``simulate --robot ur5`` writes the serial CSV format; its truth reproduces the true poses through
  an independent forward kinematics (4x4 products, :class:`test_serial_cli.Chain`), its noise has
  the stated size, and ``calibrate`` on it recovers the truth: held-out errors against the true
  poses at the noise level (0.5 mm / 0.1 deg errors per parameter before);
* ``report`` of a serial calibration: its parameter table holds CAL.json's values and stds (read
  here from the JSON and converted to mm / mdeg here), its before/after table the rms the test
  computes from ``predict``'s output and the measured positions, the prior and its
  cross-validation table; the 3-D view's skeleton ends at the predicted tip;
* ``validate`` prints the rows of the family: no leg rows for serial robots, no orientation rows
  without orientations.
"""

from __future__ import annotations

import html
import json
import math
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from iwr_calib.cli.app import main

pytest.importorskip("example_robot_data")

from cli_run import ok, run  # noqa: E402  (the CLI helpers)
from test_serial_cli import Chain  # noqa: E402  (the independent forward kinematics)
from test_serial_cli import read_csv as rows_of  # noqa: E402
from report_tables import section_rows

SIGMA, SIGMA_ROT = 20e-6, 40e-6
URL = re.compile(r"(?:https?|ftp|wss?):|(?:src|href)\s*=\s*[\"']?//", re.IGNORECASE)


def _poses(items) -> np.ndarray:
    T = np.repeat(np.eye(4)[None], len(items), axis=0)
    T[:, :3, :3] = Rotation.from_quat([p["quat"] for p in items]).as_matrix()
    T[:, :3, 3] = [p["xyz"] for p in items]
    return T


def _main(*argv) -> None:
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    assert rc == 0, argv


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """ur5, 40 identification + 15 validation poses (full poses), calibrated with the stated noise."""
    d = tmp_path_factory.mktemp("serial_report")
    noise = f"{SIGMA!r},{SIGMA_ROT!r}"
    _main("simulate", "--robot", "ur5", "--poses", 40, "--validation-poses", 15, "--noise", noise, "--seed", 3,
          "--out", d / "sim")
    _main("calibrate", d / "sim" / "identification.csv", "--robot", "ur5", "--out", d / "cal.json", "--noise", noise,
          "--prior", "none")
    return {"dir": d}


# ----------------------------------------------------------------------------- simulate
def test_simulate_truth_noise_and_calibrate_recovers_truth(sim, capsys):
    from iwr_calib.serial.load import load_serial

    d = sim["dir"]
    truth = json.loads((d / "sim" / "truth.json").read_text())
    robot = load_serial("ur5")
    assert truth["robot"] == "serial" and truth["joints"] == robot.joint_names and truth["tip"] == "tool0"
    ident = rows_of(d / "sim" / "identification.csv")
    assert list(ident[0]) == robot.joint_names + ["x1", "y1", "z1", "qx1", "qy1", "qz1", "qw1"] and len(ident) == 40
    q = np.array([[float(r[j]) for j in robot.joint_names] for r in ident])
    # the truth file reproduces its true poses through the independent chain
    theta = np.array([p["value"] for p in truth["parameters"]])
    assert [p["name"] for p in truth["parameters"]] == [p.name for p in robot.parameters]
    T_true = _poses(truth["identification_true_poses"])
    T_chain = Chain(robot).poses(theta, _poses([truth["base"]])[0], q)
    np.testing.assert_allclose(T_chain, T_true, rtol=0, atol=1e-12)
    tol = np.array([0.5e-3 if p["unit"] == "m" else math.radians(0.1) for p in truth["parameters"]])
    assert np.all(np.abs(theta) <= tol) and np.abs(theta / tol).max() > 0.9   # uniform within +/-0.5 mm, 0.1 deg
    # the noise has the stated size: per coordinate sigma, rotation angle rms sigma_rot * sqrt(3)
    p = np.array([[float(r[c]) for c in ("x1", "y1", "z1")] for r in ident])
    quat = np.array([[float(r[c]) for c in ("qx1", "qy1", "qz1", "qw1")] for r in ident])
    assert 0.7 * SIGMA < np.sqrt(np.mean((p - T_true[:, :3, 3]) ** 2)) < 1.3 * SIGMA
    ang = (Rotation.from_matrix(T_true[:, :3, :3]).inv() * Rotation.from_quat(quat)).magnitude()
    assert 0.7 * SIGMA_ROT * math.sqrt(3) < np.sqrt(np.mean(ang ** 2)) < 1.3 * SIGMA_ROT * math.sqrt(3)
    # calibrate (fixture) -> predict the held-out readings -> error against the true poses
    ok(capsys, "predict", d / "sim" / "validation.csv", "--calibration", d / "cal.json", "--out", d / "pred.csv")
    pred = np.array([[float(r[c]) for c in ("x1", "y1", "z1")] for r in rows_of(d / "pred.csv")])
    T_va = _poses(truth["validation_true_poses"])
    err = np.linalg.norm(pred - T_va[:, :3, 3], axis=1)
    assert len(err) == 15 and np.sqrt(np.mean(err ** 2)) < SIGMA       # at the noise level (per coordinate)
    va = rows_of(d / "sim" / "validation.csv")
    q_va = np.array([[float(r[j]) for j in robot.joint_names] for r in va])
    np.testing.assert_allclose(Chain(robot).poses(theta, _poses([truth["base"]])[0], q_va), T_va, rtol=0, atol=1e-12)


def test_simulate_file_layout_offsets_and_bad_options(tmp_path, capsys):
    out = ok(capsys, "simulate", "--robot", "ur10", "--poses", "7", "--noise", "none", "--model", "offsets",
             "--position-only", "--seed", "1", "--out", tmp_path / "one.csv", "--truth", tmp_path / "t.json")
    assert "7 identification poses of serial robot 'ur10'" in out
    rows = rows_of(tmp_path / "one.csv")
    assert len(rows) == 7 and list(rows[0])[-3:] == ["x1", "y1", "z1"] and len(rows[0]) == 9
    truth = json.loads((tmp_path / "t.json").read_text())
    assert truth["model"] == "offsets" and "validation_true_poses" not in truth
    for p in truth["parameters"]:       # offsets: no joint placement errors; base, offsets and target have some
        joint_placement = p["kind"] == "placement" and p["element"] in truth["joints"]
        assert (p["value"] == 0) == joint_placement, p
    p = np.array([[float(r[c]) for c in ("x1", "y1", "z1")] for r in rows])   # noise none: the true positions
    np.testing.assert_allclose(p, [t["xyz"] for t in truth["identification_true_poses"]], rtol=0, atol=1e-15)
    cases = [
        (["--out", tmp_path / "one.csv"], "already exists"),
        (["--out", tmp_path / "x.csv", "--errors", "thesis"], "--errors thesis"),
        (["--out", tmp_path / "x.csv", "--model", "dh54"], "--model dh54"),
        (["--out", tmp_path / "x.csv", "--noise", "1e-5,1e-5,1e-5"], "no legs"),
        (["--out", tmp_path / "x.csv", "--tip", "nope"], "tool frame 'nope'"),
    ]
    for extra, needle in cases:
        rc, _, err = run(capsys, "simulate", "--robot", "ur10", "--poses", "5", *extra)
        lines = err.strip().splitlines()
        assert rc == 2 and len(lines) == 1 and needle in lines[0], (extra, err)
    assert not (tmp_path / "x.csv").exists()      # the layout options of every family: tests/test_simulate.py


# ----------------------------------------------------------------------------- validate rows
def test_validate_prints_the_rows_of_the_family(sim, capsys, tmp_path):
    from iwr_calib.present.tables import format_before_after

    d = sim["dir"]
    out = ok(capsys, "validate", d / "sim" / "validation.csv", "--calibration", d / "cal.json")
    table, coverage = out.splitlines()[2:6], out.splitlines()[6:]
    labels = [ln[:24].strip() for ln in table]
    assert labels == ["RMS position (mm)", "Max. position (mm)", "RMS orientation (deg)", "Max. orientation (deg)"]
    assert len(coverage) == 1 and coverage[0].startswith("predicted uncertainty: ")     # the table's one follower
    assert "-" not in out.split()
    # position only: no orientation rows
    ok(capsys, "simulate", "--robot", "ur5", "--poses", "30", "--noise", "2e-5", "--position-only", "--seed", "4",
       "--out", tmp_path / "p")
    ok(capsys, "calibrate", tmp_path / "p" / "identification.csv", "--robot", "ur5", "--out", tmp_path / "p.json",
       "--noise", "2e-5")
    out = ok(capsys, "validate", tmp_path / "p" / "validation.csv", "--calibration", tmp_path / "p.json")
    assert [ln[:24].strip() for ln in out.splitlines()[2:4]] == ["RMS position (mm)", "Max. position (mm)"]
    assert out.splitlines()[4].startswith("predicted uncertainty: ")
    # the IWR keeps its six rows (a missing value is "-")
    ba = {"before": {"pos_rms_m": 1e-3}, "after": None}
    assert len(format_before_after(ba).splitlines()) == 7 and len(format_before_after(ba, family="serial")
                                                                   .splitlines()) == 2


# ----------------------------------------------------------------------------- report
def test_report_of_a_serial_calibration(sim, capsys, tmp_path):
    from iwr_calib.serial.family import FAMILY

    d = sim["dir"]
    va = d / "sim" / "validation.csv"
    out = ok(capsys, "report", d / "cal.json", "--data", va, "--out", tmp_path / "rep")
    text = (tmp_path / "rep" / "report.html").read_text()
    assert out.strip() == f"wrote {tmp_path / 'rep' / 'report.html'}" and (tmp_path / "rep" / "view.html").is_file()
    assert not URL.search(text) and "<script" not in text
    assert re.findall(r'<section id="([^"]+)">', text) == list(FAMILY.report_sections)
    assert "leg error" not in text.lower() and "Leg errors" not in text
    cal = json.loads((d / "cal.json").read_text())
    # parameters: every one of CAL.json's, value and std in mm (m) or mdeg (rad), identifiable or held
    table = {r[0]: r for r in section_rows(text, "parameters")}
    assert len(cal["parameters"]) == 54
    for p in cal["parameters"]:
        f = 1e3 if p["unit"] == "m" else 1e3 * 180 / math.pi
        row = table[p["name"]]
        assert row[2] == ("mm" if p["unit"] == "m" else "mdeg")
        assert row[3] == f"{p['value'] * f:.5f}"
        assert row[4] == ("-" if p["std"] is None else f"{p['std'] * f:.5f}")
        assert row[-1].startswith("yes" if p["identifiable"] else "no")
    assert sum(p["identifiable"] for p in cal["parameters"]) == 30
    # before/after: "after" is the rms the test computes from predict's output and the measured positions
    ok(capsys, "predict", va, "--calibration", d / "cal.json", "--out", tmp_path / "pred.csv")
    pred = np.array([[float(r[c]) for c in ("x1", "y1", "z1")] for r in rows_of(tmp_path / "pred.csv")])
    meas = np.array([[float(r[c]) for c in ("x1", "y1", "z1")] for r in rows_of(va)])
    e = np.linalg.norm(pred - meas, axis=1)
    ba = {r[0]: r for r in section_rows(text, "validation")}
    assert ba["RMS position (mm)"][2] == f"{np.sqrt(np.mean(e ** 2)) * 1e3:.4f}"
    assert ba["Max. position (mm)"][2] == f"{e.max() * 1e3:.4f}"
    res = json.loads(ok(capsys, "validate", va, "--calibration", d / "cal.json", "--json"))
    assert ba["RMS position (mm)"][1] == f"{res['before']['pos_rms_m'] * 1e3:.4f}"
    assert ba["RMS orientation (deg)"][2] == f"{math.degrees(res['after']['rot_rms_rad']):.5f}"
    assert list(ba) == ["RMS position (mm)", "Max. position (mm)", "RMS orientation (deg)", "Max. orientation (deg)"]
    pose_rows = section_rows(text, "pose-errors")
    assert [r[2] for r in pose_rows if len(r) == 5] == [f"{x * 1e3:.4f}" for x in e]
    assert "No prior (--prior none)" in text
    summary = {r[0]: r[1] for r in section_rows(text, "summary")}
    assert summary["tip frame"] == "tool0" and summary["poses used"] == "40 of 40"
    assert summary["prior"] == "none (--prior none)"
    check_compensation_page(d, text, capsys)


def test_report_prior_cross_validation_identification_data_and_view(sim, tmp_path):
    from iwr_calib.present.report import write_report
    from iwr_calib.serial.report import serial_pose_scene
    from iwr_calib.serial.view import skeleton_points
    from iwr_calib.serial.calfile import load_serial_calibration
    from iwr_calib.serial.csvdata import read_serial_csv

    d = sim["dir"]
    cal = json.loads((d / "cal.json").read_text())
    rms = {"0.1": 41e-6, "1.0": 37.5e-6, "inf": 39.3e-6}
    cal["prior"] = {"scale": 1.0, "std": {"elbow_joint.placement.tx": 1e-3, "elbow_joint.offset": 1e-3},
                    "cross_validation": {"scale": 1.0, "rms_m": rms, "folds": 5, "seed": 0}}
    cal["method"] = "map"
    path = d / "cal_cv.json"
    path.write_text(json.dumps(cal))
    # no --data: the identification data named in the provenance (same SHA-256) are found
    text = write_report(path, out_dir=tmp_path / "r", view=False).read_text()
    assert "Fit on the 40 identification poses of identification.csv (not a validation)" in html.unescape(text)
    cv = section_rows(text, "prior")
    assert ["none (least squares)", "0.0393", ""] in cv and ["1.0", "0.0375", "chosen"] in cv and \
        ["0.1", "0.0410", ""] in cv
    assert ["1 parameter(s) in m", "1", "mm"] in cv and ["1 parameter(s) in rad", "1", "mrad"] in cv
    assert not (tmp_path / "r" / "view.html").exists()
    # the view's skeleton ends at the tip predicted by the calibrated model (predict's tip columns)
    loaded = load_serial_calibration(d / "cal.json")
    data = read_serial_csv(d / "sim" / "validation.csv", loaded.robot)
    from iwr_calib.serial.validation import target_before_after

    _, errors = target_before_after(loaded.robot, data.q, data.p, data.R, calibration=loaded)
    scene, words = serial_pose_scene(loaded, data, errors, max_poses=4)
    paths = scene.object_paths()
    table = scene.pose_table                 # the skeletons of the 4 poses: one set of objects, 4 poses
    assert table.n == 4 and "4 of the 15 poses" in words and not table.kept
    assert {"/meshcat/nominal/joint0", "/meshcat/calibrated/joint0"} <= set(paths)
    assert not any("pose_" in p for p in paths)
    root = loaded.robot.base_pose(loaded.theta, loaded.base_registered)
    pts, _ = skeleton_points(loaded.robot, loaded.model, data.q, root)
    shown = np.unique(np.linspace(0, data.n - 1, 4).round().astype(int))
    np.testing.assert_allclose(table.channel("calibrated/joint2").T[:, :3, 3], pts[shown, 2], rtol=0, atol=1e-12)
    assert main(["predict", str(d / "sim" / "validation.csv"), "--calibration", str(d / "cal.json"), "--out",
                 str(tmp_path / "pred.csv")]) == 0
    tip = np.array([[float(r[c]) for c in ("tip_x", "tip_y", "tip_z")] for r in rows_of(tmp_path / "pred.csv")])
    np.testing.assert_allclose(pts[:, -1], tip, rtol=0, atol=1e-12)


def check_compensation_page(d, text: str, capsys) -> None:
    """The "compensation" section (issue 20 item 5) of the report of ``d/cal.json`` on its validation
    data: its rms equal those of the shared summary (:func:`iwr_calib.deploy.compensation_report.
    compensation_summary`, the serial family's inverse and forward kinematics) for the measured poses
    of target 1, started at the measured readings, and about validate's "before"."""
    from iwr_calib.deploy.compensation_report import compensation_summary
    from iwr_calib.family.protocol import DesiredPoses
    from iwr_calib.serial.calfile import load_serial_calibration
    from iwr_calib.serial.csvdata import read_serial_csv
    from iwr_calib.serial.family import FAMILY

    va = d / "sim" / "validation.csv"
    m = re.search(r'<section[^>]*id="compensation".*?</section>', text, re.S)
    assert m, "no compensation section"
    page = m.group(0)
    assert "measured poses of target1" in page and "position error of sending nominal commands (mm)" in page
    assert "correction of wrist_3_joint (calibrated - nominal command, mdeg)" in page and "<img" in page
    cal = load_serial_calibration(d / "cal.json")
    data = read_serial_csv(va, cal.robot)
    T = np.repeat(np.eye(4)[None], data.n, axis=0)
    T[:, :3, :3], T[:, :3, 3] = data.R[:, 0], data.p[:, 0]
    desired = DesiredPoses(T=T, p=T[:, :3, 3], frame=1, slot=0, start=data.q,
                           start_names=tuple(cal.robot.joint_names))
    nominal = FAMILY.registered_nominal(cal.robot, cal, data.q, data.p)
    table, _ = compensation_summary(FAMILY, cal.robot, cal, nominal, desired, figure=False)
    assert table["n_poses"] == data.n == 15 and table["n_solved"] >= 14
    missed = 15 - table["n_solved"]
    assert (f"{missed} pose(s) had no inverse kinematics solution within the limits" in page) == (missed > 0)
    rows = {r[0]: r for r in section_rows(text, "compensation")}
    row = rows["position error of sending nominal commands (mm)"]
    assert row[1:] == [f"{table['nominal_commands_pos_rms_m'] * 1e3:.4f}",
                       f"{table['nominal_commands_pos_max_m'] * 1e3:.4f}"]
    res = json.loads(ok(capsys, "validate", va, "--calibration", d / "cal.json", "--json"))
    assert table["nominal_commands_pos_rms_m"] == pytest.approx(res["before"]["pos_rms_m"], rel=0.05)
