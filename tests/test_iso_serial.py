"""ISO 9283 for serial robots through the family pipeline (``iwr-calib iso9283 --plan --robot ur5``, a serial
calibration with ``--repeatability``, a simulated measured test through the analysis and the report).

The plan's geometry is checked from the cube rebuilt here (distances to the corners), its readings by
plain Pinocchio forward kinematics of the URDF (no iwr-calib kinematics), its centre against the
candidates the docs describe; the measured test is simulated with the calibration's TRUE robot.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pinocchio as pin
import pytest

from compensation_cases import plain_fk, run
from iso_cases import ur5_calibrated
from iwr_calib.errors import DataError
from iwr_calib.metrology.iso_plan import iso_plan, iso_positions
from iwr_calib.jobs.iso_plan import POSE_COLUMNS, _check_reached
from iwr_calib.model import se3
from iwr_calib.serial import iso as SI
from iwr_calib.serial.family import FAMILY
from iwr_calib.serial.load import example_robot_urdf, load_serial
from test_iso_plan import check_geometry

pytest.importorskip("example_robot_data")
URDF = str(example_robot_urdf("ur5"))
JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
          "wrist_3_joint"]


def read_plan(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array([[float(c) for c in r] for r in rows[1:]])


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    return ur5_calibrated(tmp_path_factory.mktemp("ur5"))


def test_plan_of_the_nominal_ur5(tmp_path, capsys):
    out = tmp_path / "cmd.csv"
    rc, stdout, err = run(capsys, "iso9283", "--plan", "--robot", URDF, "--out", out)
    assert rc == 0, err
    assert "the largest that fits" in stdout and "best-conditioned" in stdout
    header, A = read_plan(out)
    assert tuple(header) == POSE_COLUMNS + tuple(JOINTS)
    np.testing.assert_array_equal(A[:, 0], [1, 2, 3, 4, 5])
    P, quat, q = A[:, 1:4], A[:, 4:8], A[:, 8:]
    side = float(np.ptp(P[1:, 0]) / 0.8)
    check_geometry(P, side)                                  # 10 % of the diagonal from the corners
    assert side >= 0.3
    np.testing.assert_allclose(quat, np.broadcast_to(quat[0], (5, 4)), atol=0)
    # the readings reach each position: plain forward kinematics of the URDF
    model = pin.buildModelFromUrdf(URDF)
    T = plain_fk(model, q, "tool0")
    assert np.abs(T[:, :3, 3] - P).max() < 1e-9
    assert se3.rotation_error(T[:, :3, :3], se3.pose_from_position_quat(P, quat)[:, :3, :3]).max() < 1e-9
    assert np.all((q >= model.lowerPositionLimit) & (q <= model.upperPositionLimit))
    # the cube stays above the robot's base plane (z = 0 of its world frame)
    corners = P[0] + side / 2 * np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])
    assert corners[:, 2].min() >= 0
    # the centre: one of the best-conditioned samples the docs describe, and no larger cube fits around it
    rob = load_serial(URDF, "tool0")
    nominal = rob.perturbed_model(rob.zero())
    cands, floor = SI.centre_candidates(rob, nominal)
    assert floor and len(cands) == SI.CANDIDATES
    chosen = [c for c in cands if np.abs(c.T[:3, 3] - P[0]).max() < 1e-12]
    assert len(chosen) == 1
    reach = SI.serial_reach(rob, nominal, chosen[0].readings, np.eye(4))
    bigger = side + 0.01
    pts = np.vstack([iso_positions(P[0], bigger), P[0] + bigger / 2 * (corners - P[0]) / (side / 2)])
    Tb = np.repeat(chosen[0].T[None], len(pts), axis=0)
    Tb[:, :3, 3] = pts
    assert not reach(Tb).reachable.all()
    # the other candidates have no larger cube
    for c in cands:
        if c is not chosen[0]:
            try:
                assert iso_plan(SI.serial_reach(rob, nominal, c.readings, np.eye(4)), c.T).side <= side
            except DataError as err:                          # no cube at all around it
                assert "no cube" in str(err)
    # a given side that is too large: one line naming the position
    rc, _, err = run(capsys, "iso9283", "--plan", "--robot", URDF, "--out", tmp_path / "big.csv", "--side", "3")
    assert rc == 2 and "cannot be reached" in err and err.count("\n") == 1


def test_plan_of_a_calibrated_ur5_predicts_and_a_measured_test_runs_through_the_report(ur5, tmp_path, capsys):
    out = tmp_path / "cmd.csv"
    sigma = 1e-5
    rc, stdout, err = run(capsys, "iso9283", "--plan", "--calibration", ur5.cal_path, "--side", "0.3",
                          "--repeatability", f"{sigma},2e-5", "--out", out)
    assert rc == 0, err
    assert "predicted before any measurement" in stdout and "cmd.json" in stdout
    header, A = read_plan(out)
    P, q = A[:, 1:4], A[:, 8:]
    check_geometry(P, 0.3)
    T_cal = ur5.rob.target_poses(q, model=ur5.cal.model, tip=True)[:, -1]
    assert np.abs(T_cal[:, :3, 3] - P).max() < 1e-9                # the calibrated robot reaches them
    nominal = ur5.rob.perturbed_model(ur5.rob.zero(), ur5.cal.base_registered)
    T_nom = ur5.rob.target_poses(q, model=nominal, tip=True)[:, -1]
    assert np.abs(T_nom[:, :3, 3] - P).max() > 1e-5                # the nominal one does not: the calibration matters
    pred = json.loads((tmp_path / "cmd.json").read_text())
    assert pred["predicted"] is True and pred["family"] == "serial" and set(pred["positions"]) == set("12345")
    assert pred["plan"]["path"] == str(out) and pred["assumptions"]["repeatability_rad"] == 2e-5
    for f in pred["positions"].values():
        assert 0 < f["AP_p"] < f["AP_p_95"] and f["RP_l"] == pytest.approx(3.5553 * sigma, rel=1e-4)
        assert f["RP_a"] == pytest.approx(6e-5) and "AP_a" in f          # full-pose calibration: AP_a predicted
    assert pred["distance"]["RD_p"] == pytest.approx(3 * math.sqrt(2) * sigma)
    # a measured test of the TRUE robot: 30 cycles, sigma per axis
    rng = np.random.default_rng(3)
    true = ur5.rob.target_poses(q, model=ur5.ex.model_true, tip=True)[:, -1, :3, 3]
    rows = [(c, k + 1, *(true[k] + rng.normal(0, sigma, 3)).tolist()) for c in range(1, 31) for k in range(5)]
    meas = tmp_path / "measured.csv"
    meas.write_text("cycle,position,x,y,z\n" + "".join(f"{c},{k},{x!r},{y!r},{z!r}\n" for c, k, x, y, z in rows))
    iso = tmp_path / "iso.json"
    rc, stdout, err = run(capsys, "iso9283", meas, "--commanded", out, "--out", iso, "--report")
    assert rc == 0, err
    res = json.loads(iso.read_text())
    assert res["predicted"]["path"] == str(tmp_path / "cmd.json")           # found beside CMD.csv
    att = np.array([r[2:] for r in rows]).reshape(30, 5, 3)
    for k in range(5):
        f = res["positions"][str(k + 1)]
        assert f["AP_p"] == pytest.approx(np.linalg.norm(att[:, k].mean(axis=0) - P[k]), rel=1e-9)
        assert f["AP_p"] < 2 * pred["positions"][str(k + 1)]["AP_p_95"]    # the true robot is within its uncertainty
    assert "predicted AP_p mean / 95 %" in stdout and "predicted |AD_p|" in stdout
    html = (tmp_path / "iso_report.html").read_text()
    assert '<section id="predicted">' in html and "within 95 %" in html
    assert html.count("data:image/png;base64,") == 3
    assert f"{pred['positions']['1']['AP_p_95'] * 1e6:.2f}" in html
    # the prediction of another plan: refused when given, left out (warning, note) when found beside CMD.csv
    other = tmp_path / "other.csv"
    assert run(capsys, "iso9283", "--plan", "--calibration", ur5.cal_path, "--side", "0.25", "--out", other)[0] == 0
    rc, _, err = run(capsys, "iso9283", meas, "--commanded", other, "--out", tmp_path / "x.json", "--predicted",
                     tmp_path / "cmd.json")
    assert rc == 2 and "the prediction is of another plan" in err and err.count("\n") == 1
    (tmp_path / "other.json").write_text((tmp_path / "cmd.json").read_text())
    rc, _, err = run(capsys, "iso9283", meas, "--commanded", other, "--out", tmp_path / "y.json")
    assert rc == 0 and "not compared" in err
    res = json.loads((tmp_path / "y.json").read_text())
    assert res["predicted"] is None and any("was not compared" in n for n in res["notes"])


def test_prediction_options_are_one_line_errors(ur5, tmp_path, capsys):
    cases = [
        (["--plan", "--robot", URDF, "--repeatability", "1e-5", "--out", tmp_path / "a.csv"], "needs --calibration"),
        (["--plan", "--calibration", ur5.cal_path, "--repeatability", "abc", "--out", tmp_path / "b.csv"],
         "--repeatability 'abc': give SIGMA[,SIGMA_ROT]"),
        (["--plan", "--calibration", ur5.cal_path, "--repeatability", "0", "--out", tmp_path / "b.csv"],
         "--repeatability '0'"),
        (["--plan", "--calibration", ur5.cal_path, "--repeatability", "1e-5", "--out", tmp_path / "p.json"],
         "give CMD.csv a .csv name"),
        (["--plan", "--robot", URDF, "--predicted", tmp_path / "p.json", "--out", tmp_path / "c.csv"],
         "belong to the analysis of a test"),
        ([tmp_path / "m.csv", "--commanded", tmp_path / "c.csv", "--repeatability", "1e-5", "--out",
          tmp_path / "i.json"], "--repeatability only with --plan"),
        (["--plan", "--robot", "iwr", "--tip", "tool0", "--out", tmp_path / "d.csv"], "--tip: only for serial robots"),
    ]
    for argv, message in cases:
        rc, _, err = run(capsys, "iso9283", *argv)
        assert rc == 2 and message in err and err.count("\n") == 1, (argv, err)
    assert not (tmp_path / "a.csv").exists() and not (tmp_path / "b.csv").exists()


def test_a_five_joint_arm_plans_positions_only():
    rob = load_serial(URDF, "tool0", joints=JOINTS[:5])
    plan = FAMILY.iso_positions(rob, None, 0.2)
    assert not plan.orientation
    check_geometry(plan.poses[:, :3, 3], 0.2)
    T = rob.target_poses(plan.readings, model=rob.perturbed_model(rob.zero()), tip=True)[:, -1]
    assert np.abs(T[:, :3, 3] - plan.poses[:, :3, 3]).max() < 1e-9
    np.testing.assert_allclose(plan.poses[:, :3, :3], T[:, :3, :3], atol=1e-12)   # the orientation it attains
    _check_reached(FAMILY, rob, None, plan)
